"""Stability prediction of the delayed feedback loop (gear_dynamics/control/delay_stability.py)
and the engine's linear model (gear_dynamics/model/linearize.py), each against an independent answer:

* single-DOF closed forms: x'' + 2 zeta x' + x = g_v x'(t - T) is stable for every T when
  |g_v| < 2 zeta; beyond it the imaginary-axis crossings (frequency and delay) solved by hand;
  x'' + 2 zeta x' + x = g_d x(t - T): the crossing delays solved by hand;
* the engine's own characteristic-root test (test_model_ev.py: g_d = -0.2, tau = T/9, the root
  found there with fsolve and matched there by the engine's growth and frequency);
* the linear model of amt_two_speed against the engine's generalised forces (finite differences
  through the public block API) and against det Delta = 0 at the roots;
* time-domain engine runs of amt_two_speed with the model's own ``feedback:`` section: a
  predicted-unstable setting grows at the predicted rate, a predicted-stable one decays.
"""
from __future__ import annotations

import cmath
import dataclasses
import math

import numpy as np
import pytest
from scipy.optimize import fsolve

from gear_dynamics.control.delay_stability import LoopSetting, characteristic_matrix, model_loop, predict, torque_arm
from gear_dynamics.io.models import load_model_spec
from gear_dynamics.model import RK4, Simulator, compile_model
from gear_dynamics.model.fourier import FourierSeries
from gear_dynamics.model.linearize import LinearModel, linearize
from gear_dynamics.model.spec import Feedback

ZETA = 0.05


def oscillator(zeta=ZETA) -> LinearModel:
    return LinearModel(("x",), np.eye(1), np.array([[2 * zeta]]), np.eye(1), {("m", 0): np.ones(1)},
                       {("m", 0): "l"}, ())


ONE = np.ones(1)


# --------------------------------------------------------------------------- closed forms
@pytest.mark.parametrize("g_v", [-0.09, 0.09, -0.05])
def test_velocity_feedback_below_twice_zeta_is_stable_for_every_delay(g_v):
    lin = oscillator()
    for T in (0.0, 0.3, 2.0, 7.5, 40.0):
        p = predict(lin, ONE, LoopSetting(0.0, g_v, 0.0, T))
        assert p.stable and p.delay_independent, (T, p.summary())
        assert p.rightmost.real < 0


def _velocity_crossings(g_v, zeta=ZETA):
    """l = i w solves l^2 + 2 zeta l + 1 = g_v l e^{-l T}: |1 - w^2 + 2 i zeta w| = |g_v| w gives
    w^4 - B w^2 + 1 = 0, B = 2 - 4 zeta^2 + g_v^2; the phase gives T = (-arg(rhs) mod 2 pi) / w."""
    B = 2 - 4 * zeta ** 2 + g_v ** 2
    out = []
    for w2 in ((B + math.sqrt(B * B - 4)) / 2, (B - math.sqrt(B * B - 4)) / 2):
        w = math.sqrt(w2)
        e = (1 - w2 + 2j * zeta * w) / (1j * g_v * w)        # = e^{-i w T}
        T = (-cmath.phase(e)) % (2 * math.pi) / w
        out.append((w, T))
    return out


def test_velocity_feedback_above_twice_zeta_crosses_where_solved_by_hand():
    g_v = -0.3                       # damping at T = 0 (x'' + 0.4 x' + x), destabilised by delay
    lin = oscillator()
    (w_up, T_up), _ = _velocity_crossings(g_v)
    at = predict(lin, ONE, LoopSetting(0.0, g_v, 0.0, T_up))
    assert abs(at.rightmost.real) < 1e-9 and at.rightmost.imag == pytest.approx(w_up, rel=1e-9)
    assert np.linalg.det(characteristic_matrix(lin, ONE, at.setting, 1j * w_up)) == pytest.approx(0, abs=1e-12)
    assert predict(lin, ONE, LoopSetting(0.0, g_v, 0.0, 0.97 * T_up)).stable
    beyond = predict(lin, ONE, LoopSetting(0.0, g_v, 0.0, 1.03 * T_up))
    assert not beyond.stable and beyond.rightmost.real > 0
    assert not beyond.delay_independent


