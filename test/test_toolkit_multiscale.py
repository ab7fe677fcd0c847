"""The multiple-scales primary resonance against direct integration of the delayed equation."""
from __future__ import annotations

import math

import numpy as np
import pytest

from gear_dynamics.analysis.multiscale import PrimaryResonance, integrate_dde, paper_form
from gear_dynamics.analysis.sweep import SweepSettings, run_sweep

TAU = 2 * math.pi / 9        # the paper's T/9 at w0 = 1


def test_amplitude_curve_agrees_with_direct_integration_of_the_delayed_equation():
    """Small epsilon (zeta 0.01, f 0.004, rho2 0.02, gains 0.01 / 0.005, delays T/9): a(sigma) from the
    amplitude-frequency equation within 2.5 % of the integrated response near the resonance."""
    p = PrimaryResonance(zeta=0.01, rho2=0.02, f=0.004, g_d=0.01, g_v=0.005, tau_d=TAU, tau_v=TAU)
    w0 = p.omega0()
    for sigma in (-0.03, -0.01, 0.0, 0.01, 0.02):
        a_direct, _ = integrate_dde(p, w0 + sigma, transient_periods=150, record_periods=20, steps_per_period=64)
        roots = p.amplitude_at(sigma)
        assert len(roots) == 1
        assert roots[0] == pytest.approx(a_direct, rel=0.025), sigma
    s_peak, a_peak = p.peak()
    a_direct, _ = integrate_dde(p, w0 + s_peak, transient_periods=200, record_periods=20, steps_per_period=64)
    assert a_peak == pytest.approx(a_direct, rel=0.01)


def test_delayed_gains_shift_and_damp_as_the_averaged_equations_say():
    """Effective damping mu and frequency shift nu: a positive delayed-velocity gain with a short delay
    lowers the damping; the integrated peak amplitude follows F / (2 w0 mu)."""
    base = PrimaryResonance(zeta=0.02, f=0.004)
    ctrl = base.with_(g_v=0.01, tau_v=TAU)
    assert ctrl.mu() == pytest.approx(0.02 - 0.01 * math.cos(TAU) / 2)
    assert ctrl.nu() == pytest.approx(-0.01 * math.sin(TAU) / 2)
    for p in (base, ctrl):
        s, a = p.peak()
        a_direct, _ = integrate_dde(p, p.omega0() + s, transient_periods=200, record_periods=20, steps_per_period=64)
        assert a == pytest.approx(a_direct, rel=0.01)


def test_hardening_curve_has_an_unstable_middle_branch_between_its_folds():
    p = PrimaryResonance(zeta=0.01, rho2=0.4, f=0.01)
    c = p.curve(800)
    s_peak, a_peak = p.peak()
    assert s_peak > 0 and a_peak == pytest.approx(0.5)
    sigma = 0.8 * s_peak
    roots = p.amplitude_at(sigma)
    assert len(roots) == 3
    stab = p.is_stable(np.full(3, sigma), roots)
    assert stab.tolist() == [True, False, True]
    assert np.any(~c.stable) and np.any(c.stable)
    # the two stable roots are reached by integration from below and from above the middle one
    lo, _ = integrate_dde(p, p.omega0() + sigma, x0=0.0, transient_periods=300, record_periods=10,
                          steps_per_period=48)
    hi, _ = integrate_dde(p, p.omega0() + sigma, x0=roots[2] * 1.05, transient_periods=300, record_periods=10,
                          steps_per_period=48)
    assert lo == pytest.approx(roots[0], rel=0.05) and hi == pytest.approx(roots[2], rel=0.05)


def test_engine_feedback_section_agrees_with_the_linear_delayed_curve():
    """The engine's own feedback: (u = g_d x(t - tau_d) + g_v x'(t - tau_v) on the mesh line) in a linear
    oscillator at w = w0 + sigma gives the amplitude of the averaged equations (rho2 = 0)."""
    p = PrimaryResonance(zeta=0.02, f=0.004, g_d=0.02, g_v=0.01, tau_d=TAU, tau_v=TAU)
    data = {"model": {"name": "delayed", "units": "dimensionless"},
            "bodies": [{"name": "b", "dofs": ["x"], "mass": 1.0}],
            "meshes": [{"name": "mesh", "type": "generic", "phase": {"frequency": 1.0},
                        "stiffness": {"mean": 1.0, "harmonics": []}, "backlash_half": 0.0,
                        "damping": {"coefficient": 2 * p.zeta},
                        "lines": [{"name": "line", "terms": {"b.x": 1.0}}]}],
            "loads": [{"name": "f", "dof": "b.x", "type": "harmonic", "mesh": "mesh", "order": 1, "amplitude": p.f}],
            "feedback": [{"name": "ctrl", "mesh": "mesh", "displacement_gain": p.g_d, "velocity_gain": p.g_v,
                          "displacement_delay": TAU, "velocity_delay": TAU}]}
    s_peak, a_peak = p.peak()
    values = tuple(round(p.omega0() + s, 9) for s in (s_peak - 0.02, s_peak, s_peak + 0.02))
    sw = run_sweep(data, "<delayed>", SweepSettings("meshes[0].phase.frequency", values, "forward", False,
                                                    150, 20, 72))
    for pt in sw.points:
        a_engine = 0.5 * (pt.dte_max - pt.dte_min)
        a_ms = p.amplitude_at(pt.value - p.omega0())[0]
        assert a_engine == pytest.approx(a_ms, rel=0.03), pt.value


def test_paper_form_differs_only_in_the_documented_terms():
    """With no gains and no static load the paper's printed equation and ours are the same curve."""
    p = PrimaryResonance(zeta=0.02, rho2=0.05, f=0.01)
    c = p.curve(200)
    np.testing.assert_allclose(paper_form(p, c.a, c.sigma), 0.0, atol=1e-10)
    q = p.with_(g_d=0.05)
    c = q.curve(50)
    assert np.max(np.abs(paper_form(q, c.a, c.sigma))) > 1e-6
