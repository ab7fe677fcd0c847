"""Rig simulator -> slcan over a pty -> can_bridge -> ROS, and commands back: separate processes.

The simulator creates and names the pty and plays the USB-CAN adapter; the bridge opens it
with python-can's slcan interface, as it would open a real adapter. This test's node listens
to /rig/drive, /rig/can/rx, /rig/can/tx and /diagnostics and publishes /gear/damping_cmd.
"""
import math
import re
import time

import numpy as np
import pytest
from ros_processes import NodeProcess
from waiting import Deadline, wait_until

from gear_dynamics.hil.profiles import RPM, run_up
from gear_dynamics.io.can_codec import RigDatabase
from gear_dynamics.nodes.diagnostics import ERROR

# the profile the simulator runs (its parameters below): hold 600 rpm 1 s, ramp to 6000 rpm in 3 s, hold
START_RPM, END_RPM, START_HOLD, RAMP = 600.0, 6000.0, 1.0, 3.0
PROFILE = run_up(START_RPM, END_RPM, ramp_s=RAMP, hold_s=10.0, start_hold_s=START_HOLD)


def sim_params(link, **extra):
    p = {"pty_link": str(link), "profile": "run_up", "speed_rpm": START_RPM, "end_rpm": END_RPM,
         "ramp_s": RAMP, "hold_s": 10.0, "start_hold_s": START_HOLD, "motor_time_constant": 0.0,
         "publish_measured": False}
    p.update(extra)
    return p


def profile_start(sim: NodeProcess, timeout=30.0) -> float:
    def started():
        assert sim.alive(), sim.log()
        return "pty ready" in sim.log() and re.search(r"profile start: ([0-9.]+)", sim.log())
    return float(wait_until(started, timeout, "the simulator's profile start", detail=sim.log).group(1))


def stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


class Listener:
    def __init__(self, node, raw=True):
        from diagnostic_msgs.msg import DiagnosticArray

        from gear_dynamics import topics
        from gear_dynamics_msgs.msg import CanFrame, DampingCommand, DriveState
        self.drive, self.rx, self.tx, self.diag = [], [], [], {}
        # deep queues: this test process spins slower than the bridge publishes on a loaded machine
        node.create_subscription(DriveState, topics.DRIVE, self.drive.append, topics.qos(2000))
        if raw:
            node.create_subscription(CanFrame, topics.CAN_RX, self.rx.append, topics.qos(5000))
            node.create_subscription(CanFrame, topics.CAN_TX, self.tx.append, topics.qos(5000))
        node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diag, 50)
        self.cmd_pub = node.create_publisher(DampingCommand, topics.DAMPING_CMD, topics.qos())

    def _on_diag(self, arr):
        for s in arr.status:
            self.diag.setdefault(s.name, []).append((s.level[0], s.message, {kv.key: kv.value for kv in s.values}))

    def last_diag(self, prefix):
        for name, entries in self.diag.items():
            if name.startswith(prefix):
                return entries[-1]
        return None


def spin_until(executor, cond, timeout):
    deadline = Deadline(timeout)
    while not deadline.passed:
        executor.spin_once(timeout_sec=0.02)
        if cond():
            return True
    return cond()


def damping_block(value, k):
    from gear_dynamics_msgs.msg import DampingCommand
    m = DampingCommand()
    m.sample_period = 1e-4
    m.first_sample_index = 100 * k
    m.mesh_name = "first"
    m.enabled = True
    m.unit = DampingCommand.UNIT_FORCE
    m.command_limit = math.inf
    m.rate_limit = math.inf
    m.command = [0.5 * value, value]          # the newest sample is what a frame carries
    return m


def spin_for(executor, seconds):
    """Spin ``executor`` for ``seconds`` (time that must pass: nothing is awaited)."""
    spin_until(executor, lambda: False, seconds)


def command_through_the_ramp(lis, ros_executor, t0):
    """A damping block every ~100 ms through the ramp into the top hold; the values sent, in order."""
    sent, k = [], 0
    t_end = max(t0 + START_HOLD + RAMP + 0.5, time.time() + 1.5)
    while time.time() < t_end:
        if k % 5 == 0:
            value = 100.0 + 1.5 * k
            lis.cmd_pub.publish(damping_block(value, k))
            sent.append(value)
        k += 1
        spin_for(ros_executor, 0.02)
    return sent


