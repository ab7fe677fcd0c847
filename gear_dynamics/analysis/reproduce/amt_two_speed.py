"""``reproduce amt-two-speed``: the AMT two-speed helical pair's studies.

``run`` measures (``_measure``: the sweeps, into an :class:`AmtStudy`), then fills the document's
templates (the ``*_TEXT`` constants) with fields built from that study; tables are built by functions.
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple, TypedDict

import numpy as np

from gear_dynamics.analysis.model_path import ModelData, model_data
from gear_dynamics.analysis.reproduce.report import Report, bands, fmt_bands
from gear_dynamics.analysis.sweep import PointResult, SweepResult, SweepSettings, run_sweep

if TYPE_CHECKING:
    from distributed import Client

Overrides = tuple[tuple[str, object], ...]      # SweepSettings.overrides: ((path, value), ...)
Peak = tuple[float, float]                      # (omega, max U_y1) of a local maximum
# pair 2-3 at one speed: (max, min, mean of d / b, the line's (drive flank, separated, back flank) fractions)
Uy2Point = tuple[float, float, float, tuple[float, float, float]]

AMT_PAPER_PEAKS = {   # the paper's table: (xi, k01) -> [(omega, max U_y1)]
    (0.08, 2.229e8): [(0.2528, 4.41), (0.4646, 3.26), (0.6653, 3.14)],
    (0.12, 2.229e8): [(0.2620, 2.02), (0.5055, 2.35), (0.6932, 1.83)],
    (0.08, 4e8): [(0.2713, 2.91), (0.4962, 3.34), (0.7025, 2.21)],
}
AMT_PAPER_UY2 = {0.04: 0.5182, 0.08: 0.6458, 0.158: 0.7931}
# The paper's model has no idler drag: the model file's 0.1 N m on gear 3 (chosen, a flank for the idler
# to rest on) is set to 0 here and shown as a variant; the axial mesh error's sign (types.AxialError) as
# printed ("- e sin(b_b)") and consistent with the transverse line ("+ e sin(b_b)")
NO_DRAG: Overrides = (("loads[idler_drag].C0", 0.0),)
CONSISTENT: Overrides = (("meshes[first].axial_error", "consistent"), ("meshes[second].axial_error", "consistent"))
UY2_VARIANTS = (("paper's model: no idler drag, d_x as printed", NO_DRAG),
                ("no idler drag, d_x consistent (+ e sin b_b)", NO_DRAG + CONSISTENT),
                ("idler drag {drag:g} N m (the model file), d_x as printed", ()),
                ("idler drag {drag:g} N m, d_x consistent", CONSISTENT))
MAX_RECORD_PERIODS = 800      # the base sweep doubles a point's record while its verdict has not converged


SHAFT_FACTORS = (0.5, 1.0, 2.0)


def _shafts_scaled(data: ModelData, factor: float) -> tuple[tuple[str, float], ...]:
    """Overrides scaling every element of every coupling's stiffness and damping matrix by ``factor``."""
    out: list[tuple[str, float]] = []
    for c in data["couplings"]:
        for key in ("stiffness_matrix", "damping_matrix"):
            for i, row in enumerate(c.get(key) or ()):
                for j, v in enumerate(row):
                    out.append((f"couplings[{c['name']}].{key}[{i}][{j}]", float(v) * factor))
    return tuple(out)


def _peaks(x: np.ndarray, y: np.ndarray, n: int = 3) -> list[Peak]:
    """The n largest local maxima of y(x) (ends excluded), in x order."""
    idx = [i for i in range(1, len(y) - 1) if y[i] >= y[i - 1] and y[i] >= y[i + 1]]
    idx = sorted(sorted(idx, key=lambda i: -y[i])[:n])
    return [(float(x[i]), float(y[i])) for i in idx]


def _idler_started_at(data: ModelData, offset_b: float) -> ModelData:
    """The model data with the idler (gear 3) started ``offset_b`` half-backlashes further along pair 2-3's
    transverse line (its angle moved by -offset b / r3: d_y grows by offset b)."""
    import copy
    d = copy.deepcopy(data)
    r3 = float(next(bd for bd in d["bodies"] if bd["name"] == "gear3")["base_radius"])
    b2 = float(next(m for m in d["meshes"] if m["name"] == "second")["backlash_half"])
    ic = d["initial_conditions"]["gear3.theta"]
    ic["position"] = float(ic["position"]) - offset_b * b2 / r3
    return d


