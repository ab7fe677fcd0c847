"""The report at the end of a live run, from its recorded bag alone.

What an engineer wants to know after a run-up on the rig: did the model keep real time
(real-time factor, deadline misses, from gear_model's /diagnostics), which contact regimes
and verdicts the analyzer saw over speed (/gear/analysis), and what the damping controller
did to the DTE: the DTE RMS of analysis windows with the controller enabled against
windows at the same speed with it disabled (enabled state from /gear/damping_cmd); when the run
had a condition_monitor, its windows (suite/condition_report.py: onset of the injected fault,
detection delay in revolutions, fault size at the first ERROR, figure over time). Writes
``report.md``, ``summary.json`` and the figures (DTE RMS and regime over speed, with and without
control; condition indicators over time) into the report folder; returns the text summary.
"""
from __future__ import annotations

import json
import math
from collections import defaultdict
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from gear_dynamics.io.ros_time import ns_to_s, stamp_ns

RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)
REGIMES = {0: "unknown", 1: "no impact (NI)", 2: "single-sided impacts (SSI)", 3: "double-sided impacts (DSI)"}
VERDICTS = {0: "unknown", 1: "stable", 2: "unstable"}


@dataclass
class Window:
    t: float                # s since the bag start
    mesh: str
    speed_rpm: float
    dte_rms: float
    regime: int
    verdict: int
    reason: str
    controlled: bool


@dataclass
class RunSummary:
    bag: str
    duration_s: float
    realtime_factor_median: float = math.nan
    realtime_factor_min: float = math.nan
    deadline_misses: int = 0
    blocks: int = 0
    divergences: int = 0
    rejected_inputs: int = 0
    state_samples: int = 0
    state_gaps: int = 0
    windows: int = 0
    regimes_by_speed: list = field(default_factory=list)      # rows: rpm band, mesh, regime counts, verdicts
    control_windows: int = 0
    control_effect: list = field(default_factory=list)        # rows: mesh, rpm, rms off, rms on, ratio
    figure: str = ""
    condition: list = field(default_factory=list)             # lines of the condition section (/gear/condition)
    condition_figure: str = ""


def _controller_intervals(reader, t0):
    """[(t_start, t_end, enabled)] of the damping command stream, s since the bag start."""
    out = []
    for _, cmd in reader.decoded(["/gear/damping_cmd"]):
        t = ns_to_s(stamp_ns(cmd.header.stamp) - t0)
        dur = len(cmd.command) * cmd.sample_period
        out.append((t, t + dur, bool(cmd.enabled)))
    return out


def _enabled_over(intervals, a: float, b: float) -> bool | None:
    """True/False if the controller was enabled/disabled over all of [a, b]; None if mixed or unknown."""
    seen = set()
    for s, e, en in intervals:
        if e > a and s < b:
            seen.add(en)
    return seen.pop() if len(seen) == 1 else None


def collect(bag: str | Path, condition_dir: Path | None = None) -> tuple[RunSummary, list[Window]]:
    """The run's numbers; with ``condition_dir`` also the condition section and its figure there."""
    from gear_dynamics.io.bag import BagReader
    reader = BagReader(bag)
    t0, last = _log_time_span(reader, bag)
    n_samples, gaps = _state_sample_count(reader)
    rtf, diag_last = _gear_model_diagnostics(reader)
    windows = _analysis_windows(reader, t0)
    s = RunSummary(str(bag), ns_to_s(last - t0))
    if rtf:
        s.realtime_factor_median = float(np.median(rtf))
        s.realtime_factor_min = float(np.min(rtf))
    s.deadline_misses = int(diag_last.get("deadline_misses", 0))
    s.blocks = int(diag_last.get("blocks", 0))
    s.divergences = int(diag_last.get("divergences", 0))
    s.rejected_inputs = int(diag_last.get("rejected_inputs", 0))
    s.state_samples = n_samples
    s.state_gaps = gaps
    s.windows = len(windows)
    s.control_windows = sum(w.controlled for w in windows)
    s.regimes_by_speed = _regimes_by_speed(windows)
    s.control_effect = _control_effect(windows)
    if condition_dir is not None:
        from gear_dynamics.suite.condition_report import condition_section
        s.condition, s.condition_figure = condition_section(reader, t0, condition_dir)
    return s, windows


