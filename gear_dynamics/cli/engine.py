"""``gear-dynamics validate`` and ``gear-dynamics simulate``: check a model, integrate it offline.

    gear-dynamics validate config/models/amt_two_speed.yaml
    gear-dynamics simulate gear_pair --duration 200 --discard 100
    gear-dynamics simulate amt_two_speed --duration 0.05 --speed-drive motor=1256.6 --output run.npz

Every flag is checked before anything is integrated or allocated, and every output path
before the run (``io.output_paths``): a mistake is one line naming the flag and exits 2.
"""
from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from gear_dynamics.errors import ConfigError, ModelAtRestError, ModelError, OutputError

SOURCE = "command line"
DEFAULT_MAX_STEPS = 100_000_000          # a run needing more integration steps is refused up front
MAX_RECORD_BYTES = 2**30                 # samples of the recorded part (kept whole for statistics and output)
CHUNK_BYTES = 32 * 2**20                 # samples of one recorded chunk (progress is reported per chunk)
PLOT_SUFFIXES = (".png", ".pdf", ".svg")

_EXIT_CODES = "exit codes: 0 ok, 2 bad input (one line: file or flag, key, value, expected), 3 integration diverged"
_MODEL_HELP = ("a model YAML path, or a reference model name: gear_pair, amt_two_speed, hypoid_axle, ev_two_stage "
               "(config/models/)")


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the epilog's line breaks (exit codes, example)."""


def register(sub) -> None:
    _register_validate(sub)
    _register_simulate(sub)


def _register_validate(sub) -> None:
    v = sub.add_parser(
        "validate", help="check a model file and print what it compiles to", formatter_class=_Formatter,
        description="Parse and validate a model, compile it, and check its default solver choice "
                    "(step, sample period, delay history) without integrating.",
        epilog=f"{_EXIT_CODES}\n\nexample:\n  gear-dynamics validate config/models/amt_two_speed.yaml")
    v.add_argument("model", help=_MODEL_HELP)
    # --show-kernel (codegen): print the right-hand side generated for the model's structure
    v.add_argument("--show-kernel", action="store_true",
                   help="also print the Python source of the right-hand side generated for this model's "
                        "structure (what the generated kernel compiles); default: off")
    v.set_defaults(run=_validate)


def _register_simulate(sub) -> None:
    s = sub.add_parser(
        "simulate", help="integrate a model and print per-mesh statistics", formatter_class=_Formatter,
        description="Integrate a model from its initial conditions: a transient (--discard) that is "
                    "dropped, then --duration recorded; prints per-mesh DTE/force statistics and the energy "
                    "balance (hypoid paper eq. 13), with a WARNING line when it is off by more than 1e-3. "
                    "Times are in model time units: s for SI models, dimensionless time otherwise.",
        epilog=f"{_EXIT_CODES}\n\nexample:\n  gear-dynamics simulate gear_pair --duration 62.83 --discard 314.16 "
               "--output run.npz --plot run.png")
    s.add_argument("model", help=_MODEL_HELP)
    s.add_argument("--duration", type=float, required=True, metavar="T",
                   help="time to record, > 0 (model time units: s for SI models); required")
    s.add_argument("--discard", type=float, default=0.0, metavar="T",
                   help="transient to integrate first and drop, >= 0 (model time units; default: 0)")
    _add_solver_flags(s)
    _add_run_flags(s)
    _add_output_flags(s)
    s.set_defaults(run=_simulate)


