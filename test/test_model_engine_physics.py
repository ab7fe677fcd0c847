"""The engine against closed-form answers and physical laws."""
import math

import numpy as np
import pytest
from model_builders import build, oscillator, torsional_pair

from gear_dynamics.model import RK4, DormandPrince, Simulator


def _fit_harmonic(t, x, w):
    """Least-squares amplitude (complex, x ~ Re(X e^{i w t})) plus mean."""
    A = np.column_stack([np.cos(w * t), -np.sin(w * t), np.ones_like(t)])
    (a, b, _), *_ = np.linalg.lstsq(A, x, rcond=None)
    return complex(a, b)


def test_linear_pair_matches_closed_form_frequency_response():
    """Torsional pair with static TE e1 cos(w t), no backlash, constant stiffness.

    With x = r_p th_p - r_g th_g - e (the DTE): m_eq x'' + c x' + k x = m_eq w^2 e1 cos(w t),
    m_eq = I_p I_g / (r_p^2 I_g + r_g^2 I_p); so X = m_eq w^2 e1 / (k - m_eq w^2 + i c w).
    Checked below, at and around the resonance.
    """
    ip, ig, rp, rg, k, zeta, e1 = 2e-3, 8e-3, 0.03, 0.06, 1e8, 0.05, 5e-6
    m_eq = ip * ig / (rp ** 2 * ig + rg ** 2 * ip)
    wn = math.sqrt(k / m_eq)
    c = 2 * zeta * math.sqrt(k * m_eq)
    for ratio in (0.5, 1.0, 1.6):
        w = ratio * wn
        model = torsional_pair(k=k, damping_ratio=zeta, frequency=w, ip=ip, ig=ig, rp=rp, rg=rg,
                               te={"harmonics": [{"order": 1, "amplitude": e1}]})
        period = 2 * math.pi / w
        sim = Simulator(model, RK4(dt=period / 128), sample_period=period / 128)
        state = sim.initial_state()
        sim.advance(state, 400 * period)          # transients decay as exp(-zeta wn t)
        block = sim.advance(state, 20 * period)
        ms = block.mesh("mesh")
        got = _fit_harmonic(block.time, ms.dte, w)
        want = m_eq * w ** 2 * e1 / (k - m_eq * w ** 2 + 1j * c * w)
        assert abs(got - want) / abs(want) < 1e-3, (ratio, got, want)
        # mesh force = k x + c x' -> amplitude |k + i c w| |X|
        f_amp = abs(_fit_harmonic(block.time, ms.force, w))
        assert f_amp == pytest.approx(abs(k + 1j * c * w) * abs(want), rel=2e-3)


def _pair_energy(model, states, k, b):
    """Kinetic + mesh potential 0.5 k (|x| - b)^2 outside the backlash, from the states alone."""
    ip, ig = 1 / model.arrays.minv
    rp, rg = 0.03, 0.06
    th_p, th_g, w_p, w_g = states[:, 0], states[:, 1], states[:, 2], states[:, 3]
    x = rp * th_p - rg * th_g
    pen = np.maximum(np.abs(x) - b, 0.0)
    return 0.5 * ip * w_p ** 2 + 0.5 * ig * w_g ** 2 + 0.5 * k * pen ** 2


@pytest.mark.parametrize("backlash", [0.0, 2e-5])
def test_undamped_unforced_pair_conserves_energy(backlash):
    """No damping, no load: kinetic + elastic energy is constant, through impacts too."""
    k = 1e8
    model = torsional_pair(k=k, backlash=backlash, extra={
        "initial_conditions": {"pinion.theta": {"velocity": 2.0}, "gear.theta": {"velocity": -0.5}}})
    period = 2 * math.pi * math.sqrt((2e-3 * 8e-3 / (0.03 ** 2 * 8e-3 + 0.06 ** 2 * 2e-3)) / k)
    sim = Simulator(model, DormandPrince(rtol=1e-12, atol=1e-12, events=True), sample_period=period / 20)
    state = sim.initial_state()
    block = sim.advance(state, 200 * period)
    e = _pair_energy(model, block.states, k, backlash)
    assert np.ptp(e) / e[0] < 1e-7
    if backlash:
        # the pair really separates and re-engages on both flanks
        c = block.mesh("mesh").contact
        assert {-1, 0, 1} <= set(np.unique(c).tolist())
        assert block.events > 50
    # the kernel's own bookkeeping agrees (model/energy.py)
    from gear_dynamics.model.energy import energy_balance
    eb = energy_balance(model, block.states, block.time, float(e[0]))
    assert eb.max_deviation < 1e-6   # the accumulated power integrals carry the solver error too