def _log_time_span(reader, bag) -> tuple[int, int]:
    """The first and last log times (ns) of the suite's topics; none in the bag is a ValueError."""
    t0 = None
    last = 0
    for m in reader.messages(["/gear/state", "/diagnostics", "/gear/analysis", "/gear/damping_cmd", "/rig/drive"]):
        t0 = m.log_time if t0 is None else min(t0, m.log_time)
        last = max(last, m.log_time)
    if t0 is None:
        raise ValueError(f"{bag}: no suite topics (/gear/state, /gear/analysis, /diagnostics) in the bag")
    return t0, last


def _state_sample_count(reader) -> tuple[int, int]:
    """The samples on /gear/state, and the gaps in their sample indices (per mesh)."""
    n_samples = 0
    gaps = 0
    next_index = {}
    for _, st in reader.decoded(["/gear/state"]):
        n_samples += len(st.dte)
        key = st.mesh_name
        if key in next_index and st.first_sample_index != next_index[key]:
            gaps += 1
        next_index[key] = st.first_sample_index + len(st.dte)
    return n_samples, gaps


def _gear_model_diagnostics(reader) -> tuple[list[float], dict]:
    """The gear model's real-time factors over the run, and its last diagnostics values."""
    rtf = []
    diag_last = {}
    for _, arr in reader.decoded(["/diagnostics"]):
        for s in arr.status:
            if s.name.startswith("gear_model"):
                kv = {v.key: v.value for v in s.values}
                if "realtime_factor" in kv:
                    rtf.append(float(kv["realtime_factor"]))
                diag_last = kv
    return rtf, diag_last


def _analysis_windows(reader, t0: int) -> list[Window]:
    """The /gear/analysis windows, each marked with whether the controller was enabled over all of it."""
    intervals = _controller_intervals(reader, t0)
    windows = []
    for _, a in reader.decoded(["/gear/analysis"]):
        t = ns_to_s(stamp_ns(a.header.stamp) - t0)
        ctl = _enabled_over(intervals, t, t + a.window_duration)
        windows.append(Window(t, a.mesh_name, a.pinion_speed_mean * RPM_PER_RAD_S, a.dte_rms, int(a.contact_regime),
                              int(a.verdict), a.verdict_reason, bool(ctl)))
    return windows


def _regimes_by_speed(windows, band_rpm: float = 500.0):
    rows = defaultdict(lambda: {"regimes": defaultdict(int), "verdicts": defaultdict(int), "reasons": set()})
    for w in windows:
        lo = math.floor(max(w.speed_rpm, 0.0) / band_rpm) * band_rpm
        r = rows[(w.mesh, lo)]
        r["regimes"][REGIMES.get(w.regime, "?")] += 1
        r["verdicts"][VERDICTS.get(w.verdict, "?")] += 1
        if w.verdict == 2:
            r["reasons"].add(w.reason)
    return [{"mesh": mesh, "rpm_low": lo, "rpm_high": lo + band_rpm, "regimes": dict(r["regimes"]),
             "verdicts": dict(r["verdicts"]), "unstable_reasons": sorted(r["reasons"])[:3]}
            for (mesh, lo), r in sorted(rows.items())]


def _control_effect(windows, rel_speed: float = 0.01):
    """Per mesh: windows with the controller on against windows off within 1 % of the same speed."""
    out = []
    by_mesh = defaultdict(list)
    for w in windows:
        by_mesh[w.mesh].append(w)
    for mesh, ws in sorted(by_mesh.items()):
        on = [w for w in ws if w.controlled and math.isfinite(w.dte_rms)]
        if not on:
            continue
        speed = float(np.median([w.speed_rpm for w in on]))
        off = [w for w in ws if not w.controlled and abs(w.speed_rpm - speed) <= rel_speed * max(speed, 1.0)
               and math.isfinite(w.dte_rms)]
        near_on = [w for w in on if abs(w.speed_rpm - speed) <= rel_speed * max(speed, 1.0)]
        if not off or not near_on:
            out.append({"mesh": mesh, "speed_rpm": speed, "windows_on": len(near_on), "windows_off": len(off),
                        "dte_rms_off_m": math.nan, "dte_rms_on_m": math.nan, "ratio": math.nan})
            continue
        r_on = float(np.mean([w.dte_rms for w in near_on]))
        r_off = float(np.mean([w.dte_rms for w in off]))
        out.append({"mesh": mesh, "speed_rpm": speed, "windows_on": len(near_on), "windows_off": len(off),
                    "dte_rms_off_m": r_off, "dte_rms_on_m": r_on, "ratio": r_on / r_off if r_off > 0 else math.nan})
    return out