def _add_solver_flags(s) -> None:
    """simulate's solver choice: the overrides of the model's ``solver`` section (model.solvers.solver_for)."""
    s.add_argument("--solver", choices=("rk4", "dopri5"), default=None,
                   help="integrator (default: the model's solver.method, else rk4)")
    s.add_argument("--dt", type=float, default=None, metavar="STEP",
                   help="RK4 step, > 0 (model time units; default: from --steps-per-mesh-period, else the "
                        "model's solver.dt)")
    s.add_argument("--steps-per-mesh-period", type=int, default=None, metavar="N",
                   help="RK4 steps per period of the fastest mesh at the initial speed, >= 4 "
                        "(default: the model's solver.steps_per_mesh_period, else 64)")
    s.add_argument("--rtol", type=float, default=None,
                   help="dopri5 relative tolerance, >= 1e-14 (default: the model's solver.rtol, else 1e-8)")
    s.add_argument("--atol", type=float, default=None,
                   help="dopri5 absolute tolerance, > 0 (state units; default: the model's solver.atol, else 1e-10)")
    s.add_argument("--sample-period", type=float, default=None, metavar="T",
                   help="time between recorded samples, > 0, a whole multiple of the RK4 step (model time units; "
                        "default: the model's solver.sample_period, else every RK4 step; dopri5: 64 per mesh period)")


def _add_run_flags(s) -> None:
    """simulate's drive inputs and its size limit."""
    s.add_argument("--drive", action="append", default=[], metavar="NAME=VALUE",
                   help="drive input held over the run (N m for a torque drive, rad/s for a speed drive); "
                        "repeatable (default: the model's drives[].value)")
    s.add_argument("--speed-drive", action="append", default=[], metavar="NAME=RAD_S",
                   help="switch a torque drive to a prescribed speed (kinematic drive), rad/s; repeatable "
                        "(default: none)")
    s.add_argument("--max-steps", type=int, default=DEFAULT_MAX_STEPS, metavar="N",
                   help="refuse, before integrating, a run that needs more RK4 steps (dopri5: samples) than N "
                        f"(default: {DEFAULT_MAX_STEPS:.0e})")


def _add_output_flags(s) -> None:
    """simulate's samples file, figures and progress."""
    s.add_argument("--output", default=None, metavar="FILE",
                   help="write the recorded samples to this .npz file (time, states, lines, feedback, names); "
                        "written atomically (default: none)")
    s.add_argument("--plot", default=None, metavar="FILE",
                   help="write a figure per mesh (DTE history, phase portrait, order spectrum), .png/.pdf/.svg; "
                        "FILE.png -> FILE_<mesh>.png for models with several meshes (default: none)")
    s.add_argument("--quiet", action="store_true", help="no progress or compile notice on stderr (default: off)")


# ----------------------------------------------------------------------------- validate

def _validate(args) -> int:
    from gear_dynamics.io.models import load_model
    from gear_dynamics.model.solvers import solver_for
    model = load_model(args.model)
    spec = model.spec
    try:
        solver, sample = solver_for(model)     # the delay history and step checks of a default run
        solver_line = f"  solver: {solver.name}, {solver.describe()}, sample period {sample:.6g}"
    except ModelAtRestError:
        solver_line = "  solver: the model starts at rest; simulate needs --dt (or a drive speed) to choose a step"
    print(f"model {spec.name} ({spec.units}) from {spec.source}")
    print(f"  {model.n_dof} DOF, {len(model.lines)} mesh lines, {len(spec.bearings)} rolling bearings, "
          f"{len(spec.loads)} loads, {len(spec.drives)} drives, {len(spec.feedback)} feedback terms")
    for m in spec.meshes:
        k = m.stiffness
        ripple = float(np.hypot(k.cos, k.sin).max()) if k.n_harmonics else 0.0
        print(f"  mesh {m.name}: {m.type}, lines {[ln.name for ln in m.lines]}, k0 {k.mean:.4g}, "
              f"1st..{k.n_harmonics} harmonics max {ripple:.4g}, half backlash {m.lines[0].backlash_half:.4g}")
    print(solver_line)
    if getattr(args, "show_kernel", False):   # codegen: the generated right-hand side
        from gear_dynamics.model.codegen import generate_source
        print()
        print(generate_source(model))
    return 0


# ----------------------------------------------------------------------------- simulate

def _time_flag(flag: str, value, *, allow_zero: bool) -> float:
    ok = value is not None and math.isfinite(value) and (value >= 0 if allow_zero else value > 0)
    if not ok:
        raise ConfigError(SOURCE, flag, value, f"a finite time {'>= 0' if allow_zero else '> 0'} (model time units)")
    return float(value)


