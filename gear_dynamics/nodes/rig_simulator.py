"""rig_simulator: the dynamometer side of the rig's CAN bus, for work without a rig (docs/can.md).

    ros2 run gear_dynamics rig_simulator --ros-args -p profile:=run_up -p end_rpm:=12000.0
    gear-dynamics rig-sim --profile run_up --end-rpm 12000      # the same node

- creates a pseudo-terminal pair and plays a slcan USB-CAN adapter on it (``pty_link`` names
  the slave: the ``channel`` can_bridge opens); logs ``pty ready: <path>`` once it exists;
- sends the drive-motor and brake status frames and both heartbeats at the DBC's cycle times
  (per-message slots, a late slot still sent, so the average rate holds on a loaded machine):
  motor speed = a first-order response (``motor_time_constant``) to the drive profile
  (``gear_dynamics.hil.profiles``), motor torque = profile torque + ``rig_inertia`` x dw/dt,
  brake torque = profile brake torque + ``brake_c0`` + ``brake_c1`` w^2;
- decodes the suite's command frames: counts them, logs the latest (at most once a second),
  and adds a torque command to the reported brake torque only if ``apply_command_torque``;
- optionally (``publish_measured``) publishes a "measured" DTE on ``/rig/measured``: the engine
  run kinematically on the simulator's own motor speed with a perturbed copy of the model and
  Gaussian sensor noise, as MeshStateBlock blocks (SOURCE_SIMULATOR, model "<model>+perturbed");
  the engine runs in a worker process, so its GIL-holding kernels never delay the frames.

The profile's time 0 is the node's start (logged as ``profile start: <unix time>``). The plain
parts (the motor response, the brake law, the perturbed model, the measured stream) are in
``gear_dynamics.hil.dynamometer`` and are tested without ROS.
"""
from __future__ import annotations

import math
import sys
import threading
import time

import numpy as np
from rclpy.node import Node

from gear_dynamics import topics
from gear_dynamics.errors import ConfigError
from gear_dynamics.hil.dynamometer import (
    FaultInjection,
    FirstOrderMotor,
    MeasuredStream,
    brake_torque,
    measured_worker,
)
from gear_dynamics.hil.profiles import KINDS, RPM, from_parameters
from gear_dynamics.io.can_codec import (
    BRAKE_HEARTBEAT,
    BRAKE_MODE,
    BRAKE_NODE,
    BRAKE_STATUS,
    BRAKE_TORQUE,
    DRIVE_HEARTBEAT,
    DRIVE_NODE,
    DRIVE_STATUS,
    MOTOR_SPEED,
    MOTOR_TORQUE,
    NMT_OPERATIONAL,
    DampingFrame,
    FrameDecoder,
    FrameEncoder,
    RawFrame,
    RigDatabase,
)
from gear_dynamics.io.ros_time import ros_time
from gear_dynamics.io.slcan import default_pty_link
from gear_dynamics.nodes.arrays import mesh_state_block
from gear_dynamics.nodes.diagnostics import ERROR, OK, WARN, Diagnostics
from gear_dynamics.nodes.parameters import Param, declare_parameters
from gear_dynamics_msgs.msg import DampingCommand

NODE_NAME = "rig_simulator"
MAX_LATE_SLOTS = 3          # a status frame later than this many cycles is dropped, not sent in a burst


# ----------------------------------------------------------------------------- parameters

