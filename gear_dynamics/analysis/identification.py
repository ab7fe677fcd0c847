"""Model calibration from a recorded run: bounded nonlinear least squares of model parameters.

The model is replayed from the run's drive inputs by a *replay* object (duck-typed:
``replay.run_data(data, source) -> ReplayOutput`` with ``t``, ``x``, ``mesh_phase``, ``diverged``;
the command line uses :class:`gear_dynamics.hil.replay.RigReplay`, the class ``validate-bag``
runs) and read at the measured samples' mesh phase (order tracking: a small difference in the
speed history does not show as a phase error; the phase offset is found once with the file's
model). The residual is, by default, per window of ``window_cycles`` mesh cycles the window
mean and the amplitudes of mesh orders 1..``orders`` of model minus measurement ("orders"):
smooth in the parameters where the sample-by-sample residual ("time", also available) is rough
across a resonance (contact loss there makes the response's phase jump with a small parameter
change; docs/identification.md shows both). The fit is ``scipy.optimize.least_squares``
(trust region reflective, bounded) on the parameters divided by their file values; its Jacobian
is by forward differences (1 % steps: finer ones see the response's small-scale roughness), one
replay a column, the columns in parallel on a ``distributed.Client`` when one is given. The phase
offset is a nuisance parameter: after the fit it is found again with the fitted model and the fit
goes on from its solution (``_realign``); a residual above ``max_noise_ratio`` x what the measured
noise and the replay's step error leave (``_step_residual``) sends the fit off again from the file's
values and its solution (``_go_on``).

At the solution theta (n parameters, m residual values r, Jacobian J):

* covariance: Newey-West (:func:`covariance`; a model error is correlated from window to window,
  sensor noise is not); the 95 % interval theta_i +- (t(0.975, m - n) sqrt(C_ii) + |delta_i|), delta
  the shift that the replay at half the step implies, -(J^T J)^-1 J^T (r_half - r) (``_step_shift``:
  the replay's numerical error, a bias, added to the noise's half-width);
* the correlation matrix C_ij / sqrt(C_ii C_jj);
* sensitivity: the RMS change of the residual's values for +1 % of the parameter (signal unit);
* **not identifiable from this bag**: a parameter with no effect (its interval reaches across its
  bounds or beyond +-100 % of its value) or correlated with another by more than
  ``max_correlation`` in magnitude: reported so, not as a number;
* a cost profile checks each interval: at theta_i + k h_i (h_i the half-width, k in
  ``profile_points``) with the others at their linearised conditional optimum, one replay each
  (all in parallel); kept is the cost rise over the rise of a quadratic cost, 1 where the
  interval's linearisation holds (``Estimate.profile``);
* residual RMS before and after, and the mesh-order amplitudes over the whole segment of the
  measured signal, the model before and after, and of the residuals.
"""
from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol, TypeVar

import numpy as np
import numpy.typing as npt

from gear_dynamics.analysis.fit_parameters import FitParameter, apply_values
from gear_dynamics.analysis.model_path import ModelData
from gear_dynamics.errors import GearDynamicsError

if TYPE_CHECKING:
    from distributed import Client, Future
    from scipy.optimize import OptimizeResult  # scipy ships no types: Any to the checker

RESIDUALS = ("orders", "time")

Vector = Sequence[float] | np.ndarray      # parameter values, in the order of Problem.params
Key = tuple[float, ...]                     # a Vector as the Evaluator's caches hold it
Rotor = tuple[np.ndarray, np.ndarray]       # real and imaginary part of exp(-i h phase)
T = TypeVar("T")


class ReplayedRun(Protocol):
    """What a replay gives (hil.replay.ReplayOutput is one)."""
    @property
    def t(self) -> np.ndarray: ...              # stream time, s
    @property
    def x(self) -> np.ndarray: ...              # the signal
    @property
    def mesh_phase(self) -> np.ndarray: ...     # the mesh's unwrapped phase, rad
    @property
    def diverged(self) -> int: ...              # blocks that diverged


class Replay(Protocol):
    """The model replayed from a run's drive inputs (hil.replay.RigReplay is one)."""
    def run_data(self, data: ModelData, source: str) -> ReplayedRun: ...


class Progress(Protocol):
    """A progress bar (tqdm's, which ships no types)."""
    def update(self, n: int = 1) -> object: ...
    def close(self) -> None: ...


class IdentificationError(GearDynamicsError, ValueError):
    """The fit cannot run on this input (empty segment, a model that diverges at its start values)."""


@dataclass(frozen=True)
class FitSettings:
    max_nfev: int = 20              # residual evaluations (replays) of least_squares, Jacobians not counted
    rel_step: float = 1e-2          # forward-difference step, relative to the parameter's file value
    stall: int = 3                  # a local fit stops after this many residual evaluations without a lower cost
    confidence: float = 0.95
    max_correlation: float = 0.95   # |correlation| above this with another parameter: not identifiable
    profile_points: tuple[float, ...] = (-1.0, 1.0)     # multiples of the interval half-width (one replay each)
    profile_band: tuple[float, float] = (0.5, 2.0)    # cost rise / quadratic at the interval's ends that agrees with it
    harmonics: int = 3              # mesh orders in the residual table
    xtol: float = 1e-5              # least_squares step tolerance on the scaled parameters
    lags: int | None = None         # Newey-West lags of the covariance (None: the rule; 0: independent residuals)
    start_grid: int = 0             # > 1: start from the best of a grid of this many values a parameter
    starts: int = 1                 # local fits from the best this many of the start grid (and the file's values)
    restarts: int = 2               # a profile point below the fit's cost restarts the fit from it, this often
    restart_drop: float = 1e-3      # ... when its cost is below the fit's by more than this (relative)
    reuse_initial: bool = True      # the replay at the file's values make_problem ran is the fit's first
    reuse_alignment: bool = True    # an offset re-found equal to the one in use keeps its replays (realigned)
    realign: int = 2                # re-find the phase offset with the fitted model and fit again, this often
    realign_tol: float = 1e-3       # ... while the offset moves by more than this (rad)
    max_noise_ratio: float = 1.5    # a residual RMS above this x the noise's: the fit goes on from its solution
    step_error: bool = True         # a replay at half the step at the solution: its parameter shift widens the interval


