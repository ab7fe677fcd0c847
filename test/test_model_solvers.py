"""solvers.solver_for: one place that merges a model's solver section with overrides.

The precedence is the CLI's (documented in solvers.py); the expected numbers are worked out
by hand from the model data (a generic mesh with ``phase.frequency: w`` has the mesh period
2 pi / w).
"""
import copy
import math

import pytest

from gear_dynamics.errors import ConfigError, ModelAtRestError
from gear_dynamics.model import RK4, DormandPrince, Simulator, compile_model, parse_model
from gear_dynamics.model.solvers import MAX_HISTORY_BYTES, METHODS, history_bytes, solver_for

W = 2.0          # mesh frequency: period pi


def model(solver=None, feedback=None):
    data = {"model": {"name": "osc", "units": "dimensionless"},
            "bodies": [{"name": "b", "dofs": ["x"], "mass": 1.0}],
            "meshes": [{"name": "mesh", "type": "generic", "phase": {"frequency": W},
                        "stiffness": {"mean": 1.0}, "damping": {"coefficient": 0.1},
                        "lines": [{"name": "line", "terms": {"b.x": 1.0}}]}],
            "initial_conditions": {"b.x": {"position": 0.1}}}
    if solver is not None:
        data["solver"] = solver
    if feedback is not None:
        data["feedback"] = feedback
    return compile_model(parse_model(copy.deepcopy(data), "osc.yaml"))


def test_the_registry_names_both_methods():
    assert METHODS == {"rk4": RK4, "dopri5": DormandPrince}


def test_rk4_step_precedence():
    period = 2 * math.pi / W
    # nothing given: 64 steps per mesh period, sampled every step
    s, sample = solver_for(model())
    assert isinstance(s, RK4) and s.dt == pytest.approx(period / 64, rel=1e-15) and sample == s.dt
    # the model's steps per mesh period, then its dt over that
    s, _ = solver_for(model({"steps_per_mesh_period": 32}))
    assert s.dt == pytest.approx(period / 32, rel=1e-15)
    s, _ = solver_for(model({"steps_per_mesh_period": 32, "dt": 0.01}))
    assert s.dt == 0.01
    # an override's steps per period beat the model's dt; an override's dt beats everything
    s, _ = solver_for(model({"dt": 0.01}), {"steps_per_mesh_period": 100})
    assert s.dt == pytest.approx(period / 100, rel=1e-15)
    s, _ = solver_for(model({"dt": 0.01}), {"steps_per_mesh_period": 100, "dt": 0.002})
    assert s.dt == 0.002
    # sample period: override, the model's, else the step
    s, sample = solver_for(model({"dt": 0.01, "sample_period": 0.05}))
    assert sample == 0.05
    s, sample = solver_for(model({"dt": 0.01, "sample_period": 0.05}), {"sample_period": 0.03})
    assert sample == 0.03


def test_dopri5_honours_the_model_tolerances():
    """The CLI used to pass its own 1e-8/1e-10 whatever the model said."""
    s, sample = solver_for(model({"method": "dopri5", "rtol": 1e-5, "atol": 1e-7}))
    assert isinstance(s, DormandPrince) and (s.rtol, s.atol) == (1e-5, 1e-7)
    assert sample == pytest.approx(2 * math.pi / W / 64, rel=1e-15)
    s, _ = solver_for(model({"method": "dopri5", "rtol": 1e-5, "atol": 1e-7}), {"rtol": 1e-9})
    assert (s.rtol, s.atol) == (1e-9, 1e-7)
    s, _ = solver_for(model({"method": "dopri5"}))
    assert (s.rtol, s.atol) == (1e-8, 1e-10)
    s, _ = solver_for(model({"method": "dopri5", "dt": 0.02}))
    assert s.name == "dopri5"
    # the method itself: an override beats the model
    s, _ = solver_for(model({"method": "dopri5"}), {"method": "rk4"})
    assert isinstance(s, RK4)


def test_the_model_tolerance_reaches_the_integration():
    """A loose model rtol gives a visibly different (cheaper) run than the default: the value is used."""
    m_loose = model({"method": "dopri5", "rtol": 1e-3, "atol": 1e-6})
    m_tight = model({"method": "dopri5"})
    steps = []
    for m in (m_loose, m_tight):
        s, sample = solver_for(m)
        sim = Simulator(m, s, sample)
        steps.append(sim.advance(sim.initial_state(), 100 * sample).steps)
    assert steps[0] < steps[1] / 3


@pytest.mark.parametrize("overrides, key, fragment", [
    ({"dt": 0.0}, "--dt", "a finite time > 0"),
    ({"dt": float("nan")}, "--dt", "a finite time > 0"),
    ({"sample_period": -1.0}, "--sample-period", "> 0"),
    ({"steps_per_mesh_period": 3}, "--steps-per-mesh-period", "an integer >= 4"),
    ({"steps_per_mesh_period": 0}, "--steps-per-mesh-period", "an integer >= 4"),
    ({"dt": 0.01, "sample_period": 0.015}, "--sample-period", "whole multiple of the RK4 step 0.01"),
    ({"method": "euler"}, "--solver", "one of rk4, dopri5"),
    ({"method": "dopri5", "rtol": 1e-16}, "--rtol", ">= 1e-14"),
    ({"method": "dopri5", "atol": 0.0}, "--atol", "> 0"),
])
def test_bad_overrides_name_the_override(overrides, key, fragment):
    names = {"dt": "--dt", "sample_period": "--sample-period", "steps_per_mesh_period": "--steps-per-mesh-period",
             "method": "--solver", "rtol": "--rtol", "atol": "--atol"}
    with pytest.raises(ConfigError) as info:
        solver_for(model(), overrides, names=names, source="command line")
    assert info.value.source == "command line" and info.value.key == key
    assert fragment in info.value.expected


