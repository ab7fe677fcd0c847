"""Shooting, pseudo-arclength continuation and Floquet multipliers against closed forms,
harmonic balance and brute-force sweeps."""
from __future__ import annotations

import cmath
import math

import numpy as np
import pytest

from gear_dynamics.analysis.continuation import branch_amplitude, continue_branch
from gear_dynamics.analysis.floquet import ModelFlow, ODEFlow
from gear_dynamics.analysis.model_path import model_data
from gear_dynamics.analysis.sweep import SweepSettings, run_sweep
from gear_dynamics.errors import ConfigError

W = "meshes[0].phase.frequency"


def _oscillator_data(c=0.1, k=1.0, amp=0.1):
    return {"model": {"name": "osc", "units": "dimensionless"},
            "bodies": [{"name": "b", "dofs": ["x"], "mass": 1.0}],
            "meshes": [{"name": "mesh", "type": "generic", "phase": {"frequency": 0.5},
                        "stiffness": {"mean": k, "harmonics": []}, "backlash_half": 0.0,
                        "damping": {"coefficient": c}, "lines": [{"name": "line", "terms": {"b.x": 1.0}}]}],
            "loads": [{"name": "f", "dof": "b.x", "type": "harmonic", "mesh": "mesh", "order": 1, "amplitude": amp}]}


def test_linear_oscillator_branch_is_the_closed_form_response_with_its_floquet_multipliers():
    """x'' + c x' + k x = F cos(W t): amplitude F / sqrt((k - W^2)^2 + (c W)^2) and multipliers
    exp((-c/2 +- i w_d) T), T = 2 pi / W, along the whole branch W = 0.5 .. 1.5."""
    c, k, F = 0.1, 1.0, 0.1
    flow = ModelFlow(_oscillator_data(c, k, F), "<oscillator>", W, steps_per_period=256)
    br = continue_branch(flow, np.zeros(2), 0.5, 1.5, ds=0.05, ds_max=0.5)
    assert br.p[-1] >= 1.5 and len(br.points) > 10 and not br.bifurcations
    wd = math.sqrt(k - c * c / 4)
    for q in br.points:
        Wq = q.p
        amp = math.hypot(q.x[0], q.x[1] / Wq)                  # x = A cos(W t - phi) on the section t = 0
        assert amp == pytest.approx(F / math.hypot(k - Wq * Wq, c * Wq), rel=2e-4)
        T = 2 * math.pi / Wq
        expected = cmath.exp(complex(-c / 2, wd) * T)
        mu = q.multipliers
        assert np.allclose(np.sort(np.abs(mu)), abs(expected), rtol=1e-5)
        assert min(abs(mu[0] - expected), abs(mu[0] - expected.conjugate())) < 1e-5
        assert q.stable


def test_duffing_fold_points_match_the_harmonic_balance_curve():
    """x'' + 2 zeta x' + x + g x^3 = F cos(W t): the two folds of the hardening response against the
    turning points of the one-term harmonic balance ((1 + 3/4 g a^2 - W^2)^2 + (2 zeta W)^2) a^2 = F^2;
    the branch between the folds is unstable (a real multiplier > 1)."""
    zeta, g, F = 0.05, 0.5, 0.1

    def f(t, y, Wp):
        return np.array([y[1], -2 * zeta * y[1] - y[0] - g * y[0] ** 3 + F * math.cos(Wp * t)])

    flow = ODEFlow(f, lambda Wp: 2 * math.pi / Wp, 2, steps_per_period=96)
    br = continue_branch(flow, np.array([0.1, 0.0]), 0.8, 1.4, ds=0.05, ds_max=0.3, max_points=300)
    folds = sorted(b.p for b in br.bifurcations if b.kind == "fold")
    # harmonic balance: W^2 from the quadratic at each a; folds are the extremes of W(a)
    a = np.linspace(0.05, 1.5, 300001)
    cc = 1 + 0.75 * g * a * a
    B = 2 * cc - 4 * zeta * zeta
    disc = B * B - 4 * (cc * cc - F * F / (a * a))
    upper = np.sqrt(np.where(disc >= 0, (B + np.sqrt(np.abs(disc))) / 2, np.nan))
    d = np.sign(np.diff(upper))
    turning = upper[1:-1][(d[1:] * d[:-1]) < 0]
    assert len(folds) == 2 and len(turning) == 2
    np.testing.assert_allclose(folds, np.sort(turning), rtol=0.02)
    between = [q for q in br.points if folds[0] < q.p < folds[1]]
    assert any(not q.stable for q in between)
    unstable = [q for q in br.points if not q.stable]
    assert all(np.max(np.abs(q.multipliers)) > 1 and abs(q.multipliers[0].imag) < 1e-9 for q in unstable)


def test_stable_branch_coincides_with_brute_force_sweep_points():
    """gear_pair's impacting branch from w = 1.2 down to 0.65 against a decreasing sweep with the state
    carried: the sweep's max DTE at each w lies on the continued (stable) branch."""
    data, src = model_data("gear_pair")
    flow = ModelFlow(data, src, W, steps_per_period=128)
    br = continue_branch(flow, flow.initial(1.2), 1.2, 0.65, ds=0.05, ds_max=0.3, settle=200)
    mx, _ = branch_amplitude(flow, br, 0, 128)
    assert br.stable.all()
    vals = tuple(np.round(np.linspace(0.7, 1.2, 21), 6))       # small steps: the carried state stays on the branch
    sw = run_sweep(data, src, SweepSettings(W, vals, "backward", True, 150, 20, 128))
    order = np.argsort(br.p)
    for p in sw.points:
        on_branch = np.interp(p.value, br.p[order], mx[order])
        assert p.dte_max == pytest.approx(on_branch, rel=2e-3), p.value
        assert p.period == 1


def test_angle_driven_models_are_refused_with_a_clear_error():
    data, src = model_data("hypoid_axle")
    with pytest.raises(ConfigError) as exc:
        ModelFlow(data, src)
    assert "time-periodic" in str(exc.value)