@dataclass
class Problem:
    """A fit's fixed data (plain, picklable: it goes to the Dask workers once).

    Alignment: with the measured mesh phase (``phase``), the model's signal is read at the
    measured sample's mesh phase + ``offset`` (rad): order tracking, so a small difference in
    the speed history (the drive input's sample-and-hold) does not show as a phase error;
    without it, at the measured time + ``offset`` (s, the dead time).
    """
    replay: Replay                  # replay.run_data(data, source) -> ReplayOutput (t, x, mesh_phase, ...)
    data: ModelData                 # the model file's data
    source: str
    params: tuple[FitParameter, ...]
    t: np.ndarray                   # measured sample times of the segment, s
    x: np.ndarray                   # measured values there
    phase: np.ndarray | None = None     # measured mesh phase there, rad (None: align in time)
    offset: float = 0.0             # rad (phase alignment) or s (time alignment)
    ref: float = 1.0                # residual unit: RMS of the measured signal about its mean
    residual: str = "orders"        # "orders": per-window mesh-order amplitudes; "time": the samples
    window_cycles: int = 8          # mesh cycles a window of the order residual
    orders: int = 3                 # mesh orders 1..orders (and the window mean) in the order residual
    window: np.ndarray | None = field(default=None, repr=False)   # window index of each measured sample
    target: np.ndarray | None = field(default=None, repr=False)   # the measured signal's features
    # (offset, model signal) at the file's values
    initial: tuple[float, np.ndarray] | None = field(default=None, repr=False)
    noise: float = math.nan         # the measured signal's white noise RMS (rig_validation.noise_level), signal unit

    def __post_init__(self) -> None:
        if self.residual not in RESIDUALS:
            raise IdentificationError(f"residual {self.residual!r}: expected one of {', '.join(RESIDUALS)}")
        if self.residual == "orders":
            if self.phase is None:
                raise IdentificationError("the order residual needs the measured mesh phase (use the time residual)")
            self.window = window_index(self.phase, self.window_cycles)
            if self.window[-1] < 1:
                cycles = (self.phase[-1] - self.phase[0]) / (2 * math.pi)
                raise IdentificationError(f"the segment spans {cycles:.1f} mesh cycles; the order residual "
                                          f"needs at least two windows of {self.window_cycles}")
        self.target = self.features(self.x)

    def features(self, y: np.ndarray) -> np.ndarray:
        """The residual's coordinates of a signal on the measured samples: the samples themselves, or per
        window the mean and the amplitude of mesh orders 1..orders (signal unit)."""
        if self.residual == "time":
            return y
        phase, window = self.phase, self.window
        if phase is None or window is None:             # __post_init__ refuses an order residual without them
            raise IdentificationError("the order residual needs the measured mesh phase (use the time residual)")
        if getattr(self, "_rotors", None) is None:     # the phase's rotors once a problem (not pickled)
            self._rotors = rotors(phase, self.orders)
        return np.concatenate(window_orders(y, phase, window, self.orders, self._rotors))

    def measured(self) -> np.ndarray:
        """The measured signal's features (``target``, which __post_init__ sets)."""
        if self.target is None:
            raise IdentificationError("the problem has no measured features (Problem.__post_init__ sets them)")
        return self.target

    def __getstate__(self) -> dict[str, object]:
        # the rotors are 2 x orders arrays of the segment's length: found again where they are needed
        return {k: v for k, v in self.__dict__.items() if k != "_rotors"}

    def noise_rms(self) -> float:
        """RMS of the residual's values (in ``ref``) that the measured signal's noise alone leaves at the
        truth: the features of the measurement with a white noise of RMS ``noise`` added, less its
        own (seeded: the same number each time); NaN without a noise level."""
        if not math.isfinite(self.noise):
            return math.nan
        extra = np.random.default_rng(0).normal(0.0, self.noise, len(self.x))
        return float(np.sqrt(np.mean((self.features(self.x + extra) - self.measured()) ** 2))) / self.ref

    def aligned(self, out: ReplayedRun, offset: float | None = None,
                coefficients: np.ndarray | None = None) -> np.ndarray:
        """A replay's signal on the measured samples (``coefficients``: ``spline_coefficients(out)``, for
        many offsets of one replay)."""
        from scipy.ndimage import map_coordinates
        offset = self.offset if offset is None else offset
        if self.phase is not None:      # the replay's time at each measured phase (the phase is smooth in t)
            t = np.interp(self.phase + offset, np.maximum.accumulate(out.mesh_phase), out.t)
        else:
            t = self.t + offset
        # cubic spline on the replay's uniform samples: linear interpolation would take ~1 % off the
        # amplitude of a mesh order at a tenth of the sample rate, a bias the fit would absorb
        index = (t - out.t[0]) / ((out.t[-1] - out.t[0]) / (len(out.t) - 1))
        y: np.ndarray
        if coefficients is None:
            y = map_coordinates(np.asarray(out.x, float), [index], order=3, mode="nearest")
        else:
            y = map_coordinates(coefficients, [index + SPLINE_PAD], order=3, mode="nearest", prefilter=False)
        return y

    def model_signal(self, values: Vector) -> tuple[np.ndarray, int]:
        """(model on the measured samples, diverged blocks) with the parameters at ``values``."""
        data = apply_values(self.data, self.source, self.params, values)
        out = self.replay.run_data(data, self.source)
        return self.aligned(out), int(out.diverged)


SPLINE_PAD = 12     # samples of edge padding before the spline filter (what map_coordinates' prefilter pads)


def spline_coefficients(out: ReplayedRun) -> np.ndarray:
    """The cubic B-spline coefficients of a replay's signal, as ``map_coordinates`` computes them for
    each call (edge-padded by SPLINE_PAD): computed once, for best_offset's 64 offsets of one replay."""
    from scipy.ndimage import spline_filter1d
    padded = np.pad(np.asarray(out.x, float), SPLINE_PAD, mode="edge")
    coefficients: np.ndarray = spline_filter1d(padded, order=3, mode="nearest", output=np.float64)
    return coefficients


def window_index(phase: np.ndarray, window_cycles: int) -> np.ndarray:
    """The window of ``window_cycles`` mesh cycles each sample falls in (from the first sample's phase)."""
    rising: np.ndarray = np.maximum.accumulate(phase)   # a phase that jitters back at standstill stays in its window
    index: np.ndarray = np.floor((rising - rising[0]) / (2 * math.pi * window_cycles)).astype(np.int64)
    return index


def rotors(phase: np.ndarray, orders: int) -> list[Rotor]:
    """[(real, imaginary part of exp(-i h phase)) for mesh orders h = 1..orders], contiguous."""
    out = []
    for h in range(1, orders + 1):
        e = np.exp(-1j * h * phase)
        out.append((np.ascontiguousarray(e.real), np.ascontiguousarray(e.imag)))
    return out


def window_orders(y: np.ndarray, phase: np.ndarray, window: np.ndarray, orders: int,
                  rotor: list[Rotor] | None = None) -> list[np.ndarray]:
    """Per window: [mean, amplitude of mesh order 1, ..., of order ``orders``] (signal unit). ``rotor``:
    ``rotors(phase, orders)``, for many signals on one phase (the exponentials are 3/4 of the work)."""
    count = np.bincount(window)
    out = [np.bincount(window, weights=y) / count]
    for re_e, im_e in rotor or rotors(phase, orders):
        re = np.bincount(window, weights=y * re_e)
        im = np.bincount(window, weights=y * im_e)
        out.append(2.0 * np.hypot(re, im) / count)
    return out


