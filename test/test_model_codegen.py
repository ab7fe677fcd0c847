"""Generated kernels against the generic kernel: the same trajectories, to 1e-12 relative.

The tolerance: every sample, line output, feedback output, final state and delay-history
entry within 1e-12 of its own scale over the run (its column's largest magnitude: a
displacement passing through zero is held to its size, not to 1e-12 of zero). The generated
RK4 rotates each step's starting sin/cos of the mesh phases and cage angles to the later
stages (codegen_intrinsics.rotate_sincos, within 5e-16 of sin/cos), so it is not bit for bit;
with the rotation off it is, and test_without_rotation_bit_for_bit holds it to that.

The generic kernel (kernel.py) is the reference; codegen.py writes a right-hand side per
model structure. Every reference model and a seeded random set of small models (random
DOF counts and axes, generic meshes with time- or angle-driven phases, Fourier orders,
exactly-zero coefficients, integral-DTE lines, couplings, Hertzian bearings with and
without an axial DOF and a cage DOF, all four load kinds, torque and speed drives,
delayed feedback with limits, actuators on lines and DOFs) go through both kernels with
RK4 and with Dormand-Prince (event location on), and every recorded state, line output
and feedback output must agree.

Mutation check of the generator (a script that rewrites the generated rhs text before it
compiles, each mutation in its own cache directory; never committed), RK4 over 50 steps of
gear_pair, amt_two_speed, ev_two_stage and the random models against the generic kernel:
  * line forces ``Q -= a F`` -> ``+=``: caught (gear_pair, amt_two_speed);
  * the sin product dropped from the stiffness series: caught (ev_two_stage, random model 0);
  * the angle-addition recurrence ``c_j = c_{j-1} c_1 - s_{j-1} s_1`` with ``+``: caught
    (ev_two_stage, random model 0);
  * the bearing element rotation never applied: caught (ev_two_stage, random model 0);
  * the damping power ``p_d += c xd xd`` dropped: caught (gear_pair, amt_two_speed);
  * the contact test ``x > b`` -> ``x >= b``: a trajectory never sits on DTE = b exactly, so
    only test_contact_flag_at_exactly_plus_minus_b below sees it.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest

from gear_dynamics.io.models import load_model
from gear_dynamics.model import RK4, DormandPrince, Simulator, compile_model, parse_model
from gear_dynamics.model.codegen import generate_source, kernel_module, structure_key
from gear_dynamics.model.codegen_intrinsics import sincos, tanh_
from gear_dynamics.model.compiled import BD_X, DIM_H, FB_LIMIT, Actuator
from gear_dynamics.model.timing import step_for_mesh

REFERENCE = ("gear_pair", "amt_two_speed", "hypoid_axle", "ev_two_stage")
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def assert_same_block(a, b, what):
    for name in ("time", "states", "lines", "feedback"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape, (what, name)
        if x.size == 0:
            continue
        # relative to each column's own scale over the block (a DTE of 1e-5 m next to an angle of 100 rad)
        scale = np.max(np.abs(x), axis=0, keepdims=True) + 1e-300
        err = np.max(np.abs(x - y) / scale)
        assert err <= 1e-12, f"{what}: {name} differ by {err:.3g} (relative)"


def run_both(model, solver, duration, sample_period, actuation=None, blocks=2):
    out = {}
    for kernel in ("generic", "generated"):
        sim = Simulator(model, solver, sample_period=sample_period, kernel=kernel)
        state = sim.initial_state()
        got = []
        for _ in range(blocks):   # two blocks: state, drives and delay history carried between them
            got.append(sim.advance(state, duration, actuation=actuation))
        out[kernel] = (got, state)
    return out


def assert_close_to_scale(x, y, scale, what):
    """|x - y| <= 1e-12 x (the larger of |x| and the entry's scale over the run): an entry that
    passes through zero (a displacement) is held to its own size, not to 1e-12 of zero."""
    err = np.abs(x - y) / (np.maximum(np.abs(x), scale) + 1e-300)
    assert np.all(err <= 1e-12), f"{what} differ by {np.max(err):.3g} (relative)"


def compare(out, what):
    (ga, sa), (gb, sb) = out["generic"], out["generated"]
    for i, (a, b) in enumerate(zip(ga, gb)):
        assert_same_block(a, b, f"{what} block {i}")
    states = np.concatenate([a.states for a in ga])
    scale = np.max(np.abs(states), axis=0) if states.shape[:1] != (0,) and states.shape[1:] == sa.y.shape \
        else np.zeros(sa.y.size)
    assert_close_to_scale(sb.y, sa.y, scale, f"{what}: final states")
    assert_close_to_scale(sb.hist, sa.hist, np.max(np.abs(sa.hist), axis=-1, keepdims=True) if sa.hist.size
                          else 0.0, f"{what}: delay history")


def _reference_step(name):
    """The model and its RK4 step: the file's dt, else its steps per period of the fastest mesh (64 default)."""
    model = load_model(name)
    opts = model.spec.solver
    return model, opts.get("dt") or step_for_mesh(model, int(opts.get("steps_per_mesh_period", 64)))


@pytest.mark.parametrize("name", REFERENCE)
def test_reference_models_rk4(name):
    model, dt = _reference_step(name)
    out = run_both(model, RK4(dt), 200 * dt, 4 * dt)
    compare(out, f"{name} rk4")


@pytest.mark.slow
@pytest.mark.parametrize("name", REFERENCE)
def test_reference_models_dormand_prince(name):
    model, dt = _reference_step(name)
    out = run_both(model, DormandPrince(rtol=1e-8, atol=1e-12, events=True), 100 * dt, 4 * dt)
    compare(out, f"{name} dopri5")


# -- randomised small models ---------------------------------------------------------------------------------
# Each builder draws from the one generator ``rng``, in the order random_model calls them: a seed gives
# the same model every time (and the same model as the single 122-line function these replaced).
def _random_bodies(rng):
    """1-3 bodies of 1-3 axes each: the bodies, every DOF's name, and the rotational DOFs' names."""
    bodies, dofs, thetas = [], [], []
    for b in range(int(rng.integers(1, 4))):
        axes = sorted(rng.choice(["x", "y", "z", "theta"], size=int(rng.integers(1, 4)), replace=False).tolist())
        body = {"name": f"b{b}", "dofs": axes}
        if any(a != "theta" for a in axes):
            body["mass"] = float(rng.uniform(0.8, 2.0))
        if "theta" in axes:
            body["inertia"] = float(rng.uniform(0.8, 2.0))
        bodies.append(body)
        dofs += [f"b{b}.{a}" for a in axes]
        thetas += [f"b{b}.{a}" for a in axes if a == "theta"]
    return bodies, dofs, thetas


def _random_series(rng, max_order, mean):
    """A Fourier series: 0-2 distinct orders up to ``max_order``, half of them with phase 0 (no sin part)."""
    harm = []
    for o in sorted(set(rng.integers(1, max_order + 1, size=int(rng.integers(0, 3))).tolist())):
        if rng.random() < 0.5:
            harm.append({"order": o, "amplitude": float(rng.uniform(0.05, 0.3))})
        else:
            harm.append({"order": o, "amplitude": float(rng.uniform(0.05, 0.3)),
                         "phase_rad": float(rng.uniform(-3, 3))})
    return {"mean": mean, "harmonics": harm}


def _random_phase(rng, thetas):
    """The mesh phase: angle-driven by a rotational DOF (1-3 teeth) half the time there is one, else timed."""
    if thetas and rng.random() < 0.5:
        return {"phase": {"dof": str(rng.choice(thetas))}, "teeth_pinion": int(rng.integers(1, 4))}
    return {"phase": {"frequency": float(rng.uniform(0.5, 2.0)), "offset_rad": float(rng.uniform(0, 1))}}


def _random_line(rng, index, dofs):
    """A line over 1-3 DOFs, each coefficient a constant or a series; three in ten integral-DTE."""
    terms = {}
    for d in rng.choice(dofs, size=int(rng.integers(1, min(3, len(dofs)) + 1)), replace=False):
        terms[str(d)] = (float(rng.choice([-1.0, 1.0]) * rng.uniform(0.5, 1.5)) if rng.random() < 0.6
                         else _random_series(rng, 2, float(rng.uniform(0.5, 1.5))))
    line = {"name": f"l{index}", "terms": terms}
    if rng.random() < 0.3:
        line["dte_form"] = "integral"
    return line


def _random_mesh(rng, index, dofs, thetas):
    """A generic mesh: backlash (sometimes none), stiffness series, phase, a transmission error half the time."""
    mesh = {"name": f"m{index}", "type": "generic", "backlash_half": float(rng.choice([0.0, 0.05, 0.2])),
            "damping": {"coefficient": float(rng.uniform(0.05, 0.3))},
            "stiffness": _random_series(rng, 3, float(rng.uniform(1.0, 3.0)))}
    mesh.update(_random_phase(rng, thetas))
    if rng.random() < 0.5:
        te = _random_series(rng, 2, 0.0)
        if te["harmonics"]:
            mesh["transmission_error"] = te
    mesh["lines"] = [_random_line(rng, li, dofs) for li in range(int(rng.integers(1, 3)))]
    return mesh


def _random_couplings(rng, dofs):
    """0-2 rounds of a coupling between two DOFs (when there are two) and one to ground."""
    couplings = []
    for i in range(int(rng.integers(0, 3))):
        if len(dofs) >= 2:
            a, b = rng.choice(dofs, size=2, replace=False)
            couplings.append({"name": f"c{i}", "between": [str(a), str(b)],
                              "stiffness": float(rng.uniform(0.5, 2)), "damping": float(rng.uniform(0, 0.2))})
        couplings.append({"name": f"g{i}", "dof": str(rng.choice(dofs)), "stiffness": float(rng.uniform(0.5, 2)),
                          "damping": float(rng.uniform(0.0, 0.2))})
    return couplings


def _random_bearing(rng, body, thetas):
    """A Hertzian bearing on a body with y and z (8 in 10), axial when it has x (7 in 10), its cage on a
    rotational DOF (8 in 10) or at a fixed rate; None for no bearing."""
    name, axes = body["name"], body["dofs"]
    if not ("y" in axes and "z" in axes and rng.random() < 0.8):
        return None
    brg = {"name": f"brg_{name}", "y": f"{name}.y", "z": f"{name}.z",
           "elements": int(rng.integers(3, 10)), "contact_stiffness": float(rng.uniform(5, 20)),
           "exponent": float(rng.choice([1.5, 10 / 9])), "radial_clearance": float(rng.uniform(0, 0.02)),
           "damping": 0.05, "cage": {"rate": float(rng.uniform(0, 1))}}
    if "x" in axes and rng.random() < 0.7:
        brg["x"] = f"{name}.x"
        brg["contact_angle_deg"] = float(rng.uniform(5, 30))
    if thetas and rng.random() < 0.8:
        brg["cage"] = {"dof": str(rng.choice(thetas)), "ratio": 0.4, "rate": 0.1}
    return brg


def _random_load(rng, index, dofs, meshes):
    """One load on a random DOF, of a random kind: constant, mesh-order harmonic, timed harmonic, road load."""
    kind = rng.integers(0, 4)
    load = {"name": f"f{index}", "dof": str(rng.choice(dofs))}
    if kind == 0:
        return load | {"type": "constant", "value": float(rng.uniform(-0.2, 0.2))}
    if kind == 1:
        return load | {"type": "harmonic", "mesh": str(rng.choice([m["name"] for m in meshes])),
                       "order": int(rng.integers(1, 6)), "amplitude": float(rng.uniform(0.01, 0.2)),
                       "phase_rad": float(rng.choice([0.0, rng.uniform(-3, 3)]))}
    if kind == 2:
        return load | {"type": "harmonic", "frequency": float(rng.uniform(0.3, 2)),
                       "amplitude": float(rng.uniform(0.01, 0.2)), "phase_rad": float(rng.uniform(-3, 3))}
    return load | {"type": "road_load", "C0": float(rng.uniform(0, 0.1)), "C1": float(rng.uniform(0, 0.1)),
                   "speed_regularization": float(rng.choice([1e-3, 0.5]))}


def _random_drives(rng, thetas):
    """A torque or speed drive on the first rotational DOF, 7 in 10 times there is one."""
    if thetas and rng.random() < 0.7:
        return [{"name": "motor", "dof": thetas[0], "mode": str(rng.choice(["torque", "speed"])),
                 "value": float(rng.uniform(0.1, 1.0))}]
    return []


def _random_feedback(rng, meshes, dofs):
    """Delayed feedback (6 in 10) from the first mesh or from a DOF, half the time with a small limit."""
    if rng.random() >= 0.6:
        return []
    fb = {"name": "fb", "displacement_gain": float(rng.uniform(-0.5, 0.5)),
          "velocity_gain": float(rng.uniform(-0.5, 0.5)), "displacement_delay": 0.05, "velocity_delay": 0.03}
    if rng.random() < 0.5:
        fb["mesh"] = meshes[0]["name"]
    else:
        fb["dof"] = str(rng.choice(dofs))
    if rng.random() < 0.5:
        fb["limit"] = 0.01   # small: the clamp acts, both signs
    return [fb]


def _random_actuators(rng, meshes, dofs):
    """An actuator on the last mesh's first line and one on a DOF, each half the time."""
    actuators = []
    if rng.random() < 0.5:
        actuators.append(Actuator("push_line", mesh=meshes[-1]["name"], line=0))
    if rng.random() < 0.5:
        actuators.append(Actuator("push_dof", dof=str(rng.choice(dofs))))
    return actuators


def random_model(seed: int):
    """A small dimensionless model whose structure is drawn from ``seed`` (see the module docstring), and
    the generator, for the test's further draws."""
    rng = np.random.default_rng(seed)
    bodies, dofs, thetas = _random_bodies(rng)
    meshes = [_random_mesh(rng, m, dofs, thetas) for m in range(int(rng.integers(1, 3)))]
    data = {"model": {"name": f"random{seed}", "units": "dimensionless", "runaway_limit": 1e6},
            "bodies": bodies, "meshes": meshes, "couplings": _random_couplings(rng, dofs)}
    data["bearings"] = [b for b in (_random_bearing(rng, body, thetas) for body in bodies) if b is not None]
    data["loads"] = [_random_load(rng, i, dofs, meshes) for i in range(int(rng.integers(1, 5)))]
    data["drives"] = _random_drives(rng, thetas)
    data["feedback"] = _random_feedback(rng, meshes, dofs)
    data["initial_conditions"] = {d: {"position": float(rng.uniform(-0.1, 0.1)),
                                      "velocity": float(rng.uniform(-0.2, 0.2))} for d in dofs}
    actuators = _random_actuators(rng, meshes, dofs)
    model = compile_model(parse_model(data, f"<random model {seed}>"), actuators=actuators)
    return model, rng


SEEDS = range(8)


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS)
def test_random_models_both_solvers(seed):
    model, rng = random_model(seed)
    dt, sample = 0.01, 0.04
    n_samples = 25
    actuation = {a.name: rng.uniform(-0.2, 0.2, n_samples) for a in model.actuators}
    out = run_both(model, RK4(dt), n_samples * sample, sample, actuation=actuation)
    compare(out, f"random model {seed} rk4")
    out = run_both(model, DormandPrince(rtol=1e-9, atol=1e-12, max_step=sample), n_samples * sample, sample,
                   actuation=actuation)
    compare(out, f"random model {seed} dopri5")


