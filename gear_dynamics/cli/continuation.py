"""``gear-dynamics continuation``: periodic orbits of period nT followed in one parameter, with Floquet stability.

    gear-dynamics continuation gear_pair --parameter meshes[0].phase.frequency --from 1.2 --to 0.6
    gear-dynamics continuation gear_pair --parameter meshes[0].phase.frequency --from 2.2 --to 1.8 \\
        --period-multiple 2 --set meshes[0].stiffness.harmonics[0].amplitude=0.3
    gear-dynamics continuation hypoid_axle --set drives[pinion_torque].mode=speed \
        --parameter drives[pinion_torque].value --from 120 --to 250     # pinion speed-driven (rad/s)

Shooting with Newton on the flow map, pseudo-arclength steps, multipliers from the
monodromy (gear_dynamics/analysis/continuation.py). Writes PREFIX.npz, PREFIX.csv and
PREFIX.png (DTE max against the parameter, stable solid, unstable dashed, folds / period
doublings / Neimark-Sacker points marked); ``--json`` lists the bifurcations.
"""
from __future__ import annotations

import csv

import numpy as np

from gear_dynamics.cli._toolkit import add_model_arguments, emit, model_from_args, output_prefix, positive, progress_bar


def register(sub) -> None:
    s = sub.add_parser("continuation", help="periodic branches by shooting + pseudo-arclength, Floquet stability",
                       description=__doc__.split("\n\n")[0])
    add_model_arguments(s)
    s.add_argument("--parameter", required=True, metavar="PATH", help="continuation parameter (path in the model)")
    s.add_argument("--from", dest="start", type=float, required=True, help="start value")
    s.add_argument("--to", dest="stop", type=float, required=True, help="end value")
    s.add_argument("--period-multiple", type=int, default=1, help="n: orbits of period n x the mesh period")
    s.add_argument("--steps-per-period", type=int, default=128, help="RK4 steps per mesh period")
    s.add_argument("--settle", type=int, default=300, help="flow-map iterations before the first Newton solve")
    s.add_argument("--ds", type=float, default=0.05, help="first step in scaled arclength")
    s.add_argument("--ds-max", type=float, default=0.3)
    s.add_argument("--max-points", type=int, default=300)
    s.add_argument("--mesh", default=None, help="mesh whose DTE range is plotted (default: the first)")
    s.add_argument("--output", default="continuation", metavar="PREFIX", help="PREFIX.npz/.csv/.png")
    s.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(run=run)


def run(args) -> int:
    from gear_dynamics.analysis.continuation import continue_branch, plot_branches
    from gear_dynamics.analysis.floquet import ModelFlow
    for name in ("period_multiple", "steps_per_period", "max_points"):
        positive("--" + name.replace("_", "-"), getattr(args, name), integer=True)
    positive("--ds", args.ds)
    data, source, _ = model_from_args(args)
    flow = ModelFlow(data, source, args.parameter, steps_per_period=args.steps_per_period,
                     period_multiple=args.period_multiple)
    bar = progress_bar(not args.quiet, args.max_points, "continuation", "point")
    br = continue_branch(flow, flow.initial(args.start), args.start, args.stop, ds=args.ds, ds_max=args.ds_max,
                         max_points=args.max_points, settle=args.settle,
                         progress=(lambda n, p: bar.update(1)) if bar else None)
    if bar:
        bar.close()
    rng = np.array([flow.dte_range(q.x, q.p, args.mesh) for q in br.points])
    prefix = output_prefix(args.output)
    mu = np.array([q.multipliers for q in br.points])
    np.savez_compressed(prefix.with_suffix(".npz"), parameter=np.array(args.parameter), p=br.p, x=br.x,
                        multipliers=mu, stable=br.stable, dte_max=rng[:, 0], dte_min=rng[:, 1],
                        state_names=np.array(flow.state_names), period_multiple=args.period_multiple)
    with open(prefix.with_suffix(".csv"), "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([args.parameter, "stable", "max_abs_multiplier", "dte_max", "dte_min", *flow.state_names])
        for q, r in zip(br.points, rng):
            w.writerow([repr(q.p), int(q.stable), repr(float(np.max(np.abs(q.multipliers)))), repr(r[0]),
                        repr(r[1]), *(repr(v) for v in q.x)])
    plot_branches([br], prefix.with_suffix(".png"), labels=[f"period-{args.period_multiple} branch"],
                  ylabel="max DTE over the orbit", xlabel=args.parameter, amplitudes=[rng[:, 0]],
                  title=f"{flow.source.split('/')[-1]}: continuation in {args.parameter}")
    bifs = [{"kind": b.kind, "parameter": b.p, "multiplier": [b.multiplier.real, b.multiplier.imag]}
            for b in br.bifurcations]
    summary = {"command": "continuation", "model": source, "parameter": args.parameter, "points": len(br.points),
               "range": [float(br.p.min()), float(br.p.max())], "stable_points": int(br.stable.sum()),
               "bifurcations": bifs, "period": br.period, "period_multiple": args.period_multiple,
               "files": {k: str(prefix.with_suffix("." + k)) for k in ("npz", "csv", "png")}}
    lines = [f"{len(br.points)} orbits from {args.parameter} = {br.p[0]:.6g} to {br.p[-1]:.6g} "
             f"({int(br.stable.sum())} stable)"]
    lines += [f"  {b['kind']} at {b['parameter']:.6g} (multiplier {complex(*b['multiplier']):.4g})" for b in bifs]
    emit(args, summary, lines)
    return 0