def best_offset(problem: Problem, out: ReplayedRun, max_delay_s: float = 0.05) -> float:
    """The alignment offset of a replay: the mesh-phase offset within +-pi minimising the squared
    residual (a grid of 64, refined by a parabola), or the dead time of best cross-correlation."""
    from gear_dynamics.analysis.rig_validation import Signal, find_delay
    if problem.phase is None:
        return find_delay(Signal(problem.t, problem.x), Signal(out.t, out.x), max_delay_s)
    grid = np.linspace(-math.pi, math.pi, 64, endpoint=False)
    coefficients = spline_coefficients(out)
    cost = np.array([np.sum((problem.aligned(out, g, coefficients) - problem.x) ** 2) for g in grid])
    k = int(np.argmin(cost))
    y0, y1, y2 = cost[k - 1], cost[k], cost[(k + 1) % len(grid)]
    den = y0 - 2 * y1 + y2
    frac = 0.5 * (y0 - y2) / den if den > 0 else 0.0
    return float(grid[k] + frac * (grid[1] - grid[0]))


def evaluate(problem: Problem, values: Vector) -> tuple[np.ndarray, int]:
    """One replay: the model signal on the measured times and its diverged block count (a Dask task)."""
    return problem.model_signal(values)


def warm_workers(client: Client, replay: Replay, data: ModelData, source: str) -> list[Future[None]]:
    """One block of ``replay`` with the model ``data`` on each of the client's workers (futures: keep
    them until the fit's first round): each worker loads the model's kernels while this process runs
    ``make_problem``'s replay of the file's model, instead of in the fit's first round (that took
    43 s of a 257 s demo fit on the loaded machine, docs/identification.md)."""
    short = (dataclasses.replace(replay, t_end=0.0)
             if dataclasses.is_dataclass(replay) and not isinstance(replay, type) else replay)
    return [client.submit(_warm, short, data, source, workers=[w], allow_other_workers=False, pure=False)
            for w in client.scheduler_info()["workers"]]


def evaluate_refined(problem: Problem, values: Vector) -> tuple[np.ndarray, int]:
    """One replay at ``values`` at about half the replay's step (``problem.replay.refined()``), aligned at
    the problem's offset (a Dask task)."""
    import copy
    fine = copy.copy(problem)       # no __post_init__: the measured features are not needed here
    fine.replay = problem.replay.refined()      # type: ignore[attr-defined]  # Evaluator.refined checks it has one
    return fine.model_signal(values)


def _warm(replay: Replay, data: ModelData, source: str) -> None:
    replay.run_data(data, source)


def _timed(task: Callable[[Problem, Vector], T], problem: Problem, values: Vector) -> tuple[T, float]:
    """``task(problem, values)``'s result and the seconds it took where it ran (a Dask task)."""
    start = time.perf_counter()
    return task(problem, values), time.perf_counter() - start


def evaluate_offset(problem: Problem, values: Vector) -> tuple[float, np.ndarray, int]:
    """One replay at ``values``: (its alignment offset, best_offset; its signal aligned there; diverged
    blocks) (a Dask task)."""
    out = problem.replay.run_data(apply_values(problem.data, problem.source, problem.params, values),
                                  problem.source)
    offset = best_offset(problem, out)
    return offset, problem.aligned(out, offset), int(out.diverged)


@dataclass
class Estimate:
    path: str
    scale: bool                     # a scale of the section's magnitudes (file value 1)
    initial: float
    value: float
    low: float
    high: float
    std_error: float
    ci_low: float
    ci_high: float
    sensitivity: float              # RMS model change for +1 % of the parameter, signal unit
    identifiable: bool
    note: str = ""
    profile: list[tuple[float, float, float]] = field(default_factory=list)   # [(k, value, cost rise / quadratic rise)]
    at_bound: bool = False
    targets: tuple[str, ...] = ()   # the concrete paths the parameter stands for
    profile_ok: bool = True         # the cost profile agrees with the interval (within profile_band)
    step_shift: float = 0.0         # the shift a replay at half the step implies (file units), in the interval

    @property
    def label(self) -> str:
        return f"{self.path} (scale)" if self.scale else self.path

    @property
    def change(self) -> float:
        """Fitted / file value - 1."""
        return self.value / self.initial - 1.0 if self.initial else math.nan


@dataclass
class IdentificationResult:
    estimates: list[Estimate]
    correlation: np.ndarray
    success: bool                   # as scipy's OptimizeResult
    status: int
    message: str
    nfev: int                       # residual evaluations
    njev: int                       # Jacobian evaluations (n replays each)
    replays: int                    # every replay of the fit, the Jacobians and the profiles
    samples: int
    dof: int                        # samples - parameters
    t_quantile: float
    offset: float                   # alignment: mesh-phase offset, rad (or dead time, s)
    rms_before: float               # residual RMS, signal unit
    rms_after: float
    nrmse_before: float             # / RMS of the measured signal about its mean
    nrmse_after: float
    residual_sigma: float           # s, signal unit
    residual_lag1: float            # lag-1 autocorrelation of the final residual
    harmonics: list[dict[str, float]]   # [{order, measured, before, after, residual_before, residual_after}]
    segment: tuple[float, ...]      # (t0, t1) s
    elapsed_s: float = 0.0
    where: str = "serial"
    diverged_blocks: int = 0
    info: dict[str, Any] = field(default_factory=dict)        # run facts, JSON data (the bag, the fit's counts)
    # t, measured, before, after, phase (None: identify was given no mesh phase); not in JSON
    arrays: dict[str, np.ndarray | None] = field(default_factory=dict, repr=False)

    def to_dict(self) -> dict[str, Any]:
        d = {k: v for k, v in asdict(self).items() if k not in ("arrays", "correlation", "estimates")}
        d["estimates"] = [{**asdict(e), "label": e.label, "change": e.change} for e in self.estimates]
        d["correlation"] = np.asarray(self.correlation).tolist()
        d["parameters"] = [e.label for e in self.estimates]
        import json
        out: dict[str, Any] = json.loads(json.dumps(d, default=float))
        return out

    def compared(self) -> dict[str, np.ndarray]:
        """The arrays of the report's plots: t, measured, before, after and the mesh phase (the order plots
        are per window of mesh cycles); IdentificationError when the fit kept no phase (identify's ``phase``)."""
        missing = [k for k in ("t", "measured", "before", "after", "phase") if self.arrays.get(k) is None]
        if missing:
            raise IdentificationError(f"the report's plots need the fit's {', '.join(missing)}: "
                                      "identify(..., phase=the measured mesh phase) keeps it")
        return {k: v for k, v in self.arrays.items() if v is not None}


