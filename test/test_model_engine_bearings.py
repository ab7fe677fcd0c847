"""Rolling-element bearings with clearance: energy and event location, against hand formulas."""

import numpy as np
from model_builders import build

from gear_dynamics.model import RK4, DormandPrince, Simulator

K_B, N, CLEAR, Z, MASS = 1.0e10, 1.5, 10e-6, 8, 0.2


def _journal(cage_rate=0.0):
    """A 0.2 kg journal (y, z) inside a ball bearing with radial clearance, no damping, no load."""
    return build({
        "model": {"name": "journal", "units": "SI", "runaway_limit": 1e3},
        "bodies": [{"name": "shaft", "dofs": ["y", "z"], "mass": MASS}],
        "bearings": [{"name": "ball", "y": "shaft.y", "z": "shaft.z", "elements": Z,
                      "contact_stiffness": K_B, "exponent": N, "radial_clearance": CLEAR,
                      "cage": {"rate": cage_rate}}],
        "initial_conditions": {"shaft.y": {"velocity": 0.3}, "shaft.z": {"velocity": 0.1}}})


def _hand_energy(states):
    """0.5 m v^2 + sum_i K_b/(n+1) max(0, y cos th_i + z sin th_i - c)^(n+1), cage fixed at 0."""
    y, z, vy, vz = states[:, 0], states[:, 1], states[:, 2], states[:, 3]
    th = 2 * np.pi * np.arange(Z) / Z
    d = np.maximum(y[:, None] * np.cos(th) + z[:, None] * np.sin(th) - CLEAR, 0.0)
    return 0.5 * MASS * (vy ** 2 + vz ** 2) + (K_B / (N + 1) * d ** (N + 1)).sum(axis=1)


def test_journal_in_clearance_conserves_energy_through_contacts():
    model = _journal()
    sim = Simulator(model, DormandPrince(rtol=1e-11, atol=1e-14, events=True), sample_period=2e-5)
    block = sim.advance(sim.initial_state(), 0.02)
    e = _hand_energy(block.states)
    assert np.ptp(e) / e[0] < 1e-6
    # it really flies across the clearance and hits the races again and again
    radial = np.hypot(block.dof("shaft.y"), block.dof("shaft.z"))
    assert radial.max() > CLEAR and np.mean(radial < CLEAR) > 0.1
    assert block.events > 20


def test_fixed_step_and_event_located_adaptive_agree_on_bearing_impacts():
    model = _journal(cage_rate=300.0)      # rotating cage: the support stiffness varies in time
    adaptive = Simulator(model, DormandPrince(rtol=1e-11, atol=1e-14, events=True), sample_period=2e-5)
    ref = adaptive.advance(adaptive.initial_state(), 0.005)
    errors = []
    for dt in (1e-6, 2.5e-7):
        fixed = Simulator(model, RK4(dt=dt), sample_period=2e-5)
        b = fixed.advance(fixed.initial_state(), 0.005)
        errors.append(np.max(np.abs(b.dof("shaft.y") - ref.dof("shaft.y"))))
    assert ref.events > 50
    assert errors[1] < 1e-6 * CLEAR
    assert errors[1] < errors[0] / 10          # RK4 converges onto the event-located solution
