"""``gear-dynamics validate`` and ``gear-dynamics simulate``: check a model, integrate it offline.

    gear-dynamics validate config/models/amt_two_speed.yaml
    gear-dynamics simulate gear_pair --duration 200 --discard 100
    gear-dynamics simulate amt_two_speed --duration 0.05 --speed-drive motor=1256.6 --output run.npz
"""
from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from gear_dynamics.errors import ConfigError


def register(sub) -> None:

    v = sub.add_parser("validate", help="check a model file and print what it compiles to")
    v.add_argument("model", help="a model YAML path or a reference model name (gear_pair, amt_two_speed, ...)")
    v.set_defaults(run=_validate)

    s = sub.add_parser("simulate", help="integrate a model and print per-mesh statistics")
    s.add_argument("model", help="a model YAML path or a reference model name")
    s.add_argument("--duration", type=float, required=True, help="time to record (model time units)")
    s.add_argument("--discard", type=float, default=0.0, help="transient to integrate first and drop")
    s.add_argument("--solver", choices=("rk4", "dopri5"), default=None,
                   help="default: the model's solver section, else rk4")
    s.add_argument("--dt", type=float, default=None, help="RK4 step (default from steps per mesh period)")
    s.add_argument("--steps-per-mesh-period", type=int, default=None)
    s.add_argument("--rtol", type=float, default=1e-8)
    s.add_argument("--atol", type=float, default=1e-10)
    s.add_argument("--sample-period", type=float, default=None)
    s.add_argument("--drive", action="append", default=[], metavar="NAME=VALUE",
                   help="drive input (torque N m or speed rad/s); repeatable")
    s.add_argument("--speed-drive", action="append", default=[], metavar="NAME=RAD_S",
                   help="switch a torque drive to a prescribed speed (kinematic drive), rad/s; repeatable")
    s.add_argument("--output", default=None, help="write samples to an .npz file")
    s.add_argument("--plot", default=None, metavar="FILE",
                   help="write a figure per mesh (DTE history, phase portrait, order spectrum); "
                        "FILE.png -> FILE_<mesh>.png for models with several meshes")
    s.add_argument("--quiet", action="store_true", help="no progress on stderr")
    s.set_defaults(run=_simulate)


def _validate(args) -> int:
    from gear_dynamics.io.models import load_model
    model = load_model(args.model)
    spec = model.spec
    print(f"model {spec.name} ({spec.units}) from {spec.source}")
    print(f"  {model.n_dof} DOF, {len(model.lines)} mesh lines, {len(spec.bearings)} rolling bearings, "
          f"{len(spec.loads)} loads, {len(spec.drives)} drives, {len(spec.feedback)} feedback terms")
    for m in spec.meshes:
        k = m.stiffness
        ripple = float(np.hypot(k.cos, k.sin).max()) if k.n_harmonics else 0.0
        print(f"  mesh {m.name}: {m.type}, lines {[ln.name for ln in m.lines]}, k0 {k.mean:.4g}, "
              f"1st..{k.n_harmonics} harmonics max {ripple:.4g}, half backlash {m.lines[0].backlash_half:.4g}")
    return 0


def _parse_drive(items) -> dict:
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            out[name] = float(value)
        except ValueError:
            raise ConfigError("--drive", name or item, value, "NAME=VALUE with a number") from None
        if not sep:
            raise ConfigError("--drive", item, item, "NAME=VALUE")
    return out