def _uy2_points(data: ModelData, source: str, motor_speeds: Sequence[float], overrides: Overrides, max_dt: float,
                offset_b: float = 0.0, line: int = 0) -> list[Uy2Point]:
    """Pair 2-3 at each motor speed, a fresh start with the idler offset: (max, min, mean of d / b, the
    line's contact fractions) of line ``line`` (0 transverse, 1 axial)."""
    from gear_dynamics.analysis.sweep import simulate_point
    d = _idler_started_at(data, offset_b)
    b2 = float(next(m for m in d["meshes"] if m["name"] == "second")["backlash_half"])
    out: list[Uy2Point] = []
    for v in motor_speeds:
        st = SweepSettings("drives[motor].value", (v,), "forward", False, 300, 100, 64, mesh="second", line=line,
                           overrides=overrides, max_dt=max_dt)
        p = simulate_point(d, source, st, v)[0]
        out.append((p.dte_max / b2, p.dte_min / b2, p.dte_mean / b2, p.contact_fraction))
    return out


IDLER_OFFSETS_B = (0.30, 0.35, 0.40, 0.45)     # the idler's start along pair 2-3's line, in b: the fit's grid


class IdlerFit(TypedDict):
    """_uy2_idler_start's fit of the idler's start offset (U_y2 points per AMT_PAPER_UY2 omega)."""
    offset_b: float                             # the fitted start offset, b
    free: list[Uy2Point]                        # consistent axial sign, no offset
    grid: list[tuple[float, list[Uy2Point]]]    # (offset, points) over IDLER_OFFSETS_B
    fitted: list[Uy2Point]                      # the fitted offset's points
    printed_axial: list[Uy2Point]               # the printed sign, the axial line
    printed_offset: list[Uy2Point]              # the printed sign started at the fitted offset
    fitted_error: list[float]                   # max U_y2 / the paper's - 1


def _uy2_idler_start(data: ModelData, source: str, motor_speeds: Sequence[float], speed: Overrides,
                     max_dt: float) -> IdlerFit:
    """Where the idler sits in its backlash: with the consistent axial sign both lines of pair 2-3 stay
    separated, the idler floats and U_y2 = its start offset + the swing the shafts drive; the offset is
    fitted to the paper's three maxima over IDLER_OFFSETS_B (the smallest largest error; each offset
    measured, since a contact the offset brings on pulls the idler back). With the printed sign the axial
    line touches and pulls the idler back (the offset does not survive)."""
    consistent, printed = speed + NO_DRAG + CONSISTENT, speed + NO_DRAG
    paper = np.array(list(AMT_PAPER_UY2.values()))
    free = _uy2_points(data, source, motor_speeds, consistent, max_dt)
    grid = [(off, _uy2_points(data, source, motor_speeds, consistent, max_dt, off)) for off in IDLER_OFFSETS_B]

    def worst(pts: list[Uy2Point]) -> float:
        return float(max(abs(q[0] / p_ - 1) for q, p_ in zip(pts, paper)))
    offset, fitted = min(grid, key=lambda g: worst(g[1]))
    printed_axial = _uy2_points(data, source, motor_speeds, printed, max_dt, 0.0, line=1)
    printed_offset = _uy2_points(data, source, motor_speeds, printed, max_dt, offset)
    return {"offset_b": offset, "free": free, "grid": grid, "fitted": fitted, "printed_axial": printed_axial,
            "printed_offset": printed_offset,
            "fitted_error": [float(q[0] / p_ - 1) for q, p_ in zip(fitted, paper)]}


