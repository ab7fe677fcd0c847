"""The live model: the engine advanced block by block in step with a rig, free of ROS.

``gear_model`` (the node) owns the clock and the topics; this class owns everything a
block needs, so a recorded run replays offline to the same numbers (``replay``):

* the drive: in speed mode the model's motor drive is kinematic (``ModelSpec.with_drive``)
  and follows the measured motor speed; in torque mode it is the motor torque. Each block
  ramps linearly from the previous block's end value to the new target (never a step);
  the brake torque acts on ``brake_dof`` as a per-sample ramp against forward rotation.
* the integration step follows the speed: RK4 with at least ``steps_per_mesh_period``
  steps per period of the fastest mesh at the block's highest speed, never longer than
  ``max_step``, and a whole divisor of the (fixed) sample period; a new step is a new
  Simulator of the same compiled model, the state carried exactly (``Simulator.adopt``).
* damping commands: per-sample values keyed by the state stream's sample index, applied as
  a force along the controlled mesh line from sample index + ``actuation_delay`` on
  (zero-order hold, the engine's actuation input). A command sample that arrives after
  its time was integrated is late: counted, not applied; with no command for more than a
  block the force goes to zero.
* a diverging integration resets the model to its initial state, at rest, at the block's start
  time; that block is held at rest (so the stream keeps tiling time) and the error, with the
  labelled state, is returned; the next block ramps from rest towards the target again.
"""
from __future__ import annotations

import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from gear_dynamics.errors import ConfigError, IntegrationDivergedError
from gear_dynamics.hil.drive_input import DriveInput, DriveTarget
from gear_dynamics.model import Block, ModelSpec, SimState, Simulator, compile_model
from gear_dynamics.model.compiled import Actuator
from gear_dynamics.model.solvers import solver_for
from gear_dynamics.model.timing import scale_to_speed

DAMPING, BRAKE = "damping", "brake"     # actuator names
MODES = ("speed", "torque")


# The gear_model node's defaults of the settings a replay of its bag needs (the node declares its
# parameters with them, hil/replay.py fills a bag's missing settings from them: one source of truth
# for live and offline runs).
NODE_DEFAULTS: dict[str, str | float] = {"drive_mode": "speed", "motor_drive": "motor", "brake_dof": "gear4.theta",
                 "sample_period": 5e-5, "block_duration": 0.02, "steps_per_mesh_period": 64, "max_step": 2e-5,
                 "actuation_delay": 0.06, "max_speed": 1600.0, "max_torque": 5000.0, "input_delay": 0.04,
                 "input_timeout": 0.5, "safe_ramp": 2.0}


@dataclass(frozen=True)
class LiveModelConfig:
    model: str                          # reference model name or YAML path
    drive_mode: str = "speed"           # "speed": kinematic motor drive; "torque": motor torque
    motor_drive: str = "motor"          # the model's drive the rig's motor feeds
    brake_dof: str = ""                 # DOF the brake torque acts on ("" = no brake input)
    damping_mesh: str = ""              # mesh whose line receives damping commands ("" = none)
    damping_line: int = 0
    sample_period: float = 5e-5         # s, fixed for the stream
    block_duration: float = 0.02        # s, a whole number of samples
    steps_per_mesh_period: int = 64
    max_step: float = 2e-5              # s, the RK4 step never exceeds it (stiff support modes)
    actuation_delay: float = 0.06       # s, a command for sample k acts from k + delay on
    source: str = "gear_model"          # for error messages

    @property
    def samples_per_block(self) -> int:
        return int(round(self.block_duration / self.sample_period))

    @property
    def actuation_delay_samples(self) -> int:
        return int(round(self.actuation_delay / self.sample_period))


def _check(cfg: LiveModelConfig) -> None:
    src = cfg.source
    if cfg.drive_mode not in MODES:
        raise ConfigError(src, "drive_mode", cfg.drive_mode, "one of " + ", ".join(MODES))
    n = cfg.block_duration / cfg.sample_period
    if not (cfg.sample_period > 0) or abs(n - round(n)) > 1e-6 or round(n) < 1:
        raise ConfigError(src, "block_duration", cfg.block_duration,
                          f"a whole multiple (>= 1) of sample_period {cfg.sample_period:g} s")
    d = cfg.actuation_delay / cfg.sample_period
    if cfg.actuation_delay < 0 or abs(d - round(d)) > 1e-6:
        raise ConfigError(src, "actuation_delay", cfg.actuation_delay,
                          f"a whole multiple (>= 0) of sample_period {cfg.sample_period:g} s")
    if cfg.actuation_delay_samples < cfg.samples_per_block and cfg.damping_mesh:
        raise ConfigError(src, "actuation_delay", cfg.actuation_delay,
                          f">= one block ({cfg.block_duration:g} s): a command computed from a block "
                          "cannot act before the block has been published")


