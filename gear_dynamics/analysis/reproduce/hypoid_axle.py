"""``reproduce hypoid-axle``: Karagiannis & Theodossiades 2014, the hypoid axle pair's studies.

Each section measures (its sweeps and continuations, into a result object or branch tables), then fills
its template (the ``*_TEXT`` constants) with fields built from them; tables are built by functions.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any, Literal, TypedDict, final

import numpy as np
import numpy.typing as npt

from gear_dynamics.analysis.model_path import ModelData, compiled_with, model_data
from gear_dynamics.analysis.reproduce.report import Report, bands, figure, fmt_bands
from gear_dynamics.analysis.sweep import SweepResult, SweepSettings, run_sweep

if TYPE_CHECKING:
    from distributed import Client

    from gear_dynamics.analysis.continuation import Branch
    from gear_dynamics.analysis.floquet import ModelFlow
    from gear_dynamics.analysis.reproduce.hypoid_fit import BandFit
    from gear_dynamics.model.road_load import Vehicle

# a ``linked`` entry of a sweep (SweepSettings.linked): (path, pinion torques N m, the path's values at them)
Linked = tuple[str, tuple[float, ...], tuple[float, ...]]


class BranchSide(TypedDict):
    """One sweep direction of a branch table, a row per speed (increasing)."""
    kmh: npt.NDArray[np.float64]
    dte_max_um: npt.NDArray[np.float64]
    dte_min_um: npt.NDArray[np.float64]
    regime: list[str]                  # contact_regime's names (NI, SSI, DSI)
    period: list[int]                  # Poincare period (0: none found)
    mesh_hz: npt.NDArray[np.float64]


class BranchTable(TypedDict):
    """_branch_table's result: both directions and the speed bands (km/h, first and last speed) where they
    differ (coexisting) and where each direction has impacts."""
    up: BranchSide
    down: BranchSide
    coexisting: list[tuple[float, float]]
    ssi_up: list[tuple[float, float]]
    ssi_down: list[tuple[float, float]]


@final
class ContinuedSide(TypedDict):
    """One followed branch of _hypoid_continuation, a row per point along it."""
    branch: Branch
    kmh: npt.NDArray[np.float64]
    dte_max_um: npt.NDArray[np.float64]
    dte_min_um: npt.NDArray[np.float64]
    stable: npt.NDArray[np.bool_]
    ssi: npt.NDArray[np.bool_]                     # the orbit leaves the drive flank (min DTE < b)
    bifurcations: list[tuple[str, float]]          # (kind, km/h)
    end_kmh: float


@final
class FailedSide(TypedDict):
    """A branch continue_branch could not follow: its ContinuationError's text."""
    error: str


class ContinuationTable(TypedDict):
    """_hypoid_continuation's result: the shot states, both branches, the no-impact branch's last speed,
    the impacting branch's slowest stable speed and the band (km/h) between them where both exist."""
    state: list[str]
    up: ContinuedSide | FailedSide
    down: ContinuedSide | FailedSide
    ni_end: float | None
    ssi_low: float | None
    coexisting: tuple[float, float] | None


def _row(label: str, tab: BranchTable) -> str:
    """| label | coexisting | impacts up | impacts down | max DTE | min DTE | of one sweep table."""
    mx = max(tab["up"]["dte_max_um"].max(), tab["down"]["dte_max_um"].max())
    mn = min(tab["up"]["dte_min_um"].min(), tab["down"]["dte_min_um"].min())
    return (f"| {label} | {fmt_bands(tab['coexisting'], 'km/h')} | {fmt_bands(tab['ssi_up'], 'km/h')} | "
            f"{fmt_bands(tab['ssi_down'], 'km/h')} | {mx:.1f} | {mn:.1f} |")



class PaperNumbers(TypedDict):
    """The paper's numbers the document compares against (km/h, Hz)."""
    coexisting_kmh: tuple[int, int]
    broadband_kmh: tuple[int, int]
    mesh_hz: tuple[int, int]
    stability_loss_kmh: int


HYPOID_PAPER: PaperNumbers = {
    "coexisting_kmh": (59, 94),          # section 3.1: "a region of multiple coexisting solutions ... 59 to 94kph"
    "broadband_kmh": (59, 131),          # "a vehicle speed span from 59 to 131kph ... (81 to 295Nm)"
    "mesh_hz": (308, 681),
    "stability_loss_kmh": 57,            # section 3.2: "stability is lost under deceleration at 57kph"
}


HERTZ_ANCHOR_KMH = 118.0     # the load-dependent k0(T) equals the model's k0 here (where w_n meets the mesh)
# fitted (hypoid_fit, with the model file's inertias and damping): k0(T) ~ T^K0_LAW_EXPONENT, the
# reproduction's default law (the model file's k0 is its value at HERTZ_ANCHOR_KMH)
K0_LAW_EXPONENT = 1.0 / 3.0


def _load_dependent_stiffness(data: ModelData, vehicle: Vehicle, torques: npt.ArrayLike,
                              exponent: float = 1.0 / 3.0) -> list[Linked]:
    """``linked`` entries for k0(T) = k_ref (T / T_ref)^exponent (1/3: Hertzian point contact), the
    stiffness harmonics scaled with it, anchored at HERTZ_ANCHOR_KMH's steady pinion torque."""
    from gear_dynamics.model.road_load import steady_torque
    tq = np.asarray(torques, float)
    factor = (tq / steady_torque(vehicle, HERTZ_ANCHOR_KMH)) ** exponent
    stiffness = data["meshes"][0]["stiffness"]
    linked = [("meshes[0].stiffness.mean", tuple(tq), tuple(float(stiffness["mean"]) * factor))]
    for j, h in enumerate(stiffness["harmonics"]):
        linked.append((f"meshes[0].stiffness.harmonics[{j}].sin", tuple(tq), tuple(float(h["sin"]) * factor)))
    return linked


def _natural_frequency(data: ModelData, source: str, k0: float) -> float:
    """The pair's torsional natural frequency sqrt(k0 (I_p R_g0^2 + I_g R_p0^2) / (I_p I_g)), rad/s."""
    m = compiled_with(data, source)
    ip, ig = 1.0 / m.arrays.minv[0], 1.0 / m.arrays.minv[1]
    mesh = data["meshes"][0]
    rp0, rg0 = float(mesh["contact_radius_pinion"]["mean"]), float(mesh["contact_radius_gear"]["mean"])
    return math.sqrt(k0 * (ip * rg0 ** 2 + ig * rp0 ** 2) / (ip * ig))