def test_random_models_cover_every_kind():
    """The random set really exercises what the docstring claims (else the equivalence proves little)."""
    seen = set()
    for seed in SEEDS:
        model, _ = random_model(seed)
        a, spec = model.arrays, model.spec
        seen |= {f"load{t}" for t in a.load_type.tolist()}
        seen |= {"bearing"} if len(spec.bearings) else set()
        seen |= {"bearing_axial"} if (a.brg_dof[:, BD_X] >= 0).any() else set()
        seen |= {"cage_dof"} if (a.brg_cage_dof >= 0).any() else set()
        seen |= {"integral"} if (a.line_int >= 0).any() else set()
        seen |= {"phase_dof"} if (a.mesh_phase_dof >= 0).any() else set()
        seen |= {"phase_time"} if (a.mesh_phase_dof < 0).any() else set()
        seen |= {"varying_term"} if a.term_varies.any() else set()
        seen |= {f"drive{m}" for m in a.drive_mode.tolist()}
        seen |= {"fb_line"} if (a.fb_line >= 0).any() else set()
        seen |= {"fb_dof"} if (a.fb_dof >= 0).any() else set()
        seen |= {"fb_limit"} if (a.fb_par[:, FB_LIMIT] < 1e300).any() else set()
        seen |= {"act_line"} if (a.act_line >= 0).any() else set()
        seen |= {"act_dof"} if (a.act_dof >= 0).any() else set()
        seen |= {"order2"} if a.dims[DIM_H] >= 2 else set()
    expected = {"load0", "load1", "load2", "load3", "bearing", "bearing_axial", "cage_dof", "integral",
                "phase_dof", "phase_time", "varying_term", "drive0", "drive1", "fb_line", "fb_dof", "fb_limit",
                "act_line", "act_dof", "order2"}
    assert expected <= seen, f"not covered: {sorted(expected - seen)}"


