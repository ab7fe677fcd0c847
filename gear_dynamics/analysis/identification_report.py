"""The calibration's summary lines and its Markdown report with plots (matplotlib, Agg).

Plots: the window mean and mesh-order-1 amplitude over the segment (measured, model before and
after the fit), the last five mesh periods of the signal, each parameter's cost profile against
the quadratic a linear interval assumes, and the residual's mesh-order amplitudes before and after.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from gear_dynamics.analysis.identification import Estimate, IdentificationResult


def _value(e: Estimate) -> str:
    if not e.identifiable:
        return "not identifiable from this bag"
    return f"{e.value:.6g} [{e.ci_low:.6g}, {e.ci_high:.6g}]"


def summary_lines(res: IdentificationResult) -> list[str]:
    unit = res.info.get("unit", "")
    lines = [f"fit: {res.message} (status {res.status}, {res.nfev} evaluations, {res.njev} Jacobians, "
             f"{res.replays} replays in {res.elapsed_s:.1f} s, {res.where})",
             f"residual ({res.info.get('residual', '')}) RMS {res.rms_before:.4g} -> {res.rms_after:.4g} {unit} "
             f"(NRMSE {res.nrmse_before:.4f} -> {res.nrmse_after:.4f}) over {res.samples} values"]
    for e in res.estimates:
        change = f", {100 * e.change:+.2f} % of the file's" if e.identifiable and math.isfinite(e.change) else ""
        lines.append(f"  {e.label}: " + (f"{_value(e)}{change}" if e.identifiable else e.note)
                     + (" (at a bound)" if e.at_bound else ""))
    return lines


def _plot_orders(res: IdentificationResult, a: dict[str, np.ndarray], out: Path) -> None:
    """``a``: the fit's arrays (IdentificationResult.compared)."""
    import matplotlib.pyplot as plt

    from gear_dynamics.analysis.identification import window_index, window_orders
    w = window_index(a["phase"], int(res.info.get("window_cycles", 8)))
    t = np.bincount(w, weights=a["t"]) / np.bincount(w)
    fig, axes = plt.subplots(3, 1, figsize=(10, 9))
    for key, style in (("measured", "k-"), ("before", "C1-"), ("after", "C0-")):
        mean, o1 = window_orders(a[key], a["phase"], w, 1)
        axes[0].plot(t, mean, style, lw=0.8, label=key if key == "measured" else f"model {key} the fit")
        axes[1].plot(t, o1, style, lw=0.8, label=key if key == "measured" else f"model {key} the fit")
    unit = res.info.get("unit", "")
    axes[0].set(ylabel=f"window mean, {unit}", title="per window of mesh cycles")
    axes[1].set(xlabel="time, s", ylabel=f"mesh order 1 amplitude, {unit}")
    n = max(16, int(len(a["t"]) * 5 / max(1.0, (a["phase"][-1] - a["phase"][0]) / (2 * math.pi))))
    z = slice(len(a["t"]) - min(n, len(a["t"])), None)
    for key, style in (("measured", "k."), ("before", "C1-"), ("after", "C0-")):
        axes[2].plot(a["t"][z], a[key][z], style, ms=2, lw=0.8, label=key)
    axes[2].set(xlabel="time, s", ylabel=f"{res.info.get('signal', 'signal')}, {unit}",
                title="the last five mesh periods")
    for ax in axes:
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "measured_vs_model.png", dpi=100)
    plt.close(fig)


def _plot_profiles(res: IdentificationResult, out: Path) -> bool:
    import matplotlib.pyplot as plt
    shown = [e for e in res.estimates if e.profile]
    if not shown:
        return False
    fig, axes = plt.subplots(1, len(shown), figsize=(4.2 * len(shown), 3.6), squeeze=False)
    for ax, e in zip(axes[0], shown):
        ks = np.array([0.0] + [p[0] for p in e.profile])
        ratio = np.array([1.0] + [p[2] for p in e.profile])
        order = np.argsort(ks)
        ax.plot(ks[order], (ratio * ks ** 2)[order], "o-", label="cost rise (replays)")
        kk = np.linspace(ks.min(), ks.max(), 50)
        ax.plot(kk, kk ** 2, "k--", lw=0.8, label="quadratic (linear interval)")
        ax.set(xlabel="interval half-widths from the estimate", ylabel="cost rise / quadratic at 1",
               title=e.label, yscale="linear")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "cost_profiles.png", dpi=100)
    plt.close(fig)
    return True