PARAMS = [
    Param("pty_link", "", "path of the pty slave link the bridge opens as its slcan channel "
          "('' = /tmp/gear_dynamics_rig_<ROS_DOMAIN_ID>.pty)"),
    Param("interface", "pty", "bus: pty (this node is the slcan adapter on a pty it creates), or a python-can "
          "interface (virtual in one process, socketcan on a rig PC) with `channel`",
          choices=("pty", "virtual", "socketcan")),
    Param("channel", "rig_sim", "python-can channel when interface is not pty"),
    Param("dbc_path", "", "DBC file ('' = the package's config/rig.dbc)"),
    Param("profile", "run_up", "drive profile", choices=KINDS),
    Param("speed_rpm", 0.0, "constant: the speed; run_up: the start speed", "rpm", low=-15000.0, high=15000.0),
    Param("end_rpm", 12000.0, "run_up: the end speed", "rpm", low=-15000.0, high=15000.0),
    Param("ramp_s", 10.0, "run_up: ramp duration", "s", low=1e-3, high=1e6),
    Param("hold_s", 5.0, "run_up: hold at the end speed", "s", low=0.0, high=1e6),
    Param("start_hold_s", 0.0, "run_up: hold at the start speed before the ramp", "s", low=0.0, high=1e6),
    Param("step_times_s", [0.0, 2.0, 4.0], "steps: times the speeds start (from 0, non-decreasing)", "s"),
    Param("step_speeds_rpm", [1000.0, 3000.0, 6000.0], "steps: speed from each time on", "rpm"),
    Param("motor_torque", 0.0, "profile motor torque setpoint", "N m", low=-1600.0, high=1600.0),
    Param("brake_torque", 0.0, "profile brake torque setpoint", "N m", low=-3200.0, high=3200.0),
    Param("csv_path", "", "csv: time_s, speed_rpm[, motor_torque_Nm, brake_torque_Nm]"),
    Param("motor_time_constant", 0.05, "first-order lag of the drive's speed control (0 = exact profile)", "s",
          low=0.0, high=100.0),
    Param("rig_inertia", 0.05, "rotating inertia the motor accelerates (its torque = profile + J dw/dt)",
          "kg m^2", low=0.0, high=100.0),
    Param("brake_c0", 0.0, "speed-dependent brake torque c0 (c0 + c1 w^2, resisting)", "N m", low=0.0, high=3200.0),
    Param("brake_c1", 0.0, "speed-dependent brake torque c1 (c0 + c1 w^2)", "N m s^2/rad^2", low=0.0, high=1.0),
    Param("brake_mode", 1, "BrakeMode sent (0 off, 1 torque control, 2 speed control, 3 fault)", low=0, high=3),
    Param("apply_command_torque", False, "add an enabled torque damping command to the reported brake torque "
          "(off: the simulated brake has no actuator dynamics to make it meaningful)"),
    Param("drive_heartbeat_stop_s", -1.0, "profile time the drive motor's heartbeat stops (fault test; "
          "-1 = never)", "s", low=-1.0, high=1e9),
    Param("publish_measured", True, "publish the perturbed model's DTE on /rig/measured"),
    Param("measured_model", "amt_two_speed", "model (name or path) of the measured DTE"),
    Param("measured_drive", "motor", "drive of that model that follows the motor speed"),
    Param("measured_brake_dof", "gear4.theta", "DOF of that model the brake torque acts on ('' = none)"),
    Param("stiffness_error", 0.05, "mesh stiffness of the 'real' rig = model x (1 + this)", "", low=-0.9, high=10.0),
    Param("damping_error", 0.1, "mesh damping of the 'real' rig = model x (1 + this)", "", low=-0.9, high=10.0),
    Param("backlash_error", 0.0, "mesh half backlash of the 'real' rig = model x (1 + this)", "", low=-0.9,
          high=10.0),
    Param("noise_dte", 1e-7, "standard deviation of the DTE sensor noise", "m", low=0.0, high=1.0),
    Param("noise_seed", 1, "seed of the sensor noise", low=0, high=2**31 - 1),
    Param("measured_block_s", 0.02, "duration of one /rig/measured block", "s", low=1e-4, high=1.0),
    Param("steps_per_mesh_period", 64, "RK4 steps per mesh period at the profile's top speed", low=8, high=4096),
    Param("measured_decimation", 4, "RK4 steps per published sample", low=1, high=1024),
    Param("fault_mesh", "", "mesh of the measured model with an injected tooth fault ('' = healthy rig)"),
    Param("fault_gear", "pinion", "its gear carrying the faulty tooth: pinion, gear or a body name"),
    Param("fault_tooth", 0, "index of the faulty tooth (0 .. teeth - 1)", low=0, high=10000),
    Param("fault_loss", 0.1, "stiffness_loss: fraction of the mesh stiffness lost over the tooth's window", "",
          low=0.0, high=0.99),
    Param("fault_start_s", 0.0, "profile time the fault appears", "s", low=0.0, high=1e9),
    Param("fault_growth_per_s", 0.0, "growth of the loss per second up to fault_loss (0 = at once)", "1/s",
          low=0.0, high=100.0),
    Param("measured_max_lag_s", 1.0, "falling further behind the wall clock skips blocks (counted)", "s",
          low=0.01, high=60.0),
]


# ----------------------------------------------------------------------------- the node