# -- evaluations, serial or on Dask ---------------------------------------------------------------
class Evaluator:
    """Replays at parameter vectors, cached; several at once run as parallel Dask tasks."""

    def __init__(self, problem: Problem, client: Client | None = None, bar: Progress | None = None, reuse: bool = True,
                 keep_alignment: bool = True):
        self.problem, self.client, self.bar, self.keep_alignment = problem, client, bar, keep_alignment
        self.cache: dict[Key, np.ndarray] = {}          # parameter values -> the residual's features there
        self.signals: dict[Key, np.ndarray] = {}        # parameter values -> the model signal there
        self.offsets: dict[Key, float] = {}     # parameter values -> the alignment offset found there (realigned)
        self.fine: dict[Key, np.ndarray] = {}   # parameter values -> the residual of the replay at half the step
        self.replays = 0
        self.diverged = 0
        # where the time goes: rounds of replays (one Evaluator.many or realignment each), their wall
        # time here, and the seconds the replays themselves took where they ran (workers or here)
        self.timing: dict[str, float] = {"rounds": 0, "wall_s": 0.0, "replay_s": 0.0}
        if reuse and problem.initial is not None and problem.initial[0] == problem.offset:
            # make_problem's replay at the file's values (aligned with the offset still in use)
            self._store(tuple(float(p.initial) for p in problem.params), (problem.initial[1], 0))
            self.replays -= 1
        light = dataclasses.replace(problem, initial=None)
        self._remote = (client.scatter(light, broadcast=True)   # type: ignore[no-untyped-call]  # unannotated in distributed
                        if client is not None else None)

    def many(self, vectors: Iterable[Vector]) -> list[np.ndarray]:
        keys = [tuple(float(v) for v in vec) for vec in vectors]
        todo = [k for k in dict.fromkeys(keys) if k not in self.cache]
        for k, res in zip(todo, self._run(evaluate, todo)):
            self._store(k, res)
        return [self.cache[k] for k in keys]

    def _run(self, task: Callable[[Problem, Vector], T], todo: list[Key]) -> list[T]:
        """``task(problem, values)`` for each of ``todo``, here or in parallel on the client; timed."""
        if not todo:
            return []
        wall = time.perf_counter()
        done: list[tuple[T, float]]
        if self.client is None:
            done = [_timed(task, self.problem, k) for k in todo]
        else:
            done = self.client.gather(  # type: ignore[no-untyped-call]  # unannotated in distributed
                self.client.map(_timed, [task] * len(todo), [self._remote] * len(todo), todo,
                                                      pure=False))
        self.timing["rounds"] += 1
        self.timing["wall_s"] += time.perf_counter() - wall
        self.timing["replay_s"] += sum(sec for _, sec in done)
        return [res for res, _ in done]

    def _store(self, key: Key, res: tuple[np.ndarray, int]) -> None:
        y, diverged = res
        self.replays += 1
        self.diverged += diverged
        self.cache[key] = self.problem.features(y)
        self.signals[key] = y
        if self.bar is not None:
            self.bar.update(1)

    def residual(self, values: Vector) -> np.ndarray:
        r: np.ndarray = (self.many([values])[0] - self.target) / self.problem.ref
        return r

    @property
    def target(self) -> np.ndarray:
        return self.problem.measured()

    def realigned(self, values: Vector) -> tuple[Evaluator, float]:
        """(An evaluator of the problem aligned at the offset of the replay at ``values``, that offset's
        shift from this one's, rad): one replay, whose signal the new evaluator keeps; the replays and
        divergences counted on. An offset already found at ``values`` is not searched again, and an
        offset equal to this one's keeps this evaluator and its replays (the same residuals: a fit from
        a point it has been run from repeats from the cache)."""
        key = tuple(float(v) for v in values)
        if self.keep_alignment and self.offsets.get(key) == self.problem.offset:
            return self, 0.0
        offset, y, diverged = self._run(evaluate_offset, [key])[0]
        self.offsets[key] = offset
        if self.keep_alignment and offset == self.problem.offset:
            if key not in self.cache:
                self._store(key, (y, diverged))
            return self, 0.0
        ev = Evaluator(dataclasses.replace(self.problem, offset=offset, initial=None), self.client, self.bar, False,
                       self.keep_alignment)
        ev.replays, ev.diverged, ev.timing, ev.offsets = self.replays, self.diverged, self.timing, self.offsets
        ev._store(key, (y, diverged))
        return ev, offset - self.problem.offset

    def refined(self, values: Vector) -> np.ndarray | None:
        """The residual at ``values`` of the replay at about half the step (``evaluate_refined``; cached), or
        None when the problem's replay has no ``refined()`` (a closed form: no step)."""
        if not callable(getattr(self.problem.replay, "refined", None)):
            return None
        key = tuple(float(v) for v in values)
        if key not in self.fine:
            y, diverged = self._run(evaluate_refined, [key])[0]
            self.replays += 1
            self.diverged += diverged
            self.fine[key] = (self.problem.features(y) - self.target) / self.problem.ref
            if self.bar is not None:
                self.bar.update(1)
        return self.fine[key]

    def signal(self, values: Vector) -> np.ndarray:
        """The model signal on the measured samples at ``values`` (replayed if not yet)."""
        self.many([values])
        return self.signals[tuple(float(v) for v in values)]


# -- the fit ---------------------------------------------------------------------------------------
def _scales(params: Sequence[FitParameter]) -> np.ndarray:
    return np.array([abs(p.initial) if p.initial != 0 else (p.high - p.low) for p in params], float)


def _jacobian(ev: Evaluator, theta: np.ndarray, params: Sequence[FitParameter], rel_step: float) -> np.ndarray:
    """Forward differences (backward at an upper bound), d residual / d theta, columns in parallel."""
    d = _scales(params)
    steps = []
    for i, p in enumerate(params):
        h = rel_step * d[i]
        steps.append(-h if theta[i] + h > p.high else h)
    vecs = [theta] + [theta + np.eye(len(theta))[i] * steps[i] for i in range(len(theta))]
    ys = ev.many(vecs)
    return np.column_stack([(ys[i + 1] - ys[0]) / (steps[i] * ev.problem.ref) for i in range(len(theta))])


def _inverse(A: np.ndarray) -> np.ndarray:
    """Pseudo-inverse of a symmetric positive semi-definite matrix. Along a direction A does not see
    (two parameters with one effect) it is 0: their correlation comes out +-1, which reports them."""
    w, v = np.linalg.eigh(A)
    tol = max(float(w.max()), 0.0) * A.shape[0] * 1e6 * np.finfo(float).eps if w.size else 0.0
    inv = np.where(w > tol, 1.0 / np.where(w > tol, w, 1.0), 0.0)
    out: np.ndarray = (v * inv) @ v.T
    return out