def test_displacement_feedback_crossing_delays_solved_by_hand():
    """l^2 + 2 zeta l + 1 = g_d e^{-l T} at l = i w: (1 - w^2)^2 + 4 zeta^2 w^2 = g_d^2, so
    w^2 = 1 - 2 zeta^2 +- sqrt(g_d^2 - 4 zeta^2 (1 - zeta^2)); e^{-i w T} = (1 - w^2 + 2 i zeta w) / g_d."""
    g_d = -0.2
    lin = oscillator()
    r = math.sqrt(g_d ** 2 - 4 * ZETA ** 2 * (1 - ZETA ** 2))
    crossings = []
    for w2 in (1 - 2 * ZETA ** 2 + r, 1 - 2 * ZETA ** 2 - r):
        w = math.sqrt(w2)
        T = (-cmath.phase((1 - w2 + 2j * ZETA * w) / g_d)) % (2 * math.pi) / w
        crossings.append((T, w))
    T1, w1 = min(crossings)
    at = predict(lin, ONE, LoopSetting(g_d, 0.0, T1, 0.0))
    assert abs(at.rightmost.real) < 1e-9 and at.rightmost.imag == pytest.approx(w1, rel=1e-9)
    assert predict(lin, ONE, LoopSetting(g_d, 0.0, 0.95 * T1, 0.0)).stable
    assert not predict(lin, ONE, LoopSetting(g_d, 0.0, 1.05 * T1, 0.0)).stable


def test_rightmost_root_is_the_engines_characteristic_root():
    """test_model_ev.py::test_delayed_feedback_instability_grows_at_the_characteristic_root:
    zeta 0.05, g_d = -0.2, tau = (2 pi / 0.8) / 9; there the engine grows at this root."""
    g_d, tau = -0.2, 2 * math.pi / 0.8 / 9

    def char(p):
        z = complex(*p)
        v = z * z + 2 * ZETA * z + 1 - g_d * np.exp(-z * tau)
        return [v.real, v.imag]
    root = complex(*fsolve(char, [0.0, 1.0], xtol=1e-13))
    p = predict(oscillator(), ONE, LoopSetting(g_d, 0.0, tau, 0.0))
    assert not p.stable
    assert abs(p.rightmost - root) < 1e-9
    # and nothing to its right: the discretised spectrum's other roots are all further left
    assert all(r.real < root.real - 1e-3 for r in p.roots[1:])


def test_bad_setting_is_refused():
    with pytest.raises(ValueError, match="velocity_delay"):
        predict(oscillator(), ONE, LoopSetting(0.0, -0.1, 0.0, -1.0))
    with pytest.raises(ValueError, match="displacement_gain"):
        predict(oscillator(), ONE, LoopSetting(math.nan, 0.0, 0.0, 0.0))


# --------------------------------------------------------------------------- the engine's linear model
def _quiet_amt():
    """amt_two_speed with the stiffness ripple and static TE off: linear while the lines stay in contact."""
    spec = load_model_spec("amt_two_speed")
    return dataclasses.replace(spec, meshes=tuple(
        dataclasses.replace(m, stiffness=FourierSeries(m.stiffness.mean), transmission_error=FourierSeries(0.0))
        for m in spec.meshes))


@pytest.fixture(scope="module")
def amt_settled():
    """The quiet AMT at 6000 rpm after 0.3 s: at rest relative to its rigid rotation, both lines loaded."""
    model = compile_model(_quiet_amt())
    sim = Simulator(model, RK4(dt=5e-6), sample_period=2e-5, kernel="generic")
    st = sim.initial_state()
    block = sim.advance(st, 0.3)
    assert np.ptp(block.mesh("first").dte[-1000:]) < 1e-12          # settled
    return model, st.y.copy()