IDLER_TEXT = """
**Where the idler sits in its backlash (measured).** Without drag nothing holds the idler's angle but pair
2-3's own contacts. With the consistent axial sign both of its lines stay separated at these speeds, so the
idler floats: U_y2 = its start position in the backlash + the swing the loaded pair drives through the
shafts (started mid-backlash the mean stays {free_mean:+.3f} b and the motion is symmetric; started
further along, the response moves with it, as long as the offset brings on no contact that pulls it back:
the means below). The paper gives no initial conditions for the idler, so its start offset is an unknown,
**fitted** to the three maxima over the offsets below (the smallest largest error): {offset:g} b.
With the printed sign the axial line touches (the fraction of the recorded time off its dead zone below) and
pulls the idler back, so an offset does not survive there: the residual of the paper's model as printed is
that pull (last column: started at the fitted offset, the maxima stay near the mid-backlash start's).

| omega | paper | consistent d_x, idler started mid-backlash (min .. max, mean) | {offsets} | printed d_x: \
axial line in contact | printed, mid-backlash | printed, started {offset:g} b along |
|---|---|---|{offset_rule}---|---|---|
{rows}

With the consistent axial sign and the idler started {offset:g} b along (fitted) the maxima differ
from the paper's by {errors}: within {worst_pct:.1f} % (issue 17's target: 10 %:
{met}). Offsets pulled back (the mean more than 0.02 b from the start):
{pulled_back}. The larger the swing, the smaller the offset the idler keeps before a line of pair 2-3
touches and pulls it back, so one start cannot give the paper's maxima at all three speeds: its 0.79 at
0.158 needs more free play than the model's pair 2-3 leaves at that swing.
"""

MODEL_TEXT = """
What is the paper's: the structure, the parameter table, the two dynamic mesh errors and the road-load law
(docs/models/amt_two_speed.md). What is chosen: the shafts (the paper gives no shaft data), the vehicle and
the support damping. The paper's model has **no idler drag** on gear 3, so every study below runs without
it (`loads[idler_drag].C0 = 0`); the model file's {drag:g} N m (chosen there to give the idler a flank to
rest on) is shown as a variant for U_y2, where it matters.

**The paper's axial mesh error.** The paper prints d_x = x_p - x_g - tan(b_b) (r_p theta_m + y_p - r_g theta_g
- y_g) **- e sin(b_b)** beside d_y = r_p theta_m + y_p - r_g theta_g - y_g - e cos(b_b). Consistent with d_y
the axial deflection is x_p - x_g - tan(b_b) d_y, i.e. **+ e sin(b_b)**: the printed sign shifts the axial
dead zone by 2 e sin(b_b), its full half-width b sin(b_b) at the paper's e = 0.5 b, so the two lines
disagree on contact. The model takes the sign as a mesh option (`axial_error: as_printed`, the default and
the paper's print; `consistent`); both results are shown below.
"""

U_Y1_TEXT = """
omega = z1 w_m / w0 with w0 = sqrt(k01 (r1^2 / I_m + r4^2 / I_4)) = {w0:.1f} rad/s (the paper's k0 / m_e of
its damping formula; the paper does not say which natural frequency it uses), U_y1 = DTE / b with
b = {b:g} m. The paper's model (no idler drag, d_x as printed). Motor speed prescribed
(`drives[motor].mode = speed`), omega {omega_first:g}-{omega_last:g} every {step:g}, 300 mesh periods of
transient and 100 recorded, RK4 with at least 64 steps per mesh period and dt <= {max_dt:g} s, state
carried up and down. Verdicts only where they converged (docs/analysis.md): a point whose period, 0-1 K or
Lyapunov exponent changed when its data doubled is recorded again as long (up to {max_record}
mesh periods; the longest here: {longest}), and is "unknown" if it never settles.

Max U_y1 at the peaks (omega: max U_y1):

| parameters | paper | ours |
|---|---|---|
{peak_table}

| | paper | ours |
|---|---|---|
| grazing (the pair first leaves its flank) | 0.1654-0.1673 | {graze_at} (steps of {fine_step:.4f}) |
| contact loss, increasing omega | | {contact_loss_up} |
| chaotic verdicts, increasing / decreasing | chaos after the grazing and past the 0.2528 peak | \
{chaos_up} / {chaos_down} |
| unknown (not converged in {max_record} periods), increasing / decreasing | | {unknown_up} / {unknown_down} |
| peaks with d_x consistent (+ e sin b_b) | | {peaks_consistent} |
| Poincare periods (increasing) | 1, 2, multi-period near 0.76-0.78 | {periods} (17: once a revolution) |

![first](amt_two_speed_first.png)

Where and why they differ: the peak frequencies and sizes depend on the coupled modes, which the
shafts set; the paper gives neither its shaft dimensions nor its normalisations, so the model's
shafts are chosen (docs/models/amt_two_speed.md) and the bands sit elsewhere. The trends can be
compared: in the paper xi 0.08 -> 0.12 lowers the largest peak from 4.41 to 2.35 and k01 2.229e8 -> 4e8
lowers it to 3.34; ours: {big_base:.2f} -> {big_xi:.2f} and {big_base:.2f} -> {big_k:.2f}. The model shows no
grazing near 0.165: its pair stays on the drive flank there. Band edges of chaotic regions are machine
dependent; periodic bands and contact regimes are not.
"""