# -- tooth faults: the stiffness window in both kernels -----------------------------------------------------
def _faulted_pair():
    """A speed-driven SI spur pair with two tooth faults on its mesh (pinion and gear: the product)."""
    faults = [{"name": "crack", "gear": "pinion", "tooth": 2, "loss": 0.2},
              {"name": "spall", "gear": "gear", "tooth": 5, "loss": 0.1, "window": {"start": -0.25, "length": 1.5}}]
    data = {"model": {"name": "faulted_pair", "units": "SI"},
            "bodies": [{"name": "pinion", "inertia": 2e-3, "base_radius": 0.03},
                       {"name": "gear", "inertia": 8e-3, "base_radius": 0.06}],
            "meshes": [{"name": "mesh", "type": "spur", "pinion": "pinion", "gear": "gear", "teeth_pinion": 4,
                        "teeth_gear": 8, "stiffness": {"mean": 1e8, "harmonics": [{"order": 1, "amplitude": 2e7}]},
                        "damping": {"ratio": 0.05}, "backlash_half": 1e-6, "faults": faults}],
            "loads": [{"name": "brake", "dof": "gear.theta", "type": "constant", "value": -50.0}],
            "drives": [{"name": "motor", "dof": "pinion.theta", "mode": "speed", "value": 300.0}],
            "initial_conditions": {"gear.theta": {"velocity": 150.0}}}
    return compile_model(parse_model(data, "<faulted pair>"))


