"""Bifurcation sweeps: one model parameter stepped through values, on Dask or serially.

At every value the model is rebuilt from its YAML data with the parameter set
(``model_path``), integrated with RK4 at ``steps_per_period`` steps per mesh period
for ``transient_periods`` (discarded) and then ``record_periods`` (kept). Kept per
point: the Poincare points (the DTE where the mesh phase crosses a multiple of
2 pi, ``poincare.poincare_section``), max/min/mean/std of the DTE, the fractions
of time on each flank and separated, the mesh frequency, and the indicators of
``window_analysis.analyze_window`` over the recorded periods (Poincare period, 0-1
test K, Rosenstein exponent, contact regime, verdict) that the stability map is
made of.

Directions: ``forward`` (increasing order of the values), ``backward`` or ``both``.
With ``carry_state`` every point starts from the final state of the previous one in
its direction (the hypoid paper's acceleration and deceleration runs, which is how
coexisting branches show up); a direction is then one chain, integrated in order.
Without it every point starts from the model's initial conditions and points are
independent. The backward chain starts at its first value from the initial
conditions too (it is not the continuation of the forward run), so the two
directions are independent chains.

Parallel runs: chains (carry) or chunks of points (independent) are Dask tasks;
each task rebuilds its model and Simulator from the YAML data (plain, picklable
data) and numba loads the compiled kernels from its disk cache. The arithmetic of
a point does not depend on where it runs, so a Dask run equals the serial run bit
for bit (tested).
"""
from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np
import numpy.typing as npt

from gear_dynamics.analysis.contact_regime import REGIME_NAMES
from gear_dynamics.analysis.model_path import ModelData, compiled_with
from gear_dynamics.analysis.window_analysis import WindowAnalysis, analyze_window
from gear_dynamics.errors import ConfigError

if TYPE_CHECKING:
    from distributed import Client, LocalCluster

    from gear_dynamics.model.compiled import CompiledModel
    from gear_dynamics.model.simulator import MeshSamples, SimState, Simulator
    from gear_dynamics.model.spec.types import ModelSpec

DIRECTIONS = ("forward", "backward", "both")
VERDICTS = {0: "unknown", 1: "stable", 2: "unstable"}


@dataclass(frozen=True)
class SweepSettings:
    parameter: str                       # path in the model file, e.g. meshes[0].phase.frequency
    values: tuple[float, ...]            # parameter values in increasing sweep order
    direction: str = "forward"
    carry_state: bool = True
    transient_periods: int = 300         # mesh periods integrated and dropped at every point
    record_periods: int = 100            # mesh periods kept
    steps_per_period: int = 64           # RK4 steps per mesh period
    mesh: str | None = None              # mesh whose DTE is recorded (default: the first)
    line: int = 0
    overrides: tuple[tuple[str, object], ...] = ()   # ((path, value), ...) set on the model before the parameter
    max_dt: float = math.inf             # RK4 step cap (time units): more steps per period when T/steps exceeds it
    rigid_start: bool = True             # fresh starts: initial velocities scaled to the speed drive's value
    # ((path, xs, ys), ...): path set to interp(value, xs, ys) at each point
    linked: tuple[tuple[str, Sequence[float], Sequence[float]], ...] = ()
    # while the verdict is "unknown (too short)" (window_analysis, convergence.py), the recording is
    # doubled, up to this many mesh periods (0: record_periods, no extension)
    max_record_periods: int = 0

    def validate(self, source: str = "sweep") -> None:
        if self.direction not in DIRECTIONS:
            raise ConfigError(source, "direction", self.direction, f"one of {DIRECTIONS}")
        if len(self.values) < 1 or not all(math.isfinite(float(v)) for v in self.values):
            raise ConfigError(source, "values", self.values, "one or more finite numbers")
        for key in ("record_periods", "steps_per_period"):
            if int(getattr(self, key)) < 1:
                raise ConfigError(source, key, getattr(self, key), "an integer >= 1")
        if int(self.max_record_periods) < 0:
            raise ConfigError(source, "max_record_periods", self.max_record_periods, "an integer >= 0")
        if int(self.transient_periods) < 0:
            raise ConfigError(source, "transient_periods", self.transient_periods, "an integer >= 0")