class RigSimulator(Node):
    def __init__(self, **node_kwargs):
        # node_kwargs (context, parameter_overrides) let a test run the node in its own process
        super().__init__(NODE_NAME, **node_kwargs)
        p = self.p = declare_parameters(self, PARAMS)
        self.db = RigDatabase(p["dbc_path"] or None)
        self.profile = self._drive_profile()
        top = self._top_speed_rpm()
        self.motor = FirstOrderMotor(self.profile, p["motor_time_constant"])
        self.encoder = FrameEncoder(self.db)
        self.decoder = FrameDecoder(self.db, heartbeat_timeout=0.5)
        self.commands_received = 0
        self.latest_command: DampingFrame | None = None
        self._last_cmd_log = -math.inf
        self.frames_sent = 0
        self.measured_blocks = self.measured_skipped = 0
        self.measured_lag = 0.0
        self._running = True
        # built before the pty exists: a bad model stops the node without leaving a link behind
        self.fault = None if not p["fault_mesh"] else FaultInjection(
            p["fault_mesh"], p["fault_gear"], int(p["fault_tooth"]), p["fault_loss"], p["fault_start_s"],
            p["fault_growth_per_s"])
        self.stream = self._measured_stream() if p["publish_measured"] else None
        if self.stream is not None:
            # and its worker's kernels loaded (on a fresh machine: compiled, ~15 s) before the profile's
            # clock starts, or the first blocks of a short run would be skipped as late
            self._start_measured_worker()

        self.diag = Diagnostics(self, "rig simulator")
        self._open_bus()
        # the profile runs on the monotonic clock (a wall-clock step must not move it backwards);
        # t0 is the wall time of its start, for stamps and the log
        self.t0, self.m0 = time.time(), time.monotonic()
        self.get_logger().info(f"profile start: {self.t0:.6f} ({self.profile.kind}, "
                               f"{self.profile.duration:g} s, top {top:g} rpm)")
        self._start_frame_sender()
        self.create_timer(1.0, self.on_health)

        if p["publish_measured"]:
            self._start_measured_publisher()

    def _drive_profile(self):
        """The drive profile the parameters describe (gear_dynamics.hil.profiles)."""
        p = self.p
        return from_parameters(p["profile"], speed_rpm=p["speed_rpm"], end_rpm=p["end_rpm"],
                               ramp_s=p["ramp_s"], hold_s=p["hold_s"], start_hold_s=p["start_hold_s"],
                               step_times_s=list(p["step_times_s"]),
                               step_speeds_rpm=list(p["step_speeds_rpm"]),
                               motor_torque=p["motor_torque"], brake_torque=p["brake_torque"],
                               csv_path=p["csv_path"], source=f"node {NODE_NAME}")

    def _top_speed_rpm(self) -> float:
        """The profile's top speed (rpm), refused beyond the DBC's MotorSpeed range."""
        lo, hi = self.db.signal_range(DRIVE_STATUS, MOTOR_SPEED)
        top = float(np.max(np.abs(self.profile.speed))) / RPM
        if top > hi or -top < lo:
            raise ConfigError(f"node {NODE_NAME}", "profile speed", f"{top:g} rpm",
                              f"speeds within the DBC's MotorSpeed range [{lo:g}, {hi:g}] rpm")
        return top

    def _start_frame_sender(self) -> None:
        """Start the thread that sends the status and heartbeat frames at the DBC's cycle times."""
        periods = {n: self.db.cycle_time(n) for n in (DRIVE_STATUS, BRAKE_STATUS, DRIVE_HEARTBEAT,
                                                      BRAKE_HEARTBEAT)}
        # each message on its own schedule of slots (profile time k * cycle); a sender thread sleeps
        # until the next slot and sends whatever is due, a slot the scheduler made late still goes out
        # (the average rate stays the DBC's), and beyond MAX_LATE_SLOTS late the schedule restarts
        # from now (counted). A thread, not an executor timer: a 2.5 ms rclpy timer cost ~400
        # executor wake-ups a second for ~200 frames
        self.periods = periods
        self._next_due = {n: 0.0 for n in periods}
        self.late_slots_skipped = 0
        self.frame_error: str | None = None     # the last error of the sender thread (diagnostics)
        self._frame_thread = threading.Thread(target=self._frame_loop, name="rig-frames", daemon=True)
        self._frame_thread.start()

    def _start_measured_publisher(self) -> None:
        """Create /rig/measured and start the thread that paces the worker's blocks onto it."""
        from gear_dynamics_msgs.msg import MeshStateBlock
        self.measured_pub = self.create_publisher(MeshStateBlock, topics.MEASURED, topics.state_qos())
        self._measured_thread = threading.Thread(target=self._measured_loop, name="rig-measured", daemon=True)
        self._measured_thread.start()

    # -- bus -----------------------------------------------------------------------------------------
    def _open_bus(self):
        p = self.p
        if p["interface"] == "pty":
            from gear_dynamics.io.slcan import SlcanAdapter
            link = p["pty_link"] or default_pty_link()
            try:
                self.adapter = SlcanAdapter(link, on_frame=self._on_adapter_frame)
            except (OSError, FileExistsError) as err:
                raise ConfigError(f"node {NODE_NAME}", "parameter pty_link", link, f"a free path ({err})") from None
            self.bus = None
            self.channel = self.adapter.channel
            self.get_logger().info(f"pty ready: {self.channel} (slave {self.adapter.slave_name})")
        else:
            import can
            self.adapter = None
            kw = {"receive_own_messages": False} if p["interface"] == "virtual" else {}
            self.bus = can.Bus(interface=p["interface"], channel=p["channel"], **kw)
            self.channel = p["channel"]
            self._bus_thread = threading.Thread(target=self._bus_loop, name="rig-bus-rx", daemon=True)
            self._bus_thread.start()

    def _send(self, frame: RawFrame) -> None:
        if self.adapter is not None:
            if self.adapter.send(frame.arbitration_id, frame.data):
                self.frames_sent += 1
        else:
            try:
                self.bus.send(frame.to_can())
                self.frames_sent += 1
            except Exception:
                pass

    def _on_adapter_frame(self, f) -> None:
        self.on_frame(RawFrame(f.arbitration_id, f.data, f.timestamp, f.is_extended, f.is_remote))

    def _bus_loop(self):
        while self._running:
            try:
                msg = self.bus.recv(0.1)
            except Exception:
                time.sleep(0.1)
                continue
            if msg is not None:
                self.on_frame(RawFrame.from_can(msg))

    def on_frame(self, frame: RawFrame) -> None:
        out = self.decoder.decode(frame)
        if isinstance(out, DampingFrame):
            self.commands_received += 1
            self.latest_command = out
            now = time.monotonic()
            if now - self._last_cmd_log >= 1.0:
                self._last_cmd_log = now
                unit = "N" if out.unit == DampingCommand.UNIT_FORCE else "N m"
                self.get_logger().info(f"damping command #{self.commands_received}: {out.value:g} {unit} "
                                       f"enabled={out.enabled} saturated={out.saturated}")

    # -- status frames -------------------------------------------------------------------------------
    def _frame_loop(self) -> None:
        while self._running:
            wait = min(self._next_due.values()) - (time.monotonic() - self.m0)
            if wait > 0:
                time.sleep(min(wait, 0.1))       # bounded: close() is seen within 0.1 s
                continue
            try:
                self.on_tick()
            except Exception as err:             # a thread dies silently: say so, and keep the rig running
                if self.frame_error is None:
                    self.get_logger().error(f"sending status frames: {type(err).__name__}: {err}")
                self.frame_error = f"{type(err).__name__}: {err}"

    def on_tick(self) -> None:
        """Send every status and heartbeat frame whose slot has come."""
        tp = time.monotonic() - self.m0
        due = []
        for name, T in self.periods.items():
            if tp >= self._next_due[name]:
                due.append(name)
                self._next_due[name] += T
                if tp - self._next_due[name] > MAX_LATE_SLOTS * T:
                    self.late_slots_skipped += int((tp - self._next_due[name]) / T)
                    self._next_due[name] = tp + T
        if not due:
            return
        now = time.time()
        w = self.motor.speed(tp)
        sp = self.profile.at(tp)
        p = self.p
        if DRIVE_STATUS in due:
            lo, hi = self.db.signal_range(DRIVE_STATUS, MOTOR_TORQUE)
            mt = min(max(sp.motor_torque + p["rig_inertia"] * self.motor.acceleration(), lo), hi)
            slo, shi = self.db.signal_range(DRIVE_STATUS, MOTOR_SPEED)
            rpm = min(max(w / RPM, slo), shi)    # 15000 rpm / RPM * RPM may round a hair beyond the DBC range
            self._send(self.encoder.encode(DRIVE_STATUS, {MOTOR_SPEED: rpm, MOTOR_TORQUE: mt}, now))
        if BRAKE_STATUS in due:
            bt = brake_torque(sp.brake_torque, w, p["brake_c0"], p["brake_c1"])
            cmd = self.latest_command
            if p["apply_command_torque"] and cmd is not None and cmd.enabled and cmd.unit == DampingCommand.UNIT_TORQUE:
                bt += cmd.value
            lo, hi = self.db.signal_range(BRAKE_STATUS, BRAKE_TORQUE)
            self._send(self.encoder.encode(BRAKE_STATUS, {BRAKE_TORQUE: min(max(bt, lo), hi),
                                                         BRAKE_MODE: p["brake_mode"]}, now))
        stop = p["drive_heartbeat_stop_s"]
        if DRIVE_HEARTBEAT in due and (stop < 0 or tp < stop):
            self._send(self.encoder.heartbeat(DRIVE_NODE, NMT_OPERATIONAL, now))
        if BRAKE_HEARTBEAT in due:
            self._send(self.encoder.heartbeat(BRAKE_NODE, NMT_OPERATIONAL, now))

    # -- measured DTE --------------------------------------------------------------------------------
    def _measured_stream(self) -> MeasuredStream:
        """The measured-DTE stream the parameters describe; a bad model is a ConfigError at start."""
        p = self.p
        self._stream_args = ((p["measured_model"], self.profile, p["motor_time_constant"]),
                             dict(drive=p["measured_drive"], stiffness_error=p["stiffness_error"],
                                  damping_error=p["damping_error"], backlash_error=p["backlash_error"],
                                  noise_dte=p["noise_dte"],
                                  seed=p["noise_seed"], block_s=p["measured_block_s"],
                                  steps_per_mesh_period=p["steps_per_mesh_period"],
                                  decimation=p["measured_decimation"], brake_dof=p["measured_brake_dof"],
                                  brake_c0=p["brake_c0"], brake_c1=p["brake_c1"], fault=self.fault))
        try:
            # built here too (the worker builds its own): a bad model is refused before anything starts
            return MeasuredStream(*self._stream_args[0], **self._stream_args[1])
        except ConfigError:
            raise
        except (ValueError, KeyError) as err:      # e.g. a perturbation the model's validation refuses
            raise ConfigError(f"node {NODE_NAME}", "parameter measured_model", p["measured_model"],
                              f"a model the perturbed kinematic run accepts ({err})") from None

    def _start_measured_worker(self) -> None:
        """Start the worker process and wait until it says its kernels are loaded."""
        import multiprocessing as mp
        t = time.monotonic()
        ctx = mp.get_context("spawn")
        conn, child = ctx.Pipe()
        self._worker = ctx.Process(target=measured_worker, args=(child, self._stream_args), daemon=True,
                                   name="rig-measured")
        self._worker.start()
        self._worker_conn = conn
        while not conn.poll(1.0):
            if not self._worker.is_alive():
                break
        try:
            kind, payload = conn.recv() if conn.poll(0) else ("error", "the worker process ended")
        except (EOFError, OSError):
            kind, payload = "error", "the worker process ended"
        if kind != "ready":
            self._worker.kill()
            raise ConfigError(f"node {NODE_NAME}", "parameter measured_model", self.p["measured_model"],
                              f"a model whose measured stream starts ({payload})")
        self.get_logger().info(f"measured DTE worker ready after {time.monotonic() - t:.1f} s (kernels loaded)")

    def _measured_loop(self) -> None:
        """Paces the measured stream on the profile's clock; the engine runs in a worker process.

        numba's kernels hold the GIL while they integrate a block, so in this process they would
        delay the 10 ms status frames by up to a block's compute time; in their own process they
        cannot. This thread asks the worker for block k once its end has passed on the wall clock
        and publishes what comes back.
        """
        p = self.p
        stream = self.stream
        self.get_logger().info(f"measured DTE: {stream.model_name}, RK4 dt {stream.dt:.3g} s, "
                               f"{stream.samples_per_block} samples per {stream.block_s:.4g} s block (worker process)")
        k_next = 0
        while self._running:
            k_wall = int((time.monotonic() - self.m0) / stream.block_s)   # blocks whose end has passed
            if k_next >= k_wall:
                wait = self.m0 + (k_next + 1) * stream.block_s - time.monotonic()
                time.sleep(min(stream.block_s, max(0.001, wait)))
                continue
            lag = (k_wall - k_next) * stream.block_s
            if lag > p["measured_max_lag_s"]:
                self.measured_skipped += k_wall - 1 - k_next
                k_next = k_wall - 1              # first_sample_index jumps too: the gap shows it
            self.measured_lag = lag
            reply = self._request_block(k_next)
            if reply is None:
                return
            kind, payload = reply
            if kind == "error":               # a diverging model must not take the CAN side down
                self.get_logger().error(f"measured DTE stopped: {payload}")
                self.diag.set(WARN, f"measured DTE stopped: {payload}")
                return
            k, ta, out = payload
            k_next = k + 1
            try:
                self._publish_measured(stream, k, ta, out)
            except Exception:
                if not self._running or not self.context.ok():
                    return                   # shutting down: the publisher is gone
                raise
            self.measured_blocks += 1

    def _request_block(self, k: int):
        """Ask the worker for measured block ``k`` and wait for its ``(kind, payload)``; None once the worker
        process or this node has ended (a worker that ended on its own is logged and put in diagnostics)."""
        conn = self._worker_conn
        try:
            conn.send(k)
            while not conn.poll(0.1):
                if not self._running or not self._worker.is_alive():
                    break
            if not conn.poll(0):
                if self._running:
                    self.get_logger().error("measured DTE stopped: the worker process ended")
                    self.diag.set(WARN, "measured DTE stopped: the worker process ended")
                return None
            return conn.recv()
        except (EOFError, OSError, BrokenPipeError):
            return None

    def _publish_measured(self, stream, k, ta, out) -> None:
        for mesh, arrays in out.items():
            msg = mesh_state_block(ros_time(self.t0 + ta), stream.model_name, mesh, stream.sample_period,
                                   k * stream.samples_per_block, arrays)
            self.measured_pub.publish(msg)

    def on_health(self) -> None:
        values = dict(channel=self.channel, frames_sent=self.frames_sent,
                      commands_received=self.commands_received,
                      latest_command=(f"{self.latest_command.value:g}" if self.latest_command else ""),
                      late_slots_skipped=self.late_slots_skipped,
                      measured_blocks=self.measured_blocks, measured_skipped=self.measured_skipped,
                      measured_lag_s=self.measured_lag)
        if self.fault is not None:     # what is injected, in the bag with /diagnostics
            f = self.fault
            values.update(fault=f"{f.mesh}/{f.gear} tooth {f.tooth}", fault_start_s=f.start_s, fault_loss=f.loss,
                          fault_growth_per_s=f.growth_per_s, fault_severity=f.severity_at(time.monotonic() - self.m0))
        values.update({f"rejected_{r.value}": n for r, n in self.decoder.rejected.items()})
        if self.adapter is not None:
            values.update(host_open=self.adapter.is_open, frames_dropped=self.adapter.dropped)
        level, msg = OK, "sending"
        if self.frame_error is not None:
            level, msg = ERROR, f"status frames failed: {self.frame_error}"
        elif self.adapter is not None and not self.adapter.is_open:
            level, msg = WARN, "no host has opened the adapter"
        elif self.measured_skipped:
            level, msg = WARN, f"measured DTE behind the wall clock ({self.measured_skipped} blocks skipped)"
        self.diag.set(level, msg, **values)

    def close(self) -> None:
        self._running = False
        frames = getattr(self, "_frame_thread", None)
        if frames is not None:
            frames.join(1.0)
        thread = getattr(self, "_measured_thread", None)
        if thread is not None:
            thread.join(1.0)                 # it leaves its loop within 0.1 s: the pipe is free
        worker = getattr(self, "_worker", None)
        if worker is not None:
            try:
                self._worker_conn.send(None)
            except (OSError, BrokenPipeError):
                pass
            worker.join(2.0)
            if worker.is_alive():
                worker.terminate()
        if self.adapter is not None:
            self.adapter.close()
        elif self.bus is not None:
            self.bus.shutdown()


def main(args=None) -> int:
    from gear_dynamics.nodes.runner import run_node
    return run_node(RigSimulator, args)


if __name__ == "__main__":
    sys.exit(main())