def covariance(J: np.ndarray, r: np.ndarray, groups: int = 1,
               lags: int | None = None) -> tuple[np.ndarray, np.ndarray, int]:
    """Covariance of the least-squares estimate from the Jacobian J (m x n) and the residual r.

    Newey-West (HAC): (J^T J)^-1 S (J^T J)^-1 m / (m - n), S = sum over lags l <= L of the Bartlett
    weight (1 - l / (L + 1)) times the lag-l products of the scores g_w (both orders): g_w is the sum
    of J_t r_t over the values t of window w, the residual being ``groups`` consecutive equal blocks
    (the order residual's mean and its orders, window after window). L = 0 is s^2 (J^T J)^-1 for
    independent residuals; the default L = 4 (k / 100)^(2/9) for k windows (Newey and West's rule)
    widens the interval as much as the residual's own correlation between windows asks (a model
    error, unlike sensor noise, is not independent from window to window). Returns (covariance,
    (J^T J)^-1, L).
    """
    m, n = J.shape
    k = m // groups
    L = int(math.floor(4.0 * (k / 100.0) ** (2.0 / 9.0))) if lags is None else int(lags)
    # one score per window: the values of a window (its mean and orders) share its model error
    g = (J * r[:, None])[:groups * k].reshape(groups, k, n).sum(axis=0)
    S = g.T @ g
    for lag in range(1, min(L, k - 1) + 1):
        acc = g[lag:].T @ g[:-lag]
        S += (1.0 - lag / (L + 1.0)) * (acc + acc.T)
    bread = _inverse(J.T @ J)
    return bread @ S @ bread * (m / max(m - n, 1)), bread, L


def _covariance_of_effective(J: np.ndarray, r: np.ndarray, groups: int, lags: int | None,
                             scales: npt.ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray, int]:
    """``covariance`` of the parameters that change the residual at all; the others get an infinite
    variance (a column of zeros would make every variance undefined). Computed on the parameters
    divided by ``scales`` (their file values), then scaled back: a half backlash in m (1e-5) beside
    scales of order 1 makes J^T J so ill-conditioned that the pseudo-inverse drops the others."""
    n = J.shape[1]
    d = np.ones(n) if scales is None else np.asarray(scales, float)
    J = J * d
    norms = np.linalg.norm(J, axis=0)
    live = norms > 1e-9 * max(float(norms.max()), 1e-300)
    cov = np.full((n, n), np.nan)
    bread = np.full((n, n), np.nan)
    np.fill_diagonal(cov, np.inf)
    np.fill_diagonal(bread, np.inf)
    L = 0
    if live.any():
        c, b, L = covariance(J[:, live], r, groups, lags)
        idx = np.flatnonzero(live)
        dd = np.outer(d[idx], d[idx])
        cov[np.ix_(idx, idx)] = c * dd
        bread[np.ix_(idx, idx)] = b * dd
    return cov, bread, L


def _order_amplitudes(x: np.ndarray, phase: np.ndarray, orders: int) -> list[float]:
    """Amplitude of each mesh order 1..orders: 2 |sum w x e^{-i h phase}| / sum w (Hann window, mean removed)."""
    w = np.hanning(len(x))
    xm = x - np.sum(w * x) / np.sum(w)
    return [float(2.0 * abs(np.sum(w * xm * np.exp(-1j * h * phase))) / np.sum(w)) for h in range(1, orders + 1)]


def harmonic_table(measured: np.ndarray, before: np.ndarray, after: np.ndarray, phase: np.ndarray,
                   orders: int) -> list[dict[str, float]]:
    """Per mesh order 1..orders: its amplitude (signal unit) in the measured signal, the model before and
    after the fit, and in the residuals before and after."""
    out: list[dict[str, float]] = []
    cols = {"measured": measured, "before": before, "after": after, "residual_before": before - measured,
            "residual_after": after - measured}
    amps = {k: _order_amplitudes(v, phase, orders) for k, v in cols.items()}
    for h in range(orders):
        out.append({"order": h + 1, **{k: amps[k][h] for k in cols}})
    return out


def _identifiability(est: list[Estimate], corr: np.ndarray, max_corr: float) -> None:
    for e in est:
        half = e.ci_high - e.value
        if not math.isfinite(e.std_error) or e.sensitivity == 0.0:
            e.identifiable, e.note = False, "not identifiable from this bag: no effect on the signal"
        elif half >= (e.high - e.low) / 2 or half >= abs(e.value):
            e.identifiable = False
            e.note = (f"not identifiable from this bag: no measurable effect (the 95 % interval, +-{half:.3g}, "
                      "is wider than its bounds or than the value itself)")
    for i, e in enumerate(est):
        partners = [f"{est[j].label} ({corr[i, j]:+.3f})" for j in range(len(est))
                    if j != i and math.isfinite(corr[i, j]) and abs(corr[i, j]) > max_corr]
        if partners:
            e.identifiable = False
            e.note = (e.note + "; " if e.note else "not identifiable from this bag: ") + \
                f"correlated > {max_corr:g} with " + ", ".join(partners)


def _profile(ev: Evaluator, theta: np.ndarray, est: list[Estimate], bread: np.ndarray,
             params: Sequence[FitParameter], settings: FitSettings, ssr: float) -> np.ndarray | None:
    """Cost profile of each identifiable parameter at k interval half-widths, the others at their
    linearised conditional optimum; every point one replay, all points in parallel. Kept per point:
    the cost rise over the rise a quadratic cost (a linear model) has there, d^2 / (J^T J)^-1_ii:
    1 where the interval's linearisation holds. Returns the point of least cost if it lies more than
    ``restart_drop`` (relative) below the solution's (the fit stopped short of the minimum), else None."""
    lows = np.array([p.low for p in params])
    highs = np.array([p.high for p in params])
    points = []
    for i, e in enumerate(est):
        if not e.identifiable:
            continue
        half = e.ci_high - e.value - abs(e.step_shift)        # the noise's half-width
        for k in settings.profile_points:
            step = k * half
            vec = theta + np.nan_to_num(bread[:, i] / bread[i, i]) * step     # no shift of a no-effect one
            vec[i] = theta[i] + step
            points.append((i, k, np.clip(vec, lows, highs)))
    if not points:
        return None
    ys = ev.many([p[2] for p in points])
    lowest, lower = -settings.restart_drop * ssr, None
    for (i, k, vec), y in zip(points, ys):
        rise = float(np.sum(((y - ev.target) / ev.problem.ref) ** 2)) - ssr
        if rise < lowest:
            lowest, lower = rise, vec
        quadratic = (vec[i] - theta[i]) ** 2 / bread[i, i]
        est[i].profile.append((float(k), float(vec[i]), rise / quadratic if quadratic > 0 else math.nan))
    for e in est:
        ratios = [r for k, _, r in e.profile if abs(k) <= 1.0]
        if ratios and not all(settings.profile_band[0] <= r <= settings.profile_band[1] for r in ratios):
            e.profile_ok = False
            e.note = (e.note + "; " if e.note else "") + (
                "the cost profile is not the quadratic the interval assumes (rise x "
                + "/".join(f"{r:.2f}" for r in ratios) + " of it at the interval's ends): the interval is not "
                "reliable (a model error, or a cost that is not smooth on the scale of the Jacobian's step)")
    return lower