def _parse_assignments(flag: str, items) -> dict:
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise ConfigError(SOURCE, flag, item, "NAME=VALUE")
        try:
            number = float(value)
        except ValueError:
            raise ConfigError(SOURCE, f"{flag} {name}", value, "a number") from None
        if not math.isfinite(number):
            raise ConfigError(SOURCE, f"{flag} {name}", value, "a finite number")
        out[name] = number
    return out


def _output_targets(args, spec):
    """The paths --output and --plot will write, checked writable before the run."""
    from pathlib import Path

    from gear_dynamics.io.output_paths import check_writable
    output = check_writable(args.output, "--output") if args.output else None
    plots = {}
    if args.plot:
        target = Path(args.plot)
        if target.suffix.lower() not in PLOT_SUFFIXES:
            raise OutputError("--plot", args.plot, "expected a figure file ending in " + ", ".join(PLOT_SUFFIXES))
        for m in spec.meshes:
            path = target if len(spec.meshes) == 1 else target.with_name(f"{target.stem}_{m.name}{target.suffix}")
            plots[m.name] = check_writable(path, "--plot")
            if output is not None and plots[m.name].resolve() == output.resolve():
                raise OutputError("--plot", path, "it is also the --output file: give the samples and the "
                                  "figure different names")
    return output, plots


def _simulate(args) -> int:
    from gear_dynamics.model import Simulator, compile_model
    from gear_dynamics.model.energy import kinetic_energy

    duration = _time_flag("--duration", args.duration, allow_zero=False)
    discard = _time_flag("--discard", args.discard, allow_zero=True)
    if args.max_steps < 1:
        raise ConfigError(SOURCE, "--max-steps", args.max_steps, "an integer >= 1")
    speed_drives = _parse_assignments("--speed-drive", args.speed_drive)
    drive = _parse_assignments("--drive", args.drive)
    spec = _spec_with_drives(args.model, speed_drives, drive)
    _check_step_fits(args, duration)
    output, plots = _output_targets(args, spec)
    model = compile_model(spec)
    drive_values = np.array([drive.get(d.name, d.value) for d in spec.drives])
    solver, sample = _solver_from_flags(args, model, drive_values)
    sim = Simulator(model, solver, sample_period=sample)

    def snap(x):
        return max(1, round(x / sample)) * sample

    record = snap(duration)
    transient = snap(discard) if discard > 0 else 0.0
    _check_run_size(sim, record, transient, args.max_steps, shown=(duration, discard))
    state = sim.initial_state()
    kin0 = float(kinetic_energy(model, state.y))
    _notice_first_compile(sim, args.quiet)
    sim.advance(state.copy(), sample, drive)   # load the compiled kernels outside the timing
    wall = time.perf_counter()
    if transient > 0:
        _advance_with_progress(sim, state, transient, drive, "transient", args.quiet, keep=False)
    block = _advance_with_progress(sim, state, record, drive, "record", args.quiet)
    wall = time.perf_counter() - wall
    _print_statistics(spec, solver, block, sample, wall, transient + record)
    _print_energy_balance(model, solver, block, kin0)
    _write_outputs(block, model, output, plots)
    return 0


def _spec_with_drives(model_arg: str, speed_drives: dict, drive: dict):
    """The model's spec with the --speed-drive switches made, every --speed-drive and --drive name checked."""
    from gear_dynamics.io.models import load_model_spec
    spec = load_model_spec(model_arg)
    for name, value in speed_drives.items():
        if name not in [d.name for d in spec.drives]:
            raise ConfigError(SOURCE, "--speed-drive", name,
                              "a drive of the model: " + (", ".join(d.name for d in spec.drives) or "(none)"))
        spec = spec.with_drive(name, "speed", value)
    names = [d.name for d in spec.drives]
    for k in drive:
        if k not in names:
            raise ConfigError(SOURCE, "--drive", k, "a drive of the model: " + (", ".join(names) or "(none)"))
    return spec


