"""model.rhs.RightHandSide: f(t, y, drive) and its Jacobian, against matrices built by hand.

A linear model (masses, springs to ground and between, a backlash-free generic mesh with a
constant stiffness, dampers) has f(y) = A y + b with A = [[0, I], [-M^-1 K, -M^-1 C]]
written out below from the model data, not from the engine; central differences are exact
on it up to rounding. The nonlinear, time-varying single pair checks the slope inside and
outside the backlash band against the closed form k(t) = 1 + kappa cos(w t).
"""
import numpy as np
import pytest

from gear_dynamics.errors import ModelError, UnknownNameError
from gear_dynamics.io.models import load_model
from gear_dynamics.model import compile_model, parse_model
from gear_dynamics.model.rhs import DEFAULT_RELATIVE_STEP, RightHandSide

M1, M2 = 2.0, 0.5
K_GROUND, C_GROUND, K_BETWEEN, C_BETWEEN = 3.0, 0.2, 1.5, 0.1
K_MESH, C_MESH, A_LINE = 4.0, 0.3, np.array([1.0, -2.0])
F_B = 0.7


def linear_model(feedback=None):
    data = {"model": {"name": "linear", "units": "dimensionless"},
            "bodies": [{"name": "a", "dofs": ["x"], "mass": M1}, {"name": "b", "dofs": ["x"], "mass": M2}],
            "couplings": [{"name": "ground", "dof": "a.x", "stiffness": K_GROUND, "damping": C_GROUND},
                          {"name": "spring", "between": ["a.x", "b.x"], "stiffness": K_BETWEEN,
                           "damping": C_BETWEEN}],
            "meshes": [{"name": "mesh", "type": "generic", "phase": {"frequency": 1.0},
                        "stiffness": {"mean": K_MESH}, "damping": {"coefficient": C_MESH},
                        "lines": [{"name": "line", "terms": {"a.x": float(A_LINE[0]), "b.x": float(A_LINE[1])}}]}],
            "loads": [{"name": "push", "dof": "b.x", "type": "constant", "value": F_B}]}
    if feedback:
        data["feedback"] = feedback
    return compile_model(parse_model(data, "linear.yaml"))


def hand_matrices():
    M = np.diag([M1, M2])
    K = np.array([[K_GROUND + K_BETWEEN, -K_BETWEEN], [-K_BETWEEN, K_BETWEEN]]) + K_MESH * np.outer(A_LINE, A_LINE)
    C = np.array([[C_GROUND + C_BETWEEN, -C_BETWEEN], [-C_BETWEEN, C_BETWEEN]]) + C_MESH * np.outer(A_LINE, A_LINE)
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    return M, K, C, A


def test_f_of_a_linear_model_is_a_y_plus_b():
    m = linear_model()
    rhs = RightHandSide(m)
    _, _, _, A = hand_matrices()
    rng = np.random.default_rng(7)
    for _ in range(5):
        y = np.zeros(m.n_state)
        y[:4] = rng.normal(size=4)
        dy = rhs.f(0.3, y)
        expected = A @ y[:4] + np.array([0.0, 0.0, 0.0, F_B / M2])
        np.testing.assert_allclose(dy[:4], expected, rtol=1e-13, atol=1e-13)


def test_jacobian_of_a_linear_model_equals_the_hand_built_matrix():
    m = linear_model()
    rhs = RightHandSide(m)
    _, K, C, A = hand_matrices()
    y = np.zeros(m.n_state)
    y[:4] = [0.3, -0.2, 1.1, 0.4]
    J = rhs.jacobian(0.0, y)
    assert J.shape == (m.n_state, m.n_state)
    np.testing.assert_allclose(J[:4, :4], A, rtol=1e-8, atol=1e-9)
    np.testing.assert_array_equal(J[:, m.energy_offset:], 0.0)   # nothing depends on the power integrals
    # the same matrix from the engine's linearisation (another implementation, read off the arrays)
    from gear_dynamics.model.linearize import linearize
    lin = linearize(m)
    np.testing.assert_allclose(lin.K, K, rtol=1e-12)
    np.testing.assert_allclose(lin.C, C, rtol=1e-12)