@pytest.mark.parametrize("unrolled", [True, False])
def test_tooth_faults_rk4_both_kernels(unrolled, monkeypatch):
    """Two pinion revolutions (8 passes of the pinion's tooth, 2 of the gear's), RK4; the scalar
    (unrolled) generated RK4 and the array one (as for models above UNROLL_MAX_LINES)."""
    from gear_dynamics.model import codegen
    if not unrolled:
        # its own cache directory: the same key, another module (kept per machine, as the default one is)
        monkeypatch.setenv("GEAR_DYNAMICS_KERNEL_CACHE", str(codegen.kernel_cache_dir() / "unroll_max_lines_0"))
        monkeypatch.setattr(codegen, "UNROLL_MAX_LINES", 0)
    model = _faulted_pair()
    src = generate_source(model)
    assert "g = tooth_fault_factor" in src and "g *= tooth_fault_factor" in src and "k0 *= g" in src
    dt = 2e-6
    block = 525 * 20 * dt                      # just over one pinion revolution (2 pi / 300 s) per block
    compare(run_both(model, RK4(dt), block, 20 * dt), f"faulted pair rk4 unrolled={unrolled}")
    model.set_fault_severity("crack", 0.5)      # a value: the same kernel, still equal
    compare(run_both(model, RK4(dt), block, 20 * dt), "faulted pair rk4, severity 0.5")