def _solver_from_flags(args, model, drive_values: np.ndarray):
    """``(solver, sample_period)`` by solver_for from the solver flags (errors name the flag)."""
    from gear_dynamics.model.solvers import solver_for
    overrides = {"method": args.solver, "dt": args.dt, "steps_per_mesh_period": args.steps_per_mesh_period,
                 "rtol": args.rtol, "atol": args.atol, "sample_period": args.sample_period}
    flags = {k: "--" + k.replace("_", "-") for k in overrides}
    flags["method"] = "--solver"
    try:
        return solver_for(model, overrides, names=flags, source=SOURCE, drive_values=drive_values)
    except ModelAtRestError as exc:
        raise ModelError(f"{exc}; or give --dt / --sample-period") from None


def _print_statistics(spec, solver, block, sample: float, wall: float, sim_time: float) -> None:
    """The run's line (samples, steps, wall time, real-time factor for SI models) and each mesh's DTE, force
    and contact statistics over the recorded part."""
    method = solver.name if solver.fixed_step else f"{solver.name} ({solver.describe()})"
    print(f"model {spec.name}: {method}, {len(block)} samples every {sample:.6g}, "
          f"{block.steps} steps in the recorded part, wall {wall:.3f} s "
          f"(real-time factor {sim_time / wall:.3g})" if spec.units == "SI" else
          f"model {spec.name}: {method}, {len(block)} samples every {sample:.6g}, wall {wall:.3f} s")
    for m in spec.meshes:
        ms = block.mesh(m.name)
        contact = {c: float(np.mean(ms.contact == c)) for c in (1, 0, -1)}
        print(f"  mesh {m.name}: DTE mean {ms.dte.mean():.6g} rms {np.sqrt(np.mean(ms.dte ** 2)):.6g} "
              f"p-p {np.ptp(ms.dte):.6g}; force mean {ms.force.mean():.6g} max {ms.force.max():.6g}; "
              f"contact drive/separated/back {contact[1]:.3f}/{contact[0]:.3f}/{contact[-1]:.3f}")


def _print_energy_balance(model, solver, block, kin0: float) -> None:
    """The energy balance over the recorded part (hypoid paper eq. 13), with a WARNING beyond its tolerance."""
    from gear_dynamics.model.energy import BALANCE_TOLERANCE, balance_advice, energy_balance
    # the power integrals run from t = 0, so the balance holds over the recorded part too
    eb = energy_balance(model, block.states, block.time, kin0)
    print(f"  energy balance (hypoid paper eq. 13): max |E_total / (E_input - E_damped) - 1| = "
          f"{eb.max_deviation:.3e}")
    if not eb.max_deviation <= BALANCE_TOLERANCE:
        print(f"WARNING: the energy balance is off by {eb.max_deviation:.3g} (more than {BALANCE_TOLERANCE:g}): "
              f"these results do not conserve energy; {balance_advice(model, solver.name)}")


def _write_outputs(block, model, output, plots) -> None:
    from gear_dynamics.io.output_paths import atomic_write
    if output is not None:
        with atomic_write(output, "--output") as tmp, open(tmp, "wb") as fh:
            # a file object: numpy would append ".npz" to a path without that suffix
            np.savez_compressed(fh, time=block.time, states=block.states, lines=block.lines,
                                feedback=block.feedback, state_names=np.array(model.state_names),
                                line_names=np.array([f"{li.mesh}.{li.name}" for li in model.lines]))
        print(f"  samples written to {output}")
    if plots:
        from gear_dynamics.analysis.plots import plot_mesh_response
        for mesh, path in plots.items():
            with atomic_write(path, "--plot") as tmp:
                plot_mesh_response(block, mesh, tmp)
            print(f"  figure written to {path}")


def _check_step_fits(args, duration: float) -> None:
    """A step or sample period given longer than --duration records nothing meaningful: refused."""
    for flag, value, what in (("--dt", args.dt, "an RK4 step"), ("--sample-period", args.sample_period,
                                                                  "a sample period")):
        if value is not None and value > duration:
            raise ConfigError(SOURCE, flag, value, f"{what} <= --duration {duration:g} (model time units)")