def run_rig_and_bridge(link, lis, ros_executor):
    """The bridge first (it retries until the pty exists, as the launcher may start them in any order), then
    the simulator's profile with commands sent back: (profile start, values sent, the bridge's last diagnostics)."""
    bridge_params = {"channel": str(link), "command_timeout": 60.0, "reopen_initial_s": 0.02, "reopen_max_s": 0.1}
    with NodeProcess("can_bridge", params=bridge_params) as bridge:
        bridge.wait_ready()
        with NodeProcess("rig_simulator", params=sim_params(link)) as sim:
            t0 = profile_start(sim)
            assert spin_until(ros_executor, lambda: len(lis.drive) > 20, 30), bridge.log()
            sent = command_through_the_ramp(lis, ros_executor, t0)
            # the simulator decoded the last command frame from the bus (diagnostics at 1 Hz)
            assert spin_until(ros_executor, lambda: (lis.last_diag("rig_simulator") or (0, "", {}))[2]
                              .get("latest_command") == f"{sent[-1]:g}", 5), (sent[-1], lis.last_diag("rig_simulator"))
            assert bridge.alive() and sim.alive()
            return t0, sent, lis.last_diag("can_bridge")


def assert_drive_follows_the_profile(drive, t0, link):
    """/rig/drive: the simulator's profile at the frame timestamps, with a small positive latency."""
    assert len(drive) > 200
    assert all(m.source == m.SOURCE_CAN and m.source_id == str(link) and m.header.frame_id == "rig" for m in drive)
    lat = []
    for m in drive:
        tau = stamp(m) - t0                                  # profile time the bridge stamped it at
        rpm = m.motor_speed / RPM
        assert math.isfinite(m.motor_speed) and math.isfinite(m.brake_torque)
        if tau < START_HOLD - 0.3:
            assert rpm == pytest.approx(START_RPM, abs=1e-6)
        elif START_HOLD + 0.01 < tau < START_HOLD + RAMP - 0.3:
            # on the ramp: the time the frame was sent is the profile's inverse at its speed
            tau_sent = START_HOLD + (rpm - START_RPM) / (END_RPM - START_RPM) * RAMP
            lat.append(tau - tau_sent)
        elif tau > START_HOLD + RAMP + 0.3:
            assert rpm == pytest.approx(END_RPM, abs=1e-6)
    lat = np.array(lat)
    assert len(lat) > 100
    # 0.5 rpm quantisation is 0.28 ms on this ramp; bus + decode latency must be positive and small
    assert lat.min() > -0.001 and np.median(lat) < 0.05 and lat.max() < 0.5, (lat.min(), np.median(lat), lat.max())


def assert_received_frames(rx, drive, db):
    """Each /rig/drive message comes from a 0x100 frame on /rig/can/rx with the same stamp and bytes; the
    DBC's cycle times on the bus: status every 10 ms, heartbeats every 100 ms (median intervals: a tick
    the loaded machine delays moves one frame, not the schedule)."""
    assert {0x100, 0x110, 0x701, 0x702} <= {f.id for f in rx} <= set(db.by_id)
    for ident, cycle in ((0x100, 0.01), (0x110, 0.01), (0x701, 0.1), (0x702, 0.1)):
        ts = np.array(sorted(stamp(f) for f in rx if f.id == ident))
        assert np.median(np.diff(ts)) == pytest.approx(cycle, rel=0.2), hex(ident)
    by_stamp = {(stamp(f), f.id): f for f in rx}
    for m in drive[::10]:
        f = by_stamp[(stamp(m), 0x100)]
        assert f.direction == f.DIRECTION_RX and f.dlc == 8 == len(f.data) and not f.is_extended
        vals = db.db.decode_message(0x100, bytes(f.data))
        assert vals["MotorSpeed"] * RPM == pytest.approx(m.motor_speed, abs=1e-9)


def assert_sent_frames(tx, sent, db):
    """Every command frame on /rig/can/tx decodes to a value we published, the last one to the last, never
    faster than the DBC's 10 ms cycle; the suite's heartbeat says operational."""
    tx_cmd = [f for f in tx if f.id == 0x200]
    assert {f.id for f in tx} == {0x200, 0x710}
    assert all(f.direction == f.DIRECTION_TX and f.dlc == len(f.data) == db.by_id[f.id].length for f in tx)
    assert all(bytes(f.data) == b"\x05" for f in tx if f.id == 0x710)
    values = [db.db.decode_message(0x200, bytes(f.data))["DampingValue"] for f in tx_cmd]
    assert len(values) >= 0.9 * len(sent)
    assert all(any(abs(v - s) < 5e-4 for s in sent) for v in values)
    assert values[-1] == pytest.approx(sent[-1], abs=5e-4)
    enabled = {db.db.decode_message(0x200, bytes(f.data))["DampingEnabled"] for f in tx_cmd}
    assert enabled == {1}
    times = np.array([stamp(f) for f in tx_cmd])
    assert np.min(np.diff(times)) > 0.0095


