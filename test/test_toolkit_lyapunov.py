"""Lyapunov exponents of a model (Benettin) against closed forms and Floquet theory."""
from __future__ import annotations

import math

import numpy as np
import pytest
from model_builders import oscillator

from gear_dynamics.analysis.continuation import shoot
from gear_dynamics.analysis.floquet import ModelFlow, multipliers
from gear_dynamics.analysis.lyapunov_model import kaplan_yorke_dimension, lyapunov_exponents
from gear_dynamics.analysis.model_path import compiled_with, model_data
from gear_dynamics.model import RK4, Simulator

W = "meshes[0].phase.frequency"


@pytest.mark.parametrize("forced", [False, True])
def test_damped_linear_oscillator_exponent_is_minus_zeta_omega_n(forced):
    """x'' + c x' + k x = F cos(0.7 t): every exponent of the underdamped oscillator is -zeta w_n,
    forced or not (the forcing does not enter the variational equation); their sum is -c/m."""
    k, c = 4.0, 0.2
    zeta_wn = c / 2.0                       # zeta w_n = c / (2 m), m = 1
    loads = [{"name": "f", "dof": "b.x", "type": "harmonic", "frequency": 0.7, "amplitude": 0.3}] if forced else []
    model = oscillator(k=k, c=c, loads=loads, initial={"position": 1.0, "velocity": 0.0})
    res = lyapunov_exponents(model, 0.01, n_exponents=2, interval=2.0, n_intervals=1500, align_intervals=10)
    assert res.largest == pytest.approx(-zeta_wn, rel=0.01)
    assert res.exponents.sum() == pytest.approx(-c, rel=1e-3)
    assert res.coordinates == ("b.x", "b.x_dot")


def test_on_a_period_one_orbit_the_exponent_is_log_of_the_floquet_multiplier_over_the_period():
    """gear_pair at w = 1.94 (the edge of the principal parametric resonance): real multipliers
    -0.97 and -0.74; Benettin along the orbit must give ln|mu_i| / T for both."""
    data, src = model_data("gear_pair")
    w = 1.94
    flow = ModelFlow(data, src, W, steps_per_period=128)
    x = np.array([1.1, 0.0])
    for _ in range(200):
        x = flow(x, w)
    x, M, _ = shoot(flow, x, w)
    mu = multipliers(M)
    T = flow.period(w)
    assert abs(mu[0].imag) < 1e-9 and abs(mu[0]) > abs(mu[1]) + 0.1          # a real, dominant multiplier
    model = compiled_with(data, src, {W: w})
    sim = Simulator(model, RK4(T / 128))
    state = sim.initial_state()
    state.y[:2] = x
    res = lyapunov_exponents(model, T / 128, n_exponents=2, interval=T, n_intervals=200, align_intervals=40,
                             state=state)
    expected = np.log(np.abs(mu)) / T
    np.testing.assert_allclose(res.exponents, expected, rtol=0.02)


def test_impacting_orbit_exponent_equals_floquet_through_the_backlash_switching():
    """The impacting branch at w = 0.8 (separates from the flank every mesh cycle): the two-trajectory
    estimate crosses the dead zone's boundaries with the orbit and still equals ln|mu| / T."""
    data, src = model_data("gear_pair")
    w = 0.8
    flow = ModelFlow(data, src, W, steps_per_period=256)
    x = np.array([0.6, 0.0])
    for _ in range(300):
        x = flow(x, w)
    x, M, _ = shoot(flow, x, w)
    T = flow.period(w)
    orbit = flow.orbit(x, w, 256)[:, 0]
    assert orbit.min() < 1.0 < orbit.max()                        # crosses the backlash boundary x = b = 1
    mu = multipliers(M)
    model = compiled_with(data, src, {W: w})
    sim = Simulator(model, RK4(T / 256))
    state = sim.initial_state()
    state.y[:2] = x
    res = lyapunov_exponents(model, T / 256, interval=T, n_intervals=150, align_intervals=30, state=state)
    assert res.largest == pytest.approx(math.log(abs(mu[0])) / T, rel=0.02)


def test_kaplan_yorke_dimension_of_known_spectra():
    assert kaplan_yorke_dimension([0.906, 0.0, -14.572]) == pytest.approx(2 + 0.906 / 14.572)
    assert kaplan_yorke_dimension([-0.1, -0.2]) == 0.0
