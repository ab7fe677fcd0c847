"""``reproduce amt-two-speed``: the AMT two-speed helical pair's studies."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from gear_dynamics.analysis.model_path import model_data
from gear_dynamics.analysis.reproduce.report import Report, bands, fmt_bands
from gear_dynamics.analysis.sweep import SweepSettings, run_sweep

AMT_PAPER_PEAKS = {   # the paper's table: (xi, k01) -> [(omega, max U_y1)]
    (0.08, 2.229e8): [(0.2528, 4.41), (0.4646, 3.26), (0.6653, 3.14)],
    (0.12, 2.229e8): [(0.2620, 2.02), (0.5055, 2.35), (0.6932, 1.83)],
    (0.08, 4e8): [(0.2713, 2.91), (0.4962, 3.34), (0.7025, 2.21)],
}
AMT_PAPER_UY2 = {0.04: 0.5182, 0.08: 0.6458, 0.158: 0.7931}


SHAFT_FACTORS = (0.5, 1.0, 2.0)


def _shafts_scaled(data, factor) -> tuple:
    """Overrides scaling every element of every coupling's stiffness and damping matrix by ``factor``."""
    out = []
    for c in data["couplings"]:
        for key in ("stiffness_matrix", "damping_matrix"):
            for i, row in enumerate(c.get(key) or ()):
                for j, v in enumerate(row):
                    out.append((f"couplings[{c['name']}].{key}[{i}][{j}]", float(v) * factor))
    return tuple(out)


def _peaks(x, y, n=3):
    """The n largest local maxima of y(x) (ends excluded), in x order."""
    idx = [i for i in range(1, len(y) - 1) if y[i] >= y[i - 1] and y[i] >= y[i + 1]]
    idx = sorted(sorted(idx, key=lambda i: -y[i])[:n])
    return [(float(x[i]), float(y[i])) for i in idx]