@pytest.mark.slow
def test_tooth_faults_dormand_prince_both_kernels():
    model = _faulted_pair()
    out = run_both(model, DormandPrince(rtol=1e-8, atol=1e-14, events=True), 525 * 4e-5, 4e-5)
    compare(out, "faulted pair dopri5")


def test_a_tooth_fault_is_structure():
    healthy = compile_model(_faulted_pair().spec.without_faults())
    assert structure_key(healthy) != structure_key(_faulted_pair())


# -- the kernel cache and the source -------------------------------------------------------------------------
def test_values_share_a_kernel_structure_does_not():
    base = load_model("gear_pair")
    stiffer = compile_model(parse_model(_with_mean_stiffness(base.spec.source, 1.7), "<stiffer>"))
    assert structure_key(stiffer) == structure_key(base)
    assert kernel_module(stiffer) is kernel_module(base)
    # same kernel, other values: the generated kernel still agrees with the generic one
    dt = 2 * math.pi / 128
    compare(run_both(stiffer, RK4(dt), 64 * dt, 4 * dt), "gear_pair, mean stiffness 1.7")
    other = random_model(0)[0]
    assert structure_key(other) != structure_key(base)


def _with_mean_stiffness(path, k):
    import yaml
    with open(path) as f:
        data = yaml.safe_load(f)
    data["meshes"][0]["stiffness"]["mean"] = k
    return data