def _generalised_forces(model, y, dt=1e-9):
    sim = Simulator(model, RK4(dt=dt), sample_period=dt, kernel="generic")
    st = sim.initial_state(y)
    sim.advance(st, dt)
    n = model.n_dof
    return (st.y[n:2 * n] - y[n:2 * n]) / dt / model.arrays.minv


def test_linear_model_matches_the_engines_forces(amt_settled):
    """K and C of linearize() = -dQ/dq and -dQ/dq' of the engine (central differences) at the
    loaded operating point; the line vector is the transverse DTE's coefficients of the AMT doc."""
    model, y0 = amt_settled
    lin = linearize(model, y0)
    # the idler pair's axial line rests inside its dead zone; the three others carry load
    assert lin.in_contact == {("first", 0): True, ("first", 1): True, ("second", 0): True, ("second", 1): False}
    n = model.n_dof
    K = np.zeros((n, n))
    C = np.zeros((n, n))
    for j, d in enumerate(model.spec.dofs):
        for i0, out, h in ((j, K, 1e-9 if d.axis != "theta" else 1e-8), (n + j, C, 1e-5)):
            yp, ym = y0.copy(), y0.copy()
            yp[i0] += h
            ym[i0] -= h
            out[:, j] = -(_generalised_forces(model, yp) - _generalised_forces(model, ym)) / (2 * h)
    np.testing.assert_allclose(lin.K, K, rtol=0, atol=2e-4 * np.abs(lin.K).max())
    # the C columns carry the step's own stiffness term K q' dt / 2 (relative ~3e-4 here): 1e-3
    np.testing.assert_allclose(lin.C, C, rtol=0, atol=1e-3 * np.abs(lin.C).max())
    c = lin.line_vector("first", 0)
    want = dict.fromkeys(lin.dof_names, 0.0)
    want.update({"gear1.y": 1.0, "input.theta": 20.89e-3, "gear4.y": -1.0, "gear4.theta": -58.98e-3})
    np.testing.assert_allclose(c, [want[d] for d in lin.dof_names], rtol=1e-12)
    w, _ = lin.undamped_modes()
    assert w[0] < 1e-3 * w[1]                                # one rigid rotation
    assert w[1] / 2 / math.pi == pytest.approx(680.4, rel=1e-3)   # torsional-dominant mode (docs: 728 with ...)


def test_roots_solve_the_characteristic_equation_of_the_full_model(amt_settled):
    model, _ = amt_settled
    lin = linearize(model)
    c = lin.line_vector("first", 0)
    s = LoopSetting(0.0, -10000.0, 0.0, 0.0015)
    p = predict(lin, c, s)
    assert p.rigid_modes_excluded == 1 and p.resolved
    for r in p.roots[:5]:
        D = characteristic_matrix(lin, c, s, r)
        sv = np.linalg.svd(D, compute_uv=False)
        assert sv[-1] < 1e-9 * sv[0], r


# --------------------------------------------------------------------------- time domain, the model's own feedback
def _envelope_rate(x, t, dt, window, select):
    win = int(round(window / dt))
    env = np.array([np.max(np.abs(x[i:i + win])) for i in range(0, len(x) - win, win)])
    tw = t[0:len(x) - win:win] + window / 2
    sel = select(tw, env)
    return np.polyfit(tw[sel], np.log(env[sel]), 1)[0], env