def test_a_model_sample_period_that_does_not_fit_its_step_names_the_model_key():
    with pytest.raises(ConfigError) as info:
        solver_for(model({"dt": 0.01, "sample_period": 0.025}))
    assert info.value.source == "osc.yaml" and info.value.key == "solver.sample_period"


def test_a_model_at_rest_cannot_take_its_step_from_the_mesh_period():
    data = {"model": {"name": "rest", "units": "SI"},
            "bodies": [{"name": "p", "inertia": 1e-3, "base_radius": 0.02},
                       {"name": "g", "inertia": 4e-3, "base_radius": 0.04}],
            "meshes": [{"name": "m", "type": "spur", "pinion": "p", "gear": "g", "teeth_pinion": 20,
                        "teeth_gear": 40, "stiffness": {"mean": 1e8}}]}
    m = compile_model(parse_model(data, "rest.yaml"))
    with pytest.raises(ModelAtRestError):
        solver_for(m)
    s, _ = solver_for(m, {"dt": 1e-6})
    assert s.dt == 1e-6


def test_a_delay_shorter_than_the_step_names_the_feedback_key():
    m = model({"dt": 0.01}, feedback=[{"name": "fb", "mesh": "mesh", "velocity_gain": 0.1,
                                       "velocity_delay": 0.005}])
    with pytest.raises(ConfigError) as info:
        solver_for(m)
    assert info.value.key == "feedback[0].velocity_delay" and "RK4 step 0.01" in info.value.expected


def test_the_delay_history_bound_matches_what_the_simulator_allocates():
    """history_bytes is the Simulator's own sizing (checked against an actual Simulator), and a
    delay just over the bound is refused with the longest allowed delay stated."""
    m = model({"dt": 0.01}, feedback=[{"name": "fb", "mesh": "mesh", "displacement_gain": 0.1,
                                       "displacement_delay": 3.0}])
    s, sample = solver_for(m)
    sim = Simulator(m, s, sample)
    assert history_bytes(m, s) == sim.initial_state().hist.nbytes
    limit_delay = (MAX_HISTORY_BYTES / 16 - 8) * 0.01
    big = model({"dt": 0.01}, feedback=[{"name": "fb", "mesh": "mesh", "displacement_gain": 0.1,
                                         "displacement_delay": 1.01 * limit_delay}])
    with pytest.raises(ConfigError) as info:
        solver_for(big)
    assert info.value.key == "feedback[0].displacement_delay"
    assert f"at most {limit_delay:.6g} time units" in info.value.expected
    ok = model({"dt": 0.01}, feedback=[{"name": "fb", "mesh": "mesh", "displacement_gain": 0.1,
                                        "displacement_delay": 0.99 * limit_delay}])
    solver_for(ok)


def test_a_simulator_built_by_hand_gets_the_same_history_bound():
    """Simulator(model, RK4(dt)) without solver_for: the oversized delay history is refused up front
    (a ConfigError naming the delay), not left to numpy (a MemoryError or a machine swapping)."""
    limit_delay = (MAX_HISTORY_BYTES / 16 - 8) * 0.01
    big = model(feedback=[{"name": "fb", "mesh": "mesh", "displacement_gain": 0.1,
                           "displacement_delay": 1e6 * limit_delay}])      # ~256 TiB of history
    for kernel in ("generic", "generated"):          # refused before a kernel is compiled
        with pytest.raises(ConfigError) as info:
            Simulator(big, RK4(0.01), kernel=kernel)
        assert not isinstance(info.value, MemoryError)
        assert info.value.key == "feedback[0].displacement_delay" and info.value.source == "osc.yaml"
        assert "feedback[0].displacement_delay" in str(info.value) and "GiB" in str(info.value)
        assert f"at most {limit_delay:.6g} time units" in info.value.expected
    # an adaptive Simulator's explicit history spacing is what the bound is checked on
    ok = model(feedback=[{"name": "fb", "mesh": "mesh", "velocity_gain": 0.1, "velocity_delay": 1.0}])
    sim = Simulator(ok, DormandPrince(), sample_period=0.1, kernel="generic")
    assert sim.initial_state().hist.nbytes == history_bytes(ok, sim.solver)
    with pytest.raises(ConfigError, match=r"feedback\[0\].velocity_delay = 1.0: .* GiB"):
        Simulator(ok, DormandPrince(), sample_period=0.1, history_spacing=1e-9, kernel="generic")
    assert history_bytes(ok, DormandPrince(), 0.25) == 16 * (4 + 8)


def test_an_explicit_rk4_step_and_sample_period_override_the_whole_solver_section():
    """What the analysis tools and the live model pass (their own step, their own sampling): the
    step and sample period come back exactly as given, whatever the model's section says."""
    m = model({"method": "dopri5", "dt": 0.02, "sample_period": 0.07, "steps_per_mesh_period": 16})
    dt = 2 * math.pi / W / 128
    s, sample = solver_for(m, {"method": "rk4", "dt": dt, "sample_period": 16 * dt})
    assert isinstance(s, RK4) and s.dt == dt and sample == 16 * dt
    s, sample = solver_for(m, {"method": "rk4", "dt": dt, "sample_period": dt})
    assert s.dt == sample == dt
    with pytest.raises(ConfigError) as info:
        solver_for(m, {"method": "rk4", "dt": dt, "sample_period": 1.5 * dt}, source="sweep",
                   names={"sample_period": "interval"})
    assert (info.value.source, info.value.key) == ("sweep", "interval")
