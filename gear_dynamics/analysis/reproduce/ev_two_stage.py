"""``reproduce ev-two-stage``: the EV two-stage transmission with delayed feedback, its studies."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from gear_dynamics.analysis.model_path import compiled_with, model_data
from gear_dynamics.analysis.reproduce.report import Report
from gear_dynamics.analysis.sweep import SweepSettings, run_sweep


def run(out: Path, client, progress, quick) -> Report:
    from gear_dynamics.analysis.multiscale import PrimaryResonance
    from gear_dynamics.cli.multiscale import plot_curves
    rep = Report("ev-two-stage",
                 "EV two-stage transmission with delayed feedback: the paper's studies with our engine")
    # Table 1 values the multi-scale section uses (dimensionless, stage 1): zeta_1, the ripple kappa,
    # f0 and f; rho2 is the paper's cubic stand-in for the backlash function, which it does not give.
    data, source = model_data("ev_two_stage")
    # stage 1 damping: coefficient 2 zeta_1 in the dimensionless model (table 1: zeta_1 = 0.05)
    zeta = 0.5 * float(data["meshes"][0]["damping"]["coefficient"])
    base = PrimaryResonance(zeta=zeta, rho2=0.05, f0=0.0, f=0.05, kappa=0.0)
    T = 2 * math.pi / base.omega0()
    tau = T / 9
    gd = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)
    gv = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)
    fl = (0.02, 0.05, 0.08, 0.1)
    rows_d, curves_d = [], []
    for g in gd:
        p = base.with_(g_d=g, tau_d=tau)
        s, a = p.peak()
        rows_d.append((g, s, a, p.mu(), p.nu()))
        curves_d.append((f"g_d={g:g}", p.curve(300)))
    rows_v, curves_v = [], []
    for g in gv:
        p = base.with_(g_v=g, tau_v=tau)
        s, a = p.peak()
        rows_v.append((g, s, a, p.mu(), p.nu()))
        if p.mu() > 0:
            curves_v.append((f"g_v={g:g}", p.curve(300)))
    rows_f = []
    for f in fl:
        p = base.with_(f=f)
        rows_f.append((f, *p.peak()))
    plot_curves(curves_d, out / "ev_two_stage_gd.png", "EV multiple scales: displacement gain g_d, tau_d = T/9")
    plot_curves(curves_v, out / "ev_two_stage_gv.png", "EV multiple scales: velocity gain g_v, tau_v = T/9")
    rep.figures += ["ev_two_stage_gd.png", "ev_two_stage_gv.png"]

    def table(rows):
        return "\n".join(f"| {g:g} | {s:+.4f} | {a:.4f} | {mu:.4f} | {nu:+.4f} |" if math.isfinite(a)
                         else f"| {g:g} | - | unbounded | {mu:.4f} | {nu:+.4f} |" for g, s, a, mu, nu in rows)
    a_d = [r[2] for r in rows_d]
    a_v = [r[2] for r in rows_v]
    trend_d = "increases then decreases" if np.argmax(a_d) not in (0, len(a_d) - 1) else \
        ("decreases monotonically" if a_d[0] > a_d[-1] else "increases monotonically")
    finite_v = [a for a in a_v if math.isfinite(a)]
    g_lost = next((g for g, a in zip(gv, a_v) if not math.isfinite(a)), None)
    trend_v = ("increases monotonically" if all(np.diff(finite_v) > 0) else "not monotonic") + \
        (f", then no bounded response from g_v = {g_lost:g} (mu <= 0: the equilibrium itself is unstable, "
         f"g_v > 2 zeta_1 / cos(w0 tau_v) = {2 * zeta / math.cos(2 * math.pi / 9):.3f})"
         if g_lost is not None else "")
    proportional = bool(np.allclose(np.array([a for f, s, a in rows_f]) / np.array(fl), rows_f[0][2] / fl[0]))
    rep.numbers["g_d_peaks"] = rows_d
    rep.numbers["g_v_peaks"] = rows_v
    rep.add("Multiple scales: table 4's trends (the multi-scale section)", f"""
