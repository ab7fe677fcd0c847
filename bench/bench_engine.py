#!/usr/bin/env python3
"""Engine benchmark: prints, in one run, measured on this machine,

1. RK4 steps per second of every reference model in config/models/ (missing ones are named);
2. the single-pair model (gear_pair) against scipy's solve_ivp (RK45, rtol 1e-8, plain Python
   right-hand side of the same equation) AT EQUAL ACCURACY: a reference solution (DOP853,
   rtol 1e-13, checked against the engine's event-located Dormand-Prince), RK45's error over
   the window, then the cheapest engine RK4 step and Dormand-Prince tolerance whose error is
   no larger; both timed (target: >= 200x);
3. the real-time factor of amt_two_speed at 12,000 rpm motor speed with 64 RK4 steps per mesh
   period on one core (target: >= 2x), numba compile excluded (warm-up first).

A target not met prints NOT MET with the measured value, and a profile of where the time goes.

    python3 bench/bench_engine.py            # from the repo root, in the project venv
    python3 bench/bench_engine.py --profile  # print the profiles even for targets met
"""
import os

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"   # house rule (nothing here uses ROS)

import argparse
import copy
import cProfile
import datetime
import io
import math
import platform
import pstats
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from gear_dynamics.io.config_loader import load_yaml  # noqa: E402
from gear_dynamics.io.models import load_model  # noqa: E402
from gear_dynamics.model import RK4, DormandPrince, Simulator, compile_model, parse_model  # noqa: E402
from gear_dynamics.model.timing import step_for_mesh  # noqa: E402

MODELS = REPO / "config" / "models"
SMOOTH_FREQUENCY = 1.4   # gear_pair stays in contact here (docs/models/gear_pair.md)
REFERENCE_MODELS = ("gear_pair", "amt_two_speed", "hypoid_axle", "ev_two_stage")
SPEEDUP_TARGET = 200.0
RTF_TARGET = 2.0
AMT_RPM = 12_000.0
PROFILE = False          # --profile: profiles for met targets too


def best_of(fn, repeats=3):
    """Minimum wall time (s) of ``fn()`` over ``repeats`` runs (the machine is shared)."""
    best = math.inf
    result = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t0)
    return best, result


def machine_note() -> str:
    cpu = platform.processor() or "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import numba
    import scipy
    return (f"{datetime.datetime.now().isoformat(timespec='seconds')}  {platform.node()}  {cpu}, "
            f"{os.cpu_count()} logical CPUs (shared), Python {platform.python_version()}, "
            f"numpy {np.__version__}, scipy {scipy.__version__}, numba {numba.__version__}")


def pin_one_core() -> str:
    """Run on one core, as the real-time target asks (the kernels are single-threaded anyway)."""
    try:
        cpu = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})
        return f"pinned to CPU {cpu}"
    except (AttributeError, OSError) as exc:
        return f"not pinned ({exc})"


# ------------------------------------------------------------------------------------------ helpers
def default_step(model):
    opts = model.spec.solver
    if opts.get("dt"):
        return float(opts["dt"]), "solver.dt"
    spp = int(opts.get("steps_per_mesh_period", 64))
    values = [d.value for d in model.spec.drives]
    return step_for_mesh(model, spp, model.initial_state(), values), f"{spp} steps/mesh period"