def test_rk4_is_fourth_order_on_a_smooth_case():
    """Damped free vibration x'' + 2 z x' + x = 0 (exact solution known): error ~ dt^4."""
    zeta = 0.1
    model = oscillator(k=1.0, c=2 * zeta, initial={"position": 1.0, "velocity": 0.0})
    T = 10.0
    wd = math.sqrt(1 - zeta ** 2)
    exact = math.exp(-zeta * T) * (math.cos(wd * T) + zeta / wd * math.sin(wd * T))
    errors = []
    for n in (50, 100, 200, 400):
        dt = T / n
        sim = Simulator(model, RK4(dt=dt), sample_period=dt)
        state = sim.initial_state()
        sim.advance(state, T)
        errors.append(abs(state.y[0] - exact))
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(3)]
    assert all(3.8 < p < 4.2 for p in orders), orders


def test_fixed_and_adaptive_solvers_agree_on_a_backlash_case():
    """Impacting single pair (separations every period): RK4 converges to the Dormand-Prince
    solution that steps onto every backlash boundary; event location makes the adaptive
    solver more accurate at the same tolerance."""
    model = oscillator(k=1.0, c=0.05, backlash=1.0, frequency=1.4,
                       ripple=[{"order": 1, "amplitude": 0.2}],
                       loads=[{"name": "f0", "dof": "b.x", "type": "constant", "value": 0.1},
                              {"name": "fa", "dof": "b.x", "type": "harmonic", "mesh": "mesh", "amplitude": 0.25}],
                       initial={"position": 1.1, "velocity": 0.0})
    period = 2 * math.pi / 1.4
    sample = period / 32

    def adaptive(rtol, events):
        sim = Simulator(model, DormandPrince(rtol=rtol, atol=1e-12, events=events), sample_period=sample)
        return sim.advance(sim.initial_state(), 30 * period)

    def fixed(n):
        sim = Simulator(model, RK4(dt=period / n), sample_period=sample)
        return sim.advance(sim.initial_state(), 30 * period).mesh("mesh").dte

    reference = adaptive(1e-12, True)
    ref = reference.mesh("mesh").dte
    assert np.mean(reference.mesh("mesh").contact == 0) > 0.05     # it really separates
    assert reference.events > 20
    err_coarse = np.max(np.abs(fixed(2048) - ref))
    err_fine = np.max(np.abs(fixed(8192) - ref))
    assert err_fine < 1e-6
    assert err_fine < err_coarse / 10                                 # converging onto the same solution
    with_events = np.max(np.abs(adaptive(1e-10, True).mesh("mesh").dte - ref))
    without = np.max(np.abs(adaptive(1e-10, False).mesh("mesh").dte - ref))
    assert with_events < 1e-7
    assert with_events < without / 5


def test_road_load_equilibrium_speed():
    """I w' = T - C0 - C1 w^2 settles at w* = sqrt((T - C0) / C1)."""
    model = build({"model": {"name": "wheel", "units": "SI"},
                   "bodies": [{"name": "axle", "inertia": 0.5}],
                   "drives": [{"name": "motor", "dof": "axle.theta", "mode": "torque", "value": 120.0}],
                   "loads": [{"name": "road", "dof": "axle.theta", "type": "road_load", "C0": 20.0, "C1": 0.01}]})
    sim = Simulator(model, RK4(dt=1e-3), sample_period=0.1)
    state = sim.initial_state()
    block = sim.advance(state, 60.0)
    assert block.velocity("axle.theta")[-1] == pytest.approx(math.sqrt(100.0 / 0.01), rel=1e-6)