@dataclass
class PointResult:
    direction: int            # +1 forward, -1 backward
    index: int                # position in the direction's order
    value: float
    mesh_frequency: float     # rad per time unit at the point's start
    pinion_speed: float       # mean |pinion speed| over the recorded periods, rad/s (NaN: no pinion DOF)
    poincare: np.ndarray      # DTE at mesh-phase multiples of 2 pi over the recorded periods
    dte_max: float
    dte_min: float
    dte_mean: float
    dte_std: float
    contact_fraction: tuple[float, float, float]   # (drive flank, separated, back flank) fractions of samples
    period: int               # Poincare period (0: none found up to poincare.MAX_PERIOD)
    zero_one_k: float         # 0-1 test K of the section's DTE
    lyapunov_series: float    # Rosenstein estimate from the section (1/time unit)
    regime: int               # contact_regime code (NI, SSI, DSI)
    verdict: int              # window_analysis VERDICT_*
    reason: str
    dte: np.ndarray | None = None   # recorded DTE per step (kept only when asked)
    record_periods: int = 0         # mesh periods recorded (more than asked when the verdict needed them)
    section_samples: int = 0        # once-per-cycle samples period, K and the exponent came from
    zero_one_k_half: float = math.nan      # K from the newest half of them (the convergence check)
    lyapunov_series_half: float = math.nan # the exponent from the newest half (1/time unit)
    period_half: int = 0                   # the period from the newest half


@dataclass
class SweepResult:
    settings: SweepSettings
    source: str
    mesh: str
    points: list[PointResult] = field(default_factory=list)   # forward first (increasing), then backward

    def direction(self, sign: int) -> list[PointResult]:
        return [p for p in self.points if p.direction == sign]

    def arrays(self) -> dict[str, np.ndarray]:
        """Flat arrays (one row per point) for NPZ output; Poincare points NaN-padded."""
        n = len(self.points)
        width = max((len(p.poincare) for p in self.points), default=0)
        pc = np.full((n, width), np.nan)
        for i, p in enumerate(self.points):
            pc[i, :len(p.poincare)] = p.poincare

        def col(key: str) -> np.ndarray:
            return np.array([getattr(p, key) for p in self.points], dtype=float)
        return {"direction": np.array([p.direction for p in self.points], np.int8),
                "index": np.array([p.index for p in self.points], np.int64),
                "value": col("value"), "mesh_frequency": col("mesh_frequency"),
                "pinion_speed": col("pinion_speed"),
                "dte_max": col("dte_max"), "dte_min": col("dte_min"), "dte_mean": col("dte_mean"),
                "dte_std": col("dte_std"), "period": col("period").astype(np.int64),
                "point_record_periods": col("record_periods").astype(np.int64),
                "section_samples": col("section_samples").astype(np.int64),
                "zero_one_k_half": col("zero_one_k_half"), "lyapunov_series_half": col("lyapunov_series_half"),
                "period_half": col("period_half").astype(np.int64),
                "zero_one_k": col("zero_one_k"), "lyapunov_series": col("lyapunov_series"),
                "regime": col("regime").astype(np.int64), "verdict": col("verdict").astype(np.int64),
                "contact_fraction": np.array([p.contact_fraction for p in self.points], dtype=float).reshape(n, 3),
                "poincare": pc}


# -- one point -------------------------------------------------------------------------------------------

Carried = tuple["SimState", float]     # a point's final state and its mesh frequency, for the next point


def _start_state(sim: Simulator, spec: ModelSpec, carried: Carried | None, w_new: float) -> SimState:
    """A fresh state, or the carried one adopted by this point's Simulator with this model's drive inputs.

    A time-periodic mesh (phase = w t) would see its excitation phase jump by (w_new - w_old) t
    when w changes under a carried state; the clock is moved instead, t -> t w_old / w_new, so the
    phase runs on continuously, as it does when a rig changes speed (the delay history moves with it).
    """
    if carried is None:
        return sim.initial_state()
    old, w_old = carried
    state = sim.adopt(old)
    state.drive[:] = [d.value for d in spec.drives]
    if all(m.phase_dof is None for m in spec.meshes) and w_old > 0 and w_new != w_old:
        shift = state.t * (w_old / w_new - 1.0)
        state.t += shift
        state.hmeta[0] += shift
    return state