def _simulate(args) -> int:
    from gear_dynamics.io.models import load_model_spec
    from gear_dynamics.model import RK4, DormandPrince, Simulator, compile_model
    from gear_dynamics.model.energy import energy_balance, kinetic_energy
    from gear_dynamics.model.timing import step_for_mesh

    spec = load_model_spec(args.model)
    for name, value in _parse_drive(args.speed_drive).items():
        try:
            spec = spec.with_drive(name, "speed", value)
        except KeyError:
            raise ConfigError("--speed-drive", name, value,
                              "a drive of the model: " + (", ".join(d.name for d in spec.drives) or "(none)")) from None
    model = compile_model(spec)
    opts = dict(spec.solver)
    method = args.solver or opts.get("method", "rk4")
    drive = _parse_drive(args.drive)
    names = [d.name for d in spec.drives]
    for k in drive:
        if k not in names:
            raise ConfigError("--drive", k, drive[k], "a drive of the model: " + (", ".join(names) or "(none)"))
    drive_values = np.array([drive.get(d.name, d.value) for d in spec.drives])
    y0 = model.initial_state()
    if method == "rk4":
        # precedence: --dt, --steps-per-mesh-period, the model's dt, its steps per mesh period
        if args.dt:
            dt = args.dt
        elif args.steps_per_mesh_period:
            dt = step_for_mesh(model, args.steps_per_mesh_period, y0, drive_values)
        elif "dt" in opts:
            dt = opts["dt"]
        else:
            dt = step_for_mesh(model, int(opts.get("steps_per_mesh_period", 64)), y0, drive_values)
        solver = RK4(dt=float(dt))
        sample = args.sample_period or opts.get("sample_period") or dt
    else:
        solver = DormandPrince(rtol=args.rtol, atol=args.atol)
        sample = (args.sample_period or opts.get("sample_period") or args.dt or opts.get("dt")
                  or step_for_mesh(model, 64, y0, drive_values))
    sim = Simulator(model, solver, sample_period=sample)
    state = sim.initial_state()
    kin0 = float(kinetic_energy(model, state.y))

    def snap(x):
        return max(1, round(x / sample)) * sample

    sim.check_sample_memory(snap(args.duration))   # the recorded part is kept whole; the transient is not
    _notice_first_compile(method, args.quiet)
    sim.advance(state.copy(), sample, drive)   # load the compiled kernels outside the timing
    wall = time.perf_counter()
    if args.discard > 0:
        _advance_with_progress(sim, state, snap(args.discard), drive, "transient", args.quiet, keep=False)
    block = _advance_with_progress(sim, state, snap(args.duration), drive, "record", args.quiet)
    wall = time.perf_counter() - wall
    sim_time = snap(args.discard) * (args.discard > 0) + snap(args.duration)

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
    # the power integrals run from t = 0, so the balance holds over the recorded part too
    eb = energy_balance(model, block.states, block.time, kin0)
    print(f"  energy balance (hypoid paper eq. 13): max |E_total / (E_input - E_damped) - 1| = "
          f"{eb.max_deviation:.3e}")
    if args.output:
        np.savez_compressed(args.output, time=block.time, states=block.states, lines=block.lines,
                            feedback=block.feedback, state_names=np.array(model.state_names),
                            line_names=np.array([f"{li.mesh}.{li.name}" for li in model.lines]))
        print(f"  samples written to {args.output}")
    if args.plot:
        from pathlib import Path

        from gear_dynamics.analysis.plots import plot_mesh_response
        target = Path(args.plot)
        for m in spec.meshes:
            path = target if len(spec.meshes) == 1 else target.with_name(f"{target.stem}_{m.name}{target.suffix}")
            print(f"  figure written to {plot_mesh_response(block, m.name, path)}")
    return 0


def _notice_first_compile(method: str, quiet: bool) -> None:
    """Tell the user why the very first run pauses (numba compiles the kernels once, then caches)."""
    from gear_dynamics.model.integrators import dopri_run, rk4_run
    from gear_dynamics.model.jit import is_cached
    if not quiet and not is_cached(rk4_run if method == "rk4" else dopri_run):
        print("compiling the integration kernels (first run only; cached afterwards, ~10-60 s) ...",
              file=sys.stderr, flush=True)


def _advance_with_progress(sim, state, duration, drive, label, quiet, keep=True):
    """Advance in chunks so long runs report progress; returns one concatenated block
    (``keep=False``: a transient, its chunks are dropped as they come and None is returned)."""
    n_chunks = 20 if duration / sim.sample_period >= 20_000 else 1
    per = duration / n_chunks
    per = max(1, round(per / sim.sample_period)) * sim.sample_period
    blocks, done = [], 0.0
    tty = sys.stderr.isatty()
    while done < duration - 0.5 * sim.sample_period:
        step = min(per, duration - done)
        step = max(1, round(step / sim.sample_period)) * sim.sample_period
        block = sim.advance(state, step, drive)
        if keep:
            blocks.append(block)
        done += step
        if not quiet and n_chunks > 1:
            if tty:
                print(f"\r{label}: {100 * done / duration:5.1f} %", end="", file=sys.stderr, flush=True)
            elif round(done / per) % 5 == 0:
                print(f"{label}: {100 * done / duration:5.1f} %", file=sys.stderr, flush=True)
    if not quiet and n_chunks > 1 and tty:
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