def _mesh_frequency(data: ModelData, vehicle: Vehicle, kmh: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """The mesh frequency (rad/s) at cruising speed ``kmh``: N_p times the steady pinion speed."""
    return np.asarray(kmh) / 3.6 / vehicle.tyre_radius_m * vehicle.ratio * float(data["meshes"][0]["teeth_pinion"])


def _hypoid_vehicle(data: ModelData) -> Vehicle:
    from gear_dynamics.model.road_load import Vehicle
    road = next(ld for ld in data["loads"] if ld["type"] == "road_load")
    mesh = data["meshes"][0]
    return Vehicle(**{**road["vehicle"], "ratio": mesh["teeth_gear"] / mesh["teeth_pinion"]})


def operating_point_stiffness(data: ModelData, vehicle: Vehicle) -> dict[str, float]:
    """Model-file overrides: the mean stiffness and its harmonics at the file's default pinion torque
    under the fitted law k0 ~ T^K0_LAW_EXPONENT (anchored at HERTZ_ANCHOR_KMH)."""
    torque = float(next(d for d in data["drives"] if d["name"] == "pinion_torque")["value"])
    return {path: float(ys[0]) for path, _, ys in _load_dependent_stiffness(data, vehicle, [torque], K0_LAW_EXPONENT)}


def _hypoid_forms(data: ModelData, source: str, vehicle: Vehicle,
                  transient_periods: int = 300) -> dict[str, dict[str, float]]:
    """Integral (eq. 5) and conventional (eq. 9) DTE at the default 62.4 km/h torque, from rest, with the
    fitted k0 law's stiffness at that torque."""
    from gear_dynamics.model import Simulator
    from gear_dynamics.model.energy import energy_balance
    from gear_dynamics.model.solvers import solver_for
    rows: dict[str, dict[str, float]] = {}
    mesh = data["meshes"][0]
    ratio = mesh["teeth_gear"] / mesh["teeth_pinion"]
    conjugate = float(mesh["contact_radius_pinion"]["harmonics"][0]["sin"]) * ratio
    k_op = operating_point_stiffness(data, vehicle)
    cases = {"integral": {"meshes[0].dte_form": "integral"},
             "conventional": {"meshes[0].dte_form": "conventional"},
             "conventional_conjugate": {"meshes[0].dte_form": "conventional",
                                        "meshes[0].contact_radius_gear.harmonics[0].sin": conjugate}}
    for form, values in cases.items():
        model = compiled_with(data, source, {**values, **k_op})
        dt = float(model.spec.solver["dt"])
        # the model file's own step, through the registry (which checks each sample period is a multiple)
        solver, sample = solver_for(model, {"method": "rk4", "dt": dt, "sample_period": dt * 16},
                                    source=f"{source} ({form} DTE form)")
        sim = Simulator(model, solver, sample_period=sample)
        state = sim.initial_state()
        transient = sim.advance(state, transient_periods * 128 * dt)    # mesh periods at 62.4 km/h
        solver, sample = solver_for(model, {"method": "rk4", "dt": dt, "sample_period": dt},
                                    source=f"{source} ({form} DTE form)")
        rec = Simulator(model, solver, sample_period=sample).advance(state, 100 * 128 * dt)
        ms = rec.mesh("hypoid")
        states = np.vstack([transient.states, rec.states])
        times = np.concatenate([transient.time, rec.time])
        eb = energy_balance(model, states, times, 0.0)
        rows[form] = {"dte_mean_um": 1e6 * ms.dte.mean(), "dte_pp_um": 1e6 * np.ptp(ms.dte),
                      "dte_min_um": 1e6 * ms.dte.min(), "separated": float(np.mean(ms.contact == 0)),
                      "pinion_rpm": float(ms.pinion_speed.mean() * 30 / math.pi),
                      "energy_deviation": eb.max_deviation}
    return rows


def _hypoid_sweep(data: ModelData, source: str, speeds: Sequence[float], vehicle: Vehicle, client: Client | None,
                  progress: bool, overrides: Iterable[tuple[str, object]] = (), linked: Iterable[Linked] = (),
                  steps: int = 128, transient: int = 300, record: int = 100) -> tuple[SweepResult, dict[float, float]]:
    """The pinion-torque sweep at the steady torques of ``speeds`` (km/h), up and down; the result and its
    torque -> speed map."""
    from gear_dynamics.model.road_load import steady_torque
    torques = tuple(float(steady_torque(vehicle, v)) for v in speeds)
    settings = SweepSettings("drives[pinion_torque].value", torques, "both", True, transient, record, steps,
                             overrides=tuple(overrides), linked=tuple(linked))
    res = run_sweep(data, source, settings, client=client, progress=progress)
    by_t = dict(zip(torques, speeds))
    return res, by_t


def _branch_side(res: SweepResult, sign: int, by_t: Mapping[float, float]) -> BranchSide:
    from gear_dynamics.analysis.contact_regime import REGIME_NAMES
    pts = sorted(res.direction(sign), key=lambda p: p.value)
    return {"kmh": np.array([by_t[p.value] for p in pts]),
            "dte_max_um": np.array([1e6 * p.dte_max for p in pts]),
            "dte_min_um": np.array([1e6 * p.dte_min for p in pts]),
            "regime": [REGIME_NAMES.get(p.regime, "?") for p in pts],
            "period": [p.period for p in pts],
            "mesh_hz": np.array([p.mesh_frequency / (2 * math.pi) for p in pts])}


def _branch_table(res: SweepResult, by_t: Mapping[float, float]) -> BranchTable:
    """Per direction: speeds, max DTE, regime name; coexistence where the directions differ."""
    up, down = _branch_side(res, 1, by_t), _branch_side(res, -1, by_t)
    differ = [(ru != rd) or abs(a - b) > 0.1 * max(a, b)
              for ru, rd, a, b in zip(up["regime"], down["regime"], up["dte_max_um"], down["dte_max_um"])]
    return {"up": up, "down": down, "coexisting": bands(up["kmh"], differ),
            "ssi_up": bands(up["kmh"], [r != "NI" for r in up["regime"]]),
            "ssi_down": bands(down["kmh"], [r != "NI" for r in down["regime"]])}


def _hypoid_continuation(data: ModelData, source: str, vehicle: Vehicle, zeta: float, steps: int = 128,
                         load_dependent: bool = False) -> ContinuationTable:
    """The paper's continuation (section 3.2) in its reduced form, eq. 23: the mesh phase N_p phi_p
    replaced by w_mesh t (``phase: {frequency}``, linked to the pinion torque through the steady
    speed), both gears free and torque-driven as before. Two branches: up from 40 km/h and down
    from 140 km/h (shooting + pseudo-arclength, Floquet multipliers from the monodromy)."""
    import copy

    from gear_dynamics.analysis.continuation import ContinuationError, continue_branch
    from gear_dynamics.analysis.floquet import ModelFlow
    from gear_dynamics.model.road_load import steady_torque
    reduced = copy.deepcopy(data)
    reduced["meshes"][0]["phase"] = {"frequency": 1.0}          # set per point by the link below
    kmh = np.linspace(30.0, 150.0, 241)
    torque = np.array([steady_torque(vehicle, v) for v in kmh])
    w_mesh = _mesh_frequency(data, vehicle, kmh)
    flow = ModelFlow(reduced, source, "drives[pinion_torque].value", steps_per_period=steps,
                     overrides={"meshes[0].damping.ratio": zeta},
                     linked=[("meshes[0].phase.frequency", tuple(torque), tuple(w_mesh))]
                     + (_load_dependent_stiffness(data, vehicle, torque, K0_LAW_EXPONENT) if load_dependent else []))
    b = float(data["meshes"][0]["backlash_half"])
    sides: dict[str, ContinuedSide | FailedSide] = {}
    for key, a, z in (("up", 40.0, 140.0), ("down", 140.0, 40.0)):
        t0, t1 = steady_torque(vehicle, a), steady_torque(vehicle, z)
        try:
            br = continue_branch(flow, flow.initial(t0), t0, t1, ds=0.02, ds_max=0.1, max_points=600, settle=400)
        except ContinuationError as err:
            sides[key] = {"error": str(err)}
            continue
        sides[key] = _continued_side(flow, br, torque, kmh, b)
    up, down = sides["up"], sides["down"]
    ni_end, ssi_low = _no_impact_end(up), _impacting_low(down)
    band: tuple[float, float] | None = None
    if ni_end is not None and ssi_low is not None and ssi_low < ni_end:
        band = (round(ssi_low, 1), round(ni_end, 1))
    return {"state": list(flow.state_names), "up": up, "down": down, "ni_end": ni_end, "ssi_low": ssi_low,
            "coexisting": band}


def _continued_side(flow: ModelFlow, br: Branch, torque: npt.NDArray[np.float64], kmh: npt.NDArray[np.float64],
                    b: float) -> ContinuedSide:
    """A followed branch's rows: speed (km/h, from the pinion torque), DTE range, stability, impacts."""
    rng = np.array([flow.dte_range(q.x, q.p) for q in br.points])
    v = np.interp(br.p, torque, kmh)
    ssi = rng[:, 1] < b                                     # the orbit leaves the drive flank
    return {"branch": br, "kmh": v, "dte_max_um": 1e6 * rng[:, 0], "dte_min_um": 1e6 * rng[:, 1],
            "stable": br.stable, "ssi": ssi,
            "bifurcations": [(bf.kind, float(np.interp(bf.p, torque, kmh))) for bf in br.bifurcations],
            "end_kmh": float(v[-1])}


# the no-impact branch, followed up, holds to its last orbit before the first impacting or
# unstable one; the impacting branch, followed down, is stable down to its slowest stable orbit
def _no_impact_end(up: ContinuedSide | FailedSide) -> float | None:
    """The last speed (km/h) of the branch followed up before its first impacting or unstable orbit."""
    if "kmh" not in up:
        return None
    lost = np.flatnonzero(up["ssi"] | ~up["stable"])
    if not len(lost):
        return float(up["kmh"].max())
    return float(up["kmh"][lost[0] - 1]) if lost[0] > 0 else None


def _impacting_low(down: ContinuedSide | FailedSide) -> float | None:
    """The slowest stable impacting orbit (km/h) of the branch followed down."""
    if "kmh" in down and np.any(down["stable"] & down["ssi"]):
        return float(down["kmh"][down["stable"] & down["ssi"]].min())
    return None


def _plot_hypoid_continuation(results: Sequence[ContinuationTable], labels: Sequence[str], path: Path,
                              backlash_um: float = 75.0) -> None:
    plt, path = figure(path)
    n = len(results)
    fig, axes = plt.subplots(1, n, figsize=(max(6.0, 3.4 * n), 3.5), dpi=100, squeeze=False, sharey=True)
    for ax, res, lab in zip(axes[0], results, labels):
        for key, color in (("up", "tab:blue"), ("down", "tab:red")):
            r = res["up"] if key == "up" else res["down"]
            if "kmh" not in r:
                continue
            for amp in (r["dte_max_um"], r["dte_min_um"]):
                ax.plot(r["kmh"], np.where(r["stable"], amp, np.nan), "-", color=color, lw=1.1)
                ax.plot(r["kmh"], np.where(~r["stable"], amp, np.nan), "--", color=color, lw=1.1)
            ax.plot([], [], "-", color=color, label=f"from {'40' if key == 'up' else '140'} km/h")
        _speed_panel(ax, lab, backlash_um)
    _save_panels(plt, fig, axes, path, "DTE max / min (um); line: b",
                 "hypoid_axle: continuation in the reduced form (eq. 23), solid stable, dashed unstable", 9)


def _speed_panel(ax: Any, label: str, backlash_um: float) -> None:      # ax: matplotlib's, untyped
    ax.axhline(backlash_um, color="k", lw=0.6)
    ax.set_title(label, fontsize=9)
    ax.set_xlabel("cruising speed (km/h)")
    ax.grid(alpha=0.3)


def _save_panels(plt: ModuleType, fig: Any, axes: Any, path: Path, ylabel: str, title: str,
                 fontsize: int) -> None:                  # fig, axes: matplotlib's, untyped
    axes[0][0].set_ylabel(ylabel)
    axes[0][0].legend(fontsize=6)
    fig.suptitle(title, fontsize=fontsize)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _plot_hypoid(tables: Sequence[BranchTable], labels: Sequence[str], path: Path, title: str,
                 backlash_um: float = 75.0) -> None:
    plt, path = figure(path)
    n = len(tables)
    fig, axes = plt.subplots(1, n, figsize=(max(6.0, 4.2 * n), 3.6), dpi=100, squeeze=False, sharey=True)
    for ax, tab, lab in zip(axes[0], tables, labels):
        ax.plot(tab["up"]["kmh"], tab["up"]["dte_max_um"], "-", color="tab:blue", lw=1.2, label="up: max")
        ax.plot(tab["up"]["kmh"], tab["up"]["dte_min_um"], "-", color="tab:blue", lw=0.7, label="up: min")
        ax.plot(tab["down"]["kmh"], tab["down"]["dte_max_um"], "--", color="tab:red", lw=1.2, label="down: max")
        ax.plot(tab["down"]["kmh"], tab["down"]["dte_min_um"], "--", color="tab:red", lw=0.7, label="down: min")
        _speed_panel(ax, lab, backlash_um)
    _save_panels(plt, fig, axes, path, "DTE (um); line: half backlash", title, 10)


def _continuation_row(z: float, c: ContinuationTable) -> str:
    up, down = c["up"], c["down"]

    def missing(r: FailedSide) -> str:
        return f"not followed ({r.get('error', 'no branch')})"
    if "kmh" in up:
        ni = f"{c['ni_end']:.1f} km/h" if c["ni_end"] is not None else "impacts from the start"
        ni += f" ({len(up['kmh'])} points, {int(up['stable'].sum())} stable)"
    else:
        ni = missing(up)
    if "kmh" in down:
        si = f"{c['ssi_low']:.1f} km/h" if c["ssi_low"] is not None else "no impacting orbit"
        si += f" ({len(down['kmh'])} points, {int(down['stable'].sum())} stable)"
    else:
        si = missing(down)
    bif = "; ".join(f"{key}: " + ", ".join(f"{k} {v:.1f}" for k, v in side["bifurcations"])
                    for key, side in (("up", up), ("down", down)) if "kmh" in side and side["bifurcations"]) or "none"
    band = f"{c['coexisting'][0]:.1f}-{c['coexisting'][1]:.1f} km/h" if c["coexisting"] else "none"
    return f"| {z:g} | {band} | {ni} | {si} | {bif} |"


def run(out: Path, client: Client | None, progress: bool, quick: bool) -> Report:
    data, source = model_data("hypoid_axle")
    vehicle = _hypoid_vehicle(data)
    rep = Report("hypoid-axle",
                 "Hypoid axle pair (Karagiannis & Theodossiades 2014): the paper's studies with our engine")
    step = 5.0 if quick else 2.5
    speeds = tuple(np.arange(40.0, 140.0 + 1e-9, step))
    forms = _forms_section(rep, data, source, vehicle)
    base, fitted = _sweep_sections(rep, data, source, speeds, step, vehicle, out, client, progress)
    _damping_section(rep, data, source, speeds, vehicle, out, client, progress, base, fitted)
    _parametric_studies(rep, data, source, speeds, vehicle, out, client, progress)
    fit = _fit_section(rep, data, source, speeds, vehicle, client, progress, quick)
    rep.sections.insert(0, ("Where each result comes from: the paper's, chosen, fitted",
                            _provenance(data, source, vehicle, fitted, fit, forms["integral"])))
    return rep



FORMS_TEXT = """
At the paper's operating point (62.4 km/h, pinion torque {torque} N m), from rest,
k0 = {k_op:.4g} N/m (the fitted law's value at this torque), RK4 at the model's step, the last 100 mesh
periods of a 400-period run. Third column: the conventional
form with conjugate contact radii (R_g1 = R_p1 N_g / N_p instead of the model's {r_g1:.4g} m), the
control case of docs/models/hypoid_axle.md.

| | integral form (eq. 5) | conventional form (eq. 9) | conventional, conjugate radii |
|---|---|---|---|
{rows}

Paper: the conventional form gives unbounded solutions and *violates the energy conservation principle*
(Fig. 3), the integral form keeps the balance (Fig. 4(d)). Ours: the same. The conventional form carries
the term (R_p1 - R_g1 N_p / N_g) sin(Phi) phi_p, which grows with the absolute pinion angle, so with the
model's non-conjugate radii its DTE wanders over millimetres and the flanks alternate (that column's
numbers depend on the run length and would change on another machine: the motion is unbounded and
sensitive to the last bit; only "unbounded, energy balance lost" is robust); with conjugate
radii it stays bounded, close to the integral form, and its energy balance is still worse (the
R'(Phi) phi terms of x' do work that no body receives). The integral form's residual imbalance is the
RK4 step's.
"""

# the forms table: (row label, _hypoid_forms key, format of the integral and conjugate columns, of the
# conventional one: its unbounded numbers in 5 significant digits)
FORMS_ROWS = (("pinion speed (rpm; paper 1497)", "pinion_rpm", ".1f", ".1f"),
              ("DTE mean (um)", "dte_mean_um", ".2f", ".5g"),
              ("DTE peak-to-peak (um)", "dte_pp_um", ".2f", ".5g"),
              ("DTE minimum (um; half backlash 75)", "dte_min_um", ".2f", ".5g"),
              ("fraction of time separated", "separated", ".3f", ".3f"),
              ("energy balance max abs(ratio - 1), eq. 13", "energy_deviation", ".2e", ".2e"))


def _forms_text(forms: Mapping[str, Mapping[str, float]], data: ModelData, k_op: float) -> str:
    integral, conventional, conjugate = (forms[k] for k in ("integral", "conventional", "conventional_conjugate"))
    rows = "\n".join(f"| {label} | {integral[key]:{bounded}} | {conventional[key]:{unbounded}} | "
                     f"{conjugate[key]:{bounded}} |" for label, key, bounded, unbounded in FORMS_ROWS)
    return FORMS_TEXT.format(torque=data["drives"][0]["value"], k_op=k_op, rows=rows,
                             r_g1=float(data["meshes"][0]["contact_radius_gear"]["harmonics"][0]["sin"]))


def _forms_section(rep: Report, data: ModelData, source: str, vehicle: Vehicle) -> dict[str, dict[str, float]]:
    """Section 1: integral against conventional DTE at the operating point, with the energy balance; returns
    _hypoid_forms' rows."""
    forms = _hypoid_forms(data, source, vehicle)
    rep.numbers["forms"] = forms
    k_op = operating_point_stiffness(data, vehicle)["meshes[0].stiffness.mean"]
    rep.add("Integral against conventional DTE, energy balance (section 2, Figs. 3-4)", _forms_text(forms, data, k_op))
    return forms


def _sweep_sections(rep: Report, data: ModelData, source: str, speeds: Sequence[float], step: float, vehicle: Vehicle,
                    out: Path, client: Client | None, progress: bool) -> tuple[BranchTable, BranchTable]:
    """Sections 2-3: the sweeps up and down with the fitted k0 law (the reproduction's default), with
    constant k0 and with k0 ~ T^(1/2) for comparison; returns (constant k0, fitted) tables."""
    from gear_dynamics.model.road_load import steady_torque
    tq = np.array([steady_torque(vehicle, v) for v in speeds])
    linked = _load_dependent_stiffness(data, vehicle, tq, exponent=K0_LAW_EXPONENT)
    fitted = _branch_table(*_hypoid_sweep(data, source, speeds, vehicle, client, progress, linked=linked))
    base = _branch_table(*_hypoid_sweep(data, source, speeds, vehicle, client, progress))
    # a stiffer law (more tooth pairs sharing the load as it grows) for comparison
    half = _branch_table(*_hypoid_sweep(data, source, speeds, vehicle, client, progress,
                                        linked=_load_dependent_stiffness(data, vehicle, tq, exponent=0.5)))
    _plot_hypoid([fitted], [f"the fitted set (k0 ~ T^{K0_LAW_EXPONENT:.3g})"], out / "hypoid_axle_sweep.png",
                 "hypoid_axle: 40-140 km/h up (blue) and down (red), state carried")
    _plot_hypoid([fitted, base, half], [f"k0 ~ T^{K0_LAW_EXPONENT:.3g} (fitted)", "constant k0", "k0 ~ T^(1/2)"],
                 out / "hypoid_axle_stiffness.png",
                 "hypoid_axle: mean mesh stiffness dependent on / independent of the torque")
    rep.figures += ["hypoid_axle_sweep.png", "hypoid_axle_stiffness.png"]
    rep.numbers["sweep"] = {"coexisting_kmh": fitted["coexisting"], "impacts_up": fitted["ssi_up"],
                            "impacts_down": fitted["ssi_down"], "k0_exponent": K0_LAW_EXPONENT}
    rep.numbers["constant_k0"] = {"coexisting_kmh": base["coexisting"], "impacts_up": base["ssi_up"],
                                  "impacts_down": base["ssi_down"]}
    rep.numbers["exponent_half"] = {"coexisting_kmh": half["coexisting"]}
    factor = np.array(linked[0][2]) / float(data["meshes"][0]["stiffness"]["mean"])
    rep.add("Speed sweeps 40-140 km/h, acceleration and deceleration (section 3.1, Fig. 8)",
            _sweep_text(data, source, vehicle, speeds, step, (fitted, base, half), factor))
    return base, fitted


SWEEP_TEXT = """
Pinion torque at each speed from the road load (`road_load.steady_torque`, the model's vehicle at the
pinion shaft), {n_speeds} speeds every {step:g} km/h, 300 mesh periods of transient and 100 recorded at
128 RK4 steps per mesh period, the state carried from speed to speed (the paper's procedure: each
integration exports its final state to the next); the deceleration run starts from rest at 140 km/h.
Mesh frequency {f_mesh_low:.0f}-{f_mesh_high:.0f} Hz over the range.

The model (config/models/hypoid_axle.yaml) with its **fitted** unknowns (last section): I_p
{i_p:g}, I_g {i_g:g} kg m^2, mesh damping ratio
{zeta:g}, and a load-dependent mean stiffness k0(T) = k_ref (T / T_ref)^e with
e = {e:.3g} (fitted; 1/3 is Hertzian point contact), the harmonics scaled with it, anchored at
{anchor_kmh:g} km/h where the paper's natural frequency meets the mesh (T_ref =
{t_ref:.1f} N m, k_ref = {k_ref:.4g} N/m, the model file's k0), set per speed
point (`SweepSettings.linked`): the natural frequency runs from {wn_low:.0f} Hz at 40 km/h to
{wn_high:.0f} Hz at 140 km/h. The paper's stiffness comes from loaded tooth-contact analysis and
moves with the torque (its Fig. 7); it does not give k0(T). For comparison: k0 constant at k_ref (natural
frequency {wn_ref:.0f} Hz at every speed), and a stiffer law, e = 1/2.

| | paper | ours, the fitted set (k0 ~ T^{e:.3g}) | ours, constant k0 | ours, k0 ~ T^(1/2) |
|---|---|---|---|---|
{rows}

![sweep](hypoid_axle_sweep.png)

![stiffness](hypoid_axle_stiffness.png)

The band follows the absolute mean stiffness (the fit's table: heavier inertias, hence a stiffer k0 at the
same natural frequency, move it down) and the load law (a stiffness that falls with the load lowers the
natural frequency at low speed). These bands are robust to the machine (they are periodic responses, NI or
SSI, not chaos); the exact edge speeds move by one grid step with the step size of the sweep.
"""

# the sweep table's rows: (label, _branch_table key, the paper's)
SWEEP_ROWS: tuple[tuple[str, Literal["coexisting", "ssi_up", "ssi_down"], str], ...] = (
              ("coexisting branches (up and down differ)", "coexisting", "59-94 km/h"),
              ("impacts (SSI/DSI), acceleration", "ssi_up", "within 59-131 km/h"),
              ("impacts (SSI/DSI), deceleration", "ssi_down", "down to 57 km/h (stability lost)"))


def _sweep_text(data: ModelData, source: str, vehicle: Vehicle, speeds: Sequence[float], step: float,
                tables: Sequence[BranchTable], factor: npt.NDArray[np.float64]) -> str:
    """``tables``: the fitted set's, constant k0's and k0 ~ T^(1/2)'s branch tables; ``factor``: the fitted
    law's k0 / k_ref per speed."""
    from gear_dynamics.model.road_load import steady_torque
    fitted = tables[0]
    k_ref = float(data["meshes"][0]["stiffness"]["mean"])
    hz_per_sqrt_k = _natural_frequency(data, source, 1.0) / (2 * math.pi)

    def wn(k: float) -> float:                            # Hz: w_n grows as sqrt(k0)
        return hz_per_sqrt_k * math.sqrt(k)
    rows = "\n".join(f"| {label} | {paper} | " + " | ".join(fmt_bands(t[key], "km/h", 1) for t in tables) + " |"
                     for label, key, paper in SWEEP_ROWS)
    return SWEEP_TEXT.format(
        n_speeds=len(speeds), step=step, f_mesh_low=float(fitted["up"]["mesh_hz"][0]),
        f_mesh_high=float(fitted["up"]["mesh_hz"][-1]), i_p=data["bodies"][0]["inertia"],
        i_g=data["bodies"][1]["inertia"], zeta=data["meshes"][0]["damping"]["ratio"], e=K0_LAW_EXPONENT,
        anchor_kmh=HERTZ_ANCHOR_KMH, t_ref=steady_torque(vehicle, HERTZ_ANCHOR_KMH), k_ref=k_ref,
        wn_low=wn(k_ref * factor[0]), wn_high=wn(k_ref * factor[-1]), wn_ref=wn(k_ref), rows=rows)


DAMPING_TEXT = """
The paper follows the periodic branches with AUTO for four damping coefficients (their values are lost
in the text: "c= e+003 Ns/m"); it reports that lower damping lengthens the SSI branch, moves its
stability loss to lower speed and adds a DSI branch. Chosen: damping ratios 0.03, 0.05, 0.07, 0.10 (the
model's, fitted: {own:g}), with k0 constant at its 118 km/h value (the sweep section's comparison column).
First the brute-force branches (sweeps up and down, stable solutions only): the model is autonomous (the
mesh phase follows the pinion angle, the speed follows the road load).

| damping ratio | coexisting | impacts up | impacts down | max DTE (um) | min DTE (um) |
|---|---|---|---|---|---|
{sweep_rows}

![damping](hypoid_axle_damping.png)

The same four damping ratios by continuation, in the paper's own reduced form: eq. 23 replaces the
mesh phase N_p phi_p by w_mesh t (here `phase: {{frequency}}` set from the steady speed at each pinion
torque), both gears stay free and torque-driven, and `ModelFlow` shoots on the coordinates a periodic
orbit returns to ({shot_states}; the angles are cyclic in the integral DTE form). One
branch followed up from 40 km/h, one down from 140 km/h; stable where every Floquet multiplier is inside
the unit circle. "Coexisting" is where a stable no-impact orbit (followed up) and a stable impacting
one (min DTE < b, followed down) exist at the same speed.

| damping ratio | coexisting (continuation) | no-impact branch, followed up, holds to \
| impacting branch, followed down, stable down to | bifurcations found (km/h) |
|---|---|---|---|---|
{continuation_rows}

![continuation](hypoid_axle_continuation.png)

The no-impact branch ends where its orbit first grazes the backlash boundary (min DTE = b): the flow is
not differentiable there (docs of `analysis/floquet.py`), so pseudo-arclength does not turn that corner
as the paper's AUTO branches do; past it the branch followed up runs on along the impacting orbits. The
impacting branch, followed down, ends where its stability is lost (the step falls below its minimum).
The trend is the paper's: the lower the damping, the slower the speed down to which impacting orbits
stay stable, and the wider the coexisting band. The bands agree with the brute-force sweeps above
within a sweep step; with constant k0 they are not the paper's 59-94 km/h (the sweep section: the fitted
load law moves the band).

The fitted set (k0 ~ T^{e:.3g}, linked to the pinion torque along the branch as the mesh
frequency is, damping ratio {own:g}):

| | coexisting (continuation) | no-impact branch, followed up, holds to | impacting branch, followed down, \
stable down to | bifurcations found (km/h) |
|---|---|---|---|---|
{fitted_row}

The sweeps of the same model gave {fitted_sweep_band}.
"""

HYPOID_DAMPING_RATIOS = (0.03, 0.05, 0.07, 0.10)     # chosen: the paper's four coefficients are lost


@dataclass
class HypoidDampingStudy:
    """Section 4's results: per damping ratio of HYPOID_DAMPING_RATIOS a sweep branch table and a
    continuation (constant k0), and the fitted set's continuation (k0 ~ T^e)."""
    own: float                   # the model file's (fitted) damping ratio
    tables: list[BranchTable]                  # per ratio (the model file's ratio: the sweep section's)
    continuations: list[ContinuationTable]     # per ratio
    fitted_continuation: ContinuationTable     # the fitted set's


def _measure_damping(data: ModelData, source: str, speeds: Sequence[float], vehicle: Vehicle, out: Path,
                     client: Client | None, progress: bool, base: BranchTable) -> HypoidDampingStudy:
    """Four mesh damping ratios by sweeps (``base``: the model file's ratio's table, constant k0) and by
    continuation; the fitted set by continuation; their two figures."""
    own = float(data["meshes"][0]["damping"]["ratio"])
    tabs = []
    for z in HYPOID_DAMPING_RATIOS:
        if z == own:
            tabs.append(base)
            continue
        r, bt = _hypoid_sweep(data, source, speeds, vehicle, client, progress,
                              overrides=(("meshes[0].damping.ratio", z),))
        tabs.append(_branch_table(r, bt))
    labels = [f"damping ratio {z:g}" for z in HYPOID_DAMPING_RATIOS]
    _plot_hypoid(tabs, labels, out / "hypoid_axle_damping.png",
                 "hypoid_axle: mesh damping (paper Figs. 10-11), up blue, down red")
    conts = [_hypoid_continuation(data, source, vehicle, z) for z in HYPOID_DAMPING_RATIOS]
    _plot_hypoid_continuation(conts, labels, out / "hypoid_axle_continuation.png")
    return HypoidDampingStudy(own=own, tables=tabs, continuations=conts,
                              fitted_continuation=_hypoid_continuation(data, source, vehicle, own,
                                                                       load_dependent=True))


def _damping_numbers(st: HypoidDampingStudy) -> dict[str, object]:
    def branch(side: ContinuedSide) -> dict[str, object]:
        return {"points": len(side["kmh"]), "end_kmh": side["end_kmh"], "stable_points": int(side["stable"].sum()),
                "bifurcations": side["bifurcations"]}
    return {"damping": {str(z): {"coexisting_kmh": t["coexisting"]} for z, t in zip(HYPOID_DAMPING_RATIOS, st.tables)},
            "continuation": {str(z): {"coexisting_kmh": c["coexisting"],
                                      **{k: branch(side) for k, side in (("up", c["up"]), ("down", c["down"]))
                                         if "kmh" in side}}
                             for z, c in zip(HYPOID_DAMPING_RATIOS, st.continuations)},
            "continuation_load_dependent": {"coexisting_kmh": st.fitted_continuation["coexisting"]}}


def _damping_text(st: HypoidDampingStudy, fitted: BranchTable) -> str:
    """``fitted``: the sweep section's table of the fitted set."""
    own, e = st.own, K0_LAW_EXPONENT
    return DAMPING_TEXT.format(
        own=own, e=e, sweep_rows="\n".join(_row(f"{z:g}", t) for z, t in zip(HYPOID_DAMPING_RATIOS, st.tables)),
        shot_states=", ".join(st.continuations[0]["state"]),
        continuation_rows="\n".join(_continuation_row(z, c) for z, c in zip(HYPOID_DAMPING_RATIOS, st.continuations)),
        fitted_row=_continuation_row(own, st.fitted_continuation).replace(
            f"| {own:g} |", f"| {own:g}, k0 ~ T^{e:.3g} |", 1),
        fitted_sweep_band=fmt_bands(fitted["coexisting"], "km/h", 1))


def _damping_section(rep: Report, data: ModelData, source: str, speeds: Sequence[float], vehicle: Vehicle, out: Path,
                     client: Client | None, progress: bool, base: BranchTable, fitted: BranchTable) -> None:
    """Section 4: four mesh damping ratios by sweeps and by continuation; the fitted set by continuation."""
    st = _measure_damping(data, source, speeds, vehicle, out, client, progress, base)
    rep.figures += ["hypoid_axle_damping.png", "hypoid_axle_continuation.png"]
    rep.numbers.update(_damping_numbers(st))
    rep.add("Mesh damping (section 3.2, Figs. 10-11)", _damping_text(st, fitted))


def _resonance_kmh(data: ModelData, source: str, vehicle: Vehicle) -> float:
    """The speed where the mesh frequency meets the natural frequency under the fitted k0 law."""
    from gear_dynamics.model.road_load import steady_torque
    kmh = np.linspace(40.0, 140.0, 1001)
    tq = np.array([steady_torque(vehicle, v) for v in kmh])
    k0 = np.array(_load_dependent_stiffness(data, vehicle, tq, K0_LAW_EXPONENT)[0][2])
    gap = _natural_frequency(data, source, 1.0) * np.sqrt(k0) - _mesh_frequency(data, vehicle, kmh)
    i = int(np.flatnonzero(np.diff(np.sign(gap)))[0])
    return float(kmh[i] - gap[i] * (kmh[i + 1] - kmh[i]) / (gap[i + 1] - gap[i]))


PROVENANCE_TEXT = """
Source of each number: **paper** (stated in its text), **derived** (follows from stated numbers:
docs/models/hypoid_axle.md), **chosen** (no number survives; the reason is in that document), **fitted**
(chosen by fitting the unknowns to the paper's published numbers, last section, with its spread).

| result | paper | ours | what it rests on | remaining difference, its measured cause |
|---|---|---|---|---|
{table}
"""


def _provenance(data: ModelData, source: str, vehicle: Vehicle, fitted: BranchTable, fit: BandFit,
                op: Mapping[str, float]) -> str:
    """The document's first section: per result, the paper's number, ours, and what it rests on."""
    best = fit["best"]
    mesh = data["meshes"][0]
    fitted_set = (f"fitted: I_p {data['bodies'][0]['inertia']:g} / I_g {data['bodies'][1]['inertia']:g} kg m^2, "
                  f"damping ratio {mesh['damping']['ratio']:g}, k0 ~ T^{K0_LAW_EXPONENT:.3g}")
    edge = (f"edges {best['edge_error_kmh']:.1f} km/h from the paper's, at the sweep's grid step"
            if best else "no fit")
    rows = [
        ("coexisting branches, sweeps up/down", "59-94 km/h", fmt_bands(fitted["coexisting"], "km/h", 1),
         f"{fitted_set}; paper: b = 75 um, vehicle data, C0, the 613 Hz resonance at 118 km/h", edge),
        ("impacts on deceleration", "down to 57 km/h", fmt_bands(fitted["ssi_down"], "km/h", 1), "as above",
         "the sweep finds stable responses only"),
        ("pinion speed at 62.4 km/h", "1497 rpm", f"{op['pinion_rpm']:.1f} rpm",
         "paper: 62.4 km/h, 87 N m; derived: N_p = 13, r; chosen: N_g = 38", "the chosen tooth ratio"),
        ("DTE at 62.4 km/h (Fig. 2)", "always above b = 75 um", f"min {op['dte_min_um']:.2f} um", fitted_set, ""),
        ("energy balance, integral form (Fig. 4(d))", "conserved",
         f"max abs(ratio - 1) = {op['energy_deviation']:.2e}", "the RK4 step", "the RK4 step"),
        ("resonance speed (w_n = w_mesh)", "118 km/h", f"{_resonance_kmh(data, source, vehicle):.1f} km/h",
         "derived: k0 from w_n at 118 km/h", "none (by construction)"),
        ("contact radii, unloaded TE harmonics, N_g", "lost / not given", "", "chosen",
         "what they move: the sections below (Figs. 12-17)"),
    ]
    return PROVENANCE_TEXT.format(table="\n".join("| " + " | ".join(r) + " |" for r in rows))


def _fit_section(rep: Report, data: ModelData, source: str, speeds: Sequence[float], vehicle: Vehicle,
                 client: Client | None, progress: bool, quick: bool) -> BandFit:
    """The unknowns fitted to the paper's band (issue 17); the model file holds the best set."""
    from gear_dynamics.analysis.reproduce.hypoid_fit import fit_band, fit_section, matches_model
    lo, hi = HYPOID_PAPER["coexisting_kmh"]
    paper_band = (float(lo), float(hi))
    fit = fit_band(data, source, vehicle, speeds, client, progress, paper_band, quick)
    in_model = matches_model(fit["best"], data, K0_LAW_EXPONENT)
    rep.numbers["fit"] = {"best": fit["best"], "within_5_kmh": fit["within"], "grid": fit["rows"],
                          "model_file_holds_best": in_model}
    k0 = float(data["meshes"][0]["stiffness"]["mean"])
    rep.add("Fitted unknowns: inertias, k0 law, mesh damping (the 59-94 km/h band)",
            fit_section(fit, speeds, paper_band, _natural_frequency(data, source, k0) / (2 * math.pi), in_model))
    return fit





# -- section 3.3: the parametric studies (Figs. 12-17) -----------------------------------------------------------

_K1, _K2 = "meshes[0].stiffness.harmonics[0].sin", "meshes[0].stiffness.harmonics[1].sin"
_RP, _RG = "meshes[0].contact_radius_pinion.harmonics[0].sin", "meshes[0].contact_radius_gear.harmonics[0].sin"
_E1S, _E1C = "meshes[0].transmission_error.harmonics[0].sin", "meshes[0].transmission_error.harmonics[0].cos"
_E2S = "meshes[0].transmission_error.harmonics[1].sin"


class FamilyNumbers(TypedDict):
    """_family_numbers' figures of merit of one sweep pair (km/h, um)."""
    max_um: float
    min_um: float
    max_kmh: float                                 # where the maximum is
    coexisting_kmh: list[tuple[float, float]]
    coexisting_width_kmh: float                    # the coexisting bands' total width, a grid step per edge
    dsi: bool                                      # double-sided impacts anywhere
    impacts_low_kmh: float | None                  # the slowest impact on the way down (None: no impacts)
    window_max_um: float                           # the maximum in the superharmonic window
    window_impacts: bool                           # impacts in that window


Overrides = tuple[tuple[str, float], ...]          # ((model-file path, SI value), ...)
# a paper's claim tested on a family's rows (and the families before it, by key)
ClaimTest = Callable[[Sequence[FamilyNumbers], Mapping[str, Sequence[FamilyNumbers]]], bool]


@dataclass(frozen=True)
class ParametricStudy:
    """One of the paper's families: a base case and one harmonic varied over ``values``.

    ``cases(v)`` gives the model-file overrides for value v (SI numbers, set before each sweep)."""
    figure: str               # the paper's figure number(s)
    key: str                  # PNG name part and --json key
    symbol: str               # the varied quantity, as the paper writes it, with its unit
    values: tuple[float, ...]
    cases: Callable[[float], Overrides]
    base: str                 # the base case in words
    paper: str                # the paper's finding (section 3.3), closely paraphrased
    claims: tuple[tuple[str, ClaimTest], ...] = ()     # (the paper's claim, its test), ...


def _col(nums: Sequence[FamilyNumbers], key: Literal["max_um", "coexisting_width_kmh"]) -> list[float]:
    return [n[key] for n in nums]


def _impacts_low(nums: Sequence[FamilyNumbers]) -> list[float]:
    """The slowest impact on the way down per row, inf where there is none."""
    return [n["impacts_low_kmh"] if n["impacts_low_kmh"] is not None else math.inf for n in nums]


def _narrower_and_later(nums: Sequence[FamilyNumbers], ref: Sequence[FamilyNumbers]) -> bool:
    """Against the reference family at the same |value|: no wider coexisting region, slowest impact no slower."""
    return all(n["coexisting_width_kmh"] <= r["coexisting_width_kmh"]
               and (n["impacts_low_kmh"] is None
                    or (r["impacts_low_kmh"] is not None and n["impacts_low_kmh"] >= r["impacts_low_kmh"]))
               for n, r in zip(nums, ref))


# the paper's claims of section 3.3 and their tests (ParametricStudy.claims)
_MAX_RISES: tuple[str, ClaimTest] = ("the maximum rises", lambda n, by: _trend(_col(n, "max_um")) == "rises")
_MAX_WITHIN_5_PERCENT: tuple[str, ClaimTest] = ("the maximum changes by less than 5 %",
                                                 lambda n, by: abs(n[-1]["max_um"] / n[0]["max_um"] - 1) < 0.05)
_SUPERHARMONIC_IMPACTS: tuple[str, ClaimTest] = ("superharmonic impacts appear",
                                                  lambda n, by: n[-1]["window_impacts"] and not n[0]["window_impacts"])
_K_S1_OUT_OF_PHASE_CLAIMS: tuple[tuple[str, ClaimTest], ...] = (
    _MAX_RISES, ("DSI at k_s1 = 0.5", lambda n, by: n[-1]["dsi"]))
_K_S1_IN_PHASE_CLAIMS: tuple[tuple[str, ClaimTest], ...] = (
    ("a narrower coexisting region and the slowest impact no slower than Fig. 12's at the same |k_s1|",
     lambda n, by: _narrower_and_later(n, by["k_s1_out_of_phase"])),
    ("no DSI", lambda n, by: not any(x["dsi"] for x in n)))
_CONTACT_RADII_CLAIMS: tuple[tuple[str, ClaimTest], ...] = (
    _MAX_RISES,
    ("the coexisting region widens", lambda n, by: _trend(_col(n, "coexisting_width_kmh")) == "rises"),
    ("the slowest impact moves to lower speed", lambda n, by: _trend(_impacts_low(n)) == "falls"),
    _SUPERHARMONIC_IMPACTS)
_TE_IN_PHASE_CLAIMS: tuple[tuple[str, ClaimTest], ...] = (
    ("the maximum falls", lambda n, by: _trend(_col(n, "max_um")) == "falls"),
    ("the coexisting region does not grow",
     lambda n, by: n[-1]["coexisting_width_kmh"] <= n[0]["coexisting_width_kmh"]))


def _parametric_studies_of(data: ModelData) -> list[ParametricStudy]:
    mesh = data["meshes"][0]
    k0 = float(mesh["stiffness"]["mean"])
    rp0, rg0 = float(mesh["contact_radius_pinion"]["mean"]), float(mesh["contact_radius_gear"]["mean"])
    e1 = float(mesh["transmission_error"]["harmonics"][0]["sin"])
    one_k = ((_K2, 0.0),)                               # eq. 24: the stiffness's fundamental harmonic only
    no_k = ((_K1, 0.0), (_K2, 0.0))

    def radii(r: float) -> Overrides:
        # "normalised ... equal for both gear wheels": R_s1 / R_0 the same on both, in phase with k_m
        return ((_RP, r * rp0), (_RG, r * rg0))
    e_alone = no_k + radii(0.1) + ((_E2S, 0.0),)        # Figs. 15-16: constant k_m, R_s1 = 0.1, e's first harmonic
    return [
        ParametricStudy("12", "k_s1_out_of_phase", "k_s1", (0.05, 0.1, 0.2, 0.3, 0.5),
                        lambda v: one_k + ((_K1, v * k0),),
                        "k_m = k0 (1 + k_s1 sin(Phi)), the radii and e nominal (e's first harmonic opposite "
                        "to k_m: out of phase)",
                        "a larger k_s1 raises the extreme amplitudes and triggers DSI branches (50 % brings DSI)",
                        _K_S1_OUT_OF_PHASE_CLAIMS),
        ParametricStudy("13", "k_s1_in_phase", "k_s1", (-0.05, -0.1, -0.2, -0.3, -0.5),
                        lambda v: one_k + ((_K1, v * k0),),
                        "as Fig. 12 with k_s1 < 0 (k_m in phase with e's first harmonic)",
                        "against Fig. 12 (out of phase): the coexisting region declines, both bifurcation points "
                        "move to higher speed, and no DSI appears (the in-phase variation cannot introduce it)",
                        _K_S1_IN_PHASE_CLAIMS),
        ParametricStudy("14", "contact_radii", "R_s1 / R_0", (0.0, 0.02, 0.05, 0.1, 0.2),
                        lambda v: one_k + ((_K1, 0.1 * k0),) + radii(v),
                        "k_s1 = 0.1, radii first harmonics R_p1 / R_p0 = R_g1 / R_g0 = R_s1 (in phase with "
                        "k_m), e nominal",
                        "larger radii variation aggravates the response, widens the coexisting region, moves "
                        "the bifurcation points to lower speed and activates superharmonic resonances",
                        _CONTACT_RADII_CLAIMS),
        ParametricStudy("15", "te_in_phase", "e_s1 (um)", (0.0, 2.0, 5.0, 10.0, 20.0),
                        lambda v: e_alone + ((_E1S, v * 1e-6), (_E1C, 0.0)),
                        "constant k_m, R_s1 = 0.1, e = e_s1 sin(Phi) alone (in phase with the radii)",
                        "a larger in-phase e_s1 smooths the response: the maximum falls (by almost 20 % at "
                        "the extreme value), the bifurcation points approach, the coexisting region shrinks",
                        _TE_IN_PHASE_CLAIMS),
        ParametricStudy("16", "te_quadrature", "e_c1 (um)", (0.0, 2.0, 5.0, 10.0, 20.0),
                        lambda v: e_alone + ((_E1S, 0.0), (_E1C, v * 1e-6)),
                        "as Fig. 15 with e = e_c1 cos(Phi) (pi/2 from the radii)",
                        "the nonlinear character is kept; the change in amplitude is trivial, the SSI region "
                        "grows slightly", (_MAX_WITHIN_5_PERCENT,)),
        ParametricStudy("17", "te_second_harmonic", "e_s2 (um)", (0.0, 0.5, 1.0, 2.0, 5.0),
                        lambda v: one_k + ((_K1, 0.1 * k0), (_E1S, e1), (_E2S, -v * 1e-6)),
                        "k_s1 = 0.1, first harmonics of the radii and e nominal, e_s2 sin(2 Phi) with the "
                        "nominal's sign",
                        "e_s2 barely changes the primary resonance; a larger e_s2 brings SSI near the "
                        "superharmonic 2 w_mesh = w_n", (_MAX_WITHIN_5_PERCENT, _SUPERHARMONIC_IMPACTS)),
    ]


def _trend(xs: Sequence[float]) -> str:
    d = np.diff(np.asarray(xs, float))
    return "rises" if np.all(d > 0) else "falls" if np.all(d < 0) else "not monotonic"


def _family_numbers(tab: BranchTable, window_kmh: tuple[float, float]) -> FamilyNumbers:
    """The figures of merit of one sweep pair: extremes, coexisting speeds, DSI, impacts near a speed window."""
    columns: tuple[Literal["kmh", "dte_max_um", "dte_min_um"], ...] = ("kmh", "dte_max_um", "dte_min_um")
    both = {k: np.concatenate([tab["up"][k], tab["down"][k]]) for k in columns}
    regimes = tab["up"]["regime"] + tab["down"]["regime"]
    lo, hi = window_kmh
    near = (both["kmh"] >= lo) & (both["kmh"] <= hi)
    step = float(np.diff(tab["up"]["kmh"]).min())
    down_impacts = tab["ssi_down"]
    return {"max_um": float(both["dte_max_um"].max()), "min_um": float(both["dte_min_um"].min()),
            "max_kmh": float(both["kmh"][int(np.argmax(both["dte_max_um"]))]),
            "coexisting_kmh": tab["coexisting"],
            "coexisting_width_kmh": sum(b - a + step for a, b in tab["coexisting"]),
            "dsi": any(r == "DSI" for r in regimes),
            "impacts_low_kmh": float(down_impacts[0][0]) if down_impacts else None,
            "window_max_um": float(both["dte_max_um"][near].max()),
            "window_impacts": any(r != "NI" for r, n in zip(regimes, near) if n)}


def _plot_family(study: ParametricStudy, tabs: Sequence[BranchTable], path: Path, backlash_um: float = 75.0) -> None:
    plt, path = figure(path)
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.4), dpi=100, squeeze=False, sharex=True)
    colors = plt.cm.viridis(np.linspace(0.0, 0.9, len(tabs)))
    for v, tab, c in zip(study.values, tabs, colors):
        for key, side, ls in (("up", tab["up"], "-"), ("down", tab["down"], "--")):
            axes[0][0].plot(side["kmh"], side["dte_max_um"], ls, color=c, lw=1.0,
                            label=f"{v:g}" if key == "up" else None)
            axes[0][1].plot(side["kmh"], side["dte_min_um"], ls, color=c, lw=1.0)
    for ax, what in zip(axes[0], ("(a) maximum", "(b) minimum")):
        _speed_panel(ax, f"{what} DTE", backlash_um)
    axes[0][0].set_ylabel("DTE (um); line: half backlash")
    axes[0][0].legend(fontsize=6, title=study.symbol, title_fontsize=6)
    fig.suptitle(f"hypoid_axle, Fig. {study.figure}: {study.symbol}; up solid, down dashed", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


PARAMETRIC_TEXT = """
Each of the paper's families as brute-force sweeps, 40-140 km/h up and down with the state carried (as
in the sweep section; constant k0, the model as it is otherwise), one sweep pair per value. A sweep
finds the stable responses only; the paper's AUTO branches also show the unstable ones. "Impacts near
{v_super:.0f} km/h": the window {window_low:.0f}-{window_high:.0f} km/h around the speed where 2 w_mesh = w_n
({wn_hz:.0f} Hz), the superharmonic resonance. Where the paper gives no values (the
amplitudes of its families are not in the text), the values are chosen; e is in um along the line of
action.

| Fig. | varied | paper | ours (computed from the tables below) | the paper's claims, tested on ours |
|---|---|---|---|---|
{summary}

{reading}

{families}
These are periodic (NI, SSI) or impacting responses found by sweeps, robust to the machine in their
regimes and bands; the edges move by a grid step with the sweep's step and start.
"""

FAMILY_TEXT = """### Fig. {figure}: {symbol}

Base: {base}.

| {symbol} | coexisting | impacts up | impacts down | DSI | max DTE (um) | min DTE (um) | \
max DTE at {window_low:.0f}-{window_high:.0f} km/h (um) |
|---|---|---|---|---|---|---|---|
{rows}

![Fig. {figure}]({name})
"""


@dataclass
class ParametricResults:
    """Figs. 12-17 as measured: per family its sweep tables and figures of merit (_family_numbers)."""
    wn: float                    # the natural frequency at the model file's k0, rad/s
    v_super: float               # km/h where 2 w_mesh = w_n
    window: tuple[float, float]              # km/h, the window around v_super
    studies: list[ParametricStudy]           # per family
    tables: dict[str, list[BranchTable]]     # family key -> per value
    numbers: dict[str, list[FamilyNumbers]]  # family key -> per value
    claims: dict[str, list[tuple[str, bool]]]    # family key -> [(the paper's claim, whether it holds on ours)]


def _measure_parametric(data: ModelData, source: str, speeds: Sequence[float], vehicle: Vehicle, out: Path,
                        client: Client | None, progress: bool) -> ParametricResults:
    """Figs. 12-17 as families of brute-force sweeps up and down (stable responses only: a sweep finds
    what attracts, where the paper's AUTO branches also show the unstable ones), and their figures."""
    wn = _natural_frequency(data, source, float(data["meshes"][0]["stiffness"]["mean"]))
    # the speed where the mesh frequency is w_n / 2 (the superharmonic 2 w_mesh = w_n)
    kmh = np.linspace(speeds[0], speeds[-1], 2001)
    v_super = float(np.interp(wn / 2, _mesh_frequency(data, vehicle, kmh), kmh))
    window = (v_super - 10.0, v_super + 10.0)
    studies = _parametric_studies_of(data)
    tables: dict[str, list[BranchTable]] = {}
    numbers: dict[str, list[FamilyNumbers]] = {}
    for study in studies:
        tabs: list[BranchTable] = []
        for v in study.values:
            r, bt = _hypoid_sweep(data, source, speeds, vehicle, client, progress, overrides=study.cases(v))
            tabs.append(_branch_table(r, bt))
        _plot_family(study, tabs, out / _family_png(study))
        tables[study.key], numbers[study.key] = tabs, [_family_numbers(t, window) for t in tabs]
    return ParametricResults(wn=wn, v_super=v_super, window=window, studies=studies, tables=tables, numbers=numbers,
                             claims=_claims_held(studies, numbers))


def _family_png(study: ParametricStudy) -> str:
    return f"hypoid_axle_fig{study.figure}_{study.key}.png"


def _family_text(study: ParametricStudy, tabs: Sequence[BranchTable], nums: Sequence[FamilyNumbers],
                 window: tuple[float, float]) -> str:
    rows = "\n".join(
        f"| {v:g} | {fmt_bands(t['coexisting'], 'km/h')} | {fmt_bands(t['ssi_up'], 'km/h')} | "
        f"{fmt_bands(t['ssi_down'], 'km/h')} | {'yes' if n['dsi'] else 'no'} | {n['max_um']:.1f} | "
        f"{n['min_um']:.1f} | {n['window_max_um']:.1f}{' (impacts)' if n['window_impacts'] else ''} |"
        for v, t, n in zip(study.values, tabs, nums))
    return FAMILY_TEXT.format(figure=study.figure, symbol=study.symbol, base=study.base, window_low=window[0],
                              window_high=window[1], rows=rows, name=_family_png(study))


def _family_ours(study: ParametricStudy, nums: Sequence[FamilyNumbers], v_super: float) -> str:
    """What our family shows, in the summary table's words."""
    mx, mn = [n["max_um"] for n in nums], [n["min_um"] for n in nums]
    width = [n["coexisting_width_kmh"] for n in nums]
    low = [n["impacts_low_kmh"] for n in nums]
    dsi_from = next((v for v, n in zip(study.values, nums) if n["dsi"]), None)
    sup_from = next((v for v, n in zip(study.values, nums) if n["window_impacts"]), None)
    lowest = "" if _trend(mx) != "not monotonic" else \
        f", lowest {min(mx):.0f} um at {study.values[int(np.argmin(mx))]:g} ({100 * (min(mx) / mx[0] - 1):+.0f} %)"
    return (f"max {_trend(mx)} ({mx[0]:.0f} -> {mx[-1]:.0f} um, {100 * (mx[-1] / mx[0] - 1):+.0f} %{lowest}); "
            f"min {_trend(mn)} ({mn[0]:.0f} -> {mn[-1]:.0f} um); coexisting over "
            f"{', '.join(f'{w:g}' for w in width)} km/h; slowest impact on the way down "
            f"{', '.join('-' if x is None else f'{x:g}' for x in low)} km/h; "
            f"DSI {'from ' + format(dsi_from, 'g') if dsi_from is not None else 'nowhere'}; impacts near "
            f"{v_super:.0f} km/h {'from ' + format(sup_from, 'g') if sup_from is not None else 'nowhere'}")


def _claims_held(studies: Sequence[ParametricStudy],
                 numbers: Mapping[str, list[FamilyNumbers]]) -> dict[str, list[tuple[str, bool]]]:
    """family key -> [(the paper's claim, whether it holds on ours)]; a claim may read the families before it."""
    by_key: dict[str, list[FamilyNumbers]] = {}
    held: dict[str, list[tuple[str, bool]]] = {}
    for study in studies:
        by_key[study.key] = numbers[study.key]
        held[study.key] = [(text, bool(test(by_key[study.key], by_key))) for text, test in study.claims]
    return held


def _parametric_numbers(pr: ParametricResults) -> dict[str, dict[str, object]]:
    out: dict[str, dict[str, object]] = {}
    for study in pr.studies:
        out[study.key] = {f"{v:g}": n for v, n in zip(study.values, pr.numbers[study.key])}
        out[study.key]["claims"] = dict(pr.claims[study.key])
    return out


def _parametric_text(pr: ParametricResults, data: ModelData, vehicle: Vehicle) -> str:
    summary = "\n".join(
        f"| {st.figure} | {st.symbol} {', '.join(f'{v:g}' for v in st.values)} | {st.paper} | "
        f"{_family_ours(st, pr.numbers[st.key], pr.v_super)} | "
        + "; ".join(f"{'holds' if ok else 'does not hold'}: {text}" for text, ok in pr.claims[st.key]) + " |"
        for st in pr.studies)
    families = "\n".join(_family_text(st, pr.tables[st.key], pr.numbers[st.key], pr.window) for st in pr.studies)
    return PARAMETRIC_TEXT.format(v_super=pr.v_super, window_low=pr.window[0], window_high=pr.window[1],
                                  wn_hz=pr.wn / (2 * math.pi), summary=summary,
                                  reading=_te_reading(data, vehicle, pr.studies, pr.numbers), families=families)


def _parametric_studies(rep: Report, data: ModelData, source: str, speeds: Sequence[float], vehicle: Vehicle,
                        out: Path, client: Client | None, progress: bool) -> None:
    pr = _measure_parametric(data, source, speeds, vehicle, out, client, progress)
    rep.figures += [_family_png(st) for st in pr.studies]
    rep.numbers["parametric"] = _parametric_numbers(pr)
    rep.add("Parametric studies: stiffness phase, contact radii, transmission error (section 3.3, Figs. 12-17)",
            _parametric_text(pr, data, vehicle))


def _te_reading(data: ModelData, vehicle: Vehicle, studies: Sequence[ParametricStudy],
               by_key: Mapping[str, Sequence[FamilyNumbers]]) -> str:
    """Why Figs. 15-16 go as they do here: with constant k_m and conjugate radii the radii act through the
    moment arms, a torque ripple R_s1 R_p0 F sin(Phi), i.e. a transmission error R_s1 F / k0 in phase with
    R; an in-phase e_s1 of that size offsets it, a quadrature e_c1 cannot."""
    from gear_dynamics.model.road_load import steady_torque
    mesh = data["meshes"][0]
    st = {x.key: x for x in studies}
    inph, quad = by_key["te_in_phase"], by_key["te_quadrature"]
    v_peak = inph[0]["max_kmh"]
    force = steady_torque(vehicle, v_peak) / float(mesh["contact_radius_pinion"]["mean"])
    equivalent_um = 1e6 * 0.1 * force / float(mesh["stiffness"]["mean"])
    mx = [n["max_um"] for n in inph]
    best = int(np.argmin(mx))
    small = [v for v, n in zip(st["te_quadrature"].values, quad) if abs(n["max_um"] / quad[0]["max_um"] - 1) < 0.05]
    return (f"Reading Figs. 15-16: with constant k_m and conjugate radii (R_s1 = 0.1 on both), the radii excite "
            f"the pair through the moment arms, a torque ripple R_s1 R_p0 F sin(Phi), i.e. a transmission error "
            f"R_s1 F / k0 = {equivalent_um:.1f} um at {v_peak:g} km/h (where the response peaks; F = T_p / R_p0). An "
            f"in-phase e_s1 of about that size offsets it: the maximum is lowest at e_s1 = "
            f"{st['te_in_phase'].values[best]:g} um ({100 * (mx[best] / mx[0] - 1):+.0f} %, the paper: almost "
            f"-20 % at its extreme value, which the text does not give), and past it e_s1 itself drives the pair "
            f"({st['te_in_phase'].values[-1]:g} um: {100 * (mx[-1] / mx[0] - 1):+.0f} %). A quadrature e_c1 "
            f"cannot offset it: the maximum changes by less than 5 % up to e_c1 = {max(small):g} um and grows "
            f"beyond, so the paper's \"trivial\" difference holds for amplitudes of that size.")