SHAFTS_TEXT = """
The paper gives no shaft dimensions (docs/models/amt_two_speed.md says what is chosen), so every shaft's
stiffness and damping matrix (bending and bearings together) is scaled by a factor; for the bending part
alone x2 is a diameter 1.19 times the chosen one, x0.5 0.84 times. xi = 0.08, k01 = {k01:.4g} N/m, the
forward sweep as above:

| shafts x | max U_y1 at the peaks (omega: U_y1) | contact loss, increasing omega | max U_y2 at omega {uy2_omegas} |
|---|---|---|---|
{shaft_table}

The largest U_y1 peak sits at omega {largest_peaks} with the shafts x {factors} (the paper: 0.2528):
the shafts place the peaks, which is why the peak table above cannot be matched without the paper's
shaft data. The unloaded pair's U_y2 maxima move with them too.
"""

U_Y2_TEXT = """
Independent points (rigid rolling at each speed), same settings, mesh `second`; max U_y2 and, in brackets,
the fraction of the recorded time pair 2-3's transverse line is separated:

| omega | paper max U_y2 | {variant_heads} |
|---|---|{variant_rule}
{uy2_table}

With the paper's model the maxima differ from the paper's by {uy2_errors}; they
{rise} with speed (the paper's do). The
idler drag is what made them large (issue 17): with {drag:g} N m the idler is held against a flank and
rattles off it. Without it pair 2-3's transverse line never touches here (separated
{separated_pct:.0f} % of the recorded time; contact needs U_y2 > cos b_b = {cb:.3f}), so U_y2
is the pair's free relative motion: the static error (e cos b_b = {static_error_b:.2f} b) and the translations
the loaded pair drives through the shafts. The paper's maxima are below cos b_b too, so (if its U_y2 is
d_y / b, as here) its pair did not touch either. What sets that free motion here, measured: the chosen
shafts, x0.5 / x2 give {shaft_u2}
(the table above, the paper's model), the axial error's sign (the consistent sign lowers it), and the
idler's start position in its backlash:
{idler_text}"""


@dataclass
class AmtStudy:
    """What ``run`` measured (the paper's model unless a variant says otherwise; U = DTE / b)."""
    quick: bool
    w0: float                    # the paper's reference frequency sqrt(k01 / m_e), rad/s
    b: float                     # pair 1-4's half backlash, m
    k01: float                   # pair 1-4's mean mesh stiffness, N/m
    drag: float                  # the model file's idler drag (a variant here), N m
    cb: float                    # cos of pair 2-3's base helix angle
    e_te: float                  # pair 2-3's mesh error amplitude, m
    omegas: np.ndarray           # the base sweep's omega grid
    step: float                  # its spacing
    max_dt: float                # RK4 step bound, s
    om: np.ndarray               # omega of the increasing sweep's points
    omd: np.ndarray              # ... of the decreasing sweep's
    separated_up: list[bool]     # the loaded pair left its flank (increasing)
    chaos_up: list[bool]         # chaotic verdict, increasing / decreasing
    chaos_down: list[bool]
    unknown_up: list[bool]       # "unknown (too short)", increasing / decreasing
    unknown_down: list[bool]
    longest: int                 # longest record any point needed, mesh periods
    periods: list[int]           # Poincare periods seen (increasing)
    peak_rows: list[tuple[float, float, list[Peak], list[Peak]]]   # (xi, k01, the paper's peaks, ours)
    fine: np.ndarray             # the grazing search's omega grid
    graze_at: str                # where pair 1-4 first leaves its flank
    peaks_consistent: list[Peak]     # pair 1-4's peaks with the consistent axial sign
    uy2_variants: list[tuple[str, np.ndarray, list[float]]]   # (label, max U_y2, separated fraction) per omega
    o2: np.ndarray               # the U_y2 omegas
    m2: np.ndarray               # max U_y2 of the paper's model
    idler: IdlerFit              # _uy2_idler_start's fit
    # (shaft factor, peaks, contact-loss bands, max U_y2)
    shaft_rows: list[tuple[float, list[Peak], list[tuple[float, float]], np.ndarray]]