def identify(problem: Problem, settings: FitSettings | None = None, *, client: Client | None = None,
             progress: bool = False, segment: tuple[float, float] = (math.nan, math.nan),
             phase: np.ndarray | None = None, unit: str = "m") -> IdentificationResult:
    """Fit ``problem.params`` to the measured segment; see the module docstring."""
    settings = settings or FitSettings()
    params = list(problem.params)
    n, m = len(params), len(problem.measured())
    if m <= n + 1:
        raise IdentificationError(f"the residual has {m} values; the fit of {n} parameters needs more")
    t_start = time.perf_counter()
    bar = _bar(progress)
    ev = Evaluator(problem, client, bar, settings.reuse_initial, settings.reuse_alignment)
    try:
        theta0 = np.array([p.initial for p in params], float)
        r0 = ev.residual(theta0)
        if ev.diverged:
            raise IdentificationError("the model diverges with its file's values on this bag's drive inputs")
        before = ev.signal(theta0)
        run = _fitted(ev, theta0, params, settings)
    finally:
        bar.close()
    ev, fit, sol, jac_count, restarted = run.ev, run.fit, run.solution, run.jacobians, run.restarted
    shifts, fresh = run.shifts, run.fresh
    theta, r, est, corr, tq, lags = sol.theta, sol.r, sol.est, sol.corr, sol.tq, sol.lags
    s2 = float(r @ r) / (m - n)
    after = ev.signal(theta)
    ref = problem.ref
    harm = harmonic_table(problem.x, before, after, phase, settings.harmonics) if phase is not None else []
    res = IdentificationResult(
        est, corr, bool(fit.success), int(fit.status), str(fit.message), int(fit.nfev), int(jac_count),
        ev.replays, m, m - n, tq, ev.problem.offset, float(np.sqrt(np.mean(r0 ** 2))) * ref,
        float(np.sqrt(np.mean(r ** 2))) * ref, float(np.sqrt(np.mean(r0 ** 2))), float(np.sqrt(np.mean(r ** 2))),
        math.sqrt(s2) * ref, _lag1(r), harm, tuple(float(v) for v in segment),
        time.perf_counter() - t_start, diverged_blocks=ev.diverged)
    res.arrays = {"t": problem.t, "measured": problem.x, "before": before, "after": after, "phase": phase}
    res.info.update(covariance_lags=lags, residual=problem.residual, window_cycles=problem.window_cycles,
                    orders=problem.orders, restarts_from_profile=restarted,
                    offset_shifts=[float(v) for v in shifts], offset_file_model=problem.offset,
                    noise=problem.noise, residual_noise_ratio=_noise_ratio(r, problem), fresh_fits=fresh,
                    step_error_rms=sol.step_rms * ref,
                    residual_expected_ratio=_noise_ratio(r, problem, sol.step_rms),
                    timing={**ev.timing, "fit_s": time.perf_counter() - t_start,
                            "rounds_by_phase": {**run.phases,
                                                "solution": ev.timing["rounds"] - sum(run.phases.values())}})
    res.info["unit"] = unit
    return res


class FitRun(NamedTuple):
    """What ``_fitted`` did: the evaluator it ended with (re-aligned), the last local fit, its solution and
    the counts ``identify`` reports."""
    ev: Evaluator
    fit: OptimizeResult
    solution: Solution
    jacobians: int
    shifts: list[float]            # the phase offset's shifts, rad (_realign)
    fresh: int                     # _go_on's fresh fits
    restarted: int                 # restarts from a lower profile point
    phases: dict[str, float]       # replay rounds of each phase of the fit, in its order


def _fitted(ev: Evaluator, theta0: np.ndarray, params: Sequence[FitParameter], settings: FitSettings) -> FitRun:
    """The fit from the file's values: multi-start, re-aligned, the replay's step error measured, gone on,
    restarted from a lower cost its own profile found (at most ``settings.restarts`` times)."""
    phases: dict[str, float] = {}

    def phase_ends(name: str) -> None:
        phases[name] = ev.timing["rounds"] - sum(phases.values())
    fit, jac_count = _multi_start(ev, theta0, params, settings)
    phase_ends("first fit")
    ev, fit, more, shifts = _realign(ev, fit, params, settings)
    jac_count += more
    phase_ends("realign")
    step_rms = _step_residual(ev, fit.x * _scales(params)) if settings.step_error else 0.0
    phase_ends("step error")
    fit, more, fresh = _go_on(ev, fit, theta0, params, settings, step_rms)
    jac_count += more
    phase_ends("fresh fits")
    for restarted in range(settings.restarts + 1):
        sol = _solution(ev, fit, params, settings)
        if sol.lower is None or restarted == settings.restarts:
            break
        # the fit stopped short of a lower cost its own profile found: go on from there
        fit, more = _local_fit(ev, sol.lower, params, settings)
        jac_count += more
    return FitRun(ev, fit, sol, jac_count, shifts, fresh, restarted, phases)


class Solution(NamedTuple):
    """A fit's solution, as ``_solution`` finds it."""
    theta: np.ndarray               # the parameters, file units
    r: np.ndarray                   # the residual there (in Problem.ref)
    est: list[Estimate]
    corr: np.ndarray                # correlation matrix of the estimates
    tq: float                       # the interval's t quantile
    lags: int                       # Newey-West lags of the covariance
    lower: np.ndarray | None        # a profile point of lower cost than the solution (None: none)
    step_rms: float = 0.0           # the residual RMS the replay at half the step no longer has (_step_residual)


def _solution(ev: Evaluator, fit: OptimizeResult, params: Sequence[FitParameter], settings: FitSettings) -> Solution:
    """At a fit's solution: residual, Jacobian, covariance, estimates with their identifiability and
    profiles, and ``lower``, a profile point of lower cost than the solution (None if none)."""
    from scipy.stats import t as student_t
    problem = ev.problem
    d = _scales(params)
    theta = fit.x * d
    r = ev.residual(theta)
    J = _jacobian(ev, theta, params, settings.rel_step)
    m, n = J.shape
    ssr = float(r @ r)
    tq = float(student_t.ppf(0.5 + settings.confidence / 2, m - n))
    cov, bread, lags = _covariance_of_effective(J, r, 1 if problem.residual == "time" else problem.orders + 1,
                                                settings.lags, d)
    est, corr = _estimates(params, theta, cov, J, tq, problem.ref, fit.active_mask)
    shift = _step_shift(ev, theta, r, J, bread) if settings.step_error else np.zeros(n)
    step_rms = _step_residual(ev, theta) if settings.step_error else 0.0
    for e, s in zip(est, shift):    # the replay's step error, a bias: added to the noise's half-width
        e.step_shift = float(s)
        e.ci_low, e.ci_high = e.ci_low - abs(s), e.ci_high + abs(s)
    _identifiability(est, corr, settings.max_correlation)
    lower = _profile(ev, theta, est, bread, params, settings, ssr)
    return Solution(theta, r, est, corr, tq, lags, lower, step_rms)


