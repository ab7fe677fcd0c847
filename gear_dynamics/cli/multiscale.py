"""``gear-dynamics multiscale``: the EV paper's primary-resonance curves a(sigma) with delayed gains.

    gear-dynamics multiscale --zeta 0.02 --rho2 0.05 --f 0.01 --g-d 0,0.1,0.3 --tau-d T/9 --tau-v T/9
    gear-dynamics multiscale --g-v 0,0.02,0.04 --f 0.005,0.01 --json

Each comma list is one factor; every combination is a curve (stable solid, unstable
dashed). Delays as numbers or T/n (T = 2 pi / w0 of the uncontrolled equation). Writes
PREFIX.csv (every curve's points), PREFIX.npz and PREFIX.png; ``--json`` gives each curve's
peak. Equations and their derivation: gear_dynamics/analysis/multiscale.py.
"""
from __future__ import annotations

import csv
import itertools
import math

import numpy as np

from gear_dynamics.cli._toolkit import emit, output_prefix
from gear_dynamics.errors import ConfigError

FACTORS = ("g_d", "g_v", "tau_d", "tau_v", "f", "kappa", "zeta")


def register(sub) -> None:
    s = sub.add_parser("multiscale", help="multiple-scales primary resonance a(sigma) with delayed feedback",
                       description=__doc__.split("\n\n")[0])
    s.add_argument("--zeta", default="0.05", help="mesh damping ratio zeta_1 (list allowed)")
    s.add_argument("--rho1", type=float, default=1.0, help="linear coefficient of f(x)")
    s.add_argument("--rho2", type=float, default=0.05, help="cubic coefficient of f(x)")
    s.add_argument("--f0", type=float, default=0.0, help="static load")
    s.add_argument("--f", default="0.01", help="dynamic load amplitude (list allowed)")
    s.add_argument("--kappa", default="0.0", help="stiffness ripple amplitude (list allowed)")
    s.add_argument("--cos-alpha", type=float, default=1.0, help="cos(alpha_n)")
    s.add_argument("--g-d", default="0", help="displacement gains (list)")
    s.add_argument("--g-v", default="0", help="velocity gains (list)")
    s.add_argument("--tau-d", default="0", help="displacement delays (list; T/n allowed)")
    s.add_argument("--tau-v", default="0", help="velocity delays (list; T/n allowed)")
    s.add_argument("--points", type=int, default=400, help="points per curve branch")
    s.add_argument("--output", default="multiscale", metavar="PREFIX")
    s.add_argument("--json", action="store_true")
    s.set_defaults(run=run)


def _list(text: str, name: str, period: float) -> list[float]:
    out = []
    for item in str(text).split(","):
        item = item.strip()
        try:
            if item.upper().startswith("T/"):
                out.append(period / float(item[2:]))
            else:
                out.append(float(item))
        except ValueError:
            raise ConfigError("multiscale", "--" + name.replace("_", "-"), text,
                              "comma-separated numbers (delays also as T/n)") from None
        if not math.isfinite(out[-1]):
            raise ConfigError("multiscale", "--" + name.replace("_", "-"), text, "finite numbers")
    return out


def run(args) -> int:
    from gear_dynamics.analysis.multiscale import PrimaryResonance
    base = PrimaryResonance(rho1=args.rho1, rho2=args.rho2, f0=args.f0, cos_alpha=args.cos_alpha)
    if not (args.rho1 > 0 and args.cos_alpha > 0):
        raise ConfigError("multiscale", "--rho1/--cos-alpha", (args.rho1, args.cos_alpha), "both > 0")
    period = 2 * math.pi / base.omega0()
    lists = {k: _list(getattr(args, k), k, period) for k in FACTORS}
    varied = [k for k in FACTORS if len(lists[k]) > 1]
    curves, rows, peaks = [], [], []
    for combo in itertools.product(*(lists[k] for k in FACTORS)):
        p = base.with_(**dict(zip(FACTORS, combo)))
        label = ", ".join(f"{k}={v:.4g}" for k, v in zip(FACTORS, combo) if k in varied) or "base"
        try:
            c = p.curve(args.points)
        except ValueError as exc:
            peaks.append({"label": label, "bounded": False, "mu": p.mu(), "reason": str(exc)})
            continue
        s_peak, a_peak = p.peak()
        curves.append((label, c))
        peaks.append({"label": label, "bounded": True, "sigma_peak": s_peak, "a_peak": a_peak, "mu": p.mu(),
                      "nu": p.nu(), "backbone": p.backbone(), "omega0": p.omega0(),
                      "unstable_fraction": float(np.mean(~c.stable))})
        rows += [(label, s, a, int(st)) for s, a, st in zip(c.sigma, c.a, c.stable)]
    prefix = output_prefix(args.output)
    with open(prefix.with_suffix(".csv"), "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["curve", "sigma", "a", "stable"])
        w.writerows([(lab, repr(float(s)), repr(float(a)), st) for lab, s, a, st in rows])
    np.savez_compressed(prefix.with_suffix(".npz"), labels=np.array([c[0] for c in curves]),
                        **{f"sigma_{i}": c.sigma for i, (_, c) in enumerate(curves)},
                        **{f"a_{i}": c.a for i, (_, c) in enumerate(curves)},
                        **{f"stable_{i}": c.stable for i, (_, c) in enumerate(curves)})
    plot_curves(curves, prefix.with_suffix(".png"))
    summary = {"command": "multiscale", "curves": peaks,
               "files": {k: str(prefix.with_suffix("." + k)) for k in ("csv", "npz", "png")}}
    lines = [f"{len(curves)} response curves (w0 = {base.omega0():.6g}, T = {period:.6g})"]
    for pk in peaks:
        if pk["bounded"]:
            lines.append(f"  {pk['label']}: peak a = {pk['a_peak']:.5g} at sigma = {pk['sigma_peak']:+.5g} "
                         f"(mu {pk['mu']:.4g}, nu {pk['nu']:+.4g}), unstable {100 * pk['unstable_fraction']:.0f} %")
        else:
            lines.append(f"  {pk['label']}: no bounded response (mu = {pk['mu']:.4g} <= 0)")
    emit(args, summary, lines)
    return 0


def split_by_stability(y, stable):
    """(y where stable, y where unstable), NaN elsewhere; each keeps the points where the stability changes
    so the solid and dashed pieces join."""
    y = np.asarray(y, float)
    st = np.asarray(stable, bool)
    edge = np.zeros(len(st), bool)
    edge[1:] |= st[1:] != st[:-1]
    edge[:-1] |= st[1:] != st[:-1]
    return np.where(st | edge, y, np.nan), np.where(~st | edge, y, np.nan)


def plot_curves(curves, path, title: str = "primary resonance (multiple scales): stable solid, unstable dashed"):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.8, 4.2), dpi=110)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (label, c) in enumerate(curves):
        col = colors[i % len(colors)]
        stable, unstable = split_by_stability(c.a, c.stable)
        ax.plot(c.sigma, stable, "-", color=col, lw=1.2, label=label)
        ax.plot(c.sigma, unstable, "--", color=col, lw=1.2)
    ax.set_xlabel("detuning sigma = w - w0")
    ax.set_ylabel("amplitude a")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