def _rolling_at_speed_drive(model: CompiledModel, y: npt.ArrayLike) -> np.ndarray:
    """A copy of state ``y`` rolling rigidly at this point's speed drive (unchanged without one): the
    speed the point settles at, from which its mesh period follows. The state itself (a fresh start, or
    the previous point's) still turns at its own speed, which need not be this point's when the mesh's
    phase DOF is not the driven one."""
    from gear_dynamics.model.timing import scale_to_speed
    y = np.array(y, dtype=float, copy=True)
    for d in model.spec.drives:
        if d.mode == "speed":
            if math.isfinite(d.value):
                scale_to_speed(model, y, d.dof, d.value)
            break
    return y


def _scale_to_speed_drive(model: CompiledModel, state: SimState) -> None:
    """A fresh sweep point starts rolling rigidly at its speed drive's value (timing.scale_to_speed),
    not with the drive DOF alone jumped to it."""
    from gear_dynamics.model.timing import scale_to_speed
    for d in model.spec.drives:
        if d.mode == "speed":
            if math.isfinite(d.value):
                scale_to_speed(model, state.y, d.dof, d.value)
            return


def simulate_point(data: ModelData, source: str, settings: SweepSettings, value: float,
                   carried: Carried | None = None, keep_dte: bool = False) -> tuple[PointResult, Carried]:
    """Integrate one sweep point; returns (PointResult without direction/index, (final SimState, w)).

    ``carried``: the (state, mesh frequency) a previous point returned, or None for a fresh start.
    """
    from gear_dynamics.model.timing import mesh_frequency

    model = _point_model(data, source, settings, value)
    spec = model.spec
    mesh = settings.mesh or spec.meshes[0].name
    y = model.initial_state() if carried is None else carried[0].y
    drives = np.array([d.value for d in spec.drives], dtype=float)
    w = mesh_frequency(model, _rolling_at_speed_drive(model, y), drives, mesh)
    if not w > 0 and carried is None and spec.solver.get("dt"):
        carried = (_spun_up(model, settings, value), 0.0)
        w = mesh_frequency(model, carried[0].y, drives, mesh)
    if not (w > 0 and math.isfinite(w)):
        raise ConfigError(source, settings.parameter, value,
                          f"a value at which mesh {mesh} turns (mesh frequency {w!r})")
    period = 2 * math.pi / w
    steps = max(int(settings.steps_per_period), int(math.ceil(period / settings.max_dt - 1e-9)))
    dt = period / steps
    rec = _rk4(model, settings, value, dt, dt)
    state = _start_state(rec, spec, carried, w)
    if carried is None and settings.rigid_start:
        _scale_to_speed_drive(model, state)
    if settings.transient_periods > 0:
        # samples once per mesh period only: the transient is dropped
        skip = _rk4(model, settings, value, dt, period)
        skip.advance(state, settings.transient_periods * period)
    teeth = spec.mesh(mesh).teeth_pinion if spec.mesh(mesh).phase_dof is not None else 1.0
    ms, win, recorded = _record_until_converged(rec, state, settings, mesh, period, dt, teeth)
    return _point_result(value, w, ms, win, recorded, keep_dte), (state, w)


def _point_model(data: ModelData, source: str, settings: SweepSettings, value: float) -> CompiledModel:
    """The model at this point: the settings' overrides, the swept parameter at ``value`` and the linked
    parameters interpolated at it."""
    values: dict[str, object] = dict(settings.overrides)
    values[settings.parameter] = float(value)
    for path, xs, ys in settings.linked:
        values[path] = float(np.interp(float(value), xs, ys))
    return compiled_with(data, source, values)


def _rk4(model: CompiledModel, settings: SweepSettings, value: float, dt: float, sample_period: float) -> Simulator:
    """An RK4 Simulator of step ``dt``: the sweep picks its step per forcing period; the registry checks it
    (and the delay history)."""
    from gear_dynamics.model import Simulator
    from gear_dynamics.model.solvers import solver_for
    solver, sample = solver_for(model, {"method": "rk4", "dt": dt, "sample_period": sample_period},
                                source=f"sweep at {settings.parameter} = {float(value):.9g}")
    return Simulator(model, solver, sample_period=sample)


def _spun_up(model: CompiledModel, settings: SweepSettings, value: float) -> SimState:
    """A model that starts at rest (torque-driven, no initial speed) spun up with its own step, for as
    many of its own mesh periods as the transient: a state with a mesh period."""
    dt0 = float(model.spec.solver["dt"])
    n0 = int(model.spec.solver.get("steps_per_mesh_period") or settings.steps_per_period)
    spin = _rk4(model, settings, value, dt0, dt0 * n0)
    first = spin.initial_state()
    spin.advance(first, max(1, settings.transient_periods) * n0 * dt0)
    return first