def test_generated_source_is_readable_python():
    src = generate_source(load_model("amt_two_speed"))
    compile(src, "<generated>", "exec")
    # one statement per physical term, each part named
    assert "# -- line first.transverse: DTE, backlash, mesh force" in src
    assert "# -- mesh second: phase" in src
    assert "road_load: road load" in src and "idler_drag: road load" in src
    assert "# on gear4.theta" in src
    body = src.split("def rhs", 1)[1].split("def state_ok", 1)[0]
    assert not [ln for ln in body.splitlines() if ln.lstrip().startswith(("for ", "while "))]   # no loops left
    ev = generate_source(load_model("ev_two_stage"))
    assert "# -- bearing rotor_bearing: 9 elements" in ev


def test_cached_kernel_starts_without_compiling(tmp_path):
    """A second process finds the generated module and numba's machine code in the cache directory."""
    env = dict(os.environ, GEAR_DYNAMICS_KERNEL_CACHE=str(tmp_path), PYTHONPATH=REPO)
    code = ("import time, math\n"
            "from gear_dynamics.io.models import load_model\n"
            "from gear_dynamics.model import RK4, Simulator\n"
            "m = load_model('gear_pair')\n"
            "t = time.perf_counter()\n"
            "sim = Simulator(m, RK4(2 * math.pi / 128))\n"
            "sim.advance(sim.initial_state(), 2 * math.pi / 128 * 16)\n"
            "st = sim._loops.rk4_run.stats\n"
            "print(len(st.cache_hits), len(st.cache_misses), time.perf_counter() - t)\n")
    first = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    hits, misses, _ = first.stdout.split()
    assert int(misses) == 1 and int(hits) == 0
    assert any(p.name.startswith("gd_kernel_") for p in tmp_path.iterdir())
    second = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert second.returncode == 0, second.stderr
    hits, misses, seconds = second.stdout.split()
    assert int(hits) == 1 and int(misses) == 0
    assert float(seconds) < 10.0   # a load, not a compile (compiling takes several seconds on this machine)


def test_sincos_is_the_same_bits_as_sin_and_cos():
    from numba import njit

    @njit
    def both(x):
        out = np.empty((x.size, 4))
        for i in range(x.size):
            s, c = sincos(x[i])
            out[i, 0] = s
            out[i, 1] = c
            out[i, 2] = math.sin(x[i])
            out[i, 3] = math.cos(x[i])
        return out
    rng = np.random.default_rng(1)
    x = np.concatenate([rng.uniform(-10, 10, 2000), rng.uniform(-1e5, 1e5, 2000), [0.0, -0.0, 1e300, 1e-300]])
    r = both(x)
    assert np.array_equal(r[:, 0], r[:, 2]) and np.array_equal(r[:, 1], r[:, 3])


def test_tanh_fast_path():
    from numba import njit

    @njit
    def both(x):
        out = np.empty((x.size, 2))
        for i in range(x.size):
            out[i, 0] = tanh_(x[i])
            out[i, 1] = math.tanh(x[i])
        return out
    x = np.concatenate([np.linspace(-30, 30, 60001), [1e300, -1e300]])
    r = both(x)
    assert np.array_equal(r[:, 0], r[:, 1])