def _step_shift(ev: Evaluator, theta: np.ndarray, r: np.ndarray, J: np.ndarray,
                bread: np.ndarray) -> np.ndarray:
    """The replay's numerical error at the solution ``theta``: the parameter shift that the replay at
    half the step implies, delta = -(J^T J)^-1 J^T (r_half - r), file units (the Gauss-Newton step the
    finer replay's residual would take). Zeros without a refined replay (``Evaluator.refined``); a
    parameter without effect (``bread`` not finite) is not shifted. For RK4 (fourth order) the error at
    step h is r_h - r_0 ~ 16/15 (r_h - r_half); where the response loses contact the difference also
    carries the response's sensitivity to any small change."""
    rf = ev.refined(theta)
    if rf is None:
        return np.zeros(len(theta))
    shift: np.ndarray = -np.where(np.isfinite(bread), bread, 0.0) @ (J.T @ (rf - r))
    return shift


def _step_residual(ev: Evaluator, theta: np.ndarray) -> float:
    """The residual RMS (in Problem.ref) that the replay at half the step no longer has at ``theta``:
    sqrt(max(0, mean r^2 - mean r_half^2)), the replay's step error as far as it shows in the residual
    (0 without a refined replay). Not the RMS of r_half - r: where the response loses contact, a replay
    at another step differs from this one as much as at a parameter change of 1e-5 (on the test's
    +12 % / -20 % / +10 % run, at the rig simulator's own step, 1.5 x the noise's RMS), and that
    difference is no error of this replay against the rig (docs/identification.md)."""
    rf = ev.refined(theta)
    if rf is None:
        return 0.0
    r = ev.residual(theta)
    return math.sqrt(max(0.0, float(np.mean(r ** 2) - np.mean(rf ** 2))))


def detectable_errors(problem: Problem, settings: FitSettings | None = None,
                      client: Client | None = None) -> list[dict[str, str | float]]:
    """The smallest error of each parameter this run would reveal, without a fit: the 95 % interval
    half-width at the file's values (the Jacobian and the residual there, Newey-West as in
    ``identify``; the residual there holds the model's error too, so this errs on the large side).
    One replay per parameter beyond the file's."""
    from scipy.stats import t as student_t
    settings = settings or FitSettings()
    params = list(problem.params)
    ev = Evaluator(problem, client)
    theta = np.array([p.initial for p in params], float)
    J = _jacobian(ev, theta, params, settings.rel_step)
    r = ev.residual(theta)
    cov, _, _ = _covariance_of_effective(J, r, 1 if problem.residual == "time" else problem.orders + 1,
                                         settings.lags, _scales(params))
    m, n = J.shape
    tq = float(student_t.ppf(0.5 + settings.confidence / 2, m - n))
    return [{"parameter": p.label, "value": p.initial,
             "detectable": float(tq * math.sqrt(cov[i, i])) if math.isfinite(cov[i, i]) else math.inf,
             "relative": float(tq * math.sqrt(cov[i, i]) / abs(p.initial)) if p.initial and
             math.isfinite(cov[i, i]) else math.inf} for i, p in enumerate(params)]


def _best_starts(ev: Evaluator, theta0: np.ndarray, params: Sequence[FitParameter], points: int,
                 count: int = 1) -> list[np.ndarray]:
    """The file's values, or the best ``count`` (least squared residual) of them and a grid of ``points``
    values from each parameter's lower to its upper bound (points^n replays, in parallel): a long
    run-up can hold a local minimum between the file's values and the rig's."""
    if points < 2:
        return [theta0]
    axes = [np.linspace(p.low, p.high, points) for p in params]
    grid = [theta0] + [np.array(v) for v in np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, len(params))]
    costs = [float(np.sum(((y - ev.target) / ev.problem.ref) ** 2)) for y in ev.many(grid)]
    return [grid[i] for i in np.argsort(costs, kind="stable")[:max(1, count)]]


class _Stalled(Exception):
    """A local fit's residual evaluations stopped lowering its cost (raised out of least_squares)."""


@dataclass
class _Best:
    """A local fit's best point so far, and the evaluations since its cost last fell."""
    cost: float = math.inf
    since: int = 0
    nfev: int = 0
    x: np.ndarray | None = None         # scaled parameters
    fun: np.ndarray | None = None       # the residual there


def _local_fit(ev: Evaluator, start: np.ndarray, params: Sequence[FitParameter],
               settings: FitSettings) -> tuple[OptimizeResult, int]:
    """One bounded least_squares run from ``start``: (OptimizeResult on the scaled parameters, Jacobians).

    After ``settings.stall`` residual evaluations in a row without a cost lower by
    ``settings.restart_drop`` (relative) than the best so far, the fit stops at the best point. The
    cost is rough on small scales where the response loses contact near a resonance (on the demo's
    run it changes by half for a 1e-5 change of the damping scale, six times what the noise
    leaves): each rejected step quarters the trust region, and below the roughness's scale no step
    is lower; least_squares' ``xtol`` ended each of the demo's local fits only after 4-5 such
    evaluations, one round of replays each. The point returned is the one ``xtol`` would have
    returned whenever no later step would have been lower (docs/identification.md)."""
    from scipy.optimize import least_squares
    d = _scales(params)
    count = [0]
    best = _Best()

    def fun(z: np.ndarray) -> np.ndarray:
        r = ev.residual(z * d)
        cost = 0.5 * float(r @ r)
        if cost < best.cost * (1.0 - settings.restart_drop):
            best.since = 0
        else:
            best.since += 1
        if cost < best.cost:
            best.cost, best.x, best.fun = cost, z.copy(), r
        best.nfev += 1
        if best.since >= settings.stall:
            raise _Stalled
        return r

    def jac(z: np.ndarray) -> np.ndarray:
        count[0] += 1
        scaled: np.ndarray = _jacobian(ev, z * d, params, settings.rel_step) * d
        return scaled

    lows, highs = np.array([p.low for p in params]), np.array([p.high for p in params])
    try:
        fit = least_squares(fun, np.clip(start, lows, highs) / d, jac=jac,
                            bounds=(lows / d, highs / d), method="trf", x_scale=1.0, max_nfev=settings.max_nfev,
                            xtol=settings.xtol, ftol=1e-10, gtol=1e-10)
    except _Stalled:
        fit = _stalled_fit(best, lows / d, highs / d, settings.stall)
    return fit, count[0]


