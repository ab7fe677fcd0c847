"""``gear-dynamics condition BAG``: gear condition indicators and alarms of a recorded run, offline.

    gear-dynamics condition bags/sample_run --gear pinion --json cond.json --plot cond.png

The measured stream is a MeshStateBlock topic (``/rig/measured``), one mesh of it; the
monitored gear's tooth phase is the stream's mesh phase and its tooth count comes from the
model named in the messages (``--teeth`` overrides). The healthy model's DTE under the same
drive is ``/gear/state`` (the live model, recorded in the same bag) for the model-based
residual; ``--model-topic ''`` leaves it out. Windows, indicators, baselines and levels are
:mod:`gear_dynamics.analysis.condition_monitor` (the same code the bench and the tests run).
Exit 0 when it ran (levels are in the output), 2 on bad input.
"""
from __future__ import annotations

import json
import math

import numpy as np

from gear_dynamics.errors import ConfigError
from gear_dynamics.io.ros_time import stamp_ns

COLUMNS = ("fm4", "na4", "residual_rms", "model_residual_rms")


def _streams(bag, measured_topic: str, model_topic: str, mesh: str | None):
    """(measured blocks, model blocks or [], mesh name) of one mesh, in sample-index order."""
    from gear_dynamics.io.bag import BagReader
    reader = BagReader(bag)
    topics = reader.topics()
    wanted = [t for t in (measured_topic, model_topic) if t]
    for t in wanted:
        if t not in topics:
            raise ConfigError(str(bag), "topic", t, "a topic of the bag: " + ", ".join(sorted(topics)))
    found = {t: {} for t in wanted}
    for m, msg in reader.decoded(wanted):
        found[m.topic].setdefault(msg.mesh_name, []).append(msg)
    measured = found[measured_topic]
    if not measured:
        raise ConfigError(str(bag), measured_topic, "no messages", "MeshStateBlock messages of the measured signal")
    mesh = mesh or sorted(measured)[0]
    if mesh not in measured:
        raise ConfigError(str(bag), f"{measured_topic} mesh", mesh, "one of " + ", ".join(sorted(measured)))
    model = found.get(model_topic, {}).get(mesh, []) if model_topic else []

    def order(blocks):
        return sorted(blocks, key=lambda b: b.first_sample_index)
    return order(measured[mesh]), order(model), mesh


def _teeth(args, block, mesh: str) -> tuple[int, tuple[int, ...]]:
    """(teeth, other gears on its shaft): --teeth alone, or both from the model named in the messages."""
    if args.teeth:
        return args.teeth, ()
    from gear_dynamics.analysis.condition_monitor import monitored_gear
    from gear_dynamics.io.models import load_model
    # the rig simulator names its measured model "<model>+perturbed": the tooth counts are the model's
    return monitored_gear(load_model(block.model_name.split("+")[0]).spec, mesh, args.gear)


def run(args) -> int:
    from gear_dynamics.analysis.condition_monitor import MonitorConfig, monitor_record
    from gear_dynamics.cli._toolkit import positive
    from gear_dynamics.cli.validate_bag import measured_signal
    from gear_dynamics.io.output_paths import check_writable
    positive("--model-speed-match", args.model_speed_match)
    targets = {flag: check_writable(p, flag) for flag, p in (("--json", args.json), ("--plot", args.plot))
               if p and p != "-"}
    blocks, model_blocks, mesh = _streams(args.bag, args.measured_topic, args.model_topic, args.mesh)
    t0_ns = stamp_ns(blocks[0].header.stamp)
    meas = measured_signal(blocks, t0_ns, "dte")
    speed = _gear_speed(blocks, args.gear)
    teeth, other_meshes = _teeth(args, blocks[0], mesh)
    model = _model_signal(args, model_blocks, t0_ns, meas, speed) if model_blocks else None
    cfg = MonitorConfig(teeth=teeth, revolutions_per_window=args.revolutions_per_window,
                        baseline_windows=args.baseline_windows, warn_sigma=args.warn_sigma,
                        error_sigma=args.error_sigma, other_meshes=other_meshes)
    windows = monitor_record(meas.t, meas.x, meas.mesh_phase, speed, cfg, model_signal=model)
    print(f"bag {args.bag}: mesh {mesh}, {args.gear} ({teeth} teeth), {len(meas.t)} samples, "
          f"{len(windows)} windows of {cfg.revolutions_per_window} revolutions; model residual: "
          + (f"{args.model_topic} ({len(model_blocks)} blocks)" if model is not None else "none"))
    for line in summary_lines(windows):
        print(line)
    onset = _print_detection(args.bag, blocks, windows)
    if args.json:
        text = json.dumps([_window_dict(w) for w in windows], indent=1)
        _write(args.json, targets.get("--json"), text)
    if args.plot:
        from gear_dynamics.analysis.condition_plots import plot_condition
        from gear_dynamics.io.output_paths import atomic_write
        with atomic_write(targets["--plot"], "--plot") as tmp:
            plot_condition(windows, tmp, cfg, title=f"{args.bag}: {mesh} {args.gear}", onset_time=onset)
        print(f"plot: {targets['--plot']}")
    return 0