def _plot_harmonics(res: IdentificationResult, out: Path) -> None:
    import matplotlib.pyplot as plt
    orders = [h["order"] for h in res.harmonics]
    fig, ax = plt.subplots(figsize=(6, 3.6))
    x = np.arange(len(orders))
    for j, (key, label) in enumerate((("measured", "measured"), ("residual_before", "residual before"),
                                      ("residual_after", "residual after"))):
        ax.bar(x + (j - 1) * 0.27, [h[key] for h in res.harmonics], 0.27, label=label)
    ax.set(xticks=x, xticklabels=[f"{o} x mesh" for o in orders], yscale="log",
           ylabel=f"amplitude, {res.info.get('unit', '')}", title="mesh orders over the segment")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "harmonics.png", dpi=100)
    plt.close(fig)


def write_report(res: IdentificationResult, out: str | Path, title: str, model_file: str = "") -> Path:
    """DIR/report.md and its PNGs (written atomically); returns the report's path."""
    import matplotlib
    matplotlib.use("Agg")

    from gear_dynamics.io.output_paths import atomic_write
    arrays = res.compared()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    _plot_orders(res, arrays, out)
    profiles = _plot_profiles(res, out)
    if res.harmonics:
        _plot_harmonics(res, out)
    md = _summary_table(res, title, model_file) + _estimates_table(res) + _correlation_table(res)
    md += _harmonics_table(res)
    md += ["", "![measured versus model](measured_vs_model.png)", ""]
    if res.harmonics:
        md += ["![mesh orders](harmonics.png)", ""]
    if profiles:
        md += ["![cost profiles](cost_profiles.png)", ""]
    path = out / "report.md"
    with atomic_write(path, "--report") as tmp:
        tmp.write_text("\n".join(md))
    return path


def _summary_table(res: IdentificationResult, title: str, model_file: str) -> list[str]:
    """The report's title and its table of the run: info, segment, fit, replays, residual, offset."""
    unit = res.info.get("unit", "")
    md = [f"# {title}", "", "| | |", "|---|---|"]
    md += [f"| {k} | {v} |" for k, v in res.info.items()]
    md += [f"| segment | {res.segment[0]:.3f} .. {res.segment[1]:.3f} s |",
           f"| fit | {res.message} (status {res.status}, success {res.success}) |",
           f"| replays | {res.replays} ({res.nfev} evaluations, {res.njev} Jacobians) in {res.elapsed_s:.1f} s, "
           f"{res.where} |",
           f"| residual RMS | {res.rms_before:.4g} -> {res.rms_after:.4g} {unit} (NRMSE {res.nrmse_before:.4f} -> "
           f"{res.nrmse_after:.4f}), lag-1 autocorrelation {res.residual_lag1:.3f} |",
           f"| alignment offset | {res.offset:.4g} |"]
    if model_file:
        md.append(f"| calibrated model | {model_file} |")
    return md


def _estimates_table(res: IdentificationResult) -> list[str]:
    """## Estimates: each parameter's file value, estimate with its 95 % interval, sensitivity and profile."""
    unit = res.info.get("unit", "")
    md = ["", "## Estimates", "",
          "95 % intervals from the Jacobian and the residual (Newey-West, "
          f"{res.info.get('covariance_lags', 0)} lags); profile: the cost rise over the quadratic's at "
          "k interval half-widths (1: the linear interval holds).", "",
          "| parameter | file value | estimate [95 % interval] | change | sensitivity (per +1 %) | profile | note |",
          "|---|---|---|---|---|---|---|"]
    for e in res.estimates:
        prof = ", ".join(f"{k:+g}: {r:.2f}" for k, _, r in e.profile)
        change = f"{100 * e.change:+.2f} %" if e.identifiable else ""
        md.append(f"| {e.label} | {e.initial:.6g} | {_value(e)} | {change} | {e.sensitivity:.3g} {unit} | {prof} | "
                  f"{e.note}{' (at a bound)' if e.at_bound else ''} |")
    return md


def _correlation_table(res: IdentificationResult) -> list[str]:
    """## Correlation of the estimates."""
    labels = [e.label for e in res.estimates]
    md = ["", "## Correlation", "", "| | " + " | ".join(labels) + " |", "|---" * (len(labels) + 1) + "|"]
    for lab, row in zip(labels, np.asarray(res.correlation)):
        md.append(f"| {lab} | " + " | ".join(f"{v:+.3f}" for v in row) + " |")
    return md


def _harmonics_table(res: IdentificationResult) -> list[str]:
    """## Residual in mesh orders: measured, model and residual amplitudes before and after the fit."""
    md = ["", "## Residual in mesh orders", "", "| order | measured | model before | model after | residual before "
          "| residual after |", "|---|---|---|---|---|---|"]
    for h in res.harmonics:
        md.append(f"| {h['order']} x mesh | {h['measured']:.4g} | {h['before']:.4g} | {h['after']:.4g} | "
                  f"{h['residual_before']:.4g} | {h['residual_after']:.4g} |")
    return md
