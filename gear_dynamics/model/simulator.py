"""Block API: advance a model's state by a duration, returning samples of the outputs.

The same Simulator runs a real-time loop (one block per call, drive inputs per
block), a sweep worker and a test::

    sim = Simulator(model, RK4(dt=1e-5), sample_period=1e-4)
    state = sim.initial_state()
    block = sim.advance(state, 0.01, drive={"motor": 50.0})
    block.mesh("stage1").dte

Samples of a block lie at ``t0 + i*sample_period``, i = 0..N-1 (the block's
start included, its end excluded), so consecutive blocks tile time.

Actuation inputs (``compile_model(spec, actuators=[Actuator(...)])``) take one value per
sample of a block, held over that sample's interval (zero-order hold), so a command
stream computed sample by sample acts sample-exact::

    block = sim.advance(state, 0.02, drive={"motor": (w0, w1)}, actuation={"damper": u})

A state carries into another Simulator of the same model (another RK4 step, a speed
that a run-up has changed) with ``other.adopt(state)``.

Kernels: ``Simulator(..., kernel="generated")`` (the default) integrates with a right-hand
side generated for the model's structure (codegen.py: loops unrolled, compiled once per
structure and cached on disk); ``kernel="generic"`` with the one kernel for every model
(kernel.py), the reference the generated one is tested against. Both give the same numbers.

Work arrays belong to the state (``SimState.scratch``, like MuJoCo's mjData; a block's drive and
actuation arrays too), not to the Simulator, so one Simulator steps any number of states,
interleaved or from threads. A Block's samples are its own arrays, unless the caller hands an
earlier Block back to be overwritten (``advance(state, duration, out=block)``: no sample memory
a block, for a caller that reads each block before the next, as a replay does).

``advance(state, duration, record=False)`` integrates without allocating samples: for
sweeps, shooting and transients. It returns a Block with zero samples (its arrays have
the usual trailing shapes) and the step counts; the final state is ``state`` itself.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import ModuleType
from typing import NamedTuple, NoReturn

import numpy as np
import numpy.typing as npt

from gear_dynamics.errors import IntegrationDivergedError, ModelError, SolverError, UnknownNameError
from gear_dynamics.model import integrators
from gear_dynamics.model.compiled import DIM_H, DIM_NTERM, DRIVE_SPEED, FB_TAUD, FB_TAUV, CompiledModel
from gear_dynamics.model.kernel import (
    ACT_DT,
    ACT_T0,
    ACT_TSTEP,
    ACT_V0,
    DRV_RATE,
    DRV_T0,
    DRV_VALUE,
    HM_CAP,
    HM_H,
    HM_N,
    HM_T0,
    MV_E,
    N_DRV,
    N_FB_OUT,
    N_LINE_OUT,
    N_MV,
    OUT_CONTACT,
    OUT_DTE,
    OUT_FORCE,
    OUT_RATE,
    STATUS_BUDGET,
    STATUS_NONFINITE,
    STATUS_OK,
    STATUS_RUNAWAY,
    STATUS_UNDERFLOW,
    TV_A,
    mesh_phases,
    n_events,
)
from gear_dynamics.model.solvers import METHODS, RK4, DormandPrince, Solver, check_feedback_fits, whole_multiple

# a block's drive inputs: drive name -> a value held over the block or a (start, end) pair ramped across it
DriveInputs = Mapping[str, float | tuple[float, float] | list[float]]
Actuation = Mapping[str, npt.ArrayLike]   # actuator name -> one value per sample, or a scalar

MAX_BLOCK_BYTES = 4 * 2**30   # sample memory of one block; beyond it advance() refuses up front
KERNELS = ("generated", "generic")


class Scratch:
    """Work arrays of the integrators for one state of one model (MuJoCo's mjData part).

    Nothing in here carries over between blocks (every block recomputes what it reads),
    so a copied state gets fresh scratch and a state may move between Simulators.
    """

    def __init__(self, model: CompiledModel):
        a = model.arrays
        n, ns = model.n_dof, model.n_state
        L, F, Mn = len(model.lines), len(model.spec.feedback), len(model.spec.meshes)
        H = int(a.dims[DIM_H])
        self.model = model
        self.ws = np.zeros((max(Mn, 1), 2 * H))                    # cos/sin(j Phi) per mesh
        self.mv = np.zeros((max(Mn, 1), N_MV))                     # mesh values, kernel.MV_*
        self.tv = np.zeros((max(int(a.dims[DIM_NTERM]), 1), 2))     # term coefficients, kernel.TV_*
        self.Q = np.zeros(n)                                       # generalised forces
        self.line_out = np.zeros((L, N_LINE_OUT))
        self.fb_out = np.zeros((F, N_FB_OUT))
        self.line_tmp = np.zeros((L, N_LINE_OUT))
        self.fb_tmp = np.zeros((F, N_FB_OUT))
        self.k = np.zeros((7, ns))                                 # Runge-Kutta stages
        self.vec = [np.zeros(ns) for _ in range(6)]                # ytmp, y5, err, ysamp, dscratch, spare
        ng = max(n_events(a), 1)
        self.g = (np.zeros(ng), np.zeros(ng), np.zeros(ng))        # switching functions
        self.counters = np.zeros(4, np.int64)                      # accepted, rejected, events, evaluations
        self.drv = np.zeros((len(model.spec.drives), N_DRV))       # a block's drive inputs, kernel.DRV_*
        self.act = np.zeros((len(model.actuators), ACT_V0))        # a recorded block's actuation, kernel.ACT_*

    def actuation(self, n_samples: int) -> np.ndarray:
        """The actuation array of a block of ``n_samples`` (kernel.ACT_*), kept for the next block of
        that length; its contents are the caller's to set."""
        if self.act.shape[1] != ACT_V0 + n_samples:
            self.act = np.zeros((self.act.shape[0], ACT_V0 + n_samples))
        return self.act


@dataclass
class SimState:
    """Mutable simulation data: time, state vector, drive inputs, the delay history and the
    integrators' work arrays (``scratch``, made on first use for the state's model)."""
    t: float
    y: np.ndarray
    drive: np.ndarray                 # current input value per drive
    hist: np.ndarray                  # (n_feedback, 2, capacity)
    hmeta: np.ndarray                 # kernel.HM_*: t_first, spacing, n_pushed, capacity
    h: float = 0.0                    # adaptive: next step size
    scratch: Scratch | None = field(default=None, repr=False, compare=False)

    def copy(self) -> SimState:
        return SimState(self.t, self.y.copy(), self.drive.copy(), self.hist.copy(), self.hmeta.copy(), self.h)

    def scratch_for(self, model: CompiledModel) -> Scratch:
        if self.scratch is None or self.scratch.model is not model:
            self.scratch = Scratch(model)
        return self.scratch


@dataclass(frozen=True)
class MeshSamples:
    """Per-sample outputs of one mesh (its first line: transverse or line of action)."""
    time: np.ndarray
    dte: np.ndarray            # dynamic transmission error (m, or dimensionless)
    dte_rate: np.ndarray
    force: np.ndarray          # mesh force along the line (N)
    pinion_speed: np.ndarray   # rad/s (NaN for a generic mesh, which has no pinion DOF)
    gear_speed: np.ndarray
    mesh_phase: np.ndarray     # rad, teeth x pinion angle (unwrapped)
    contact: np.ndarray        # int8: +1 drive flank, 0 separated, -1 back flank


SampleArrays = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]   # a Block's time, states, lines, feedback