Our derivation of the primary resonance of the controlled stage-1 equation
(`gear_dynamics/analysis/multiscale.py`, checked against direct integration of the delayed equation
and against the engine's own `feedback:` section in test/test_toolkit_multiscale.py). Values:
zeta_1 = {zeta:g} (the model's stage-1 damping ratio), cos(alpha_n) = 1, rho1 = 1, rho2 = {base.rho2:g}
(chosen: the paper replaces the backlash function by rho1 x + rho2 x^3 without giving rho2), f = {base.f:g},
f0 = 0, delays tau_d = tau_v = T/9 (table 4) with T = 2 pi / w0 = {T:.4f}. The expansion assumes
small gains; at g_d = 0.5 the shift nu is already 0.19 of w0, so the upper rows are the first-order
trend, not a quantitative prediction.

Displacement gain (peak of a(sigma), its detuning, the effective damping mu and frequency shift nu):

| g_d | sigma_peak | a_peak | mu | nu |
|---|---|---|---|---|
{table(rows_d)}

Velocity gain:

| g_v | sigma_peak | a_peak | mu | nu |
|---|---|---|---|---|
{table(rows_v)}

Load fluctuation: peak amplitude {', '.join(f'{a:.4f} at f = {f:g}' for f, s, a in rows_f)}
(proportional to f: {'yes' if proportional else 'no'}).

| table 4 | paper | ours |
|---|---|---|
| g_d 0-0.5 | increases then decreases, optimum near 0.3 | {trend_d} (peak amplitude {a_d[0]:.4f} -> {a_d[-1]:.4f}) |
| g_v 0-0.5 | monotonically increases the amplitude | {trend_v} |
| f 0-0.1 | directly proportional to the resonance peak | proportional (F / (2 w0 mu)) |

![g_d](ev_two_stage_gd.png) ![g_v](ev_two_stage_gv.png)

Why the g_d trend differs: at first order a delayed displacement gain enters the damping only through
g_d sin(w0 tau_d) / (2 w0) (positive for tau_d = T/9: it adds damping) and shifts the resonance by
-g_d cos(w0 tau_d) / (2 w0); the peak amplitude F / (2 w0 mu) then falls monotonically with g_d. An
optimum inside 0-0.5 needs an effect beyond first order or the paper's printed W2 sign (its W2 has
+g_d cos(w0 tau_d) / (2 w0), which shifts the resonance the wrong way for a positive gain on the right-hand
side; `multiscale.paper_form` keeps that form for comparison) and its stability inequality's
12 rho2 a^2 where the Jacobian gives 9 rho2 a^2.
""")
    _ev_table2(rep, data, source, out, client, progress, quick)
    return rep


EV_TABLE2_STAGE1 = {"stable": [(0.20, 0.23), (0.26, 0.32), (0.48, 0.52)], "unstable": [(0.23, 0.25), (0.32, 0.48)]}


EV_TABLE2_STAGE2 = {"stable": [(0.40, 0.52), (0.70, 1.02), (1.08, math.inf)], "unstable": [(0.53, 0.70)]}


def _ev_paper(spans, w):
    for kind, ranges in spans.items():
        if any(a <= w <= b for a, b in ranges):
            return kind
    return "-"


def _ev_rows(ws, spans, speed_runs, time_runs):
    """Table rows for one pair: per w_e the paper's class, ours in both forms (up / down), and the counts
    of agreement (both directions, at least one) per form."""
    from gear_dynamics.analysis.sweep import VERDICTS

    def both(pu, pd):
        return VERDICTS[pu.verdict] if pu.verdict == pd.verdict else f"{VERDICTS[pu.verdict]} / {VERDICTS[pd.verdict]}"

    def cells(pu, pd):
        off = pu.contact_fraction[1] + pu.contact_fraction[2]
        return (f"{both(pu, pd)} | {pu.period} / {pd.period} | {pu.zero_one_k:.2f} / {pd.zero_one_k:.2f} | "
                f"{off:.2f}")
    lines, counts = [], {"speed": [0, 0, 0], "time": [0, 0, 0]}    # both agree, one agrees, directions differ
    for w in ws:
        w = round(float(w), 4)
        ref = _ev_paper(spans, w)
        row = [f"{w:.2f}", ref]
        for form, runs in (("speed", speed_runs), ("time", time_runs)):
            pu, pd = runs[0][w], runs[1][w]
            verdicts = (VERDICTS[pu.verdict], VERDICTS[pd.verdict])
            counts[form][0] += int(ref != "-" and verdicts[0] == verdicts[1] == ref)
            counts[form][1] += int(ref != "-" and ref in verdicts)
            counts[form][2] += int(verdicts[0] != verdicts[1])
            row.append(cells(pu, pd))
        lines.append("| " + " | ".join(row) + " |")
    return lines, counts, sum(1 for w in ws if _ev_paper(spans, round(float(w), 4)) != "-")


def _ev_table2(rep, data, source, out, client, progress, quick):
    """Table 2 (both pairs) and the damping study with the 30-DOF model: the rotor speed prescribed, and
    the paper's own form (K_m(t), the rotor torque-driven)."""
    from gear_dynamics.analysis.sweep import VERDICTS, plot_bifurcation
    from gear_dynamics.model.timing import mesh_frequency
    w_ref, v_ref = 0.26, 0.013               # the model file's rigid-rolling rotor speed is for w = 0.26
    step = 0.04 if quick else 0.02
    speed = (("drives[motor].mode", "speed"),)
    pairs = (("first", "stage1", np.round(np.arange(0.20, 0.52 + 1e-9, step), 4), EV_TABLE2_STAGE1),
             ("second", "stage2", np.round(np.arange(0.40, 1.12 + 1e-9, step), 4), EV_TABLE2_STAGE2))
    model = compiled_with(data, source)
    y0 = model.initial_state()
    ratio = mesh_frequency(model, y0, mesh="stage2") / mesh_frequency(model, y0, mesh="stage1")
    tables = {}
    for pair, mesh, ws, spans in pairs:
        # the same step for both pairs: 384 per stage-1 mesh period, so 384 / ratio per stage-2 period
        steps = 384 if mesh == "stage1" else int(round(384 / ratio))
        st = SweepSettings("drives[motor].value", tuple(float(w) * v_ref / w_ref for w in ws), "both", True, 300,
                           100, steps, mesh=mesh, overrides=speed)
        res = run_sweep(data, source, st, client=client, progress=progress)
        name = "ev_two_stage_table2" + ("" if pair == "first" else "_pair2")
        plot_bifurcation(res, out / f"{name}.png", xscale=w_ref / v_ref, xlabel="w_e (stage-1 mesh)",
                         title=f"ev_two_stage: {mesh} DTE over w_e, up and down (speed prescribed)")
        # the paper's own form: K_m(t), the meshes periodic in time at w_e and the stage-2 mesh at
        # its rigid-rolling share of it, the rotor torque-driven as in the model file
        res_t = _ev_time_periodic_sweep(data, source, ws, ratio, mesh, steps, client, progress)
        plot_bifurcation(res_t, out / f"{name}_time.png", xlabel="w_e (stage-1 mesh)",
                         title=f"ev_two_stage: {mesh} DTE over w_e, up and down (K_m(t), rotor torque-driven)")
        rep.figures += [f"{name}.png", f"{name}_time.png"]
        speed_runs = [{round(p.value * w_ref / v_ref, 4): p for p in res.direction(sg)} for sg in (1, -1)]
        time_runs = [{round(p.value, 4): p for p in res_t.direction(sg)} for sg in (1, -1)]
        tables[pair] = (ws, name, *_ev_rows(ws, spans, speed_runs, time_runs))
        rep.numbers[f"table2_{pair}_pair_max_off_flank"] = max(
            p.contact_fraction[1] + p.contact_fraction[2] for r in (res, res_t) for p in r.points)
    # damping study: zeta_1 0.03 -> 0.13 at a w the paper calls chaotic
    w_d = 0.34
    zrows = []
    for z in (0.03, 0.13):
        sz = SweepSettings("drives[motor].value", (w_d * v_ref / w_ref,), "forward", False, 300, 100, 384,
                           mesh="stage1", overrides=speed + (("meshes[stage1].damping.coefficient", 2 * z),))
        p = run_sweep(data, source, sz, client=client, progress=progress).points[0]
        zrows.append(f"| {z:g} | {VERDICTS[p.verdict]} | {p.period} | {p.zero_one_k:.2f} | {p.reason} |")
    for pair, (_, _, _, counts, n_ref) in tables.items():
        rep.numbers[f"table2_{pair}_pair_agreement"] = {"points": n_ref, "speed_prescribed": counts["speed"],
                                                        "time_periodic": counts["time"]}
    header = ("| w_e | table 2 | speed prescribed: ours (up / down) | period | 0-1 K | off the drive flank | "
              "K_m(t): ours | period | 0-1 K | off |\n|---|---|---|---|---|---|---|---|---|---|")

    def section(pair):
        ws, name, lines, counts, n_ref = tables[pair]
        return f"""{header}
{chr(10).join(lines)}

Where the paper classifies the point ({n_ref} points): speed prescribed, both directions agree with
table 2 at {counts['speed'][0]}, at least one direction at {counts['speed'][1]}; K_m(t) with the rotor
torque-driven, both at {counts['time'][0]}, at least one at {counts['time'][1]}. The two directions
differ at {counts['speed'][2]} (speed prescribed) and {counts['time'][2]} (K_m(t)) of the {len(ws)} speeds:
there a stable and an unstable response coexist, and which one a run finds depends on where it comes
from, which a table of one verdict per speed cannot show.

![{pair} pair, speed prescribed]({name}.png)

![{pair} pair, K_m(t)]({name}_time.png)
"""
    ws1 = tables["first"][0]
    ws2 = tables["second"][0]
    rep.add("Table 2, both pairs, and the damping study (30-DOF model)", f"""
Two forms of `ev_two_stage`, each swept over w_e every {step:g} (first pair {ws1[0]:.2f}-{ws1[-1]:.2f},
second pair {ws2[0]:.2f}-{ws2[-1]:.2f}), 384 RK4 steps per stage-1 mesh period (the model's solver
setting, for both pairs), 300 periods of the pair's mesh as transient and 100 recorded, state carried
up and down; per point the verdict, the Poincare period (in the pair's own mesh cycles: for the first
pair the stage-2 mesh runs at w/3, so a regular response is period 3), 0-1 K (up / down) and the
fraction of time the pair's teeth leave the drive flank.

- Speed prescribed: the motor speed at w_e / 0.26 times the model file's rigid-rolling speed (the file's
  initial speeds scaled with it). A choice that removes the rotor's torsional freedom.
- K_m(t), the paper's own form: both meshes periodic in time (`phase: {{frequency}}`), stage 1 at w_e and
  stage 2 at {ratio:.6g} w_e (its rigid-rolling share, from the file's initial speeds), the rotor
  torque-driven as in the model file, so it keeps its freedom and the mean speed no longer sets the
  excitation.

### First pair (stage 1)

{section("first")}
### Second pair (stage 2; the paper: periodic 0.40-0.52, 0.70-1.02 and above 1.08, chaotic 0.53-0.70)

{section("second")}
The second pair's teeth leave the drive flank at most {rep.numbers['table2_second_pair_max_off_flank']:.3f}
of the time anywhere in these two sweeps: the stage-2 mesh (its stiffness from the geometry that gives
table 1's kappa_2 and f0_2, docs/models/ev_two_stage.md) keeps contact; where the paper finds chaos
(0.53-0.70) both forms give periodic responses here, and the irregular points found elsewhere (0-1 K
near 1) arise without stage-2 contact loss. w_e is read here as the paper writes it for both pairs,
the motor's excitation frequency (the stage-1 mesh; stage 2 then meshes at w_e / 3); read as the
second pair's own mesh frequency, its intervals would sit at three times these motor speeds, which
are not swept.

### Damping study

At w_e = {w_d} (inside the paper's unstable 0.32-0.48), speed prescribed: stage-1 damping ratio zeta_1
set through the line coefficient 2 zeta_1 (paper: 0.03 -> 0.13 takes the chaotic response to periodic):

| zeta_1 | verdict | period | 0-1 K | reason |
|---|---|---|---|---|
{chr(10).join(zrows)}

Which of these are robust: the verdicts and periods of periodic points, and the contact fractions;
the chaotic points' Poincare clouds, K values near 0.5 and the exact interval edges depend on the
machine (a table-2 row rerun elsewhere gave other spreads) and on the sweep's step.
""")


def _ev_time_periodic_sweep(data, source, ws, ratio, mesh, steps, client, progress):
    """Table 2's sweep in the paper's form: meshes with ``phase: {frequency}`` (stage 1 at w_e, stage 2 at
    ``ratio`` w_e), the rotor torque-driven; analysed on ``mesh`` at ``steps`` per its period."""
    import copy
    timed = copy.deepcopy(data)
    for m in timed["meshes"]:
        m["phase"] = {"frequency": 1.0}                    # set per point: the parameter and its link
    st = SweepSettings("meshes[stage1].phase.frequency", tuple(float(w) for w in ws), "both", True, 300, 100, steps,
                       mesh=mesh, linked=(("meshes[stage2].phase.frequency", (0.0, 10.0), (0.0, 10.0 * ratio)),))
    return run_sweep(timed, source, st, client=client, progress=progress)

