"""The dynamometer side of a rig, as plain models (no ROS): what ``rig_simulator`` simulates.

- :class:`FirstOrderMotor`: a speed-controlled drive motor lagging its profile setpoint
  (exact first-order response on each piecewise-linear segment);
- :func:`brake_torque`: the absorber's torque, profile torque + c0 + c1 w^2;
- :func:`perturbed_model_data`: a copy of a model file with its mesh stiffness and damping
  off by given fractions (the "real" gearbox the model is validated against);
- :class:`MeasuredStream`: that perturbed model run kinematically on the motor speed plus
  Gaussian sensor noise, block by block: the rig's "measured" DTE; ``measured_worker`` runs it
  in its own process (numba holds the interpreter lock while it integrates a block).
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import TYPE_CHECKING, Any

import numpy as np

from gear_dynamics.errors import ConfigError
from gear_dynamics.hil.profiles import DriveProfile

if TYPE_CHECKING:
    from gear_dynamics.model.compiled import CompiledModel
    from gear_dynamics.model.spec import ModelSpec, ToothFault


class FirstOrderMotor:
    """Speed of a drive whose speed control lags its setpoint: tau dw/dt = w_set(t) - w.

    ``w_set`` is the profile's piecewise-linear speed; on a segment w_set = a + b s the exact
    solution is w(s) = w_set(s) - b tau + (w0 - a + b tau) exp(-s / tau), applied segment by
    segment, so the response is exact at any query time (no integration step). Queries must be
    non-decreasing in time. tau = 0 follows the profile exactly.
    """

    def __init__(self, profile: DriveProfile, tau: float, w0: float | None = None) -> None:
        self.profile = profile
        self.tau = float(tau)
        self.t = 0.0
        self.w = float(profile.at(0.0).speed if w0 is None else w0)

    def _segment(self, s: float) -> tuple[float, float, float]:
        """(setpoint at s from the right, slope, end of the linear piece) of the profile at time s."""
        tt, ww = self.profile.time, self.profile.speed
        j = int(np.searchsorted(tt, s, side="right"))
        if j >= len(tt):
            return float(ww[-1]), 0.0, math.inf
        if j == 0:
            return float(ww[0]), 0.0, float(tt[0])
        t0, t1 = tt[j - 1], tt[j]
        b = (ww[j] - ww[j - 1]) / (t1 - t0)
        return float(ww[j - 1] + b * (s - t0)), float(b), float(t1)

    def speed(self, t: float) -> float:
        """Motor speed at profile time t, rad/s."""
        if t < self.t:
            raise ValueError(f"motor queried at t={t!r} before the last query {self.t!r}")
        if self.tau == 0.0:
            self.t, self.w = t, self.profile.at(t).speed
            return self.w
        while self.t < t:
            a, b, end = self._segment(self.t)
            s1 = min(end, t)
            h = s1 - self.t
            e = math.exp(-h / self.tau)
            self.w = (a + b * h) - b * self.tau + (self.w - a + b * self.tau) * e
            self.t = s1
        return self.w

    def acceleration(self) -> float:
        """dw/dt at the last queried time, rad/s^2."""
        a, b, _ = self._segment(self.t)
        if self.tau == 0.0:
            return b
        return (a - self.w) / self.tau


def brake_torque(profile_torque: float, speed: float, c0: float, c1: float) -> float:
    """Brake torque: the profile's setpoint plus a speed-dependent absorber law c0 + c1 w^2 (N m).

    The speed-dependent part resists rotation (sign of w), like a water-brake or fan load.
    """
    return profile_torque + math.copysign(c0 + c1 * speed * speed, speed) if speed != 0.0 else profile_torque


def perturbed_model_data(data: dict[str, Any], stiffness_error: float, damping_error: float,
                         backlash_error: float = 0.0) -> dict[str, Any]:
    """A copy of a model's YAML mapping with every mesh's stiffness x (1 + stiffness_error), damping
    x (1 + damping_error) and half backlash x (1 + backlash_error): the "real" rig that differs from
    the model."""
    out = copy.deepcopy(data)
    ks, kd = 1.0 + stiffness_error, 1.0 + damping_error
    for mesh in out.get("meshes", []) or []:
        if backlash_error and "backlash_half" in mesh:
            mesh["backlash_half"] = float(mesh["backlash_half"]) * (1.0 + backlash_error)
        st = mesh.get("stiffness")
        if isinstance(st, dict):
            if "geometry" in st:
                # geometry stiffness is divided by its scale: a smaller scale is a stiffer mesh
                if "scale" in st:
                    st["scale"] = float(st["scale"]) / ks
                else:
                    units = (out.get("model") or {}).get("units", "SI")
                    base = 1.0 if units == "SI" else float((out["model"].get("scales") or {})["stiffness_N_per_m"])
                    st["scale"] = base / ks
            else:
                if "mean" in st:
                    st["mean"] = float(st["mean"]) * ks
                for h in st.get("harmonics", []) or []:
                    for key in ("amplitude", "cos", "sin"):
                        if key in h:
                            h[key] = float(h[key]) * ks
        dm = mesh.get("damping")
        if isinstance(dm, dict):
            for key in ("coefficient", "ratio"):
                if key in dm:
                    dm[key] = float(dm[key]) * kd
    name = (out.get("model") or {}).get("name", "model")
    out.setdefault("model", {})["name"] = f"{name}+perturbed"
    return out


FAULT_NAME = "injected"

# one mesh's arrays of a measured block: dte (with noise), dte_rate, force, pinion speed, gear speed,
# mesh phase, contact (MeshSamples' fields in that order)
MeshArrays = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
MeasuredBlock = tuple[int, float, dict[str, MeshArrays]]


@dataclass(frozen=True)
class FaultInjection:
    """A tooth fault of the "real" gearbox with an onset and a growth (rig_simulator's fault_* parameters).

    Severity (stiffness_loss: fraction of the mesh stiffness lost over the tooth's window) is 0
    before ``start_s`` (profile time); from it on ``loss`` at once when ``growth_per_s`` is 0,
    else growing by ``growth_per_s`` per second up to ``loss``.
    """
    mesh: str
    gear: str           # body name, or "pinion" / "gear"
    tooth: int
    loss: float
    start_s: float = 0.0
    growth_per_s: float = 0.0

    def __post_init__(self) -> None:
        if not (0.0 <= self.loss < 1.0 and self.growth_per_s >= 0.0):
            raise ConfigError("node rig_simulator", "parameter fault_loss / fault_growth_per_s",
                              (self.loss, self.growth_per_s), "a loss in [0, 1) and a growth >= 0")

    def severity_at(self, t: float) -> float:
        if t < self.start_s:
            return 0.0
        if self.growth_per_s <= 0.0:
            return self.loss
        return min(self.loss, self.growth_per_s * (t - self.start_s))

    def tooth_fault(self, spec: ModelSpec) -> ToothFault:
        from gear_dynamics.model.spec.tooth_faults import stiffness_loss_fault
        return stiffness_loss_fault(spec.mesh(self.mesh), FAULT_NAME, self.gear, self.tooth, 0.0)


def _perturbed_spec(model_name: str, stiffness_error: float, damping_error: float, backlash_error: float,
                    drive: str) -> tuple[ModelSpec, float]:
    """The "real" gearbox: the model file perturbed (perturbed_model_data), parsed, with ``drive`` checked to
    be one of its drives; and the RK4 step of the model as its file drives it (its own step), s."""
    from gear_dynamics.io.config_loader import load_yaml
    from gear_dynamics.io.models import resolve_model_path
    from gear_dynamics.model import compile_model, parse_model
    from gear_dynamics.model.timing import step_for_mesh
    path = resolve_model_path(model_name)
    data = perturbed_model_data(load_yaml(path), stiffness_error, damping_error, backlash_error)
    spec = parse_model(data, source=f"{path} (perturbed)")
    names = [d.name for d in spec.drives]
    if drive not in names:
        raise ConfigError("node rig_simulator", "parameter measured_drive", drive, f"one of {names}")
    ref = compile_model(spec)                      # the model as its file drives it: its own step
    spm_file = int(spec.solver.get("steps_per_mesh_period", 64))
    dt_file = spec.solver.get("dt") or step_for_mesh(ref, spm_file)
    return spec, float(dt_file)


def _top_speed_step(model: CompiledModel, spec: ModelSpec, drive_index: int, dt_file: float, profile: DriveProfile,
                    steps_per_mesh_period: int) -> float:
    """The RK4 step: ``steps_per_mesh_period`` steps per mesh period at the profile's top speed, never
    coarser than the model file's own step ``dt_file`` (which keeps the stiff shaft modes stable at low speed)."""
    from gear_dynamics.model.timing import step_for_mesh
    w_top = float(np.max(np.abs(profile.speed)))
    dt = dt_file
    if w_top > 0:
        dv = np.array([d.value for d in spec.drives], float)
        dv[drive_index] = w_top
        dt = min(dt, step_for_mesh(model, steps_per_mesh_period, drive_values=dv))
    return dt


def _rolling_start(model: CompiledModel, spec: ModelSpec, drive_dof: str, w0: float) -> np.ndarray:
    """The model's initial state in rigid rolling at the motor's initial speed ``w0`` (the file's initial
    velocities scaled so the drive DOF turns at w0; all zero when it does not turn in the file)."""
    y0 = model.initial_state()
    nd = model.n_dof
    v_ref = y0[nd + spec.dof_index(drive_dof)]
    y0[nd:2 * nd] *= (w0 / v_ref) if v_ref != 0 else 0.0
    return y0


class MeasuredStream:
    """The "measured" DTE: a perturbed model driven kinematically by the rig's motor speed.

    ``next_block()`` integrates one block (profile time [k T, (k+1) T)) with the drive speed
    ramped from the motor's speed at the block's start to its end, adds Gaussian noise
    (``noise_dte`` m, seeded) to the DTE and returns (k, block start time, {mesh: arrays}).
    The RK4 step gives ``steps_per_mesh_period`` steps per mesh period at the profile's top
    speed (never coarser than the model file's own step, which keeps the stiff shaft modes
    stable at low speed).

    ``fault`` (a :class:`FaultInjection`) puts a tooth fault into the "real" gearbox: healthy up
    to its start, then its severity (``severity_at``) per block; ``fault_severity`` is the value
    of the last block (what was injected, for the bag).
    """

    def __init__(self, model_name: str, profile: DriveProfile, motor_tau: float, *, drive: str = "motor",
                 stiffness_error: float = 0.05, damping_error: float = 0.1, backlash_error: float = 0.0,
                 noise_dte: float = 1e-7, seed: int = 1, block_s: float = 0.02, steps_per_mesh_period: int = 64,
                 decimation: int = 4,
                 brake_dof: str = "", brake_c0: float = 0.0, brake_c1: float = 0.0,
                 fault: FaultInjection | None = None) -> None:
        from gear_dynamics.model import Simulator, compile_model
        from gear_dynamics.model.compiled import Actuator
        from gear_dynamics.model.solvers import solver_for
        spec, dt_file = _perturbed_spec(model_name, stiffness_error, damping_error, backlash_error, drive)
        names = [d.name for d in spec.drives]
        self.motor = FirstOrderMotor(profile, motor_tau)
        w0 = self.motor.speed(0.0)
        spec = spec.with_drive(drive, "speed", w0)
        # the brake loads the "real" gearbox as it loads the model (gear_model's brake_dof)
        if brake_dof and brake_dof not in spec.dof_names:
            raise ConfigError("node rig_simulator", "parameter measured_brake_dof", brake_dof,
                              f"a DOF of {spec.name} ('' for none)")
        self.fault = fault
        self.fault_severity = 0.0
        if fault is not None:
            spec = spec.with_tooth_faults(fault.mesh, [fault.tooth_fault(spec)])
        self.model = compile_model(spec, actuators=[Actuator("brake", dof=brake_dof)] if brake_dof else [])
        self.profile = profile
        self.brake_c = (float(brake_c0), float(brake_c1)) if brake_dof else None
        dt = _top_speed_step(self.model, spec, names.index(drive), dt_file, profile, steps_per_mesh_period)
        self.dt = dt
        self.sample_period = dt * decimation
        n = max(1, int(round(block_s / self.sample_period)))
        self.block_s = n * self.sample_period
        self.samples_per_block = n
        solver, sample = solver_for(self.model, {"method": "rk4", "dt": dt, "sample_period": self.sample_period},
                                    source="node rig_simulator",
                                    names={"dt": "RK4 step",
                                           "sample_period": "parameter measured_decimation x RK4 step"})
        self.sim = Simulator(self.model, solver, sample)
        self.drive = drive
        y0 = _rolling_start(self.model, spec, spec.drives[names.index(drive)].dof, w0)
        self.state = self.sim.initial_state(y0, drive={drive: w0})
        self.model_name = spec.name
        self.meshes = [m.name for m in spec.meshes]
        self.noise_dte = float(noise_dte)
        self.rng = np.random.default_rng(seed)
        self.k = 0

    def warmup(self) -> None:
        """Load (or compile) the kernels: one sample integrated on a copy of the state, with the
        drive ramp and actuation of a real block, so the first block does not pay for the compile."""
        w = self.motor.speed(0.0)
        actuation = {"brake": np.zeros(1)} if self.brake_c is not None else {}
        self.sim.advance(self.state.copy(), self.sample_period, drive={self.drive: (w, w)}, actuation=actuation)

    def skip_to(self, k: int) -> None:
        """Jump to block k (catching up after falling behind the wall clock); the speed jumps too."""
        self.k = max(self.k, k)

    def next_block(self) -> MeasuredBlock:
        """The next block: (block index, profile time of its start s, {mesh: MeshArrays})."""
        k = self.k
        ta, tb = k * self.block_s, (k + 1) * self.block_s
        if self.state.t < ta - 1e-12:      # skipped blocks: move the model's clock with the rig's
            self.state.t = ta
        wa = self.motor.speed(ta)
        wb = self.motor.speed(tb)
        actuation: dict[str, np.ndarray] = {}
        if self.brake_c is not None:    # the brake torque against forward rotation, ramped per sample
            ba = brake_torque(self.profile.at(ta).brake_torque, wa, *self.brake_c)
            bb = brake_torque(self.profile.at(tb).brake_torque, wb, *self.brake_c)
            n = self.samples_per_block
            actuation["brake"] = -(ba + (bb - ba) * (np.arange(n) + 0.5) / n)
        if self.fault is not None:
            self.fault_severity = self.fault.severity_at(ta)
            self.model.set_fault_severity(FAULT_NAME, self.fault_severity)
        block = self.sim.advance(self.state, self.block_s, drive={self.drive: (wa, wb)}, actuation=actuation)
        out: dict[str, MeshArrays] = {}
        for name in self.meshes:
            ms = block.mesh(name)
            dte = ms.dte + self.rng.normal(0.0, self.noise_dte, len(ms.dte)) if self.noise_dte > 0 else ms.dte
            out[name] = (dte, ms.dte_rate, ms.force, ms.pinion_speed, ms.gear_speed, ms.mesh_phase, ms.contact)
        self.k = k + 1
        return k, ta, out


def measured_worker(conn: Connection, stream_args: tuple[tuple[Any, ...], dict[str, Any]]) -> None:
    """Worker process of the measured stream: builds the stream and loads (or compiles) its kernels,
    says ("ready", None), then receives a block index and returns that block."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # the node stops it (its pipe closes, or None)
    try:
        stream = MeasuredStream(*stream_args[0], **stream_args[1])
        stream.warmup()
    except Exception as err:
        conn.send(("error", f"{type(err).__name__}: {err}"))
        return
    conn.send(("ready", None))
    while True:
        try:
            k = conn.recv()
        except (EOFError, OSError):
            return
        if k is None:
            return
        stream.skip_to(k)
        try:
            conn.send(("block", stream.next_block()))
        except Exception as err:
            conn.send(("error", f"{type(err).__name__}: {err}"))
            return
