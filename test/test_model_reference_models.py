"""Every reference model in config/models/ validates, is documented and runs with its own solver defaults."""
from pathlib import Path

import numpy as np
import pytest

from gear_dynamics.io.models import load_model, models_dir
from gear_dynamics.model import RK4, Simulator
from gear_dynamics.model.timing import mesh_frequency, scale_to_speed, step_for_mesh

REPO = Path(__file__).resolve().parents[1]
MODELS = sorted(p.stem for p in (REPO / "config" / "models").glob("*.yaml"))


def test_the_papers_reference_models_are_present():
    assert {"gear_pair", "amt_two_speed", "hypoid_axle", "ev_two_stage"} <= set(MODELS)
    assert models_dir() == REPO / "config" / "models"


@pytest.mark.parametrize("name", MODELS)
def test_reference_model_is_documented_and_runs(name):
    model = load_model(name)
    doc = REPO / "docs" / "models" / f"{model.spec.name}.md"
    assert doc.is_file(), f"{name}: no model doc {doc}"
    opts = model.spec.solver
    y0 = model.initial_state()
    dt = opts.get("dt") or step_for_mesh(model, int(opts.get("steps_per_mesh_period", 64)), y0)
    sim = Simulator(model, RK4(dt=dt), sample_period=dt)
    block = sim.advance(sim.initial_state(), 256 * dt)
    assert np.all(np.isfinite(block.states))
    for mesh in model.spec.meshes:
        ms = block.mesh(mesh.name)
        assert np.all(np.isfinite(ms.dte)) and np.all(np.isfinite(ms.force))


def test_scale_to_speed_keeps_the_rigid_rolling_of_the_initial_conditions():
    """amt_two_speed's initial state rolls rigidly; scaled to twice its input speed every velocity
    doubles (so the mesh frequencies do); hypoid_axle starts at rest, which is left as it is."""
    amt = load_model("amt_two_speed")
    y = amt.initial_state()
    w = y[amt.n_dof + amt.spec.dof_index("input.theta")]
    scaled = y.copy()
    assert scale_to_speed(amt, scaled, "input.theta", 2 * w)
    np.testing.assert_allclose(scaled[amt.n_dof:2 * amt.n_dof], 2 * y[amt.n_dof:2 * amt.n_dof], rtol=1e-15)
    np.testing.assert_array_equal(scaled[:amt.n_dof], y[:amt.n_dof])
    assert mesh_frequency(amt, scaled, mesh="second") == pytest.approx(2 * mesh_frequency(amt, y, mesh="second"))
    hyp = load_model("hypoid_axle")
    rest = hyp.initial_state()
    assert not scale_to_speed(hyp, rest, "pinion.theta", 150.0) and not rest.any()
