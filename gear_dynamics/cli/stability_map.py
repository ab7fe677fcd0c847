"""``gear-dynamics stability-map``: sweep the prescribed pinion speed, classify each, write the map.

    gear-dynamics stability-map amt_two_speed --speeds-rpm 1000:12000:45 --mesh first \
        --output config/stability_maps/amt_two_speed.yaml

At each speed the model's drive (default ``motor``) is switched to a prescribed speed
(``ModelSpec.with_drive(drive, "speed", w)``), the initial velocities are scaled to it (a model's
initial conditions are rigid rolling at its initial speed), the transient is integrated and
dropped, and the recorded window is classified with ``analyze_window`` (the mesh analyzer's
verdict). Neighbouring speeds with the same regime, verdict and period merge into one band.
"""
from __future__ import annotations

import math
import shlex
import sys

import numpy as np

from gear_dynamics.errors import ConfigError
from gear_dynamics.flags import count, positive

RAD_S_PER_RPM = 2 * math.pi / 60
MAX_SPEEDS = 10_000              # speeds of one map


def register(sub) -> None:
    p = sub.add_parser("stability-map", help="sweep the pinion speed kinematically and write a stability map (YAML)")
    p.add_argument("model", help="a model YAML path or a reference model name")
    p.add_argument("--speeds-rpm", required=True, metavar="A:B:N", help="N speeds from A to B rpm (inclusive)")
    p.add_argument("--mesh", required=True, help="the mesh to classify")
    p.add_argument("--output", required=True, help="the map file to write (YAML)")
    p.add_argument("--drive", default="motor", help="the drive switched to a prescribed speed (default motor)")
    p.add_argument("--discard", type=positive("s"), default=0.1,
                   help="transient integrated and dropped at each speed, s")
    p.add_argument("--window", type=positive("s"), default=0.3, help="recorded window classified at each speed, s")
    p.add_argument("--steps-per-mesh-period", type=count(4, 10**6), default=64,
                   help="RK4 steps per period of the fastest mesh (default 64)")
    p.add_argument("--max-dt", type=positive("s"), default=1e-5,
                   help="RK4 step cap, s (stiff translational modes need it at low speed)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=_run)


def parse_speeds_rpm(text: str) -> np.ndarray:
    parts = text.split(":")
    try:
        a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
        if len(parts) != 3:
            raise ValueError
    except (ValueError, IndexError):
        raise ConfigError("--speeds-rpm", "A:B:N", text, "two speeds in rpm and a count, e.g. 1000:12000:45") from None
    if not (0 < a < b < math.inf) or not 2 <= n <= MAX_SPEEDS:
        raise ConfigError("--speeds-rpm", "A:B:N", text, f"finite 0 < A < B and 2 <= N <= {MAX_SPEEDS}")
    return np.linspace(a, b, n)


def classify_speed(spec, drive: str, mesh: str, speed: float, discard: float, window: float,
                   steps_per_mesh_period: int, max_dt: float):
    """analyze_window of ``mesh`` after ``discard`` s at the prescribed ``speed`` (rad/s)."""
    from gear_dynamics.analysis.window_analysis import analyze_window
    from gear_dynamics.model import Simulator, compile_model
    from gear_dynamics.model.solvers import solver_for
    from gear_dynamics.model.timing import scale_to_speed, step_for_mesh

    kin = spec.with_drive(drive, "speed", speed)
    model = compile_model(kin)
    y0 = model.initial_state()
    d = next(x for x in kin.drives if x.name == drive)
    if not scale_to_speed(model, y0, d.dof, speed):
        y0[model.n_dof + kin.dof_index(d.dof)] = speed      # the file starts at rest: the drive DOF alone
    dt = min(step_for_mesh(model, steps_per_mesh_period, y=y0), max_dt)
    solver, sample = solver_for(model, {"method": "rk4", "dt": dt, "sample_period": dt}, source="stability-map",
                                names={"dt": "RK4 step (--steps-per-mesh-period, --max-dt)"})
    sim = Simulator(model, solver, sample_period=sample)
    state = sim.initial_state(y0)
    sim.advance(state, max(1, round(discard / dt)) * dt)
    block = sim.advance(state, max(1, round(window / dt)) * dt)
    ms = block.mesh(mesh)
    return analyze_window(ms.dte, ms.dte_rate, ms.force, ms.pinion_speed, ms.mesh_phase, ms.contact, dt)


def _run(args) -> int:
    from tqdm import tqdm

    from gear_dynamics.analysis.contact_regime import REGIME_NAMES
    from gear_dynamics.analysis.stability_map import StabilityMap, bands_from_points, write_stability_map
    from gear_dynamics.analysis.window_analysis import VERDICT_STABLE, VERDICT_UNSTABLE
    from gear_dynamics.io.models import load_model_spec
    speeds_rpm = parse_speeds_rpm(args.speeds_rpm)
    from gear_dynamics.cli._toolkit import output_prefix
    from gear_dynamics.io.output_paths import check_writable
    check_writable(output_prefix(args.output), "--output")       # its folder is created when missing
    spec = load_model_spec(args.model)
    meshes = [m.name for m in spec.meshes]
    if args.mesh not in meshes:
        raise ConfigError(str(spec.source), "--mesh", args.mesh, "one of " + ", ".join(meshes))
    if args.drive not in [d.name for d in spec.drives]:
        raise ConfigError(str(spec.source), "--drive", args.drive, "one of " + ", ".join(d.name for d in spec.drives))
    verdicts = {VERDICT_STABLE: "stable", VERDICT_UNSTABLE: "unstable"}
    points = []
    for r in tqdm(speeds_rpm, desc=f"stability map {spec.name}/{args.mesh}", unit="speed", disable=args.quiet,
                  file=sys.stderr):
        w = float(r) * RAD_S_PER_RPM
        a = classify_speed(spec, args.drive, args.mesh, w, args.discard, args.window,
                           args.steps_per_mesh_period, args.max_dt)
        points.append((w, REGIME_NAMES[a.contact_regime], verdicts.get(a.verdict, "unknown"),
                       a.poincare_period, a.verdict_reason))
    command = "gear-dynamics stability-map " + " ".join(shlex.quote(x) for x in _argv_of(args))
    smap = StabilityMap(spec.name, args.mesh, tuple(bands_from_points(points)), command)
    write_stability_map(args.output, smap)
    for b in smap.bands:
        print(f"{b.label():>16}  {b.regime:<7} {b.verdict:<8} period {b.period}  {b.note}")
    print(f"wrote {args.output}: {len(smap.bands)} bands from {len(points)} speeds")
    return 0


def _argv_of(args) -> list[str]:
    """The command's arguments, every option spelled out, so the line reproduces the map even if a
    default changes later."""
    return [args.model, "--speeds-rpm", args.speeds_rpm, "--mesh", args.mesh, "--output", args.output,
            "--drive", args.drive, "--discard", f"{args.discard:g}", "--window", f"{args.window:g}",
            "--steps-per-mesh-period", str(args.steps_per_mesh_period), "--max-dt", f"{args.max_dt:g}"]