class StepCounts(NamedTuple):
    """What one advance's integration loop did (a Block's step counts)."""
    steps: int
    rejected: int
    events: int
    rhs_evaluations: int


@dataclass
class Block:
    t0: float
    sample_period: float
    time: np.ndarray
    states: np.ndarray         # (N, n_state)
    lines: np.ndarray          # (N, n_lines, 4): DTE, DTE rate, force, contact
    feedback: np.ndarray       # (N, n_feedback, 6): u, displacement term, velocity term, s, s', saturated
    model: CompiledModel = field(repr=False)
    actuation: np.ndarray | None = None   # (N, n_actuators): the value each actuator held from each sample on
    steps: int = 0
    rejected: int = 0
    events: int = 0
    rhs_evaluations: int = 0

    def __len__(self) -> int:
        return len(self.time)

    def dof(self, name: str) -> np.ndarray:
        return self.states[:, self.model.spec.dof_index(name)]

    def velocity(self, name: str) -> np.ndarray:
        return self.states[:, self.model.n_dof + self.model.spec.dof_index(name)]

    def line(self, mesh: str, line: int | str = 0) -> np.ndarray:
        return self.lines[:, self.model.line_index(mesh, line), :]

    def mesh(self, name: str, line: int | str = 0) -> MeshSamples:
        spec = self.model.spec
        m = spec.mesh(name)
        arr = self.line(name, line)
        if m.phase_dof is not None:
            phase = m.teeth_pinion * self.dof(m.phase_dof) + m.phase0
        else:
            phase = m.phase_frequency * self.time + m.phase0
        nan = np.full(len(self.time), np.nan)

        def speed(dof: str | None) -> np.ndarray:
            return nan if dof is None else self.velocity(dof)
        return MeshSamples(self.time, arr[:, OUT_DTE], arr[:, OUT_RATE], arr[:, OUT_FORCE],
                           speed(m.pinion_dof), speed(m.gear_dof), phase, arr[:, OUT_CONTACT].astype(np.int8))


