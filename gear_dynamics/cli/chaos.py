"""``gear-dynamics chaos``: the series indicators on a CSV column or a bag's mesh-state topic.

    gear-dynamics chaos run.csv --column dte --time-column time --phase-column mesh_phase
    gear-dynamics chaos lorenz.csv --column x --sample-period 0.01 --json
    gear-dynamics chaos bags/run1 --topic /gear/state --mesh first

Indicators (the functions the mesh_analyzer node runs, gear_dynamics/analysis/): the 0-1 test
K, the largest Lyapunov exponent by Rosenstein, the Poincare period (once per mesh cycle, when
a mesh phase is known), the spectral broadband index (1 - the fraction of the energy in the
dominant spectral lines) and the contact regime (when contact states are given). A bag topic of
MeshStateBlock messages, or a CSV with every mesh column, gets ``analyze_window`` and its verdict.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from gear_dynamics.cli._toolkit import emit
from gear_dynamics.errors import ConfigError
from gear_dynamics.flags import count, positive

if TYPE_CHECKING:
    from gear_dynamics.analysis.window_analysis import WindowAnalysis

CONTACT_STATES = (-1, 0, 1)        # back side, separated, drive side (MeshStateBlock.contact_state)


def register(sub) -> None:
    s = sub.add_parser("chaos", help="0-1 test, Rosenstein exponent, Poincare period, broadband index, "
                                     "contact regime of a CSV column or a bag topic",
                       description=__doc__.split("\n\n")[0])
    s.add_argument("input", help="a CSV file, or a bag (folder or .mcap)")
    s.add_argument("--column", default=None, help="CSV: the series column")
    s.add_argument("--time-column", default=None, help="CSV: a time column (uniform sampling)")
    s.add_argument("--sample-period", type=positive("time units"), default=None,
                   help="CSV: the sample period (no time column)")
    s.add_argument("--phase-column", default=None, help="CSV: mesh phase (rad, unwrapped) for the section")
    s.add_argument("--rate-column", default=None, help="CSV: the series' time derivative (sharper section)")
    s.add_argument("--contact-column", default=None, help="CSV: contact states (+1, 0, -1)")
    s.add_argument("--topic", default=None, help="bag: a MeshStateBlock topic, e.g. /gear/state")
    s.add_argument("--mesh", default=None, help="bag: the mesh_name to keep (default: the first seen)")
    s.add_argument("--stride", type=count(1, 10**6), default=None,
                   help="samples between the 0-1 test's observations without a mesh phase "
                        "(default: the first 1/e decay of the autocorrelation)")
    s.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    s.set_defaults(run=run)


def read_csv_columns(path: Path) -> dict:
    try:
        with open(path, newline="") as fh:
            reader = csv.reader(fh)
            header = next(reader)
            rows = [r for r in reader if r]
    except (OSError, StopIteration) as exc:
        raise ConfigError(str(path), "input", str(path), f"a readable CSV file with a header ({exc})") from None
    cols = {}
    for j, name in enumerate(header):
        try:
            cols[name.strip()] = np.array([float(r[j]) for r in rows])
        except (ValueError, IndexError):
            continue
    return cols


def _column(cols, name, path, flag):
    if name not in cols:
        raise ConfigError(str(path), flag, name, f"a numeric column of the CSV ({sorted(cols)})")
    return cols[name]


def series_indicators(x, sample_period: float, phase=None, rate=None, contact=None, stride=None,
                      source: str = "series") -> dict:
    """Every indicator of one series; the ones that need a phase or contacts are None without them.
    ``source`` (FILE:COLUMN or BAG:TOPIC[MESH]) names the series in a refusal."""
    from gear_dynamics.analysis.contact_regime import contact_regime
    from gear_dynamics.analysis.lyapunov_series import embedding_delay, largest_lyapunov
    from gear_dynamics.analysis.order_spectrum import order_spectrum
    from gear_dynamics.analysis.poincare import poincare_period, poincare_section
    from gear_dynamics.analysis.zero_one_test import zero_one_test
    x = np.asarray(x, float)
    if len(x) < 64:
        raise ConfigError(source, "samples", len(x), "at least 64 samples")
    if not np.all(np.isfinite(x)):
        first = int(np.flatnonzero(~np.isfinite(x))[0])
        raise ConfigError(source, f"sample {first}", float(x[first]),
                          f"finite samples ({int((~np.isfinite(x)).sum())} of {len(x)} are NaN or inf)")
    out = {"samples": len(x), "sample_period": sample_period}
    lam = largest_lyapunov(x, sample_period)
    out["lyapunov_rosenstein"] = lam.exponent
    out["lyapunov_embedding"] = {"delay": lam.delay, "dimension": lam.dimension}
    if phase is not None:
        v = np.gradient(x, sample_period) if rate is None else np.asarray(rate, float)
        sec = poincare_section(phase, x, v, sample_period)
        out["poincare_points"] = len(sec)
        out["poincare_period"] = int(poincare_period(sec.points(), np.array([np.ptp(x), np.ptp(v)])))
        obs = sec.dte
        spec = order_spectrum(x, phase, sample_period, 1.0)
    else:
        step = stride or max(1, embedding_delay(x))
        obs = x[::step]
        out["zero_one_stride"] = step
        out["poincare_period"] = None
        # orders of a phase that advances 2 pi per time unit: frequencies in cycles per time unit
        spec = order_spectrum(x, 2 * math.pi * sample_period * np.arange(len(x)), sample_period, 1.0)
    out["zero_one_k"] = zero_one_test(obs) if np.ptp(obs) > 0 else 0.0
    out["broadband_index"] = 1.0 - spec.line_fraction if math.isfinite(spec.line_fraction) else None
    out["dominant"] = [[float(o), float(a)] for o, a in zip(spec.dominant_orders, spec.dominant_amplitudes)]
    if contact is not None:
        reg = contact_regime(np.asarray(contact).astype(np.int8))
        out["contact_regime"] = reg.name
        out["separated_fraction"] = reg.separated_fraction
        out["back_side_fraction"] = reg.back_side_fraction
    return out


def _bag_arrays(path, topic, mesh):
    from gear_dynamics.io.bag.reader import BagReader, decode
    reader = BagReader(path)
    topics = reader.topics()
    if topic not in topics:
        raise ConfigError(str(path), "--topic", topic, f"a topic of the bag ({sorted(topics)})")
    parts = {k: [] for k in ("dte", "dte_rate", "mesh_force", "pinion_speed", "mesh_phase", "contact_state")}
    dt = None
    for m in reader.messages([topic]):
        msg = decode(m)
        if not hasattr(msg, "dte"):
            raise ConfigError(str(path), "--topic", topic, "a gear_dynamics_msgs/MeshStateBlock topic")
        if mesh is None:
            mesh = msg.mesh_name
        if msg.mesh_name != mesh:
            continue
        dt = msg.sample_period
        for k in parts:
            parts[k].append(np.asarray(getattr(msg, k), float))
    if dt is None:
        raise ConfigError(str(path), "--mesh", mesh, "a mesh with samples on the topic")
    return {k: np.concatenate(v) for k, v in parts.items()}, dt, mesh


@dataclass(frozen=True)
class SeriesAnalysis:
    """What `run` reports on one series: where it came from, its indicators, and the window verdict
    (`analyze_window`'s result) when every mesh column is known, else None."""
    source: str
    indicators: dict
    window: WindowAnalysis | None


def run(args) -> int:
    path = Path(args.input)
    if not path.exists():
        raise ConfigError(str(path), "input", str(path), "an existing CSV file or bag")
    if args.topic or path.is_dir() or path.suffix == ".mcap":
        analysis = _analyse_bag(args, path)
    else:
        analysis = _analyse_csv(args, path)
    summary = {"command": "chaos", "source": analysis.source, **analysis.indicators}
    if analysis.window is not None:
        summary.update(_verdict_summary(analysis.window))
    emit(args, summary, _report_lines(analysis, summary))
    return 0


def _analyse_bag(args, path: Path) -> SeriesAnalysis:
    """The indicators and the window verdict of a bag topic's MeshStateBlock series (one mesh)."""
    from gear_dynamics.analysis.window_analysis import analyze_window
    if not args.topic:
        raise ConfigError(str(path), "--topic", None, "the MeshStateBlock topic to analyse")
    arr, dt, mesh = _bag_arrays(path, args.topic, args.mesh)
    source = f"{path}:{args.topic}[{mesh}]"
    ind = series_indicators(arr["dte"], dt, arr["mesh_phase"], arr["dte_rate"], arr["contact_state"], args.stride,
                            source)
    window = analyze_window(arr["dte"], arr["dte_rate"], arr["mesh_force"], arr["pinion_speed"],
                            arr["mesh_phase"], arr["contact_state"].astype(np.int8), dt)
    return SeriesAnalysis(source, ind, window)


def _analyse_csv(args, path: Path) -> SeriesAnalysis:
    """The indicators of a CSV column; the window verdict too when its phase and contact columns are given."""
    from gear_dynamics.analysis.window_analysis import analyze_window
    cols = read_csv_columns(path)
    if not args.column:
        raise ConfigError(str(path), "--column", None, f"the series column ({sorted(cols)})")
    x = _column(cols, args.column, path, "--column")
    dt = _csv_sample_period(args, cols, path)
    get = lambda name, flag: _column(cols, name, path, flag) if name else None  # noqa: E731
    phase, rate = get(args.phase_column, "--phase-column"), get(args.rate_column, "--rate-column")
    contact = get(args.contact_column, "--contact-column")
    if contact is not None and not np.isin(contact, CONTACT_STATES).all():
        bad = contact[~np.isin(contact, CONTACT_STATES)][0]
        raise ConfigError(str(path), "--contact-column", f"{args.contact_column} value {bad:g}",
                          "contact states -1 (back side), 0 (separated), +1 (drive side)")
    source = f"{path}:{args.column}"
    ind = series_indicators(x, dt, phase, rate, contact, args.stride, source)
    window = None
    if phase is not None and contact is not None:
        force = cols.get("force", cols.get("mesh_force", np.zeros_like(x)))
        speed = cols.get("pinion_speed", np.full_like(x, np.nan))
        window = analyze_window(x, rate if rate is not None else np.gradient(x, dt), force, speed, phase,
                                contact.astype(np.int8), dt)
    return SeriesAnalysis(source, ind, window)


def _csv_sample_period(args, cols: dict, path: Path) -> float:
    """The CSV series' sample period: from a uniformly increasing --time-column, else --sample-period."""
    if args.time_column:
        t = _column(cols, args.time_column, path, "--time-column")
        d = np.diff(t)
        dt = float(np.mean(d)) if len(d) else math.nan
        if not (dt > 0) or np.max(np.abs(d - dt)) > 1e-6 * dt:
            raise ConfigError(str(path), "--time-column", args.time_column, "uniformly increasing times")
        return dt
    if args.sample_period:
        return args.sample_period
    raise ConfigError(str(path), "--time-column/--sample-period", None, "one of them")


def _verdict_summary(window: WindowAnalysis) -> dict:
    """The summary's verdict, its reason and the data it rests on (all samples / the newest half)."""
    from gear_dynamics.analysis.sweep import VERDICTS
    return {"verdict": VERDICTS.get(window.verdict, "unknown"),
            "verdict_reason": window.verdict_reason,
            "convergence": {"section_samples": int(window.section_sample_count),
                            "converged": bool(window.converged),
                            "period": [int(window.poincare_period), int(window.poincare_period_half)],
                            "zero_one_k": [_finite(window.zero_one_test_k), _finite(window.zero_one_test_k_half)],
                            "lyapunov": [_finite(window.largest_lyapunov_exponent),
                                         _finite(window.largest_lyapunov_exponent_half)]}}


def _report_lines(analysis: SeriesAnalysis, summary: dict) -> list[str]:
    """The text report: the indicators, the contact regime when known, the verdict and its data."""
    ind, source = analysis.indicators, analysis.source
    period = ind["poincare_period"]
    broadband = ind["broadband_index"]
    lines = [f"{source}: {ind['samples']} samples, sample period {ind['sample_period']:.6g}",
             f"  0-1 test K         {ind['zero_one_k']:.3f}  (~0 regular, ~1 chaotic)",
             f"  Rosenstein lambda  {ind['lyapunov_rosenstein']:+.4g} per time unit",
             f"  Poincare period    {period if period is not None else 'n/a (no phase)'}",
             f"  broadband index    {'n/a' if broadband is None else round(broadband, 3)}"]
    if "contact_regime" in ind:
        lines.append(f"  contact regime     {ind['contact_regime']} "
                     f"(separated {100 * ind['separated_fraction']:.1f} %, "
                     f"back side {100 * ind['back_side_fraction']:.1f} %)")
    if analysis.window is not None:
        c = summary["convergence"]
        k, lam = (" / ".join("n/a" if v is None else f"{v:{f}}" for v in c[key])
                  for key, f in (("zero_one_k", ".3f"), ("lyapunov", "+.4g")))
        lines.append(f"  verdict's data     {c['section_samples']} section samples; all / newest half: period "
                     f"{c['period'][0]} / {c['period'][1]}, K {k}, lambda {lam}; "
                     f"{'converged' if c['converged'] else 'not converged'}")
        lines.append(f"  verdict            {summary['verdict']}: {summary['verdict_reason']}")
    return lines


def _finite(v: float):
    """v, or None (JSON null) where it was not computed (NaN)."""
    return float(v) if math.isfinite(v) else None