def test_rig_simulator_to_bridge_and_commands_back(tmp_path, ros_node, ros_executor):
    db = RigDatabase()
    link = tmp_path / "rig.pty"
    lis = Listener(ros_node)
    t0, sent, bridge_diag = run_rig_and_bridge(link, lis, ros_executor)
    assert_drive_follows_the_profile(lis.drive, t0, link)
    assert_received_frames(lis.rx, lis.drive, db)
    assert_sent_frames(lis.tx, sent, db)
    assert bridge_diag is not None and bridge_diag[2]["rejected_bad_checksum"] == "0"


def test_silent_drive_heartbeat_stops_drive_and_reports_stale(tmp_path, ros_node, ros_executor):
    link = tmp_path / "rig.pty"
    lis = Listener(ros_node)
    stop_at = 2.5
    # the bridge first: it retries until the simulator's pty exists, so the drive's 2.5 s of
    # heartbeat are not spent on the bridge's start-up
    bridge_params = {"channel": str(link), "heartbeat_timeout": 0.3, "reopen_initial_s": 0.02, "reopen_max_s": 0.1}
    with NodeProcess("can_bridge", params=bridge_params) as bridge:
        bridge.wait_ready()
        with NodeProcess("rig_simulator", params=sim_params(link, drive_heartbeat_stop_s=stop_at)) as sim:
            t0 = profile_start(sim)
            assert spin_until(ros_executor, lambda: len(lis.drive) > 10, 30), bridge.log()

            def stale():
                d = lis.last_diag("can_bridge")
                return d is not None and d[0] == ERROR and "drive stale" in d[1] and time.time() > t0 + stop_at + 1.0
            assert spin_until(ros_executor, stale, 20), (lis.last_diag("can_bridge"), bridge.log())
            stale_seen = time.time()
            spin_until(ros_executor, lambda: False, 1.0)
            # nothing published while stale: what still arrives was stamped before (in flight on a
            # loaded machine), none is stamped after the bridge said stale
            assert all(stamp(m) <= stale_seen for m in lis.drive), max(stamp(m) for m in lis.drive) - stale_seen
            d = lis.last_diag("can_bridge")
            assert int(d[2]["rejected_stale_heartbeat"]) > 50  # status frames kept coming, refused
            assert bridge.alive()
            assert "drive stale: drive heartbeat stale" in bridge.log()
    last = max(stamp(m) for m in lis.drive) - t0
    # the last accepted frame: within the timeout after the last heartbeat (sent before stop_at)
    assert stop_at - 0.2 < last <= stop_at + 0.3 + 0.02


def test_rig_simulator_publishes_the_measured_dte_of_a_perturbed_model(tmp_path, ros_node, ros_executor):
    from gear_dynamics import topics
    from gear_dynamics_msgs.msg import MeshStateBlock
    blocks = []
    ros_node.create_subscription(MeshStateBlock, topics.MEASURED, blocks.append, topics.state_qos())
    params = sim_params(tmp_path / "m.pty", profile="constant", speed_rpm=3000.0, publish_measured=True,
                        measured_max_lag_s=60.0, noise_dte=1e-7)
    with NodeProcess("rig_simulator", params=params) as sim:
        t0 = profile_start(sim, timeout=240.0)        # the measured model's kernels load (or compile) first
        assert spin_until(ros_executor, lambda: len([b for b in blocks if b.mesh_name == "first"]) >= 10, 60), \
            sim.log()
        assert sim.alive()
    first = sorted((b for b in blocks if b.mesh_name == "first"), key=lambda b: b.first_sample_index)
    n = len(first[0].dte)
    T = first[0].sample_period * n
    assert {b.mesh_name for b in blocks} == {"first", "second"}
    for b in first:
        k = b.first_sample_index // n
        assert b.first_sample_index == k * n                            # whole blocks, no gap inside
        assert stamp(b) == pytest.approx(t0 + k * T, abs=2e-6)           # stamped on the profile's clock
        assert b.source == b.SOURCE_SIMULATOR and b.model_name == "amt_two_speed+perturbed"
        assert len(b.dte) == len(b.dte_rate) == len(b.mesh_force) == len(b.pinion_speed) == len(b.contact_state) == n
        assert np.all(np.isfinite(b.dte)) and np.all(np.isfinite(b.mesh_force))
        assert np.allclose(b.pinion_speed, 3000 * RPM, rtol=1e-9)       # kinematic: the rig's motor speed
    idx = [b.first_sample_index for b in first]
    assert idx == list(range(idx[0], idx[0] + n * len(idx), n))          # consecutive blocks