def _point_result(value: float, w: float, ms: MeshSamples, win: WindowAnalysis, recorded: int,
                  keep_dte: bool) -> PointResult:
    """The point's PointResult (direction and index 0: the sweep sets them) from its recording's samples
    and analysis."""
    contact = ms.contact
    n = max(len(contact), 1)
    speed = float(np.mean(np.abs(ms.pinion_speed))) if np.all(np.isfinite(ms.pinion_speed)) else math.nan
    return PointResult(0, 0, float(value), float(w), speed, np.asarray(win.section_dte, float),
                       float(ms.dte.max()), float(ms.dte.min()), float(ms.dte.mean()), float(ms.dte.std()),
                       (float(np.sum(contact > 0)) / n, float(np.sum(contact == 0)) / n,
                        float(np.sum(contact < 0)) / n),
                       int(win.poincare_period), float(win.zero_one_test_k), float(win.largest_lyapunov_exponent),
                       int(win.contact_regime), int(win.verdict), win.verdict_reason,
                       ms.dte.copy() if keep_dte else None, recorded, int(win.section_sample_count),
                       float(win.zero_one_test_k_half), float(win.largest_lyapunov_exponent_half),
                       int(win.poincare_period_half))


def _record_until_converged(rec: Simulator, state: SimState, settings: SweepSettings, mesh: str, period: float,
                            dt: float, teeth: float | None) -> tuple[MeshSamples, WindowAnalysis, int]:
    """Record ``record_periods`` mesh periods and analyse them; while the verdict is "unknown (too
    short)", record as many again (doubling the data) up to ``max_record_periods``.
    Returns (MeshSamples of the whole recording, WindowAnalysis, mesh periods recorded)."""
    from gear_dynamics.model.simulator import MeshSamples
    limit = max(int(settings.record_periods), int(settings.max_record_periods))
    parts: list[MeshSamples] = []
    recorded = 0
    more = int(settings.record_periods)
    while True:
        parts.append(rec.advance(state, more * period).mesh(mesh, settings.line))
        recorded += more
        ms = parts[0] if len(parts) == 1 else MeshSamples(
            *(np.concatenate([getattr(p, f) for p in parts]) for f in MeshSamples.__dataclass_fields__))
        win = analyze_window(ms.dte, ms.dte_rate, ms.force, ms.pinion_speed, ms.mesh_phase, ms.contact, dt,
                             pinion_teeth=teeth)
        if not win.too_short or recorded >= limit:
            return ms, win, recorded
        more = min(recorded, limit - recorded)


# -- chains and tasks ------------------------------------------------------------------------------------

def run_chain(data: ModelData, source: str, settings: SweepSettings, sign: int, indices: Sequence[int],
              values: Sequence[float], carry: bool) -> list[PointResult]:
    """Points of one direction in order (a Dask task): carried state or fresh starts."""
    out: list[PointResult] = []
    state: Carried | None = None
    for i, v in zip(indices, values):
        res, final = simulate_point(data, source, settings, v, state if carry else None)
        res.direction, res.index = sign, i
        out.append(res)
        state = final
    return out


Task = tuple[int, list[int], list[float], bool]     # (sign, indices, values, carry state)


def plan(settings: SweepSettings, n_chunks: int = 1) -> list[Task]:
    """Tasks as (sign, indices, values, carry): one per direction when carrying state, else chunks."""
    vals = [float(v) for v in settings.values]
    dirs = {"forward": [1], "backward": [-1], "both": [1, -1]}[settings.direction]
    tasks: list[Task] = []
    for sign in dirs:
        ordered = vals if sign > 0 else vals[::-1]
        idx = list(range(len(ordered)))
        if settings.carry_state:
            tasks.append((sign, idx, ordered, True))
        else:
            size = max(1, math.ceil(len(ordered) / max(1, n_chunks)))
            for s in range(0, len(ordered), size):
                tasks.append((sign, idx[s:s + size], ordered[s:s + size], False))
    return tasks