@pytest.mark.parametrize("x0", [1.0, -1.0, 1.0 + 2.0**-52, -1.0 - 2.0**-52])
def test_contact_flag_at_exactly_plus_minus_b(x0):
    """At DTE = +-b exactly the flanks are just not touching (backlash: strict > and <), one ulp past
    they are; both kernels say so at the first sample, which is the initial state itself."""
    model = load_model("gear_pair")            # half backlash b = 1 (dimensionless)
    assert model.spec.meshes[0].lines[0].backlash_half == 1.0
    y0 = model.initial_state()
    y0[0], y0[1] = x0, 0.0
    flags = {}
    for kernel in ("generic", "generated"):
        sim = Simulator(model, RK4(2 * math.pi / 128), kernel=kernel)
        flags[kernel] = sim.advance(sim.initial_state(y0=y0), 2 * math.pi / 128).lines[0, 0, 3]
    expected = 0.0 if abs(x0) == 1.0 else math.copysign(1.0, x0)
    assert flags["generic"] == flags["generated"] == expected


def test_rotated_sincos_is_sin_and_cos_to_rounding():
    """rotate_sincos(d, sin(x - d), cos(x - d), x) within 5e-16 of (sin x, cos x) for |d| up to
    ROTATE_MAX and phases up to 1e5 rad; past ROTATE_MAX it is sincos(x) itself. A polynomial one
    term shorter (through d^7) is off by ~2e-14 at d = 1/8 and fails the same bound."""
    from numba import njit

    from gear_dynamics.model.codegen_intrinsics import ROTATE_MAX, rotate_sincos

    @njit
    def both(x0, d):
        out = np.empty((x0.size, 4))
        for i in range(x0.size):
            s0, c0 = sincos(x0[i])
            x = x0[i] + d[i]
            s, c = rotate_sincos(x - x0[i], s0, c0, x)
            out[i, 0], out[i, 1], out[i, 2], out[i, 3] = s, c, math.sin(x), math.cos(x)
        return out
    rng = np.random.default_rng(7)
    x0 = np.concatenate([rng.uniform(-10, 10, 3000), rng.uniform(-1e5, 1e5, 3000)])
    d = rng.uniform(-ROTATE_MAX, ROTATE_MAX, x0.size)
    d[:4] = [ROTATE_MAX, -ROTATE_MAX, 0.0, 1e-300]
    r = both(x0, d)
    assert np.max(np.abs(r[:, 0] - r[:, 2])) <= 5e-16 and np.max(np.abs(r[:, 1] - r[:, 3])) <= 5e-16
    far = both(x0[:500], np.full(500, 3 * ROTATE_MAX))          # beyond the bound: the library's values
    assert np.array_equal(far[:, 0], far[:, 2]) and np.array_equal(far[:, 1], far[:, 3])
    # the bound has teeth: sin d through d^7 only, at d = 1/8
    dd = ROTATE_MAX
    short = dd - dd ** 3 / 6 + dd ** 5 / 120 - dd ** 7 / 5040
    assert abs(short - math.sin(dd)) > 5e-16


@pytest.mark.parametrize("name", ["gear_pair", pytest.param("ev_two_stage", marks=pytest.mark.slow)])
def test_without_rotation_bit_for_bit(name):
    """With the step-start rotation of sin/cos switched off (codegen.Variant) the generated RK4
    does the generic kernel's arithmetic in its order, hoisted or not (gear_pair: the scalar RK4;
    ev_two_stage: the array loop; the branch-free backlash gives the same values, sincos the same
    bits as sin and cos): the same numbers exactly, not only to the 1e-12 of the rotated kernel."""
    from gear_dynamics.model.codegen import Variant
    model, dt = _reference_step(name)
    out = {}
    for kernel in ("generic", "generated"):
        sim = Simulator(model, RK4(dt), sample_period=4 * dt, kernel=kernel)
        if kernel == "generated":
            sim._loops = kernel_module(model, Variant(rotation=False))
        state = sim.initial_state()
        out[kernel] = (sim.advance(state, 100 * dt), state)
    (a, sa), (b, sb) = out["generic"], out["generated"]
    for field in ("states", "lines"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), (name, field)
    assert np.array_equal(sa.y, sb.y)