@pytest.mark.slow
def test_measured_stream_loses_no_block_while_its_kernels_compile(tmp_path, ros_node, ros_executor):
    """On a fresh machine the measured model's kernels compile first (~15 s). The rig simulator waits for
    its worker before the profile's clock starts, so the stream starts at block 0 and nothing is skipped
    with the default 1 s lag allowance (before, a 20 s main-job run on a fresh machine published no
    measured block at all). An empty kernel cache stands in for the fresh machine."""
    params = sim_params(tmp_path / "c.pty", profile="constant", speed_rpm=3000.0, publish_measured=True)
    lst = Listener(ros_node, raw=False)
    with NodeProcess("rig_simulator", params=params,
                     env={"GEAR_DYNAMICS_KERNEL_CACHE": str(tmp_path / "kernels")}) as sim:
        profile_start(sim, timeout=240.0)
        assert "measured DTE worker ready after" in sim.log()

        def measured(n):
            d = lst.last_diag("rig_simulator")
            return d is not None and int(d[2].get("measured_blocks", "0")) >= n
        assert spin_until(ros_executor, lambda: measured(50), 30.0), sim.log()
        assert sim.alive()
    level, message, values = lst.last_diag("rig_simulator")
    assert int(values["measured_skipped"]) == 0, (message, values)
    assert list((tmp_path / "kernels").glob("gd_kernel_*.py"))          # the cache really was empty and filled


@pytest.mark.slow
def test_silent_drive_over_can_ramps_the_live_model_down(tmp_path, ros_node, ros_executor):
    """rig_simulator -> can_bridge -> gear_model: the model runs on the CAN speed; when the drive's
    heartbeat stops, /rig/drive stops and gear_model's input timeout ramps it to standstill."""
    from gear_dynamics import topics
    from gear_dynamics_msgs.msg import MeshStateBlock
    states = []
    ros_node.create_subscription(MeshStateBlock, topics.STATE, states.append, topics.state_qos())
    lis = Listener(ros_node, raw=False)
    link = tmp_path / "chain.pty"
    rpm = 1900.0
    gm_params = {"model": "amt_two_speed", "drive_mode": "speed", "sample_period": 5e-5, "block_duration": 0.02,
                 "damping_mesh": "", "brake_dof": "gear4.theta", "input_timeout": 0.3, "safe_ramp": 1.0,
                 "input_delay": 0.05}
    with NodeProcess("gear_model", params=gm_params) as gm:
        gm.wait_ready(120)
        bridge_params = {"channel": str(link), "heartbeat_timeout": 0.3, "reopen_initial_s": 0.02,
                         "reopen_max_s": 0.1}
        with NodeProcess("can_bridge", params=bridge_params) as bridge:
            bridge.wait_ready()
            stop_at = 6.0
            sim = NodeProcess("rig_simulator", params=sim_params(link, profile="constant", speed_rpm=rpm,
                                                                  drive_heartbeat_stop_s=stop_at))
            with sim:
                t0 = profile_start(sim)

                def model_at_speed():
                    first = [b for b in states if b.mesh_name == "first"]
                    return first and abs(first[-1].pinion_speed[-1] - rpm * RPM) < 1e-6
                assert spin_until(ros_executor, model_at_speed, 30), gm.log()[-2000:]
                assert time.time() < t0 + stop_at, "the chain took too long to start to see the fault"

                def standstill():
                    first = [b for b in states if b.mesh_name == "first"]
                    return time.time() > t0 + stop_at and first and first[-1].pinion_speed[-1] == 0.0
                assert spin_until(ros_executor, standstill, 30), (lis.last_diag("gear_model"), gm.log()[-2000:])
                t_still = time.time()
                bridge_diag = lis.last_diag("can_bridge")
                assert bridge_diag[0] == ERROR and "drive stale" in bridge_diag[1]
                assert gm.alive() and bridge.alive() and sim.alive()
    # standstill not before the heartbeat's last use + bridge timeout + model timeout + ramp
    assert t_still - (t0 + stop_at) > 0.3 + 0.3 + 1.0 - 0.3
    gm_messages = [e[1] for name, entries in lis.diag.items() if name.startswith("gear_model") for e in entries]
    assert any("stale" in m for m in gm_messages), gm_messages
    speeds = np.concatenate([b.pinion_speed for b in states if b.mesh_name == "first"])
    assert np.all(np.isfinite(speeds)) and np.max(speeds) == pytest.approx(rpm * RPM, rel=1e-12)