def time_rk4(model, dt, y0=None, drive=None, decimation=16, min_wall=0.4, block_steps=16384):
    """(steps per second, simulated time per wall second) of RK4 after a warm-up block: the best
    block of those run in ``min_wall`` seconds (the cores are shared, so the best is the
    least disturbed)."""
    sim = Simulator(model, RK4(dt=dt), sample_period=decimation * dt)
    state = sim.initial_state(y0)
    block = decimation * dt * max(1, block_steps // decimation)
    sim.advance(state, block, drive)                      # warm-up: numba dispatch / cache load
    best, wall = 0.0, 0.0
    while wall < min_wall:
        t0 = time.perf_counter()
        b = sim.advance(state, block, drive)
        w = time.perf_counter() - t0
        wall += w
        best = max(best, b.steps / w)
    return best, best * dt


# ------------------------------------------------------------------------------- 1. every model
def section_models():
    print("\n== 1. RK4 steps per second, every reference model (default operating point, "
          "a sample every 16 steps)")
    print(f"{'model':26s} {'DOF':>4s} {'lines':>5s} {'dt':>11s}  {'step from':22s} {'steps/s':>10s} "
          f"{'ns/step':>8s}  real-time factor")
    present = {p.stem for p in MODELS.glob("*.yaml")}
    for name in list(REFERENCE_MODELS) + sorted(present - set(REFERENCE_MODELS)):
        if name not in present:
            print(f"{name:26s} skipped: config/models/{name}.yaml is not there (yet)")
            continue
        try:
            model = load_model(name)
            dt, how = default_step(model)
            sps, rtf = time_rk4(model, dt)
        except Exception as exc:                          # a colleague's model in progress
            print(f"{name:26s} skipped: {type(exc).__name__}: {exc}")
            continue
        rt = f"{rtf:.3g}" if model.spec.units == "SI" else "(dimensionless time)"
        print(f"{name:26s} {model.n_dof:4d} {len(model.lines):5d} {dt:11.4g}  {how:22s} {sps:10.4g} "
              f"{1e9 / sps:8.0f}  {rt}")


# ------------------------------------------------------------------- 2. gear_pair vs solve_ivp
def plain_rhs(spec):
    """The gear_pair equation m x'' + c x' + k(Phi) f_b(x) = f0 + sum fa cos(order Phi + phase),
    Phi = w t + phi0, with its numbers read from the model spec; plain Python floats."""
    if len(spec.dofs) != 1 or len(spec.meshes) != 1 or len(spec.meshes[0].lines) != 1 \
            or spec.meshes[0].phase_frequency is None or spec.bearings or spec.couplings or spec.feedback:
        raise ValueError("gear_pair is no longer a one-coordinate, time-periodic single mesh")
    mesh = spec.meshes[0]
    line = mesh.lines[0]
    if len(line.terms) != 1 or line.terms[0].coefficient.n_harmonics or mesh.transmission_error.n_harmonics:
        raise ValueError("gear_pair has terms the plain right-hand side does not model")
    a = line.terms[0].coefficient.mean
    k0 = mesh.stiffness.mean * line.stiffness_factor
    kc = [float(v) * line.stiffness_factor for v in mesh.stiffness.cos]
    ks = [float(v) * line.stiffness_factor for v in mesh.stiffness.sin]
    b, c, w, phi0 = line.backlash_half, line.damping, mesh.phase_frequency, mesh.phase0
    m = spec.dofs[0].inertia
    f0 = sum(ld.value for ld in spec.loads if ld.type == "constant")
    harm = [(ld.amplitude, ld.order, ld.phase) for ld in spec.loads if ld.type == "harmonic" and ld.mesh]
    if len(harm) + sum(ld.type == "constant" for ld in spec.loads) != len(spec.loads):
        raise ValueError("gear_pair has loads the plain right-hand side does not model")
    cos, sin = math.cos, math.sin

    def rhs(t, y):
        x, v = y
        ph = w * t + phi0
        k = k0
        for j in range(len(kc)):
            k += kc[j] * cos((j + 1) * ph) + ks[j] * sin((j + 1) * ph)
        d = a * x
        fb = d - b if d > b else (d + b if d < -b else 0.0)
        f = f0
        for amp, order, phase in harm:
            f += amp * cos(order * ph + phase)
        return [v, (f - a * (k * fb + c * a * v)) / m]

    def rhs_numpy(t, y):
        ph = w * t + phi0
        orders = np.arange(1, len(kc) + 1)
        k = k0 + np.sum(np.asarray(kc) * np.cos(orders * ph) + np.asarray(ks) * np.sin(orders * ph))
        d = a * y[0]
        fb = np.where(d > b, d - b, np.where(d < -b, d + b, 0.0))
        f = f0 + sum(amp * np.cos(order * ph + phase) for amp, order, phase in harm)
        return np.array([y[1], (f - a * (k * fb + c * a * y[1])) / m])

    return rhs, rhs_numpy, 2 * math.pi / w


def section_speedup(frequency=None):
    """gear_pair against solve_ivp; ``frequency`` overrides the mesh frequency (operating point)."""
    from dataclasses import replace

    from scipy.integrate import solve_ivp
    point = "its default operating point" if frequency is None else f"mesh frequency w = {frequency:g}"
    print(f"\n== 2. gear_pair at {point}: engine vs scipy solve_ivp at equal accuracy")
    if not (MODELS / "gear_pair.yaml").exists():
        print("skipped: config/models/gear_pair.yaml is not there")
        return None
    spec = parse_model(load_yaml(MODELS / "gear_pair.yaml"), str(MODELS / "gear_pair.yaml"))
    if frequency is not None:
        spec = replace(spec, meshes=(replace(spec.meshes[0], phase_frequency=float(frequency)),))
    model = compile_model(spec)
    rhs, rhs_numpy, period = plain_rhs(model.spec)
    n_periods, per_period = 100, 8
    T = n_periods * period
    n_samples = n_periods * per_period
    grid = np.arange(n_samples) * (T / n_samples)
    y0 = model.initial_state()[:2]
    print(f"window: {n_periods} mesh periods (t = 0..{T:.6g}) from the model's initial state "
          f"x = {y0[0]:g}; error = max |x - x_ref| on a common grid of {per_period} samples per period "
          f"(each code's own output there), and |x - x_ref| at the end")

    t0 = time.perf_counter()
    ref = solve_ivp(rhs, (0, T), y0, method="DOP853", rtol=1e-13, atol=1e-13, dense_output=True)
    t_ref = time.perf_counter() - t0
    x_ref = ref.sol(grid)[0]
    sim = Simulator(model, DormandPrince(rtol=1e-12, atol=1e-13, events=True), sample_period=T / n_samples)
    ref_block = sim.advance(sim.initial_state(), T)
    engine_ref = ref_block.states[:, 0]
    engine_contact = ref_block.mesh(spec.meshes[0].name).contact
    agree = float(np.max(np.abs(engine_ref - x_ref)))
    print(f"reference: solve_ivp DOP853 rtol 1e-13 ({ref.nfev} evaluations, {t_ref:.2f} s); engine "
          f"Dormand-Prince rtol 1e-12 with events agrees to {agree:.2e} (same equation, two codes)")

    x_ref_end = float(ref.sol(T)[0])
    t_eval = np.append(grid, T)          # the engine's sample grid (its dense output) and the end

    def rk45(f=rhs):
        return solve_ivp(f, (0, T), y0, method="RK45", rtol=1e-8, atol=1e-10, t_eval=t_eval)
    t45, sol45 = best_of(rk45)
    err45 = float(np.max(np.abs(sol45.y[0, :-1] - x_ref)))
    err45_end = float(abs(sol45.y[0, -1] - x_ref_end))
    t45_np, sol45_np = best_of(lambda: rk45(rhs_numpy), 1)
    print(f"scipy RK45 rtol 1e-8 atol 1e-10, plain-Python RHS: {t45 * 1e3:8.1f} ms, {sol45.nfev} evaluations "
          f"({t45 / sol45.nfev * 1e6:.2f} us each), error {err45:.2e} ({err45_end:.1e} at the end)")
    print(f"  (the same with a numpy-array RHS: {t45_np * 1e3:.1f} ms, {t45_np / sol45_np.nfev * 1e6:.2f} us "
          f"per evaluation)")
    if agree > 0.1 * err45:
        print(f"  WARNING: the reference is not 10x more accurate than RK45 ({agree:.1e} vs {err45:.1e})")

    def engine_run(solver):
        sim = Simulator(model, solver, sample_period=T / n_samples)
        sim.advance(sim.initial_state(), T / n_samples)                     # warm-up
        states = []

        def run():
            states.append(sim.initial_state())
            return sim.advance(states[-1], T)
        wall, block = best_of(run)
        end = abs(states[-1].y[0] - x_ref_end)
        return wall, float(np.max(np.abs(block.states[:, 0] - x_ref))), end, block

    print(f"{'engine solver':40s} {'error':>9s} {'at end':>8s} {'wall ms':>8s} {'RHS evals':>9s}  <= RK45 error?")
    # each ladder from coarse to fine; the first setting as accurate as RK45 is the one compared
    ladders = {
        "RK4": [(f"RK4, {spp} steps/period", f"RK4 {spp} steps/period", RK4(dt=period / spp))
                for spp in (128, 192, 256, 384, 512, 768, 1024, 1536, 2048, 3072, 4096)],
        "DP": [(f"Dormand-Prince rtol=atol={rtol:.0e}, events", f"Dormand-Prince rtol {rtol:.0e}",
                DormandPrince(rtol=rtol, atol=rtol, events=True))
               for rtol in (1e-6, 3e-7, 1e-7, 3e-8, 1e-8, 3e-9, 1e-9, 3e-10, 1e-10)],
    }
    chosen = {}
    for key, ladder in ladders.items():
        for row, label, solver in ladder:
            wall, err, end, block = engine_run(solver)
            ok = err <= err45
            print(f"{row:40s} {err:9.2e} {end:8.1e} {wall * 1e3:8.2f} {block.rhs_evaluations:9d}  "
                  f"{'yes' if ok else 'no'}")
            if ok:
                chosen[key] = (label, wall, err, block.rhs_evaluations)
                break
    if not chosen:
        print("NOT MET: no engine setting reached RK45's accuracy in the range tried")
        return False
    for label, wall, err, _ in chosen.values():
        print(f"speed-up at equal accuracy, {label}: {t45 / wall:7.1f}x  (error {err:.2e} <= {err45:.2e})")
    best = min(chosen.values(), key=lambda c: c[1])
    speedup = t45 / best[1]
    verdict = "met" if speedup >= SPEEDUP_TARGET else "NOT MET"
    print(f"RESULT speed-up vs solve_ivp RK45: {speedup:.1f}x with {best[0]} "
          f"(target >= {SPEEDUP_TARGET:.0f}x): {verdict}")
    if speedup < SPEEDUP_TARGET or PROFILE:
        impacting = bool(np.any(engine_contact == 0))
        profile_speedup(model, rhs, T, t45, sol45, chosen, impacting)
    return speedup >= SPEEDUP_TARGET


def profile_speedup(model, rhs, T, t45, sol45, chosen, impacting):
    """Where the time goes: wall = evaluations x cost per evaluation, for both codes."""
    from scipy.integrate import solve_ivp
    print("-- profile (2): wall time = right-hand-side evaluations x cost per evaluation")
    pr = cProfile.Profile()
    pr.enable()
    solve_ivp(rhs, (0, T), model.initial_state()[:2], method="RK45", rtol=1e-8, atol=1e-10)
    pr.disable()
    stats = pstats.Stats(pr).stats
    own = sum(v[2] for k, v in stats.items() if k[2] == "rhs")
    total = sum(v[2] for v in stats.values())
    per45 = t45 / sol45.nfev
    print(f"   scipy RK45: {sol45.nfev} evaluations x {per45 * 1e6:.2f} us; cProfile puts "
          f"{100 * own / total:.0f} % of the self time in the Python RHS, the rest in scipy's "
          f"per-step numpy work on 2-vectors")
    for label, wall, _, n_eval in chosen.values():
        per = wall / n_eval
        print(f"   engine {label}: {n_eval} evaluations x {per * 1e9:.0f} ns (integrator and sampling "
              f"included) = {per45 / per:.0f}x cheaper per evaluation, {n_eval / sol45.nfev:.2f}x as many")
    print(f"   200x needs the window in <= {t45 / SPEEDUP_TARGET * 1e3:.2f} ms, i.e. <= "
          f"{t45 / SPEEDUP_TARGET / min(c[1] / c[3] for c in chosen.values()):.0f} engine evaluations at "
          f"this cost.")
    if impacting:
        print("   The backlash kinks (the DTE leaves and re-enters contact twice a period) cap fixed-step "
              "RK4 well below 4th order, so its error falls slowly with dt; the event-located "
              "Dormand-Prince restarts at every kink.")
    else:
        print("   In contact the equation is smooth: both engine solvers reach RK45's accuracy with a "
              "similar number of evaluations; the gain is the cost per evaluation.")


# --------------------------------------------------------------------- 3. AMT real-time factor
def rigid_rolling_state(model, w_in):
    """State with the first mesh's pinion rotation at w_in (rad/s) and every gear reached through
    the meshes at its rigid-rolling speed (base radii), positions zero."""
    spec = model.spec
    y = np.zeros(model.n_state)
    n = model.n_dof
    speeds = {spec.meshes[0].phase_dof: w_in}
    for _ in range(len(spec.meshes)):
        for m in spec.meshes:
            gear_rot = [t.dof for t in m.lines[0].terms if t.dof.endswith(".theta") and t.dof != m.phase_dof]
            if m.phase_dof in speeds and gear_rot:
                speeds[gear_rot[0]] = speeds[m.phase_dof] * spec.base_radius[m.pinion] / spec.base_radius[m.gear]
    for dof, w in speeds.items():
        y[n + spec.dof_index(dof)] = w
    return y


def equilibrium_torque(model, y, w_in):
    """Motor torque that balances the speed-dependent loads at state y (power balance)."""
    n = model.n_dof
    power = 0.0
    for ld in model.spec.loads:
        w = y[n + model.spec.dof_index(ld.dof)]
        if ld.type == "road_load":
            power += (ld.c0 * math.tanh(w / ld.speed_regularization) + ld.c1 * w * abs(w)) * w
        elif ld.type == "constant":
            power -= ld.value * w
    return power / w_in


def section_realtime():
    print(f"\n== 3. amt_two_speed real-time factor at {AMT_RPM:.0f} rpm, 64 RK4 steps per mesh period, one core")
    if not (MODELS / "amt_two_speed.yaml").exists():
        print("skipped: config/models/amt_two_speed.yaml is not there")
        return None
    model = load_model("amt_two_speed")
    w_in = AMT_RPM * math.pi / 30
    y0 = rigid_rolling_state(model, w_in)
    drive = {model.spec.drives[0].name: equilibrium_torque(model, y0, w_in)}
    print(f"motor torque {drive[model.spec.drives[0].name]:.3f} N m (road-load equilibrium), "
          f"a sample every 4 steps, blocks of 10 ms as a real-time loop calls advance()")
    results = {}
    for mesh, label in ((None, "fastest mesh (gear 2-3, 23 teeth; the engine's step_for_mesh)"),
                        ("first", "loaded mesh (gear 1-4, 17 teeth; the paper's mesh frequency)")):
        dt = step_for_mesh(model, 64, y0, mesh=mesh)
        sim = Simulator(model, RK4(dt=dt), sample_period=4 * dt)
        block = round(0.01 / (4 * dt)) * 4 * dt
        state = sim.initial_state(y0)
        sim.advance(state, block, drive)                    # warm-up (compile / cache load excluded)

        def loop(n_blocks=25, sim=sim, state=state, block=block):    # bound now: called in this iteration
            for _ in range(n_blocks):
                sim.advance(state, block, drive)
            return n_blocks * block
        wall, simulated = best_of(loop)
        rtf = simulated / wall
        results[mesh] = (rtf, dt)
        print(f"  {label}: dt = {dt:.4g} s, {simulated / dt / wall:.4g} steps/s, real-time factor {rtf:.2f}")
    rtf, dt = results[None]
    verdict = "met" if rtf >= RTF_TARGET else "NOT MET"
    print(f"RESULT amt_two_speed real-time factor at {AMT_RPM:.0f} rpm: {rtf:.2f}x "
          f"(fastest mesh, 64 steps/period; target >= {RTF_TARGET:.0f}x): {verdict}")
    if rtf < RTF_TARGET or PROFILE:
        profile_realtime(model, y0, drive, dt)
    return rtf >= RTF_TARGET


def profile_realtime(model, y0, drive, dt):
    print("-- profile (3): Python side (cProfile of 25 blocks), then the kernel by ablation")
    sim = Simulator(model, RK4(dt=dt), sample_period=4 * dt)
    state = sim.initial_state(y0)
    block = round(0.01 / (4 * dt)) * 4 * dt
    sim.advance(state, block, drive)
    pr = cProfile.Profile()
    pr.enable()
    for _ in range(25):
        sim.advance(state, block, drive)
    pr.disable()
    out = io.StringIO()
    pstats.Stats(pr, stream=out).sort_stats("tottime").print_stats(5)
    lines = [ln for ln in out.getvalue().splitlines() if ln.strip()][-6:]
    print("\n".join("   " + ln for ln in lines))
    ablation(model, y0, drive, dt)


def ablation(model, y0, drive, dt):
    """Steps/s of the model with parts removed; the differences are the parts' costs per step."""
    data = load_yaml(Path(model.spec.source))
    variants = {"full model": data}
    v = copy.deepcopy(data)
    for m in v["meshes"]:
        m["stiffness"]["harmonics"] = []
        m.pop("transmission_error", None)
    variants["no ripple, no TE"] = v
    v = copy.deepcopy(data)
    v["meshes"] = v["meshes"][:1]
    variants["one mesh (2 lines)"] = v
    v = copy.deepcopy(data)
    v.pop("meshes")
    variants["no meshes (couplings, loads)"] = v
    v = copy.deepcopy(v)
    v.pop("couplings")
    v.pop("loads")
    variants["bodies only (integrator)"] = v
    print(f"   {'variant':32s} {'steps/s':>10s} {'ns/step':>8s} {'ns/RHS':>7s}")
    ns = {}
    for label, d in variants.items():
        m = compile_model(parse_model(d, f"{model.spec.source} ({label})"))
        sps, _ = time_rk4(m, dt, y0=y0.copy(), drive=drive if d.get("drives") else None, decimation=4,
                          min_wall=0.3)
        ns[label] = 1e9 / sps
        print(f"   {label:32s} {sps:10.4g} {ns[label]:8.0f} {ns[label] / 4:7.0f}")
    print("   (a step is 4 right-hand-side evaluations + the RK4 update + a finite/runaway check)")
    full = ns["full model"]
    parts = [("integrator, state checks, energy integrals, call overhead", ns["bodies only (integrator)"]),
             ("4 shaft matrices + road load + idler drag", ns["no meshes (couplings, loads)"]
              - ns["bodies only (integrator)"]),
             ("mesh 'first' (2 lines)", ns["one mesh (2 lines)"] - ns["no meshes (couplings, loads)"]),
             ("mesh 'second' (2 lines)", full - ns["one mesh (2 lines)"]),
             ("of which ripple + TE series (both meshes)", full - ns["no ripple, no TE"])]
    print("   where a step's time goes:")
    for label, t in parts:
        print(f"     {label:58s} {t:6.0f} ns  {100 * t / full:4.0f} %")


def main():
    global PROFILE
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--profile", action="store_true", help="print the profiles even for targets met")
    PROFILE = parser.parse_args().profile
    print("gear_dynamics engine benchmark")
    print(machine_note())
    print(pin_one_core())
    section_models()
    ok2 = section_speedup()
    # the same comparison where the teeth stay in contact (no backlash kinks): the smooth case
    ok2_smooth = section_speedup(frequency=SMOOTH_FREQUENCY)
    ok3 = section_realtime()
    print("\n== summary")
    for label, ok in (("speed-up vs solve_ivp >= 200x (gear_pair default point, impacting)", ok2),
                      (f"speed-up vs solve_ivp >= 200x (gear_pair at w = {SMOOTH_FREQUENCY:g}, in contact)",
                       ok2_smooth),
                      ("amt_two_speed real time >= 2x at 12,000 rpm", ok3)):
        print(f"{label}: {'skipped' if ok is None else ('met' if ok else 'NOT MET')}")


if __name__ == "__main__":
    main()