class Simulator:
    """Integrates one CompiledModel with one solver, block by block."""

    def __init__(self, model: CompiledModel, solver: Solver, sample_period: float | None = None,
                 history_spacing: float | None = None, kernel: str = "generated") -> None:
        if type(solver) not in METHODS.values():
            raise ModelError(f"solver must be {' or '.join(c.__name__ for c in METHODS.values())}, "
                             f"got {type(solver).__name__}")
        if kernel not in KERNELS:
            raise ModelError(f"kernel = {kernel!r}: expected one of {KERNELS}")
        self.model = model
        self.solver = solver
        self.kernel = kernel
        a = model.arrays
        spec = model.spec
        self._drive_index = {d.name: i for i, d in enumerate(spec.drives)}
        self._actuator_index = {act.name: i for i, act in enumerate(model.actuators)}
        # kinematic drives: (drive index, state index of the speed it sets)
        self._speed_drives = [(i, model.n_dof + spec.dof_index(d.dof)) for i, d in enumerate(spec.drives)
                              if a.drive_mode[i] == DRIVE_SPEED]
        delays = [d for d in np.concatenate([a.fb_par[:, FB_TAUD], a.fb_par[:, FB_TAUV]]) if d > 0] \
            if len(a.fb_par) else []
        self.min_delay = min(delays) if delays else math.inf
        max_delay = max(delays) if delays else 0.0
        if solver.fixed_step:           # a delay shorter than the step: check_feedback_fits below
            if sample_period is None:
                sample_period = solver.dt
            decimation = whole_multiple(sample_period, solver.dt)
            if decimation is None:
                raise ModelError(f"sample_period {sample_period!r} must be a whole multiple of RK4.dt {solver.dt!r}")
            self.decimation = decimation
            self.history_spacing = solver.dt
        else:
            if sample_period is None:
                raise ModelError("DormandPrince needs an explicit sample_period")
            if history_spacing is not None and not (math.isfinite(history_spacing) and history_spacing > 0):
                raise ModelError(f"history_spacing = {history_spacing!r}: expected a finite time > 0")
            if history_spacing is None:
                history_spacing = self.min_delay / 32 if math.isfinite(self.min_delay) else 1.0
            self.history_spacing = float(history_spacing)
        if not (sample_period > 0):
            raise ModelError(f"sample_period = {sample_period!r}: expected > 0")
        self.sample_period = float(sample_period)
        # the registry's bound on the delay history (ConfigError naming the delay), before
        # initial_state() allocates it and before a kernel is compiled
        check_feedback_fits(model, solver, spacing=self.history_spacing)
        self.history_capacity = int(math.ceil(max_delay / self.history_spacing)) + 8 if max_delay > 0 else 1
        self._loops: ModuleType     # the kernel module: rk4_run, dopri_run
        if kernel == "generated":
            from gear_dynamics.model.codegen import kernel_module
            self._loops = kernel_module(model)
        else:
            self._loops = integrators

    # -- state -------------------------------------------------------------------------------------------
    def initial_state(self, y0: npt.ArrayLike | None = None, t0: float = 0.0, drive: Mapping[str, float] | None = None,
                      integral_dte: str = "conventional") -> SimState:
        """A state at time ``t0`` (y0 default: the model's initial conditions).

        ``drive`` overrides the drives' starting values (default: the model file's).
        ``integral_dte="conventional"`` starts every integral-DTE state at the conventional
        DTE of y0, so both forms agree at t0; ``"keep"`` takes them from y0 as given (a full
        state vector saved from a run). To continue a run in another Simulator use ``adopt``.
        """
        y = self.model.initial_state() if y0 is None else np.array(y0, dtype=float)
        if y.shape != (self.model.n_state,):
            raise ModelError(f"initial state has shape {y.shape}, expected ({self.model.n_state},)")
        if integral_dte not in ("conventional", "keep"):
            raise ModelError(f"integral_dte = {integral_dte!r}: expected 'conventional' or 'keep'")
        spec = self.model.spec
        drive_values = np.array([d.value for d in spec.drives], dtype=float)
        names = self.drive_names()
        for key, value in (drive or {}).items():
            if key not in names:
                raise UnknownNameError(f"no drive named {key!r}; drives: {names}")
            drive_values[names.index(key)] = float(value)
        if integral_dte == "conventional":
            self._init_integral_dte(y, t0)
        F = len(spec.feedback)
        hist = np.zeros((F, 2, self.history_capacity))
        hmeta = np.array([t0, self.history_spacing, 0.0, float(self.history_capacity)])
        h0 = self.solver.first_step if not self.solver.fixed_step and self.solver.first_step \
            else self.sample_period / 4
        return SimState(float(t0), y, drive_values, hist, hmeta, h0, Scratch(self.model))

    def adopt(self, state: SimState) -> SimState:
        """``state`` (from a Simulator of the same model, any solver or step) as a state of this one.

        Time, state vector (integral DTE included) and drive inputs carry over unchanged; the
        delay history is resampled onto this Simulator's grid by the same linear interpolation
        the kernel reads it with: exact when the spacing is unchanged; otherwise within the
        interpolation's O(dt^2), and the value at most one new step past the last stored sample
        is held (O(dt)). Without delayed feedback the carry is exact.
        """
        if state.y.shape != (self.model.n_state,):
            raise ModelError(f"state has shape {state.y.shape}, this model's states have ({self.model.n_state},)")
        out = SimState(state.t, state.y.copy(), state.drive.copy(),
                       np.zeros((state.hist.shape[0], 2, self.history_capacity)),
                       np.array([state.t, self.history_spacing, 0.0, float(self.history_capacity)]),
                       state.h if not self.solver.fixed_step else self.sample_period / 4)
        n_old = int(state.hmeta[HM_N])
        if state.hist.shape[0] == 0 or n_old == 0:
            return out
        cap_old, h_old, t0_old = int(state.hmeta[HM_CAP]), state.hmeta[HM_H], state.hmeta[HM_T0]
        first = max(0, n_old - cap_old)
        t_old = t0_old + h_old * np.arange(first, n_old)
        vals = state.hist[:, :, np.arange(first, n_old) % cap_old]
        # RK4 pushes the history at every step start, so the new grid must end one new step
        # before state.t (the next push lands on it); past the old last sample the value is held.
        # Dormand-Prince pushes on its own grid, which may end at the old last sample.
        t_last = state.t - self.history_spacing if self.solver.fixed_step else t_old[-1]
        n_new = min(self.history_capacity, int(np.floor((t_last - t_old[0]) / self.history_spacing + 1e-9)) + 1)
        if n_new < 1:
            return out
        t_new = t_last - self.history_spacing * np.arange(n_new - 1, -1, -1)
        for f in range(state.hist.shape[0]):
            for c in range(2):
                out.hist[f, c, :n_new] = np.interp(t_new, t_old, vals[f, c])
        out.hmeta[:] = (t_new[0], self.history_spacing, float(n_new), float(self.history_capacity))
        return out

    def with_solver(self, solver: Solver) -> Simulator:
        """A Simulator of the same model, sample period and kernel with another solver (e.g. RK4 step)."""
        return Simulator(self.model, solver, self.sample_period, kernel=self.kernel)

    def _init_integral_dte(self, y: np.ndarray, t0: float) -> None:
        """Start each integral DTE at the conventional value, so both forms agree at t0."""
        a = self.model.arrays
        if not np.any(a.line_int >= 0):
            return
        sc = Scratch(self.model)
        ws, mv, tv = sc.ws, sc.mv, sc.tv
        mesh_phases(a, t0, y, ws, mv, tv)
        for l in np.nonzero(a.line_int >= 0)[0]:
            terms = range(a.line_t0[l], a.line_t1[l])
            conventional = (sum(tv[t, TV_A] * y[a.term_dof[t]] for t in terms)
                            - a.line_efac[l] * mv[a.line_mesh[l], MV_E])
            y[a.line_int[l]] = conventional

    def drive_names(self) -> list[str]:
        return [d.name for d in self.model.spec.drives]

    def _drive_array(self, state: SimState, drive: DriveInputs | None, duration: float,
                     drv: np.ndarray) -> np.ndarray:
        """The block's drive inputs written into ``drv`` (kernel.DRV_*, one row a drive), returned."""
        start = state.drive.copy()
        end = state.drive.copy()
        for key, value in (drive or {}).items():
            i = self._drive_index.get(key)
            if i is None:
                raise UnknownNameError(f"no drive named {key!r}; drives: {self.drive_names()}")
            if isinstance(value, (tuple, list)):
                start[i], end[i] = float(value[0]), float(value[1])
            else:
                start[i] = end[i] = float(value)
        if not (np.isfinite(start).all() and np.isfinite(end).all()):
            raise ModelError(f"drive inputs must be finite, got start={start}, end={end}")
        drv[:, DRV_VALUE] = start
        drv[:, DRV_RATE] = (end - start) / duration
        drv[:, DRV_T0] = state.t
        n = self.model.n_dof
        e_ext = self.model.energy_offset + 2
        for i, j in self._speed_drives:
            # kinematic drive: the speed follows the input; a step in it is impulsive work
            # of the drive, booked so the energy balance stays exact
            mass = 1.0 / self.model.arrays.minv[j - n]
            state.y[e_ext] += 0.5 * mass * (start[i] ** 2 - state.y[j] ** 2)
            state.y[j] = start[i]
        state.drive[:] = end
        return drv

    # -- integration ---------------------------------------------------------------------------------------
    def sample_bytes(self, duration: float) -> int:
        """Memory the samples of ``duration`` take (time, states, line and feedback outputs)."""
        n_samples = int(round(duration / self.sample_period))
        m = self.model
        return 8 * n_samples * (1 + m.n_state + N_LINE_OUT * len(m.lines) + N_FB_OUT * len(m.spec.feedback))

    def check_sample_memory(self, duration: float) -> None:
        """Refuse, before integrating anything, samples that would not fit MAX_BLOCK_BYTES."""
        nbytes = self.sample_bytes(duration)
        if nbytes > MAX_BLOCK_BYTES:
            raise ModelError(f"the samples of {duration:g} time units would take {nbytes / 2**30:.1f} GiB: "
                             f"record a shorter time or use a longer sample period "
                             f"(limit {MAX_BLOCK_BYTES / 2**30:.0f} GiB)")

    def actuator_names(self) -> list[str]:
        return [a.name for a in self.model.actuators]

    def _actuation_array(self, state: SimState, actuation: Actuation | None, n_samples: int,
                         act: np.ndarray) -> np.ndarray:
        """The block's actuation written into ``act`` (kernel.ACT_*, one row an actuator), returned."""
        act[:, ACT_T0] = state.t
        act[:, ACT_DT] = self.sample_period
        act[:, ACT_TSTEP] = state.t
        act[:, ACT_V0:] = 0.0
        for key, value in (actuation or {}).items():
            i = self._actuator_index.get(key)
            if i is None:
                names = self.actuator_names()
                raise UnknownNameError(f"no actuator named {key!r}; "
                               f"actuators: {names or '(none: compile_model(actuators=...))'}")
            v = np.asarray(value, dtype=float)
            if v.ndim == 0:
                v = np.full(n_samples, float(v))
            if v.shape != (n_samples,):
                raise ModelError(f"actuation {key!r}: {v.shape} values for a block of {n_samples} samples; "
                                 "expected one per sample or a scalar")
            if not np.isfinite(v).all():
                raise ModelError(f"actuation {key!r}: values must be finite")
            act[i, ACT_V0:] = v
        return act

    def advance(self, state: SimState, duration: float, drive: DriveInputs | None = None,
                actuation: Actuation | None = None, record: bool = True, out: Block | None = None) -> Block:
        """Integrate ``state`` in place over ``duration``; returns the block's samples.

        ``drive`` maps drive names to a value held over the block or a (start, end)
        pair ramped linearly across it; drives not named keep their last value.
        ``actuation`` maps actuator names to one value per sample (or a scalar), each held
        from its sample's time to the next; actuators not named are 0 for the block. RK4 steps
        tile the sample intervals, so the hold is exact; a Dormand-Prince step that straddles a
        sample boundary uses the value at its start (cap ``max_step`` at the sample period for
        sample-exact actuation).
        ``record=False``: no samples are allocated or written (the final state is ``state``);
        the Block returned has zero samples and the step counts. The trajectory is the same.
        ``out``: a Block an earlier ``advance`` of this model returned, of as many samples: this block's
        samples overwrite its arrays and ``out`` itself is returned, so a caller that reads each block
        before the next allocates no sample memory (``RigReplay.run``); whatever still refers to
        ``out``'s arrays sees the new samples. Without it every Block has arrays of its own.
        """
        n_samples = self._block_samples(duration, record)
        model = self.model
        n_out = n_samples if record else 0
        samples = self._sample_arrays(n_out, out)
        sc = state.scratch_for(model)
        act = self._actuation_array(state, actuation, n_samples, sc.actuation(n_samples) if record else
                                    np.zeros((len(model.actuators), ACT_V0 + n_samples)))
        drv = self._drive_array(state, drive, duration, sc.drv)
        sc.counters[:] = 0
        t_start = state.t
        solver = self.solver
        if solver.fixed_step:
            counts = self._run_rk4(solver, state, n_samples, drv, act, sc, samples)
        else:
            counts = self._run_dormand_prince(solver, state, duration, n_out, drv, act, sc, samples)
        state.t = t_start + duration
        if out is None:
            actuation_held = act[:, ACT_V0:].T.copy() if record else np.zeros((0, len(model.actuators)))
            return Block(t_start, self.sample_period, *samples, model, steps=counts.steps,
                         rejected=counts.rejected, events=counts.events, rhs_evaluations=counts.rhs_evaluations,
                         actuation=actuation_held)
        assert out.actuation is not None, "advance's Blocks hold their actuation"
        np.copyto(out.actuation, act[:, ACT_V0:].T)
        out.t0, out.steps, out.rejected, out.events = t_start, counts.steps, counts.rejected, counts.events
        out.rhs_evaluations = counts.rhs_evaluations
        return out

    def _block_samples(self, duration: float, record: bool) -> int:
        """The number of samples in a block of ``duration`` (a whole multiple of the sample period), refused
        before anything is allocated when the samples (or, ``record=False``, the actuation) would not fit."""
        if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
            raise ModelError(f"duration = {duration!r}: expected a time > 0")
        n_samples = int(round(duration / self.sample_period))
        if n_samples < 1 or abs(n_samples * self.sample_period - duration) > 1e-9 * duration:
            raise ModelError(f"duration {duration!r} must be a whole multiple of the sample period "
                             f"{self.sample_period!r}")
        if record:
            self.check_sample_memory(duration)
        elif 8 * n_samples * len(self.model.actuators) > MAX_BLOCK_BYTES:
            raise ModelError(f"the actuation values of {duration:g} time units would not fit "
                             f"{MAX_BLOCK_BYTES / 2**30:.0f} GiB: advance in shorter blocks")
        return n_samples

    def _run_rk4(self, solver: RK4, state: SimState, n_samples: int, drv: np.ndarray, act: np.ndarray, sc: Scratch,
                 samples: SampleArrays) -> StepCounts:
        """The kernel's RK4 loop over ``n_samples`` sample intervals (``decimation`` steps each) from ``state``
        (its y and history in place), the samples into ``samples``; raises on a diverged state."""
        status, steps, n_done, t_reached = self._loops.rk4_run(
            self.model.arrays, state.y, state.t, solver.dt, n_samples * self.decimation, self.decimation,
            drv, act, state.hist, state.hmeta, sc.ws, sc.mv, sc.tv, sc.Q, sc.k[:4], sc.vec[0],
            sc.line_out, sc.fb_out, sc.line_tmp, sc.fb_tmp, *samples)
        if status != STATUS_OK:
            self._raise(status, t_reached, state.y, samples[0], samples[1], n_done)
        return StepCounts(steps, 0, 0, 4 * steps)

    def _run_dormand_prince(self, s: DormandPrince, state: SimState, duration: float, n_out: int, drv: np.ndarray,
                            act: np.ndarray, sc: Scratch, samples: SampleArrays) -> StepCounts:
        """The kernel's Dormand-Prince loop over ``duration`` from ``state`` (its y, history and next step ``h``
        in place; steps capped below the shortest delay), ``n_out`` samples into ``samples``; raises on a
        diverged state or a failed step control."""
        h_max = s.max_step
        if math.isfinite(self.min_delay):
            h_max = min(h_max, self.min_delay - self.history_spacing)
        v = sc.vec
        status, t_reached, h_next, n_done = self._loops.dopri_run(
            self.model.arrays, state.y, state.t, state.t + duration, state.h, s.rtol, s.atol, h_max, s.min_step,
            s.max_steps, s.events, self.sample_period, n_out, self.history_spacing, drv, act, state.hist,
            state.hmeta, sc.ws, sc.mv, sc.tv, sc.Q, sc.k, v[0], v[1], v[2], v[3], v[4], *sc.g,
            sc.line_out, sc.fb_out, sc.line_tmp, sc.fb_tmp, *samples, sc.counters)
        state.h = h_next
        steps, rejected, events, evals = (int(c) for c in sc.counters)
        if status != STATUS_OK:
            self._raise(status, t_reached, state.y, samples[0], samples[1], n_done)
        return StepCounts(steps, rejected, events, evals)

    def _sample_arrays(self, n_out: int, out: Block | None) -> SampleArrays:
        """The arrays a block's ``n_out`` samples are written to: new ones, or ``out``'s (advance)."""
        m = self.model
        if out is None:
            return (np.zeros(n_out), np.zeros((n_out, m.n_state)), np.zeros((n_out, len(m.lines), N_LINE_OUT)),
                    np.zeros((n_out, len(m.spec.feedback), N_FB_OUT)))
        if out.model is not m or len(out) != n_out or out.sample_period != self.sample_period:
            raise ModelError(f"advance(out=...): a Block of {n_out} samples of {self.sample_period:g} of this "
                             f"model is needed, got {len(out)} of {out.sample_period:g}"
                             + ("" if out.model is m else " of another model"))
        return out.time, out.states, out.lines, out.feedback

    def _raise(self, status: int, t: float, y: np.ndarray, out_t: np.ndarray, out_y: np.ndarray,
               n_done: int) -> NoReturn:
        names = self.model.state_names
        if status in (STATUS_NONFINITE, STATUS_RUNAWAY):
            reason = ("NaN or inf in the state" if status == STATUS_NONFINITE else
                      f"|state| exceeded the runaway limit {self.model.spec.runaway_limit:g}")
            bad = [names[i] for i in range(len(y)) if not np.isfinite(y[i])
                   or (self.model.arrays.runaway_mask[i] and abs(y[i]) > self.model.spec.runaway_limit)]
            reason += f" ({', '.join(bad[:6])})"
            if n_done > 0 and np.all(np.isfinite(out_y[n_done - 1])):
                reason += f"; last finite sample at t={out_t[n_done - 1]:.9g} shown"
                raise IntegrationDivergedError(reason, t, out_y[n_done - 1], names)
            raise IntegrationDivergedError(reason, t, y, names)
        if status == STATUS_UNDERFLOW:
            raise SolverError(f"step size fell below min_step at t={t:.9g}: the problem is too stiff or "
                              "discontinuous for the tolerances")
        if status == STATUS_BUDGET:
            raise SolverError(f"max_steps exhausted at t={t:.9g}; raise DormandPrince.max_steps or loosen rtol")
        raise SolverError(f"solver status {status} at t={t:.9g}")

    def run(self, duration: float, state: SimState | None = None, drive: DriveInputs | None = None,
            discard: float = 0.0) -> Block:
        """Convenience: integrate from ``state`` (or the initial state), dropping the first ``discard`` time."""
        state = self.initial_state() if state is None else state
        if discard > 0:
            self.advance(state, discard, drive, record=False)
        return self.advance(state, duration, drive)