def test_jacobian_does_not_depend_on_the_step_for_a_linear_model():
    m = linear_model()
    rhs = RightHandSide(m)
    y = np.zeros(m.n_state)
    y[:4] = [0.3, -0.2, 1.1, 0.4]
    J1 = rhs.jacobian(0.0, y, step=1e-3)
    J2 = rhs.jacobian(0.0, y, step=DEFAULT_RELATIVE_STEP)
    np.testing.assert_allclose(J1[:4, :4], J2[:4, :4], rtol=1e-8, atol=1e-9)


def test_a_time_varying_backlash_pair_has_the_closed_form_slope_in_and_out_of_contact():
    """gear_pair: x'' + 0.1 x' + (1 + 0.2 cos t) f_b(x) = f0 + fa cos t with b = 1."""
    m = load_model("gear_pair")
    rhs = RightHandSide(m)
    for t in (0.0, 0.7, 2.0):
        in_contact = rhs.jacobian(t, np.r_[1.5, 0.2, np.zeros(m.n_state - 2)], scale=0.1)
        assert in_contact[1, 0] == pytest.approx(-(1 + 0.2 * np.cos(t)), rel=1e-8)
        assert in_contact[1, 1] == pytest.approx(-0.1, rel=1e-8)
        assert in_contact[0, 1] == 1.0 and in_contact[0, 0] == 0.0
        separated = rhs.jacobian(t, np.r_[0.2, 0.2, np.zeros(m.n_state - 2)], scale=0.1)
        assert abs(separated[1, 0]) < 1e-12
    dy = rhs.f(0.7, np.r_[1.5, 0.2, np.zeros(m.n_state - 2)])
    expected = -0.1 * 0.2 - (1 + 0.2 * np.cos(0.7)) * 0.5 + 0.1 + 0.05 * np.cos(0.7)
    assert dy[1] == pytest.approx(expected, rel=1e-13)


def test_feedback_is_the_delay_free_law_in_f():
    """With no history the kernel reads the present value: u = g_d s(t) + g_v s'(t)."""
    gd, gv = 0.25, -0.4
    m = linear_model([{"name": "fb", "mesh": "mesh", "displacement_gain": gd, "velocity_gain": gv,
                       "displacement_delay": 0.3, "velocity_delay": 0.2}])
    rhs = RightHandSide(m)
    M, K, C, A = hand_matrices()
    y = np.zeros(m.n_state)
    y[:4] = [0.3, -0.2, 1.1, 0.4]
    J = rhs.jacobian(0.0, y)
    aa = np.outer(A_LINE, A_LINE)
    A_fb = A + np.block([[np.zeros((2, 4))], [np.linalg.solve(M, gd * aa), np.linalg.solve(M, gv * aa)]])
    np.testing.assert_allclose(J[:4, :4], A_fb, rtol=1e-8, atol=1e-9)


def test_drives_and_bad_calls():
    m = load_model("hypoid_axle")
    rhs = RightHandSide(m)
    y = m.initial_state()
    name = m.spec.drives[0].name
    d1 = rhs.f(0.0, y, drive={name: 100.0})
    d2 = rhs.f(0.0, y, drive={name: 200.0})
    dof = m.spec.dof_index(m.spec.drives[0].dof)
    # a torque drive adds (200 - 100) / I to its DOF's acceleration and nothing else
    inertia = m.spec.dofs[dof].inertia
    assert d2[m.n_dof + dof] - d1[m.n_dof + dof] == pytest.approx(100.0 / inertia, rel=1e-12)
    before = y.copy()
    rhs.jacobian(0.0, y)
    np.testing.assert_array_equal(y, before)             # the caller's state is not touched
    with pytest.raises(UnknownNameError, match="no drive named"):
        rhs.f(0.0, y, drive={"motr": 1.0})
    with pytest.raises(ModelError, match="expected"):
        rhs.f(0.0, y[:-1])
    with pytest.raises(ModelError, match="relative step"):
        rhs.jacobian(0.0, y, step=0.0)