@pytest.mark.parametrize("g_v, tau, kick", [(-10000.0, 0.0015, 1e-9), (-6000.0, 0.001, 1e-7)])
def test_time_domain_growth_or_decay_as_predicted(amt_settled, g_v, tau, kick):
    """From the settled operating point, a kick of the gear1.y velocity; the engine runs with
    ``feedback: [{mesh: first, velocity_gain: g_v, velocity_delay: tau}]``. Unstable: the DTE's
    envelope grows at the rightmost root's rate (fitted while still linear: the idling pair rests
    only 8.6 nm beyond its backlash); stable: it decays."""
    model, y0 = amt_settled
    lin = linearize(model, y0)
    p = predict(lin, lin.line_vector("first", 0), LoopSetting(0.0, g_v, 0.0, tau))
    fb = Feedback("damper", "first", 0, None, 0.0, g_v, 0.0, tau, math.inf, True)
    controlled = compile_model(dataclasses.replace(model.spec, feedback=(fb,)))
    dt = 5e-6
    sim = Simulator(controlled, RK4(dt=dt), sample_period=dt, kernel="generic")
    y = y0.copy()
    y[controlled.n_dof + controlled.spec.dof_index("gear1.y")] += kick
    block = sim.advance(sim.initial_state(y), 0.08)
    x = block.mesh("first").dte
    x = x - np.median(x)
    if p.stable:
        rate, env = _envelope_rate(x, block.time, dt, 0.002, lambda tw, env: tw > 0.01)
        assert rate < 0 and env[-1] < 0.1 * env[0]
        assert rate == pytest.approx(p.rightmost.real, rel=0.25)
    else:
        rate, env = _envelope_rate(x, block.time, dt, 0.002, lambda tw, env: (tw > 0.02) & (env < 3e-10))
        assert env.max() > 1e3 * env[0]
        assert rate == pytest.approx(p.rightmost.real, rel=0.1)


def test_model_loop_as_gear_model_runs_it():
    """Speed mode: the motor DOF is prescribed and leaves the linear model; the torque arm of the
    first mesh's transverse line is gear 1's base radius (its coefficient on input.theta)."""
    model, lin, c = model_loop("amt_two_speed", "first", 0, "speed", "motor")
    assert lin.removed == ("input.theta",) and "input.theta" not in lin.dof_names
    assert c[lin.dof_names.index("gear4.theta")] == pytest.approx(-58.98e-3, rel=1e-12)
    assert torque_arm(model, "first", 0) == pytest.approx(20.89e-3, rel=1e-12)
    with pytest.raises(KeyError, match="nope"):
        model_loop("amt_two_speed", "first", 0, "speed", "nope")


def test_bearing_stiffness_is_the_engines_hertz_force_derivative():
    """ev_two_stage's pinion1 bearing alone (no damping): linearize's bearing stiffness at one cage
    angle (cage_samples=1: angle 0, the engine's at theta = 0) = -dQ/dq of the engine's Hertz force
    by central differences, at a displacement that loads several elements."""
    from gear_dynamics.io.models import load_model
    from gear_dynamics.model.linearize import bearing_stiffness
    ev = load_model("ev_two_stage")
    spec = dataclasses.replace(ev.spec, couplings=(), meshes=(), loads=(), drives=(), feedback=(),
                               bearings=tuple(dataclasses.replace(b, damping=0.0) for b in ev.spec.bearings
                                              if b.name == "pinion1_bearing"))
    model = compile_model(spec)
    (b,) = spec.bearings
    iy, iz = spec.dof_index("pinion1.y"), spec.dof_index("pinion1.z")
    y0 = np.zeros(model.n_state)
    y0[iy], y0[iz] = 1.6 * b.radial_clearance, 0.5 * b.radial_clearance
    K = bearing_stiffness(model, y0[:model.n_dof], cage_samples=1)
    for j in (iy, iz):
        h = 1e-4 * b.radial_clearance
        yp, ym = y0.copy(), y0.copy()
        yp[j] += h
        ym[j] -= h
        col = -(_generalised_forces(model, yp, dt=1e-7) - _generalised_forces(model, ym, dt=1e-7)) / (2 * h)
        np.testing.assert_allclose(K[[iy, iz], j], col[[iy, iz]], rtol=1e-5, atol=1e-9 * np.abs(K).max())
    assert K[iy, iy] > 0 and np.count_nonzero(K) == 4