@dataclass
class BlockResult:
    """One block of the live model: the engine's Block plus what the node reports."""
    block: Block
    first_sample_index: int
    target: DriveTarget
    dt: float                           # RK4 step used, s
    compute_s: float                    # wall time spent integrating, s
    damping: np.ndarray                 # per-sample damping force applied (N)
    brake: np.ndarray                   # per-sample torque applied on brake_dof (N m)
    diverged: str = ""                  # non-empty: the integration diverged and the model was reset


@dataclass
class CommandSchedule:
    """Damping command samples by state-stream sample index (the index they were computed for).

    A sample with no command holds the last one for at most ``hold_samples``, then the force
    is zero: a controller that stops (killed, disabled, its input stale) must not leave a force
    applied.
    """
    delay_samples: int
    hold_samples: int = 0
    values: dict[int, float] = field(default_factory=dict)
    applied_until: int = 0              # samples below this index (+ delay) are integrated
    late: int = 0
    received: int = 0
    missing: int = 0                    # samples integrated with no command (held, then zero)
    last_value: float = 0.0
    _since: int = 0

    def add(self, first_index: int, commands: Sequence[float] | np.ndarray, enabled: bool = True) -> None:
        cmds = np.zeros(len(commands)) if not enabled else np.asarray(commands, float)
        for k, u in enumerate(cmds):
            i = first_index + k
            self.received += 1
            if i + self.delay_samples < self.applied_until:
                self.late += 1
                continue
            self.values[i] = float(u) if math.isfinite(u) else 0.0

    def take(self, first_index: int, n: int) -> np.ndarray:
        """Per-sample forces for samples first_index .. +n: command of index j - delay, held."""
        out = np.empty(n)
        last = self.last_value
        for k in range(n):
            src = first_index + k - self.delay_samples
            if src in self.values:
                last = self.values.pop(src)
                self._since = 0
            else:
                self._since += 1
                if self._since > self.hold_samples:
                    last = 0.0
                if self.received:
                    self.missing += 1
            out[k] = last
        self.last_value = last
        self.applied_until = first_index + n
        for key in [key for key in self.values if key + self.delay_samples < self.applied_until]:
            del self.values[key]
            self.late += 1
        return out


def _actuators(cfg: LiveModelConfig, spec: ModelSpec) -> list[Actuator]:
    """The damping and brake actuators ``cfg`` asks for, checked against the model (a ConfigError naming
    the parameter: the compiler's error would not)."""
    actuators = []
    if cfg.damping_mesh:
        meshes = {m.name: m for m in spec.meshes}
        if cfg.damping_mesh not in meshes:
            raise ConfigError(cfg.source, "damping_mesh", cfg.damping_mesh,
                              "a mesh of model " + spec.name + ": " + ", ".join(meshes))
        lines = [ln.name for ln in meshes[cfg.damping_mesh].lines]
        if not 0 <= cfg.damping_line < len(lines):
            raise ConfigError(cfg.source, "damping_line", cfg.damping_line,
                              f"a line index of mesh {cfg.damping_mesh!r} in [0, {len(lines) - 1}] "
                              f"({', '.join(lines)})")
        actuators.append(Actuator(DAMPING, mesh=cfg.damping_mesh, line=cfg.damping_line))
    if cfg.brake_dof:
        if cfg.brake_dof not in spec.dof_names:
            raise ConfigError(cfg.source, "brake_dof", cfg.brake_dof, "a DOF of model " + spec.name)
        actuators.append(Actuator(BRAKE, dof=cfg.brake_dof))
    return actuators