SPEED_DRIVEN: Overrides = (("drives[motor].mode", "speed"),)
MAX_DT = 1e-5                 # RK4 step bound, s: the 17.7 kHz axial mode needs RK4 dt < 2.5e-5 s
XI0 = 0.08                    # the model file's damping is 2 xi sqrt(...) with xi = 0.08


class UyCurve(NamedTuple):
    """One direction of a sweep by omega (increasing): omega, max and min U = DTE / b, the points."""
    om: np.ndarray
    u_max: np.ndarray
    u_min: np.ndarray
    points: list[PointResult]


@dataclass(frozen=True)
class AmtSweeps:
    """The model file's pair 1-4 and the motor-speed sweeps ``_measure`` runs over the paper's omega axis
    (omega = z1 w_m / w0)."""
    data: ModelData
    source: str
    client: Client | None
    progress: bool
    omegas: np.ndarray                  # the base sweep's omega grid
    inertias: tuple[float, float]       # input, gear4, kg m^2
    base_radii: tuple[float, float]     # gear1, gear4, m
    b: float                            # pair 1-4's half backlash, m
    z1: int
    k01: float                          # pair 1-4's mean mesh stiffness, N/m
    c01: float                          # its damping coefficient, N s/m

    @classmethod
    def of(cls, data: ModelData, source: str, client: Client | None, progress: bool,
           omegas: np.ndarray) -> AmtSweeps:
        bodies = {b["name"]: b for b in data["bodies"]}
        first = data["meshes"][0]
        return cls(data, source, client, progress, omegas,
                   (float(bodies["input"]["inertia"]), float(bodies["gear4"]["inertia"])),
                   (float(bodies["gear1"]["base_radius"]), float(bodies["gear4"]["base_radius"])),
                   float(first["backlash_half"]), int(first["teeth_pinion"]),
                   float(first["stiffness"]["mean"]), float(first["damping"]["coefficient"]))

    def w0(self, k: float) -> float:
        """The paper's reference frequency sqrt(k01 / m_e) (m_e of its damping formula), rad/s."""
        (i_m, i_4), (r1, r4) = self.inertias, self.base_radii
        return math.sqrt(k * (r1 ** 2 / i_m + r4 ** 2 / i_4))

    def motor(self, omegas: Iterable[float], k: float) -> tuple[float, ...]:
        """The motor speeds (rad/s) of the paper's omegas at pair 1-4's stiffness k."""
        return tuple(float(o) * self.w0(k) / self.z1 for o in omegas)

    def sweep(self, k: float, xi: float, direction: str = "forward", mesh: str | None = None,
              values: Iterable[float] | None = None, carry: bool = True, shafts: float = 1.0,
              variant: Overrides = NO_DRAG, max_record: int = 0) -> SweepResult:
        """The motor-speed sweep over ``values`` (default the base grid), pair 1-4 at stiffness k, damping
        ratio xi, every shaft matrix scaled by ``shafts``."""
        vals = self.motor(self.omegas if values is None else values, k)
        ov: Overrides = SPEED_DRIVEN + variant + (
            ("meshes[first].stiffness.mean", k),
            ("meshes[first].damping.coefficient", self.c01 * xi / XI0 * math.sqrt(k / self.k01)))
        ov += _shafts_scaled(self.data, shafts) if shafts != 1.0 else ()
        st = SweepSettings("drives[motor].value", vals, direction, carry, 300, 100, 64, mesh=mesh, overrides=ov,
                           max_dt=MAX_DT, max_record_periods=max_record)
        return run_sweep(self.data, self.source, st, client=self.client, progress=self.progress)

    def u_y(self, res: SweepResult, sign: int, k: float) -> UyCurve:
        """Direction ``sign`` of a sweep at stiffness k by omega."""
        pts = sorted(res.direction(sign), key=lambda p: p.value)
        om = np.array([p.value * self.z1 / self.w0(k) for p in pts])
        return UyCurve(om, np.array([p.dte_max / self.b for p in pts]), np.array([p.dte_min / self.b for p in pts]),
                       pts)

    def uy2(self, variant: Overrides = NO_DRAG, shafts: float = 1.0) -> UyCurve:
        """Pair 2-3 (U_y2) at the paper's omegas, independent points."""
        return self.u_y(self.sweep(self.k01, 0.08, mesh="second", values=tuple(AMT_PAPER_UY2), carry=False,
                                   variant=variant, shafts=shafts), 1, self.k01)