def local_cluster(n_workers: int) -> LocalCluster:
    """A loopback-only LocalCluster of worker processes (no dashboard), one thread each.

    Two of Dask's worker defaults are turned off, as they give a sweep nothing: its
    MALLOC_TRIM_THRESHOLD_ (set, it turns off glibc's dynamic mmap threshold, so every point's
    sample arrays are mapped and zeroed anew; bench_sweep's serial run with it set took 6 % more
    and 2 % less time in two comparisons, within the machine's noise) and the statistical
    profiler (a thread sampling the stack every 10 ms).
    """
    import dask
    from distributed import LocalCluster
    with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
                          "distributed.worker.profile.enabled": False}):
        # distributed's LocalCluster.__init__ carries no annotations
        return LocalCluster(n_workers=n_workers, threads_per_worker=1,   # type: ignore[no-untyped-call]
                            processes=True, host="127.0.0.1", dashboard_address=None)


def run_sweep(data: ModelData, source: str, settings: SweepSettings, *, client: Client | None = None,
              progress: bool = False) -> SweepResult:
    """Run a sweep serially (``client=None``) or on a ``distributed.Client``; same numbers either way."""
    settings.validate(source)
    compiled = compiled_with(data, source, dict(settings.overrides))   # bad paths fail here, once
    settings_mesh = settings.mesh or compiled.spec.meshes[0].name
    if settings.mesh is not None and settings.mesh not in [m.name for m in compiled.spec.meshes]:
        raise ConfigError(source, "mesh", settings.mesh, f"one of {[m.name for m in compiled.spec.meshes]}")
    compiled_with(data, source, {**dict(settings.overrides), settings.parameter: float(settings.values[0])})
    result = SweepResult(settings, source, settings_mesh)
    n_points = len(settings.values) * (2 if settings.direction == "both" else 1)
    bar = _bar(progress, n_points)
    chunks = 1
    if client is not None:
        n_workers = max(1, len(client.scheduler_info().get("workers", {})))
        chunks = 4 * n_workers
    tasks = plan(settings, chunks)
    pieces: dict[int, list[PointResult]] = {}
    try:
        if client is None:
            for k, (sign, idx, vals, carry) in enumerate(tasks):
                out = []
                state = None
                for i, v in zip(idx, vals):
                    res, final = simulate_point(data, source, settings, v, state if carry else None)
                    res.direction, res.index = sign, i
                    out.append(res)
                    state = final
                    bar.update(1)
                pieces[k] = out
        else:
            from distributed import as_completed
            futures = {client.submit(run_chain, data, source, settings, sign, idx, vals, carry, pure=False): k
                       for k, (sign, idx, vals, carry) in enumerate(tasks)}
            for fut in as_completed(list(futures)):   # type: ignore[no-untyped-call]  # unannotated in distributed
                out = fut.result()
                pieces[futures[fut]] = out
                bar.update(len(out))
    finally:
        bar.close()
    for k in range(len(tasks)):
        result.points.extend(pieces[k])
    return result


class _Progress(Protocol):
    """What run_sweep uses of a tqdm bar."""
    def update(self, n: int) -> object: ...

    def close(self) -> None: ...


class _NoBar:
    def update(self, n: int) -> None:
        pass

    def close(self) -> None:
        pass


def _bar(progress: bool, total: int) -> _Progress:
    if not progress:
        return _NoBar()
    from tqdm import tqdm
    bar: _Progress = tqdm(total=total, unit="point", desc="sweep", leave=False)
    return bar


# -- output ----------------------------------------------------------------------------------------------

def write_npz(result: SweepResult, path: str | Path) -> None:
    s = result.settings
    # numpy's stubs type savez's keyword allow_pickle as bool, and a **dict might hold that key
    np.savez_compressed(path, parameter=np.array(s.parameter), source=np.array(result.source),
                        mesh=np.array(result.mesh), transient_periods=s.transient_periods,
                        record_periods=s.record_periods, max_record_periods=s.max_record_periods,
                        steps_per_period=s.steps_per_period,
                        carry_state=s.carry_state, **result.arrays())  # type: ignore[arg-type]  # SweepResult.arrays keys