def _gear_speed(blocks, gear: str) -> np.ndarray:
    """The speed (rad/s) of the monitored gear (``pinion`` or ``gear``) over the blocks."""
    return np.concatenate([np.asarray(b.pinion_speed if gear == "pinion" else b.gear_speed, float)
                           for b in blocks])


def _model_signal(args, model_blocks, t0_ns: int, meas, speed: np.ndarray) -> np.ndarray:
    """The model's DTE at the measured times, NaN where the model ran at another speed (as the node)."""
    from gear_dynamics.analysis.condition_stream import model_at
    from gear_dynamics.analysis.model_pairing import off_drive
    from gear_dynamics.cli.validate_bag import measured_signal
    ms = measured_signal(model_blocks, t0_ns, "dte")
    model = model_at(meas.t, ms.t, ms.x)
    ms_speed = _gear_speed(model_blocks, args.gear)
    model[off_drive(meas.t, speed, ms.t, ms_speed, args.model_speed_match)] = np.nan     # as the node
    return model


def _print_detection(bag, blocks, windows) -> float | None:
    """When the bag holds an injected fault: print how the windows detected it; its onset (s, the record's
    time) or None."""
    from gear_dynamics.suite.condition_report import detection_lines, injected_fault
    fault = injected_fault(bag)
    if fault is None or not windows:
        return None
    profile_t0 = blocks[0].first_sample_index * blocks[0].sample_period
    onset: float = fault[1].start_s - profile_t0
    rev_s = 2 * math.pi / float(np.mean([w.speed for w in windows]))
    for line in detection_lines(windows, fault, profile_t0, rev_s):
        print(line)
    return onset


def summary_lines(windows) -> list[str]:
    head = f"{'t0 s':>8} {'rev':>5} {'w rad/s':>8} {'level':>5} {'worst':>24} {'tooth':>5} " + \
        " ".join(f"{c:>18}" for c in COLUMNS)
    out = [head]
    for w in windows:
        cells = " ".join(f"{w.metrics.get(c, math.nan):>18.4g}" for c in COLUMNS)
        state = w.level.name if w.baseline_ready else "learn"
        out.append(f"{w.t_start:8.3f} {w.first_revolution:5d} {w.speed:8.2f} {state:>5} {w.worst_indicator:>24} "
                   f"{w.tooth:5d} {cells}")
    first = {lv: next((w for w in windows if w.level.name == lv), None) for lv in ("WARN", "ERROR")}
    for lv, w in first.items():
        out.append(f"first {lv}: " + (f"t = {w.t_start:.3f} s, revolution {w.first_revolution}, "
                                      f"{w.worst_indicator}, tooth {w.tooth}" if w else "none"))
    return out


def _window_dict(w) -> dict:
    def num(v):
        return None if v is None or (isinstance(v, float) and not math.isfinite(v)) else float(v)
    return {"t_start": w.t_start, "t_end": w.t_end, "first_revolution": w.first_revolution,
            "revolutions": w.revolutions, "speed_rad_s": w.speed, "band": w.band, "baseline_ready": w.baseline_ready,
            "level": w.level.name, "worst_indicator": w.worst_indicator, "tooth": w.tooth,
            "peak_tooth_phase_rad": w.peak_tooth_phase,
            "metrics": {k: num(v) for k, v in w.metrics.items()},
            "scores": {k: num(v) for k, v in w.scores.items()}}


def _write(dest: str, target, text: str) -> None:
    if dest == "-":
        print(text)
        return
    from gear_dynamics.io.output_paths import atomic_write
    with atomic_write(target, "--json") as tmp:
        tmp.write_text(text)
    print(f"json: {target}")


def register(subparsers) -> None:
    p = subparsers.add_parser("condition", help="gear condition indicators (TSA, FM4, NA4, ..., model-based "
                              "residual) and OK/WARN/ERROR per window of a recorded run",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("bag", help="bag folder or .mcap file")
    p.add_argument("--gear", choices=("pinion", "gear"), default="pinion", help="monitored gear (default pinion)")
    p.add_argument("--teeth", type=int, help="its tooth count (default: from the model named in the messages)")
    p.add_argument("--mesh", help="mesh (default: the first mesh name in the measured topic)")
    p.add_argument("--measured-topic", default="/rig/measured", help="MeshStateBlock topic of the measurement")
    p.add_argument("--model-topic", default="/gear/state",
                   help="MeshStateBlock topic of the healthy model ('': no model-based residual)")
    p.add_argument("--model-speed-match", type=float, default=0.01,
                   help="the model is a reference only where its speed is within this fraction of the measured "
                        "speed (default 0.01, as condition_monitor)")
    p.add_argument("--revolutions-per-window", type=int, default=5, help="revolutions per TSA window (default 5)")
    p.add_argument("--baseline-windows", type=int, default=10, help="windows per speed band learning the baseline")
    p.add_argument("--warn-sigma", type=float, default=6.0, help="WARN above baseline mean + this x spread")
    p.add_argument("--error-sigma", type=float, default=10.0, help="ERROR above baseline mean + this x spread")
    p.add_argument("--json", metavar="FILE", help="write every window as JSON to FILE ('-': stdout)")
    p.add_argument("--plot", metavar="PNG", help="plot the indicators' scores over time with the levels")
    p.set_defaults(run=run)