def _separated(p: PointResult) -> bool:
    """The point's pair left its drive flank (separated or on the back flank) some of the time."""
    return p.contact_fraction[1] + p.contact_fraction[2] > 0


def _measure(out: Path, client: Client | None, progress: bool, quick: bool) -> AmtStudy:
    from gear_dynamics.analysis.sweep import plot_bifurcation
    data, source = model_data("amt_two_speed")
    step = 0.05 if quick else 0.02
    s = AmtSweeps.of(data, source, client, progress, np.round(np.arange(0.10, 1.0 + 1e-9, step), 4))
    k01 = s.k01
    drag = float(next(ld for ld in data["loads"] if ld["name"] == "idler_drag")["C0"])
    base = s.sweep(k01, 0.08, "both", max_record=MAX_RECORD_PERIODS)
    plot_bifurcation(base, out / "amt_two_speed_first.png", xscale=s.z1 / s.w0(k01), xlabel="omega = z1 w_m / w0",
                     title="amt_two_speed: loaded pair (first), DTE (m) over omega, up and down")
    up, down = s.u_y(base, 1, k01), s.u_y(base, -1, k01)
    pts, ptsd = up.points, down.points
    # peak table: xi and k01 variants (forward sweeps)
    peak_rows: list[tuple[float, float, list[Peak], list[Peak]]] = []
    for (xi, k), paper in AMT_PAPER_PEAKS.items():
        c = s.u_y(base if (xi, k) == (0.08, k01) else s.sweep(k, xi), 1, k)
        peak_rows.append((xi, k, paper, _peaks(c.om, c.u_max)))
    # grazing: the first omega where the loaded pair leaves its flank, fine steps
    fine = np.round(np.arange(0.150, 0.180 + 1e-9, 0.003 if quick else 0.0015), 4)
    g = s.u_y(s.sweep(k01, 0.08, values=fine), 1, k01)
    lost = [o for o, p in zip(g.om, g.points) if _separated(p)]
    # the loaded pair's peaks with the consistent axial error
    consistent = s.u_y(s.sweep(k01, 0.08, variant=NO_DRAG + CONSISTENT), 1, k01)
    # unloaded pair's U_y2 maxima, the paper's model and the variants
    uy2_variants: list[tuple[str, np.ndarray, list[float]]] = []
    for label, variant in UY2_VARIANTS:
        v2 = s.uy2(variant=variant)
        uy2_variants.append((label.format(drag=drag), v2.u_max, [p.contact_fraction[1] for p in v2.points]))
    m2 = uy2_variants[0][1]
    shaft_rows = _shaft_rows(s, base, m2)
    return AmtStudy(
        quick=quick, w0=s.w0(k01), b=s.b, k01=k01, drag=drag,
        cb=math.cos(math.radians(float(data["meshes"][1]["helix_angle_deg"]))),
        e_te=float(data["meshes"][1]["transmission_error"]["harmonics"][0]["amplitude"]), omegas=s.omegas,
        step=step, max_dt=MAX_DT, om=up.om, omd=down.om, separated_up=[_separated(p) for p in pts],
        chaos_up=[p.verdict == 2 for p in pts], chaos_down=[p.verdict == 2 for p in ptsd],
        unknown_up=[p.verdict == 0 for p in pts], unknown_down=[p.verdict == 0 for p in ptsd],
        longest=max(p.record_periods for p in pts + ptsd), periods=sorted({p.period for p in pts}),
        peak_rows=peak_rows, fine=fine, graze_at=f"{lost[0]:.4f}" if lost else f"none in {fine[0]:.3f}-{fine[-1]:.3f}",
        peaks_consistent=_peaks(consistent.om, consistent.u_max), uy2_variants=uy2_variants, o2=v2.om, m2=m2,
        idler=_uy2_idler_start(data, source, s.motor(tuple(AMT_PAPER_UY2), k01), SPEED_DRIVEN, MAX_DT),
        shaft_rows=shaft_rows)