def write_csv(result: SweepResult, path: str | Path) -> None:
    """One row per point: direction, index, value, mesh frequency, DTE statistics, contact fractions."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["direction", "index", result.settings.parameter, "mesh_frequency", "pinion_speed_rad_s",
                    "dte_max", "dte_min",
                    "dte_mean", "dte_std", "drive_flank_fraction", "separated_fraction", "back_flank_fraction",
                    "poincare_points", "period", "zero_one_k", "lyapunov_series", "record_periods",
                    "section_samples", "period_half", "zero_one_k_half", "lyapunov_series_half",
                    "regime", "verdict", "reason"])
        for p in result.points:
            w.writerow(["forward" if p.direction > 0 else "backward", p.index, repr(p.value),
                        repr(p.mesh_frequency), repr(p.pinion_speed), repr(p.dte_max), repr(p.dte_min),
                        repr(p.dte_mean),
                        repr(p.dte_std), *(repr(c) for c in p.contact_fraction), len(p.poincare), p.period,
                        repr(p.zero_one_k), repr(p.lyapunov_series), p.record_periods, p.section_samples,
                        p.period_half, repr(p.zero_one_k_half), repr(p.lyapunov_series_half),
                        REGIME_NAMES.get(p.regime, p.regime),
                        VERDICTS.get(p.verdict, p.verdict), p.reason])


def plot_bifurcation(result: SweepResult, path: str | Path, title: str | None = None, last: int | None = None,
                     xscale: float = 1.0, xlabel: str | None = None) -> None:
    """Poincare points (dots) and max/min DTE (lines) against the parameter, both directions in one figure."""
    from gear_dynamics.analysis.plots import pyplot
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.0, 4.2), dpi=110)
    styles = {1: ("tab:blue", "forward (increasing)"), -1: ("tab:red", "backward (decreasing)")}
    for sign, (color, label) in styles.items():
        pts = result.direction(sign)
        if not pts:
            continue
        xs: list[np.ndarray] = []
        ys: list[np.ndarray] = []
        for p in pts:
            pc = p.poincare if last is None else p.poincare[-last:]
            xs.append(np.full(len(pc), p.value * xscale))
            ys.append(pc)
        ax.plot(np.concatenate(xs), np.concatenate(ys), ".", ms=1.6, color=color, alpha=0.6,
                label=f"{label}: Poincare points")
        v = np.array([p.value for p in pts]) * xscale
        ax.plot(v, [p.dte_max for p in pts], "-", lw=0.8, color=color, alpha=0.8, label=f"{label}: max/min DTE")
        ax.plot(v, [p.dte_min for p in pts], "-", lw=0.8, color=color, alpha=0.8)
    ax.set_xlabel(xlabel or result.settings.parameter)
    ax.set_ylabel(f"DTE of mesh {result.mesh}")
    ax.set_title(title or f"{result.settings.parameter} sweep", fontsize=10)
    ax.legend(fontsize=7, markerscale=4, loc="best")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


_RANK = {2: 2, 0: 1, 1: 0}     # unstable worse than unknown worse than stable


StabilityPoint = tuple[float, str, str, int, str]   # stability_map.bands_from_points' points


def stability_points(result: SweepResult) -> list[StabilityPoint]:
    """(pinion speed rad/s, regime, verdict, period, note) per swept value: the worse of the directions.

    Where the forward and backward runs disagree (coexisting branches), the map must warn for the
    worse one: an unstable verdict of either direction makes the point unstable.
    """
    from gear_dynamics.analysis.contact_regime import REGIME_NAMES
    by_value: dict[float, PointResult] = {}
    for p in result.points:
        if not math.isfinite(p.pinion_speed):
            continue
        key = p.value
        best = by_value.get(key)
        if best is None or _RANK[p.verdict] > _RANK[best.verdict]:
            by_value[key] = p
    out: list[StabilityPoint] = []
    for p in by_value.values():
        where = "forward" if p.direction > 0 else "backward"
        out.append((p.pinion_speed, REGIME_NAMES.get(p.regime, "unknown"), VERDICTS.get(p.verdict, "unknown"),
                    int(p.period), f"{where} sweep at {result.settings.parameter} = {p.value:.6g}: {p.reason}"))
    return out


def write_stability_map(result: SweepResult, path: str | Path, model_name: str, generated_by: str = "") -> Path | None:
    """The sweep's stability map (``stability_map`` format, pinion-speed bands); None when the mesh has
    no pinion speed (a time-periodic model has no speed to map)."""
    pts = stability_points(result)
    if not pts:
        return None
    from gear_dynamics.analysis import stability_map as sm
    smap = sm.StabilityMap(model_name, result.mesh, tuple(sm.bands_from_points(pts)), generated_by)
    return sm.write_stability_map(path, smap)