def _check_run_size(sim, record: float, transient: float, max_steps: int, shown=None) -> None:
    """Refuse, before integrating, a run beyond the step budget or whose recorded samples exceed memory
    (``shown``: the --duration and --discard values as the user gave them, for the message)."""
    shown_duration, shown_discard = shown or (record, transient)
    nbytes = sim.sample_bytes(record)
    if nbytes > MAX_RECORD_BYTES:
        raise ConfigError(SOURCE, "--duration", shown_duration,
                          f"a recorded part whose samples fit {MAX_RECORD_BYTES / 2**30:g} GiB (this one: "
                          f"{nbytes / 2**30:.3g} GiB): record less or use a longer --sample-period")
    per = sim.solver.dt if sim.solver.fixed_step else sim.sample_period
    what = "RK4 steps" if sim.solver.fixed_step else "samples"
    n = (transient + record) / per
    if n > max_steps:
        flag, value = ("--discard", shown_discard) if transient > record else ("--duration", shown_duration)
        raise ConfigError(SOURCE, flag, value, f"a run of at most --max-steps {max_steps:.3g} {what} "
                          f"(this one needs {n:.3g} at {per:.3g} per {what[:-1]}): shorten it or raise --max-steps")


def _notice_first_compile(sim, quiet: bool) -> None:
    """Tell the user why the very first run pauses (numba compiles the kernels once, then caches):
    the integrator of the kernel this Simulator runs (the generated one of this model's structure,
    or the generic one)."""
    from gear_dynamics.model.jit import is_cached
    loops = sim._loops
    if not quiet and not is_cached(getattr(loops, sim.solver.loop)):
        print("compiling the integration kernels (first run only; cached afterwards, ~10-60 s) ...",
              file=sys.stderr, flush=True)


def _advance_with_progress(sim, state, duration, drive, label, quiet, keep=True):
    """Advance in chunks so long runs report progress; returns one concatenated block
    (``keep=False``: a transient, its chunks are dropped as they come and None is returned).

    A recorded chunk holds at most CHUNK_BYTES of samples and at most 1/20 of the run (progress
    every 5 %); a transient allocates no samples at all (``advance(record=False)``).
    """
    per_sample = max(1, sim.sample_bytes(sim.sample_period))
    n_total = max(1, round(duration / sim.sample_period))
    n_chunk = min(n_total, max(1, CHUNK_BYTES // per_sample))
    if n_total >= 20_000:
        n_chunk = min(n_chunk, math.ceil(n_total / 20))
    blocks, done = [], 0
    tty = sys.stderr.isatty()
    chunks = math.ceil(n_total / n_chunk)
    last_shown = -1
    for _ in range(chunks):
        n = min(n_chunk, n_total - done)
        if keep:
            blocks.append(sim.advance(state, n * sim.sample_period, drive))
        else:
            sim.advance(state, n * sim.sample_period, drive, record=False)   # no samples allocated
        done += n
        percent = 100 * done / n_total
        if not quiet and chunks > 1:
            if tty:
                print(f"\r{label}: {percent:5.1f} %", end="", file=sys.stderr, flush=True)
            elif int(percent // 25) != last_shown:
                last_shown = int(percent // 25)
                print(f"{label}: {percent:5.1f} %", file=sys.stderr, flush=True)
    if not quiet and chunks > 1 and tty:
        print(file=sys.stderr)
    if not keep:
        return None
    if len(blocks) == 1:
        return blocks[0]
    from gear_dynamics.model.simulator import Block
    b0 = blocks[0]
    return Block(b0.t0, b0.sample_period, np.concatenate([b.time for b in blocks]),
                 np.concatenate([b.states for b in blocks]), np.concatenate([b.lines for b in blocks]),
                 np.concatenate([b.feedback for b in blocks]), b0.model,
                 steps=sum(b.steps for b in blocks), rejected=sum(b.rejected for b in blocks),
                 events=sum(b.events for b in blocks), rhs_evaluations=sum(b.rhs_evaluations for b in blocks))