def test_kinematic_drive_follows_a_speed_ramp_and_sets_the_mesh_phase():
    """A prescribed pinion speed ramp w0 -> w1: the pinion angle is its integral, mesh phase = teeth x angle."""
    model = torsional_pair(extra={"drives": [{"name": "motor_speed", "dof": "pinion.theta", "mode": "speed",
                                              "value": 100.0}]}, damping_ratio=0.05, teeth=20)
    sim = Simulator(model, RK4(dt=2e-6), sample_period=1e-4)
    state = sim.initial_state()
    T = 0.05
    block = sim.advance(state, T, drive={"motor_speed": (100.0, 300.0)})
    t = block.time - block.t0
    ms = block.mesh("mesh")
    np.testing.assert_allclose(ms.pinion_speed, 100.0 + 200.0 * t / T, rtol=1e-12)
    np.testing.assert_allclose(ms.mesh_phase, 20 * (100.0 * t + 100.0 * t ** 2 / T), rtol=1e-9, atol=1e-9)
    # the gear follows through the mesh: mean speed ratio r_p / r_g
    assert np.mean(ms.gear_speed[-100:] / ms.pinion_speed[-100:]) == pytest.approx(0.5, rel=1e-3)
    # a step in the prescribed speed between blocks is booked as the drive's (impulsive) work:
    # the energy balance of the whole run (from rest, t = 0) still closes
    from gear_dynamics.model.energy import energy_balance
    step = sim.advance(state, 0.01, drive={"motor_speed": 150.0})
    assert step.mesh("mesh").pinion_speed[0] == 150.0
    eb = energy_balance(model, np.vstack([block.states, step.states]),
                        np.concatenate([block.time, step.time]), initial_kinetic=0.0)
    assert eb.max_deviation < 1e-6


def test_consecutive_blocks_tile_one_long_run():
    model = oscillator(k=1.0, c=0.1, backlash=0.5, ripple=[{"order": 1, "amplitude": 0.3}], frequency=0.9,
                       loads=[{"name": "f", "dof": "b.x", "type": "harmonic", "mesh": "mesh", "amplitude": 0.3}],
                       initial={"position": 0.7})
    dt = 0.01
    one = Simulator(model, RK4(dt=dt), sample_period=5 * dt)
    whole = one.advance(one.initial_state(), 20.0)
    two = Simulator(model, RK4(dt=dt), sample_period=5 * dt)
    st = two.initial_state()
    parts = [two.advance(st, 5.0) for _ in range(4)]
    np.testing.assert_allclose(np.concatenate([p.time for p in parts]), whole.time, atol=1e-12)
    np.testing.assert_allclose(np.concatenate([p.states for p in parts]), whole.states, rtol=1e-12, atol=1e-12)


def test_run_up_excites_the_mesh_order_not_a_fixed_frequency():
    """Stiffness ripple periodic in the pinion ANGLE: during a speed run-up the DTE's dominant
    frequency tracks teeth x speed / 2 pi (order 1 of the mesh), window by window."""
    teeth = 20
    model = torsional_pair(teeth=teeth, damping_ratio=0.05, ripple=[{"order": 1, "amplitude": 2e7}],
                           extra={"drives": [{"name": "motor_speed", "dof": "pinion.theta", "mode": "speed",
                                              "value": 100.0}],
                                  "loads": [{"name": "brake", "dof": "gear.theta", "type": "constant",
                                             "value": -20.0}]})
    dt = 2e-6
    sim = Simulator(model, RK4(dt=dt), sample_period=5 * dt)
    state = sim.initial_state()
    sim.advance(state, 0.02, drive={"motor_speed": 100.0})             # settle on the drive flank
    block = sim.advance(state, 0.4, drive={"motor_speed": (100.0, 300.0)})
    ms = block.mesh("mesh")
    from gear_dynamics.analysis.plots import amplitude_spectrum
    n = len(ms.time) // 8
    for w in range(8):
        sl = slice(w * n, (w + 1) * n)
        f, amp = amplitude_spectrum(ms.time[sl], ms.dte[sl])
        f_peak = f[np.argmax(amp[1:]) + 1]
        f_mesh = teeth * np.mean(ms.pinion_speed[sl]) / (2 * np.pi)
        assert f_peak == pytest.approx(f_mesh, rel=0.05), (w, f_peak, f_mesh)