def run(out: Path, client, progress, quick) -> Report:
    rep = Report("amt-two-speed", "AMT two-speed helical pair: the paper's studies with our engine")
    data, source = model_data("amt_two_speed")
    bodies = {b["name"]: b for b in data["bodies"]}
    first = data["meshes"][0]
    i_m, i_4 = float(bodies["input"]["inertia"]), float(bodies["gear4"]["inertia"])
    r1, r4 = float(bodies["gear1"]["base_radius"]), float(bodies["gear4"]["base_radius"])
    b, z1 = float(first["backlash_half"]), int(first["teeth_pinion"])
    k01, c01 = float(first["stiffness"]["mean"]), float(first["damping"]["coefficient"])
    xi0 = 0.08                                    # the model file's damping is 2 xi sqrt(...) with xi = 0.08

    def w0(k):
        """The paper's reference frequency sqrt(k01 / m_e) (m_e of its damping formula), rad/s."""
        return math.sqrt(k * (r1 ** 2 / i_m + r4 ** 2 / i_4))

    def motor(omegas, k):
        return tuple(float(o) * w0(k) / z1 for o in omegas)

    speed = (("drives[motor].mode", "speed"),)
    max_dt = 1e-5                                 # the 17.7 kHz axial mode needs RK4 dt < 2.5e-5 s
    from gear_dynamics.analysis.sweep import plot_bifurcation
    step = 0.05 if quick else 0.02
    omegas = np.round(np.arange(0.10, 1.0 + 1e-9, step), 4)

    def sweep(k, xi, direction="forward", mesh=None, values=None, carry=True, shafts=1.0):
        vals = motor(omegas if values is None else values, k)
        ov = speed + (("meshes[first].stiffness.mean", k), ("meshes[first].damping.coefficient",
                                                             c01 * xi / xi0 * math.sqrt(k / k01)))
        ov += _shafts_scaled(data, shafts) if shafts != 1.0 else ()
        st = SweepSettings("drives[motor].value", vals, direction, carry, 300, 100, 64, mesh=mesh, overrides=ov,
                           max_dt=max_dt)
        return run_sweep(data, source, st, client=client, progress=progress)

    def u_y(res, sign, k):
        pts = sorted(res.direction(sign), key=lambda p: p.value)
        om = np.array([p.value * z1 / w0(k) for p in pts])
        return om, np.array([p.dte_max / b for p in pts]), np.array([p.dte_min / b for p in pts]), pts

    base = sweep(k01, 0.08, "both")
    plot_bifurcation(base, out / "amt_two_speed_first.png", xscale=z1 / w0(k01), xlabel="omega = z1 w_m / w0",
                     title="amt_two_speed: loaded pair (first), DTE (m) over omega, up and down")
    rep.figures.append("amt_two_speed_first.png")
    om, umax, umin, pts = u_y(base, 1, k01)
    omd, umaxd, umind, ptsd = u_y(base, -1, k01)
    sep_up = [p.contact_fraction[1] + p.contact_fraction[2] > 0 for p in pts]
    chaos_up = [p.verdict == 2 for p in pts]
    chaos_down = [p.verdict == 2 for p in ptsd]
    periods = sorted({p.period for p in pts})

    # peak table: xi and k01 variants (forward sweeps)
    rows = []
    for (xi, k), paper in AMT_PAPER_PEAKS.items():
        res = base if (xi, k) == (0.08, k01) else sweep(k, xi)
        o, mx, _, _ = u_y(res, 1, k)
        ours = _peaks(o, mx)
        rows.append((xi, k, paper, ours))

    # grazing: the first omega where the loaded pair leaves its flank, fine steps
    fine = np.round(np.arange(0.150, 0.180 + 1e-9, 0.003 if quick else 0.0015), 4)
    graze = sweep(k01, 0.08, values=fine)
    of, _, _, pf = u_y(graze, 1, k01)
    lost = [o for o, p in zip(of, pf) if p.contact_fraction[1] + p.contact_fraction[2] > 0]
    graze_at = f"{lost[0]:.4f}" if lost else f"none in {fine[0]:.3f}-{fine[-1]:.3f}"

    # unloaded pair's U_y2 maxima
    uy2 = sweep(k01, 0.08, mesh="second", values=tuple(AMT_PAPER_UY2), carry=False)
    o2, m2, _, _ = u_y(uy2, 1, k01)

    # the chosen shafts: every shaft's stiffness and damping matrix scaled (the paper gives no shaft data)
    shaft_rows = []
    for f in SHAFT_FACTORS:
        res = base if f == 1.0 else sweep(k01, 0.08, shafts=f)
        o, mx, _, pf = u_y(res, 1, k01)
        lost_f = bands(o, [p.contact_fraction[1] + p.contact_fraction[2] > 0 for p in pf])
        u2 = m2 if f == 1.0 else u_y(sweep(k01, 0.08, mesh="second", values=tuple(AMT_PAPER_UY2), carry=False,
                                           shafts=f), 1, k01)[1]
        shaft_rows.append((f, _peaks(o, mx), lost_f, u2))
    rep.numbers["shafts"] = [{"factor": f, "peaks": pk, "contact_loss": lo, "u_y2": list(u2)}
                             for f, pk, lo, u2 in shaft_rows]

    rep.numbers.update({"w0_rad_s": w0(k01), "peaks": [(r[0], r[1], r[3]) for r in rows],
                        "grazing": graze_at, "u_y2": list(zip(o2.tolist(), m2.tolist()))})
    big = [max((u for _, u in ours), default=math.nan) for _, _, _, ours in rows]
    peak_rows = "\n".join(
        f"| xi = {xi:g}, k01 = {k:.4g} N/m | " + ", ".join(f"{o:.4f}: {u:.2f}" for o, u in paper) + " | "
        + (", ".join(f"{o:.3f}: {u:.2f}" for o, u in ours) or "no interior maximum") + " |"
        for xi, k, paper, ours in rows)
    uy2_rows = "\n".join(f"| {o:.3f} | {AMT_PAPER_UY2[round(o, 3)]:.4f} | {u:.4f} |" for o, u in zip(o2, m2))
    rep.add("The U_y1 bifurcation over omega, peaks, grazing (loaded pair 1-4)", f"""
omega = z1 w_m / w0 with w0 = sqrt(k01 (r1^2 / I_m + r4^2 / I_4)) = {w0(k01):.1f} rad/s (the paper's k0 / m_e of
its damping formula; the paper does not say which natural frequency it uses), U_y1 = DTE / b with
b = {b:g} m. Motor speed prescribed (`drives[motor].mode = speed`), omega {omegas[0]:g}-{omegas[-1]:g} every
{step:g}, 300 mesh periods of transient and 100 recorded, RK4 with at least 64 steps per mesh period and
dt <= {max_dt:g} s, state carried up and down.

Max U_y1 at the peaks (omega: max U_y1):

| parameters | paper | ours |
|---|---|---|
{peak_rows}

| | paper | ours |
|---|---|---|
| grazing (the pair first leaves its flank) | 0.1654-0.1673 | {graze_at} (steps of {fine[1] - fine[0]:.4f}) |
| contact loss, increasing omega | | {fmt_bands(bands(om, sep_up), '', 3)} |
| chaotic verdicts, increasing / decreasing | chaos after the grazing and past the 0.2528 peak | {
fmt_bands(bands(om, chaos_up), '', 3)} / {fmt_bands(bands(omd, chaos_down), '', 3)} |
| Poincare periods (increasing) | 1, 2, multi-period near 0.76-0.78 | {periods} (17: once a revolution) |

![first](amt_two_speed_first.png)

Where and why they differ: the peak frequencies and sizes depend on the coupled modes, which the
shafts set; the paper gives neither its shaft dimensions nor its normalisations, so the model's
shafts are chosen (docs/models/amt_two_speed.md) and the bands sit elsewhere. The trends can be
compared: in the paper xi 0.08 -> 0.12 lowers the largest peak from 4.41 to 2.35 and k01 2.229e8 -> 4e8
lowers it to 3.34; ours: {big[0]:.2f} -> {big[1]:.2f} and {big[0]:.2f} -> {big[2]:.2f}. The model shows no
grazing near 0.165: its pair stays on the drive flank there. Band edges of chaotic regions are machine
dependent; periodic bands and contact regimes are not.
""")
    uy2_omegas = ", ".join(f"{o:g}" for o in AMT_PAPER_UY2)
    shaft_table = "\n".join(
        f"| {f:g} | " + (", ".join(f"{o:.3f}: {u:.2f}" for o, u in pk) or "no interior maximum") + " | "
        + fmt_bands(lo, "", 3) + " | " + ", ".join(f"{u:.3f}" for u in u2) + " |" for f, pk, lo, u2 in shaft_rows)
    rep.add("How the chosen shafts move the result", f"""
The paper gives no shaft dimensions (docs/models/amt_two_speed.md says what is chosen), so every shaft's
stiffness and damping matrix (bending and bearings together) is scaled by a factor; for the bending part
alone x2 is a diameter 1.19 times the chosen one, x0.5 0.84 times. xi = 0.08, k01 = {k01:.4g} N/m, the
forward sweep as above:

| shafts x | max U_y1 at the peaks (omega: U_y1) | contact loss, increasing omega | max U_y2 at omega {uy2_omegas} |
|---|---|---|---|
{shaft_table}

The largest U_y1 peak sits at omega {" / ".join(f"{max(pk, key=lambda q: q[1])[0]:.3f}" if pk else "-"
                                               for _, pk, _, _ in shaft_rows)} with the shafts x {
" / ".join(f"{f:g}" for f in SHAFT_FACTORS)} (the paper: 0.2528):
the shafts place the peaks, which is why the peak table above cannot be matched without the paper's
shaft data. The unloaded pair's U_y2 maxima move with them too.
""")
    rep.add("The unloaded pair's U_y2 (pair 2-3)", f"""
Independent points (rigid rolling at each speed), same settings, mesh `second`:

| omega | paper max U_y2 | ours |
|---|---|---|
{uy2_rows}

The same size as the paper's; the paper's values rise with speed, ours {"rise" if np.all(np.diff(m2) > 0) else
"do not rise monotonically"} (at the lowest speed the idler's free flight across its backlash dominates:
it is separated most of the time, which a single maximum does not show).
""")
    return rep
