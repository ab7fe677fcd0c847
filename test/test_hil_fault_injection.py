"""rig_simulator's fault injection (hil/dynamometer.py): the measured stream is the healthy one up to
fault_start_s, then carries the tooth fault, grown as the parameters say."""
from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from gear_dynamics.errors import ConfigError
from gear_dynamics.hil.dynamometer import FaultInjection, MeasuredStream
from gear_dynamics.hil.profiles import constant

PAIR = {"model": {"name": "pair", "units": "SI"},
        "bodies": [{"name": "pinion", "inertia": 2e-3, "base_radius": 0.03},
                   {"name": "gear", "inertia": 8e-3, "base_radius": 0.06}],
        "meshes": [{"name": "mesh", "type": "spur", "pinion": "pinion", "gear": "gear", "teeth_pinion": 20,
                    "teeth_gear": 40, "stiffness": {"mean": 1e8}, "damping": {"ratio": 0.1}}],
        "drives": [{"name": "motor", "dof": "pinion.theta", "mode": "torque", "value": 0.0}],
        "solver": {"dt": 2e-5}}


def stream(tmp_path, fault=None, seed=3):
    path = tmp_path / "pair.yaml"
    path.write_text(yaml.safe_dump(PAIR))
    # 300 rpm = 31.4 rad/s: a pinion revolution in 0.2 s, 10 blocks of 0.02 s
    return MeasuredStream(str(path), constant(300.0, 0.0, 50.0), 0.0, stiffness_error=0.0, damping_error=0.0,
                          noise_dte=0.0, seed=seed, brake_dof="gear.theta", fault=fault)


def blocks(s, n):
    out = [s.next_block() for _ in range(n)]
    return np.concatenate([o[2]["mesh"][0] for o in out]), np.concatenate([o[2]["mesh"][5] for o in out])


def test_the_injected_fault_starts_at_its_time_on_its_tooth(tmp_path):
    healthy_dte, _ = blocks(stream(tmp_path), 40)
    s = stream(tmp_path, FaultInjection("mesh", "pinion", 7, 0.2, start_s=0.3))
    dte, phase = blocks(s, 40)
    t = np.arange(len(dte)) * s.sample_period
    before = t < 0.3
    np.testing.assert_array_equal(dte[before], healthy_dte[before])      # healthy until the onset
    with np.errstate(invalid="ignore", divide="ignore"):    # the first sample: both 0
        ratio = dte / healthy_dte
    tooth = np.floor(np.mod(phase, 2 * math.pi * 20) / (2 * math.pi))
    settled = (~before) & (np.mod(phase, 2 * math.pi) / (2 * math.pi) > 0.4)   # the step's ringing decayed
    assert np.median(ratio[settled & (tooth == 7)]) == pytest.approx(1 / 0.8, rel=0.01)
    np.testing.assert_allclose(ratio[settled & (tooth == 7)], 1 / 0.8, rtol=0.04)   # + the ringing
    np.testing.assert_allclose(ratio[settled & (np.abs(tooth - 7) > 1)], 1.0, atol=0.02)
    assert s.fault_severity == 0.2


def test_growth_and_bad_faults():
    f = FaultInjection("mesh", "gear", 3, 0.1, start_s=2.0, growth_per_s=0.02)
    assert [f.severity_at(t) for t in (1.9, 2.0, 4.5, 9.0)] == pytest.approx([0.0, 0.0, 0.05, 0.1])
    assert FaultInjection("mesh", "gear", 3, 0.1, start_s=2.0).severity_at(2.0) == 0.1
    with pytest.raises(ConfigError, match="fault_loss"):
        FaultInjection("mesh", "gear", 3, 1.0)


def test_a_fault_on_a_missing_tooth_is_refused(tmp_path):
    with pytest.raises(ValueError, match="tooth 20"):
        stream(tmp_path, FaultInjection("mesh", "pinion", 20, 0.1))