def _shaft_rows(s: AmtSweeps, base: SweepResult,
                m2: np.ndarray) -> list[tuple[float, list[Peak], list[tuple[float, float]], np.ndarray]]:
    """The chosen shafts: every shaft's stiffness and damping matrix scaled by SHAFT_FACTORS (the paper gives
    no shaft data); per factor pair 1-4's peaks, its contact-loss bands and max U_y2."""
    rows: list[tuple[float, list[Peak], list[tuple[float, float]], np.ndarray]] = []
    for f in SHAFT_FACTORS:
        c = s.u_y(base if f == 1.0 else s.sweep(s.k01, 0.08, shafts=f), 1, s.k01)
        lost_f = bands(c.om, [_separated(p) for p in c.points])
        rows.append((f, _peaks(c.om, c.u_max), lost_f, m2 if f == 1.0 else s.uy2(shafts=f).u_max))
    return rows


def _pulled_back(fit: IdlerFit) -> str:
    out: list[str] = []
    for off, pts in fit["grid"]:
        where = [f"{o:g}" for o, q in zip(AMT_PAPER_UY2, pts) if abs(q[2] - off) > 0.02]
        if where:
            out.append(f"{off:g} b at omega {', '.join(where)}")
    return "; ".join(out) or "none"


def _peak_list(peaks: Sequence[Peak], digits: int = 3) -> str:
    return ", ".join(f"{o:.{digits}f}: {u:.2f}" for o, u in peaks) or "no interior maximum"


def _idler_table(fit: IdlerFit, printed_max: np.ndarray) -> str:
    paper = list(AMT_PAPER_UY2.values())
    return "\n".join(
        f"| {o:g} | {p_:.4f} | {fr[0]:.4f} ({fr[1]:+.3f} .. {fr[0]:.3f}, mean {fr[2]:+.3f}) | "
        + " | ".join(f"{g[1][i][0]:.4f} (mean {g[1][i][2]:+.3f})" for g in fit["grid"])
        + f" | {100 * (ax[3][0] + ax[3][2]):.1f} % | {pm:.4f} | {po[0]:.4f} (mean {po[2]:+.3f}) |"
        for i, (o, p_, fr, ax, pm, po) in enumerate(zip(AMT_PAPER_UY2, paper, fit["free"], fit["printed_axial"],
                                                       printed_max, fit["printed_offset"])))


def _idler_text(fit: IdlerFit, printed_max: np.ndarray) -> str:
    worst = max(abs(e) for e in fit["fitted_error"])
    return IDLER_TEXT.format(
        free_mean=fit["free"][0][2], offset=fit["offset_b"],
        offsets=" | ".join(f"consistent, started {g[0]:g} b along" for g in fit["grid"]),
        offset_rule="---|" * len(fit["grid"]), rows=_idler_table(fit, printed_max),
        errors=", ".join(f"{100 * e:+.1f} %" for e in fit["fitted_error"]), worst_pct=100 * worst,
        met="met" if worst <= 0.10 else "not met", pulled_back=_pulled_back(fit))


def _peak_table(st: AmtStudy) -> str:
    return "\n".join(
        f"| xi = {xi:g}, k01 = {k:.4g} N/m | " + ", ".join(f"{o:.4f}: {u:.2f}" for o, u in paper) + " | "
        + _peak_list(ours) + " |" for xi, k, paper, ours in st.peak_rows)


def _u_y1_text(st: AmtStudy) -> str:
    big = [max((u for _, u in ours), default=math.nan) for _, _, _, ours in st.peak_rows]
    return U_Y1_TEXT.format(
        w0=st.w0, b=st.b, omega_first=st.omegas[0], omega_last=st.omegas[-1], step=st.step, max_dt=st.max_dt,
        max_record=MAX_RECORD_PERIODS, longest=st.longest, peak_table=_peak_table(st), graze_at=st.graze_at,
        fine_step=st.fine[1] - st.fine[0], contact_loss_up=fmt_bands(bands(st.om, st.separated_up), "", 3),
        chaos_up=fmt_bands(bands(st.om, st.chaos_up), "", 3), chaos_down=fmt_bands(bands(st.omd, st.chaos_down), "", 3),
        unknown_up=fmt_bands(bands(st.om, st.unknown_up), "", 3),
        unknown_down=fmt_bands(bands(st.omd, st.unknown_down), "", 3),
        peaks_consistent=_peak_list(st.peaks_consistent), periods=st.periods, big_base=big[0], big_xi=big[1],
        big_k=big[2])