def _stalled_fit(best: _Best, lows: np.ndarray, highs: np.ndarray, stall: int) -> OptimizeResult:
    """A stalled local fit's result: its best point (scaled parameters, bounds ``lows`` .. ``highs``)."""
    from scipy.optimize import OptimizeResult
    x = best.x
    if x is None:       # every cost so far NaN: no point to stop at
        raise IdentificationError(f"the residual was not finite in {best.nfev} evaluations of a local "
                                  "fit") from None
    active = np.where(x <= lows, -1, np.where(x >= highs, 1, 0))
    return OptimizeResult(x=x, cost=best.cost, fun=best.fun, active_mask=active, nfev=best.nfev,
                          status=2, success=True, message=f"the cost did not fall in {stall} "
                          "evaluations in a row (its roughness at the trust region's scale)")


def _realign(ev: Evaluator, fit: OptimizeResult, params: Sequence[FitParameter],
             settings: FitSettings) -> tuple[Evaluator, OptimizeResult, int, list[float]]:
    """The phase offset re-found with the fitted model, and the fit again from its solution, while the
    offset moves by more than ``settings.realign_tol`` (at most ``settings.realign`` times): the offset
    is a nuisance parameter the file's model sets wrong (its phase error; 0.09 rad on the test's
    +12 % stiffness run), and held there the fit absorbs it into the parameters, a bias their
    intervals do not hold (docs/identification.md). Returns (evaluator, fit, Jacobians, the shifts, rad)."""
    jacs, shifts = 0, list[float]()
    if ev.problem.phase is None:
        return ev, fit, jacs, shifts
    d = _scales(params)
    for _ in range(settings.realign):
        theta = fit.x * d
        ev, shift = ev.realigned(theta)
        shifts.append(shift)
        if abs(shift) <= settings.realign_tol:
            break
        fit, more = _local_fit(ev, theta, params, settings)
        jacs += more
    return ev, fit, jacs, shifts


def _noise_ratio(r: np.ndarray, problem: Problem, step_rms: float = 0.0) -> float:
    """Residual RMS over the RMS the measurement's noise alone leaves (1 at the truth of a right model), or
    with ``step_rms`` (the replay's step error, _step_residual) over the two's root sum of squares."""
    return float(np.sqrt(np.mean(r ** 2))) / math.hypot(problem.noise_rms(), step_rms)


def _go_on(ev: Evaluator, fit: OptimizeResult, theta0: np.ndarray, params: Sequence[FitParameter],
           settings: FitSettings, step_rms: float = 0.0) -> tuple[OptimizeResult, int, int]:
    """A fit whose residual is above ``settings.max_noise_ratio`` x what the noise and the replay's
    step error (``step_rms``, ``_step_residual``; RMS, added in quadrature: independent) leave stopped
    in a local minimum (or the model is wrong): local fits again from the file's values ``theta0`` (now with the
    offset re-found) and from the solution (a fresh trust region), at most ``settings.restarts``; the
    one of least cost is kept. The cost is rough on the Jacobian's scale where the response loses
    contact, and the trust region shrinks to nothing there, short of the minimum (the
    three-perturbation test's +12 % / -20 % / +10 % run, docs/identification.md). Returns (fit,
    Jacobians, fits run)."""
    jacs = fresh = 0
    for start in (theta0, fit.x * _scales(params))[:settings.restarts]:
        if not _noise_ratio(fit.fun, ev.problem, step_rms) > settings.max_noise_ratio:    # NaN (no noise): done
            break
        new, more = _local_fit(ev, start, params, settings)
        jacs, fresh = jacs + more, fresh + 1
        if new.cost < fit.cost * (1.0 - settings.restart_drop):
            fit = new
    return fit, jacs, fresh


def _multi_start(ev: Evaluator, theta0: np.ndarray, params: Sequence[FitParameter],
                 settings: FitSettings) -> tuple[OptimizeResult, int]:
    """The local fit from each of the best ``settings.starts`` start points; the one of least cost."""
    best, jacs = None, 0
    for start in _best_starts(ev, theta0, params, settings.start_grid, settings.starts):
        fit, count = _local_fit(ev, start, params, settings)
        jacs += count
        if best is None or fit.cost < best.cost:
            best = fit
    return best, jacs


def _estimates(params: Sequence[FitParameter], theta: np.ndarray, cov: np.ndarray, J: np.ndarray, tq: float,
               ref: float, active: np.ndarray) -> tuple[list[Estimate], np.ndarray]:
    n = len(params)
    var = np.diag(cov).copy()
    sd = np.sqrt(np.where(var >= 0, var, np.nan))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd, sd)
    corr[~np.isfinite(corr)] = np.nan
    np.fill_diagonal(corr, 1.0)
    est: list[Estimate] = []
    for i, p in enumerate(params):
        sens = float(np.sqrt(np.mean((J[:, i] * ref * 0.01 * abs(theta[i])) ** 2)))
        half = tq * sd[i]
        est.append(Estimate(p.path, p.scale, p.initial, float(theta[i]), p.low, p.high, float(sd[i]),
                            float(theta[i] - half), float(theta[i] + half), sens, True,
                            at_bound=bool(active[i] != 0) if i < len(active) else False, targets=p.targets))
    return est, corr if n else np.zeros((0, 0))


def _lag1(r: np.ndarray) -> float:
    a = r - r.mean()
    den = float(a @ a)
    return float(a[1:] @ a[:-1] / den) if den > 0 else 0.0


def _bar(progress: bool) -> Progress:
    from tqdm import tqdm
    bar: Progress = tqdm(unit="replay", desc="identify", leave=False, disable=not progress)
    return bar


def make_problem(replay: Replay, data: ModelData, source: str, params: Iterable[FitParameter], t: npt.ArrayLike,
                 x: npt.ArrayLike, phase: npt.ArrayLike | None = None, *, residual: str = "orders",
                 window_cycles: int = 8, orders: int = 3, max_delay_s: float = 0.05) -> Problem:
    """A Problem on the measured segment (t, x[, mesh phase]): residual unit from the measurement, the
    alignment offset from a replay of the file's model (IdentificationError if that diverges)."""
    x = np.asarray(x, float)
    ref = float(np.sqrt(np.mean((x - x.mean()) ** 2)))
    problem = Problem(replay, data, source, tuple(params), np.asarray(t, float), x,
                      None if phase is None else np.asarray(phase, float), 0.0, ref if ref > 0 else 1.0,
                      residual, int(window_cycles), int(orders))
    out = replay.run_data(data, source)
    if out.diverged:
        raise IdentificationError(f"{source}: the model diverges with its file's values on this run's drive "
                                  f"inputs ({out.diverged} blocks)")
    problem.offset = best_offset(problem, out, max_delay_s)
    problem.initial = (problem.offset, problem.aligned(out))
    from gear_dynamics.analysis.rig_validation import noise_level
    problem.noise = noise_level(x, float(np.median(np.diff(problem.t)))) if len(x) > 1 else math.nan
    return problem


__all__ = ["FitParameter", "FitSettings", "Problem", "Estimate", "IdentificationResult", "IdentificationError",
           "identify", "make_problem", "evaluate", "harmonic_table", "detectable_errors", "warm_workers"]