class LiveModel:
    """Advances one model block by block from drive targets and damping commands."""

    def __init__(self, cfg: LiveModelConfig, drive_input: DriveInput, t0: float = 0.0,
                 spec: ModelSpec | None = None, reuse_samples: bool = False) -> None:
        """``spec``: the parsed ModelSpec to run instead of loading ``cfg.model`` (a model changed in
        memory, as identification does); ``cfg.model`` then only names it. ``reuse_samples``: every
        block ``step`` returns has the same sample arrays, overwritten by the next step
        (``Simulator.advance(out=...)``), for a caller that reads each block before the next, as
        ``RigReplay.run`` does; by default (the node, which publishes the blocks) each has its own."""
        from gear_dynamics.io.models import load_model_spec
        _check(cfg)
        self.cfg = cfg
        self.drive_input = drive_input
        spec = load_model_spec(cfg.model) if spec is None else spec
        names = [d.name for d in spec.drives]
        if cfg.motor_drive not in names:
            raise ConfigError(cfg.source, "motor_drive", cfg.motor_drive,
                              "a drive of model " + spec.name + ": " + (", ".join(names) or "(none)"))
        drive = spec.drives[names.index(cfg.motor_drive)]
        if cfg.drive_mode == "speed":
            spec = spec.with_drive(cfg.motor_drive, "speed", 0.0)
        self.spec = spec
        self.model = compile_model(spec, actuators=_actuators(cfg, spec))
        self.motor_dof = spec.dof_index(drive.dof)
        self.reuse_samples = reuse_samples
        self._samples: Block | None = None          # the blocks' arrays, with reuse_samples
        n = cfg.samples_per_block
        self._ramp = (np.arange(n) + 0.5) / n      # the brake's ramp across a block, per sample
        self._mesh_rates = self._mesh_rate_terms()
        self._sims: dict[int, Simulator] = {}
        self.commands = CommandSchedule(cfg.actuation_delay_samples, hold_samples=cfg.samples_per_block)
        self.next_index = 0
        self.t0 = t0                     # stream time of sample 0 (ROS seconds)
        self.divergences = 0
        self.state: SimState             # set by _reset
        self._last_speed = 0.0
        self._last_torque = 0.0
        self._last_brake = 0.0
        self._reset(drive_input.initial.motor_speed, self.model.initial_state())

    # -- state ------------------------------------------------------------------------------------
    def _simulator(self, dt_max: float) -> Simulator:
        T = self.cfg.sample_period
        decim = max(1, int(math.ceil(T / dt_max - 1e-9)))
        sim = self._sims.get(decim)
        if sim is None:
            # the block's own step, through the registry (it checks the step, the sample period
            # multiple and that the delay history fits)
            solver, sample = solver_for(self.model, {"method": "rk4", "dt": T / decim, "sample_period": T},
                                        source=self.cfg.source,
                                        names={"dt": "RK4 step (max_step, steps_per_mesh_period)"})
            sim = Simulator(self.model, solver, sample_period=sample)
            self._sims[decim] = sim
        return sim

    def _mesh_rate_terms(self) -> list[tuple[int, int | None, float]]:
        """Per mesh, how _dt_max gets its mesh frequency (rad/s): (teeth, the state index of its phase
        DOF's speed, None for the motor's; a fixed frequency), teeth 0 for a fixed-frequency mesh."""
        terms: list[tuple[int, int | None, float]] = []
        for m in self.spec.meshes:
            if m.phase_dof is None:
                terms.append((0, None, abs(m.phase_frequency if m.phase_frequency is not None else 0.0)))
            else:
                assert m.teeth_pinion is not None, "the parser requires it for an angle-driven phase"
                dof = self.spec.dof_index(m.phase_dof)
                terms.append((m.teeth_pinion, None if dof == self.motor_dof else self.model.n_dof + dof, 0.0))
        return terms

    def _dt_max(self, speed: float, y: np.ndarray | None = None) -> float:
        """Longest RK4 step for the fastest mesh at motor speed ``speed`` (rad/s), the other phase
        DOFs at their speeds in state vector ``y`` (None: the current state)."""
        y = self.state.y if y is None else y
        best = 0.0
        for teeth, speed_index, fixed in self._mesh_rates:
            if not teeth:
                best = max(best, fixed)
            else:
                w = abs(speed) if speed_index is None else abs(y[speed_index])
                best = max(best, teeth * w)
        if best <= 0:
            return self.cfg.max_step
        return min(self.cfg.max_step, 2.0 * math.pi / best / self.cfg.steps_per_mesh_period)

    def reset(self, initial_speed: float = 0.0) -> None:
        """The model's initial state at the current stream time, velocities scaled to ``initial_speed``
        (rigid rolling as in the model file; at rest when the file's motor speed is 0)."""
        self._reset(initial_speed, self.state.y)

    def _reset(self, initial_speed: float, y_now: np.ndarray) -> None:
        """``reset``, the step chosen for the speeds of state vector ``y_now`` (the state being left)."""
        t = self.next_index * self.cfg.sample_period
        sim = self._simulator(self._dt_max(initial_speed, y_now))
        y = self.model.initial_state()
        n = self.model.n_dof
        scale_to_speed(self.model, y, self.spec.dof_names[self.motor_dof], initial_speed)
        drive: dict[str, float] = {}
        if self.cfg.drive_mode == "speed":
            y[n + self.motor_dof] = initial_speed
            drive = {self.cfg.motor_drive: initial_speed}
        self.state = sim.initial_state(y0=y, t0=t, drive=drive)
        self._last_speed = initial_speed
        self._sim = sim

    def warmup(self) -> None:
        """Load (or compile) the kernels: one sample integrated on a copy of the state."""
        self._sim.advance(self.state.copy(), self._sim.sample_period)

    # -- one block --------------------------------------------------------------------------------
    def step(self) -> BlockResult:
        """Integrate the next block with the inputs known now; returns its samples."""
        cfg = self.cfg
        n = cfg.samples_per_block
        i0 = self.next_index
        t_end = self.t0 + (i0 + n) * cfg.sample_period
        target = self.drive_input.target(t_end)
        if cfg.drive_mode == "speed":
            w0, w1 = self._last_speed, target.motor_speed
            drive = {cfg.motor_drive: (w0, w1)}
            top = max(abs(w0), abs(w1))
        else:
            drive = {cfg.motor_drive: (self._last_torque, target.motor_torque)}
            top = abs(self.state.y[self.model.n_dof + self.motor_dof])
        sim = self._simulator(self._dt_max(top))
        if sim is not self._sim:
            self.state = sim.adopt(self.state)
            self._sim = sim
        actuation: dict[str, np.ndarray] = {}
        damping = self.commands.take(i0, n) if cfg.damping_mesh else np.zeros(n)
        if cfg.damping_mesh:
            actuation[DAMPING] = damping
        brake = -(self._last_brake + (target.brake_torque - self._last_brake) * self._ramp)
        if cfg.brake_dof:
            actuation[BRAKE] = brake
        wall = time.perf_counter()
        diverged = ""
        try:
            block = sim.advance(self.state, n * cfg.sample_period, drive=drive, actuation=actuation,
                                out=self._samples)
        except IntegrationDivergedError as err:
            # reset to the initial state at this block's start, at rest, and hold the block there
            # with the drive at zero: a model at rest with no input cannot diverge, so the stream
            # keeps tiling time; the next block ramps towards the target again
            diverged = str(err)
            block, target = self._held_at_rest(i0, actuation, target)
            damping, brake = np.zeros(n), np.zeros(n)
            sim = self._sim
        compute = time.perf_counter() - wall
        if self.reuse_samples:
            self._samples = block
        self._last_speed = target.motor_speed
        self._last_torque = target.motor_torque
        self._last_brake = target.brake_torque
        self.next_index = i0 + n
        solver = sim.solver
        assert solver.fixed_step, "the live model's blocks are RK4 (_simulator)"
        return BlockResult(block, i0, target, solver.dt, compute, damping, brake if cfg.brake_dof else
                           np.zeros(n), diverged)

    def _held_at_rest(self, i0: int, actuation: dict[str, np.ndarray],
                      target: DriveTarget) -> tuple[Block, DriveTarget]:
        """The block from sample ``i0`` integrated again from the initial state, at rest, with the drive
        and the ``actuation`` inputs at zero (after a divergence); the block and the target it held."""
        n = self.cfg.samples_per_block
        self.divergences += 1
        self.next_index = i0
        self.reset(initial_speed=0.0)
        self._last_speed = self._last_torque = self._last_brake = 0.0
        zeros = {k: np.zeros(n) for k in actuation}
        block = self._sim.advance(self.state, n * self.cfg.sample_period, drive={self.cfg.motor_drive: 0.0},
                                  actuation=zeros, out=self._samples)
        return block, DriveTarget(0.0, 0.0, 0.0, target.status, target.sample_stamp)

    def stream_time(self, index: int) -> float:
        """ROS time (s) of sample ``index`` of the stream."""
        return self.t0 + index * self.cfg.sample_period


Command = tuple[int, Sequence[float] | np.ndarray, bool]             # first_sample_index, values, enabled
ScheduledCommand = tuple[int, int, Sequence[float] | np.ndarray, bool]  # block, then a Command


def replay(cfg: LiveModelConfig, drive_input: DriveInput, t0: float, n_blocks: int,
           commands: Iterable[Command | ScheduledCommand] = ()) -> list[BlockResult]:
    """Run ``n_blocks`` offline as the live node did: drive samples already offered to
    ``drive_input``; damping ``commands`` as ``(first_sample_index, values, enabled)`` (all
    scheduled before block 0) or ``(block, first_sample_index, values, enabled)`` (scheduled just
    before that block is computed, as the node received it). Returns the BlockResults.
    """
    lm = LiveModel(cfg, drive_input, t0=t0)
    pending = sorted(((c[0], c[1:]) if len(c) == 4 else (-1, c) for c in commands), key=lambda x: x[0])
    out: list[BlockResult] = []
    j = 0
    for b in range(n_blocks):
        while j < len(pending) and pending[j][0] <= b:
            idx, vals, en = pending[j][1]
            lm.commands.add(idx, vals, en)
            j += 1
        out.append(lm.step())
    return out