def plot_run(windows, path: Path) -> Path:
    from gear_dynamics.analysis.plots import pyplot
    plt = pyplot()
    meshes = sorted({w.mesh for w in windows})
    fig, axes = plt.subplots(len(meshes), 1, figsize=(9, 3.2 * len(meshes)), squeeze=False, sharex=True)
    colors = {0: "0.6", 1: "tab:green", 2: "tab:orange", 3: "tab:red"}
    for ax, mesh in zip(axes[:, 0], meshes):
        for ctl, marker, label in ((False, "o", "controller off"), (True, "^", "controller on")):
            ws = [w for w in windows if w.mesh == mesh and w.controlled == ctl]
            if not ws:
                continue
            ax.scatter([w.speed_rpm for w in ws], [w.dte_rms * 1e6 for w in ws], s=14, marker=marker,
                       c=[colors.get(w.regime, "k") for w in ws], label=label, edgecolors="k" if ctl else "none",
                       linewidths=0.4)
        ax.set_ylabel(f"{mesh}: DTE RMS (um)")
        ax.grid(alpha=0.3)
        handles = [plt.Line2D([], [], ls="", marker="s", color=c, label=REGIMES[k]) for k, c in colors.items()]
        handles += [plt.Line2D([], [], ls="", marker=m, color="k", mfc="w", label=lab)
                    for m, lab in (("o", "controller off"), ("^", "controller on"))]
        ax.legend(handles=handles, fontsize=7, loc="upper left", ncol=2)
    axes[-1, 0].set_xlabel("pinion speed (rpm)")
    fig.suptitle("Live run: DTE RMS per analysis window over speed, coloured by contact regime")
    fig.tight_layout()
    from gear_dynamics.io.output_paths import atomic_write
    with atomic_write(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path


def _fmt(x, unit="", scale=1.0, digits=3):
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x * scale:.{digits}g}{unit}"


def render(s: RunSummary) -> str:
    lines = [f"run report: {s.bag} ({s.duration_s:.1f} s recorded)",
             f"  model: real-time factor median {_fmt(s.realtime_factor_median)} (min {_fmt(s.realtime_factor_min)}), "
             f"{s.deadline_misses} deadline misses in {s.blocks} blocks, {s.divergences} divergences, "
             f"{s.rejected_inputs} rejected drive inputs",
             f"  state stream: {s.state_samples} samples, {s.state_gaps} gaps; {s.windows} analysis windows"]
    for r in s.regimes_by_speed:
        reg = ", ".join(f"{k} {v}" for k, v in sorted(r["regimes"].items()))
        ver = ", ".join(f"{k} {v}" for k, v in sorted(r["verdicts"].items()))
        lines.append(f"  {r['mesh']:>8} {r['rpm_low']:6.0f}-{r['rpm_high']:<6.0f} rpm: {reg}; verdicts: {ver}")
    if not s.control_effect:
        lines.append("  controller: never enabled during an analysis window")
    for c in s.control_effect:
        lines.append(f"  controller on {c['mesh']} at {c['speed_rpm']:.0f} rpm: "
                     f"DTE RMS {_fmt(c['dte_rms_off_m'], ' um', 1e6)} off ({c['windows_off']} windows) -> "
                     f"{_fmt(c['dte_rms_on_m'], ' um', 1e6)} on "
                     f"({c['windows_on']} windows): ratio {_fmt(c['ratio'])}")
    if s.figure:
        lines.append(f"  figure: {s.figure}")
    lines += ["  " + ln for ln in s.condition]
    if s.condition_figure:
        lines.append(f"  condition figure: {s.condition_figure}")
    return "\n".join(lines)


def write_run_report(bag: str | Path, out_dir: str | Path) -> str:
    from gear_dynamics.io.output_paths import atomic_write
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    s, windows = collect(bag, out)
    if windows:
        s.figure = str(plot_run(windows, out / "dte_rms_over_speed.png"))
    text = render(s)
    with atomic_write(out / "summary.json") as tmp:
        Path(tmp).write_text(json.dumps(asdict(s), indent=1, default=float))
    md = ["# Live run report", "", "```", text, "```", ""]
    if s.figure:
        md += ["![DTE RMS and regime over speed](dte_rms_over_speed.png)", ""]
    if s.condition_figure:
        md += ["![condition indicators over time, onset and first alarms](condition_over_time.png)", ""]
    with atomic_write(out / "report.md") as tmp:
        Path(tmp).write_text("\n".join(md))
    return text
