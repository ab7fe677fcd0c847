"""Solver objects, and the one place a run's solver is chosen.

``RK4(dt)`` and ``DormandPrince(rtol, atol, ...)`` are option objects validated up
front with a narrow interface (like scipy.integrate). ``solver_for(model, overrides)``
merges a model's ``solver`` section with overrides (CLI flags, node parameters) and
returns ``(solver, sample_period)``; ``METHODS`` maps the method names to the classes.

Precedence (first that is given wins):

- method: override, the model's ``solver.method``, ``rk4``;
- RK4 step: override ``dt``, override ``steps_per_mesh_period``, the model's ``dt``,
  the model's ``steps_per_mesh_period``, 64 steps per period of the fastest mesh
  (at the initial speed or the speed drives' values);
- Dormand-Prince tolerances: override, the model's ``rtol``/``atol``, 1e-8 / 1e-10;
- sample period: override, the model's ``sample_period``; then for RK4 the step, for
  Dormand-Prince an explicit ``dt`` (override, then the model's) or 64 samples per mesh period.

Every value is checked before anything is allocated: steps and periods > 0 and finite,
at least MIN_STEPS_PER_MESH_PERIOD steps per mesh period, an RK4 sample period that is
a whole multiple of the step, feedback delays no shorter than the RK4 step, and a
delay history that fits MAX_HISTORY_BYTES. A bad value is a ConfigError naming the
override (as ``names`` spells it, e.g. ``--dt``) or the model file's key.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ClassVar, Literal

import numpy as np

from gear_dynamics.errors import ConfigError, ModelError
from gear_dynamics.model.spec.parsing import MIN_STEPS_PER_MESH_PERIOD  # one minimum for the file and overrides

if TYPE_CHECKING:
    from gear_dynamics.model.compiled import CompiledModel


@dataclass(frozen=True)
class RK4:
    """Classical fixed-step 4th-order Runge-Kutta (the papers' method).

    ``dt`` in model time units (s, or dimensionless time).
    """
    dt: float

    def __post_init__(self) -> None:
        if isinstance(self.dt, bool) or not (isinstance(self.dt, (int, float)) and math.isfinite(self.dt)
                                             and self.dt > 0):
            raise ModelError(f"RK4.dt = {self.dt!r}: expected a step > 0")

    name: ClassVar[str] = "rk4"
    fixed_step: ClassVar[Literal[True]] = True   # samples every ``decimation`` steps; the history on the step grid
    loop: ClassVar[str] = "rk4_run"              # the kernel module's integration loop

    def describe(self) -> str:
        return f"dt {self.dt:.6g}"


@dataclass(frozen=True)
class DormandPrince:
    """Adaptive Dormand-Prince 5(4) with error control on positions, velocities and DTE states.

    With ``events=True`` every step that crosses a backlash boundary (DTE = +-b) or
    a bearing element's contact boundary is shortened to end on that switching
    point, so no step straddles a kink of the force law.
    """
    rtol: float = 1e-8
    atol: float = 1e-10
    max_step: float = math.inf
    first_step: float | None = None
    min_step: float = 1e-16
    events: bool = True
    max_steps: int = 50_000_000

    name: ClassVar[str] = "dopri5"
    fixed_step: ClassVar[Literal[False]] = False
    loop: ClassVar[str] = "dopri_run"

    def describe(self) -> str:
        return f"rtol {self.rtol:g}, atol {self.atol:g}"

    def __post_init__(self) -> None:
        for key in ("rtol", "atol"):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ModelError(f"DormandPrince.{key} = {v!r}: expected a tolerance > 0")
        if self.rtol < MIN_RTOL:
            raise ModelError(f"DormandPrince.rtol = {self.rtol!r}: expected >= {MIN_RTOL:g} (machine precision)")
        if not (self.max_step > 0):
            raise ModelError(f"DormandPrince.max_step = {self.max_step!r}: expected > 0")
        if self.first_step is not None and not (self.first_step > 0):
            raise ModelError(f"DormandPrince.first_step = {self.first_step!r}: expected > 0")
        if not (isinstance(self.max_steps, int) and self.max_steps > 0):
            raise ModelError(f"DormandPrince.max_steps = {self.max_steps!r}: expected an integer > 0")


Solver = RK4 | DormandPrince
# the one dispatch: a solver's class says what it needs
METHODS: dict[str, type[RK4] | type[DormandPrince]] = {"rk4": RK4, "dopri5": DormandPrince}

MIN_RTOL = 1e-14
DEFAULT_RTOL, DEFAULT_ATOL = 1e-8, 1e-10
DEFAULT_STEPS_PER_MESH_PERIOD = 64
MAX_HISTORY_BYTES = 256 * 2**20           # delay history of one Simulator (2 signals x feedback x samples)
OPTIONS = ("method", "dt", "steps_per_mesh_period", "rtol", "atol", "sample_period")


def whole_multiple(sample_period: float, dt: float) -> int | None:
    """The number of fixed steps ``dt`` in a sample period, or None if it is not a whole multiple
    (to 1e-9 relative) of at least one step."""
    ratio = sample_period / dt
    n = int(round(ratio))
    return n if n >= 1 and abs(ratio - n) <= 1e-9 * ratio else None


def history_spacing(model: CompiledModel, solver: Solver, spacing: float | None = None) -> float:
    """The delay history's grid step: the RK4 step, or (adaptive) ``spacing`` if given (a
    Simulator's explicit ``history_spacing``), else 1/32 of the shortest delay."""
    delays = _delays(model)
    if solver.fixed_step:
        return solver.dt
    if spacing is not None:
        return float(spacing)
    return min(d for _, _, d in delays) / 32 if delays else 1.0


def history_bytes(model: CompiledModel, solver: Solver, spacing: float | None = None) -> int:
    """Memory of the delay history a Simulator of ``model`` with ``solver`` allocates (as Simulator sizes it;
    ``spacing``: its explicit ``history_spacing``, adaptive solvers only)."""
    delays = _delays(model)
    if not delays:
        return 0
    capacity = math.ceil(max(d for _, _, d in delays) / history_spacing(model, solver, spacing)) + 8
    return 8 * 2 * len(model.spec.feedback) * capacity


def _delays(model: CompiledModel) -> list[tuple[int, str, float]]:
    """(feedback index, key, delay > 0) of every feedback term."""
    out: list[tuple[int, str, float]] = []
    for i, fb in enumerate(model.spec.feedback):
        for key in ("displacement_delay", "velocity_delay"):
            d: float = getattr(fb, key)
            if d > 0:
                out.append((i, key, d))
    return out


def solver_for(model: CompiledModel, overrides: Mapping[str, object] | None = None, *,
               names: Mapping[str, str] | None = None, source: str = "command line", y: np.ndarray | None = None,
               drive_values: Sequence[float] | np.ndarray | None = None) -> tuple[Solver, float]:
    """``(solver, sample_period)`` for ``model`` from its ``solver`` section and ``overrides``.

    ``overrides`` maps OPTIONS to values, None meaning "not given". ``names`` maps an option
    to the name the user typed (``{"dt": "--dt"}``) for the error messages, ``source`` says
    where overrides come from. ``y``/``drive_values`` give the speed the mesh period is taken
    at (default: the model's initial state and drive values). See the module docstring for
    the precedence.
    """
    given = {k: v for k, v in (overrides or {}).items() if v is not None}
    unknown = set(given) - set(OPTIONS)
    if unknown:
        raise ModelError(f"unknown solver options {sorted(unknown)}: expected some of {', '.join(OPTIONS)}")
    opts = dict(model.spec.solver)
    file_num = {k: v for k, v in opts.items() if not isinstance(v, str)}    # the file's numbers (parsed)
    request = _SolverRequest(model, given, file_num=file_num,
                             names=dict(names or {}), source=source, y=y, drive_values=drive_values)
    request.check_overrides()
    method = given.get("method", opts.get("method", "rk4"))
    if not isinstance(method, str) or method not in METHODS:
        raise request.err("method", method, "one of " + ", ".join(METHODS))
    solver, sample = _rk4_for(request) if METHODS[method].fixed_step else _dormand_prince_for(request)
    check_feedback_fits(model, solver)
    return solver, float(sample)


@dataclass
class _SolverRequest:
    """What solver_for chooses from: the overrides given (``num``: their numbers, checked) and the
    model file's numbers (``file_num``, parsed), with where each comes from for the error messages."""
    model: CompiledModel
    given: dict[str, object]
    file_num: dict[str, float]
    names: dict[str, str]
    source: str
    y: np.ndarray | None
    drive_values: Sequence[float] | np.ndarray | None
    num: dict[str, float] = field(default_factory=dict)

    def err(self, key: str, value: object, expected: str, from_model: bool = False) -> ConfigError:
        if from_model:
            return ConfigError(self.model.spec.source, f"solver.{key}", value, expected)
        return ConfigError(self.source, self.names.get(key, key), value, expected)

    def positive(self, key: str, value: object, what: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                or value <= 0:
            raise self.err(key, value, f"a finite {what} > 0")
        return float(value)

    def check_overrides(self) -> None:
        """Fill ``num`` with the overrides' numbers, each checked (steps per mesh period: an integer
        >= MIN_STEPS_PER_MESH_PERIOD)."""
        for key in ("dt", "rtol", "atol", "sample_period"):
            if key in self.given:
                self.num[key] = self.positive(key, self.given[key],
                                              "tolerance" if key in ("rtol", "atol") else "time")
        if "steps_per_mesh_period" in self.given:
            n = self.given["steps_per_mesh_period"]
            if isinstance(n, bool) or not isinstance(n, int) or n < MIN_STEPS_PER_MESH_PERIOD:
                raise self.err("steps_per_mesh_period", n, f"an integer >= {MIN_STEPS_PER_MESH_PERIOD} "
                               "(RK4 needs at least that many steps to follow one mesh period)")
            self.num["steps_per_mesh_period"] = n

    def mesh_step(self, n_steps: float) -> float:
        """The step of ``n_steps`` per period of the fastest mesh (at ``y`` and ``drive_values``)."""
        from gear_dynamics.model.timing import step_for_mesh
        return step_for_mesh(self.model, int(n_steps), self.y, self.drive_values)


def _rk4_for(request: _SolverRequest) -> tuple[RK4, float]:
    """The RK4 step by the precedence of the module docstring, and a sample period that is a whole
    multiple of it."""
    num, file_num = request.num, request.file_num
    if "dt" in num:
        dt = num["dt"]
    elif "steps_per_mesh_period" in num:
        dt = request.mesh_step(num["steps_per_mesh_period"])
    elif "dt" in file_num:
        dt = file_num["dt"]
    else:
        dt = request.mesh_step(file_num.get("steps_per_mesh_period", DEFAULT_STEPS_PER_MESH_PERIOD))
    solver = RK4(dt=float(dt))
    sample = num.get("sample_period", file_num.get("sample_period", dt))
    if whole_multiple(sample, dt) is None:
        key = "sample_period"
        raise request.err(key, sample, f"a whole multiple of the RK4 step {dt:.9g}",
                          from_model=key not in request.given)
    return solver, sample


def _dormand_prince_for(request: _SolverRequest) -> tuple[DormandPrince, float]:
    """Dormand-Prince with the tolerances by the precedence of the module docstring, and its sample period:
    given, an explicit ``dt``, or 64 samples per mesh period."""
    num, file_num = request.num, request.file_num
    rtol = num.get("rtol", file_num.get("rtol", DEFAULT_RTOL))
    atol = num.get("atol", file_num.get("atol", DEFAULT_ATOL))
    if rtol < MIN_RTOL:
        raise request.err("rtol", rtol, f"a tolerance >= {MIN_RTOL:g} (machine precision)",
                          from_model="rtol" not in request.given)
    solver = DormandPrince(rtol=float(rtol), atol=float(atol))
    sample = (num.get("sample_period") or file_num.get("sample_period") or num.get("dt") or file_num.get("dt")
              or request.mesh_step(DEFAULT_STEPS_PER_MESH_PERIOD))
    return solver, sample


def check_feedback_fits(model: CompiledModel, solver: Solver, spacing: float | None = None) -> None:
    """Refuse, before a Simulator allocates it, a delay the solver cannot resolve or store:
    a delay shorter than the RK4 step, or a delay history beyond MAX_HISTORY_BYTES.

    solver_for and Simulator.__init__ both call it (a Simulator built by hand gets the same
    bound); ``spacing`` is a Simulator's explicit ``history_spacing`` (adaptive solvers)."""
    delays = _delays(model)
    if not delays:
        return
    source = model.spec.source
    if solver.fixed_step:
        for i, key, d in delays:
            if d < solver.dt:
                raise ConfigError(source, f"feedback[{i}].{key}", d,
                                  f"a delay >= the RK4 step {solver.dt:.6g} (or a smaller step)")
    nbytes = history_bytes(model, solver, spacing)
    if nbytes > MAX_HISTORY_BYTES:
        spacing = history_spacing(model, solver, spacing)
        i, key, d = max(delays, key=lambda item: item[2])
        longest = (MAX_HISTORY_BYTES / (16 * len(model.spec.feedback)) - 8) * spacing
        raise ConfigError(source, f"feedback[{i}].{key}", d,
                          f"a delay of at most {longest:.6g} time units: its history on a grid of {spacing:.6g} "
                          f"would take {nbytes / 2**30:.3g} GiB (limit {MAX_HISTORY_BYTES // 2**20} MiB)")