def _shafts_text(st: AmtStudy) -> str:
    table = "\n".join(
        f"| {f:g} | " + _peak_list(pk) + " | " + fmt_bands(lo, "", 3) + " | " + ", ".join(f"{u:.3f}" for u in u2)
        + " |" for f, pk, lo, u2 in st.shaft_rows)
    return SHAFTS_TEXT.format(
        k01=st.k01, uy2_omegas=", ".join(f"{o:g}" for o in AMT_PAPER_UY2), shaft_table=table,
        largest_peaks=" / ".join(f"{max(pk, key=lambda q: q[1])[0]:.3f}" if pk else "-"
                                 for _, pk, _, _ in st.shaft_rows),
        factors=" / ".join(f"{f:g}" for f in SHAFT_FACTORS))


def _u_y2_text(st: AmtStudy) -> str:
    table = "\n".join(
        f"| {o:.3f} | {AMT_PAPER_UY2[round(o, 3)]:.4f} | "
        + " | ".join(f"{m[i]:.4f} ({100 * sep[i]:.0f} %)" for _, m, sep in st.uy2_variants) + " |"
        for i, o in enumerate(st.o2))
    paper_uy2 = np.array(list(AMT_PAPER_UY2.values()))
    return U_Y2_TEXT.format(
        variant_heads=" | ".join(lb for lb, _, _ in st.uy2_variants), variant_rule="---|" * len(st.uy2_variants),
        uy2_table=table, uy2_errors=", ".join(f"{100 * (u / p - 1):+.0f} %" for u, p in zip(st.m2, paper_uy2)),
        rise="rise" if np.all(np.diff(st.m2) > 0) else "do not rise monotonically", drag=st.drag,
        separated_pct=100 * min(st.uy2_variants[0][2]), cb=st.cb, static_error_b=st.e_te / st.b * st.cb,
        shaft_u2=" / ".join(", ".join(f"{u:.3f}" for u in u2) for f, _, _, u2 in st.shaft_rows if f != 1.0),
        idler_text=_idler_text(st.idler, st.m2))


def _numbers(st: AmtStudy) -> dict[str, object]:
    idler = st.idler
    return {"shafts": [{"factor": f, "peaks": pk, "contact_loss": lo, "u_y2": list(u2)}
                       for f, pk, lo, u2 in st.shaft_rows],
            "w0_rad_s": st.w0, "peaks": [(r[0], r[1], r[3]) for r in st.peak_rows],
            "peaks_consistent_axial_error": st.peaks_consistent,
            "grazing": st.graze_at, "u_y2": list(zip(st.o2.tolist(), st.m2.tolist())),
            "u_y2_variants": [{"model": lb, "u_y2": list(m), "separated": sep} for lb, m, sep in st.uy2_variants],
            "u_y2_idler_start": {"offset_b": idler["offset_b"], "fitted_error": idler["fitted_error"],
                                 "fitted_max": [q[0] for q in idler["fitted"]]}}


def run(out: Path, client: Client | None, progress: bool, quick: bool) -> Report:
    st = _measure(out, client, progress, quick)
    rep = Report("amt-two-speed", "AMT two-speed helical pair: the paper's studies with our engine")
    rep.figures.append("amt_two_speed_first.png")
    rep.numbers.update(_numbers(st))
    rep.add("The model: the paper's, and the two variants", MODEL_TEXT.format(drag=st.drag))
    rep.add("The U_y1 bifurcation over omega, peaks, grazing (loaded pair 1-4)", _u_y1_text(st))
    rep.add("How the chosen shafts move the result", _shafts_text(st))
    rep.add("The unloaded pair's U_y2 (pair 2-3)", _u_y2_text(st))
    return rep
