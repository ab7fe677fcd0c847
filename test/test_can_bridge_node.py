"""can_bridge as its own process on a real slcan pty played by this test: fuzz and a lost bus.

This test is the adapter (gear_dynamics.io.slcan.SlcanAdapter) and the rig (frames from
FrameEncoder); the bridge opens the pty with python-can's slcan interface as on a rig PC.
"""
import contextlib
import math
import random
import threading
import time

import numpy as np
import pytest
from ros_processes import NodeProcess
from test_can_end_to_end import Listener, spin_until, stamp
from waiting import wait_until

from gear_dynamics.io.can_codec import RPM, FrameEncoder, RawFrame, Rejection, RigDatabase, RigMonitor, frame_checksum
from gear_dynamics.io.slcan import SlcanAdapter
from gear_dynamics.nodes.diagnostics import ERROR, OK


class FakeRig:
    """Drive and brake at the DBC's rates on an adapter; optional junk after every status slot."""

    def __init__(self, adapter, db, junk=None, seed=1):
        self.adapter, self.db, self.junk = adapter, db, junk
        self.enc = FrameEncoder(db)
        self.rng = random.Random(seed)
        self.sent: list[RawFrame] = []          # every frame put on the bus, in order
        self.malformed = 0                      # lines python-can cannot parse
        self.drive_rpm = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self):
        self._thread.start()
        return self

    def stop(self):
        self._stop.set()
        self._thread.join(5)

    def put(self, f: RawFrame):
        if self.adapter.send(f.arbitration_id, f.data, f.is_extended, f.is_remote):
            self.sent.append(RawFrame(f.arbitration_id, f.data, time.time(), f.is_extended, f.is_remote, False,
                                      f.is_fd))

    def _run(self):
        n = 0
        wait_until(lambda: self._stop.is_set() or self.adapter.is_open, 120, "the bridge to open the adapter",
                   poll=0.005)
        while not self._stop.is_set():
            t = time.time()
            if n % 10 == 0:
                self.put(self.enc.heartbeat("DriveMotor"))
                self.put(self.enc.heartbeat("Brake"))
            rpm = self.rng.randrange(0, 24000) * 0.5
            self.put(self.enc.encode("DriveMotorStatus", {"MotorSpeed": rpm, "MotorTorque": 1.0}))
            self.drive_rpm.append(rpm)
            self.put(self.enc.encode("BrakeStatus", {"BrakeTorque": 2.0, "BrakeMode": 1}))
            if self.junk is not None:
                self.junk(self)
            n += 1
            time.sleep(max(0.0, 0.01 - (time.time() - t)))      # the rig's 10 ms cycle itself


def bridge_reports(lis, level, text) -> bool:
    """Whether the bridge's last diagnostics are at ``level`` with ``text`` in the message."""
    d = lis.last_diag("can_bridge")
    return d is not None and d[0] == level and text in d[1]


def raw_authentic(db, enc, name, raw):
    m = db.by_name[name]
    c = enc._counter[name]
    enc._counter[name] = (c + 1) % 16
    vals = dict(raw, **{db.counter_signal[name]: c, db.checksum_signal[name]: 0})
    vals[db.checksum_signal[name]] = frame_checksum(m.frame_id, m.encode(vals, scaling=False, strict=False))
    return bytes(m.encode(vals, scaling=False, strict=False))


def junk(rig: FakeRig):
    """Ten frames of random trouble per 10 ms slot (each with one cause the bridge must find)."""
    rng, db = rig.rng, rig.db
    for _ in range(10):
        k = rng.random()
        if k < 0.2:
            ident = rng.randrange(0x800)
            if ident not in db.by_id:
                rig.put(RawFrame(ident, rng.randbytes(rng.randrange(9))))
        elif k < 0.3:
            rig.put(RawFrame(rng.randrange(1 << 29), rng.randbytes(rng.randrange(9)), is_extended=True))
        elif k < 0.4:
            ident = rng.choice(sorted(db.by_id))
            rig.put(RawFrame(ident, rng.randbytes(rng.choice([n for n in range(9) if n != db.by_id[ident].length]))))
        elif k < 0.5:
            data = bytearray(rng.randbytes(8))
            if data[7] == frame_checksum(0x100, bytes(data)):
                data[7] ^= 1
            rig.put(RawFrame(0x100, bytes(data)))
        elif k < 0.6:
            rig.put(RawFrame(rng.choice([0x100, 0x110]), b"", is_remote=True))
        elif k < 0.7:
            rig.put(RawFrame(0x100, raw_authentic(db, rig.enc, "DriveMotorStatus",
                                                  {"MotorSpeed": rng.choice([-32768, 32767]), "MotorTorque": 0})))
        elif k < 0.75:
            rig.put(RawFrame(0x701, bytes([rng.choice([1, 2, 3, 6, 100])])))
        elif k < 0.85:
            last = [f for f in rig.sent[-30:] if f.arbitration_id == 0x110]
            if last:
                rig.put(RawFrame(0x110, last[-1].data))          # a replay
        elif k < 0.9:
            # python-can's slcan parser raises on these: the bridge counts them as decode errors
            if rig.adapter.send_raw(rng.choice([b"t12\r", b"tGGG1AA\r", b"T1234\r"])):
                rig.malformed += 1
        # else: quiet


def test_fuzz_over_the_real_bridge_process(tmp_path, ros_node, ros_executor):
    db = RigDatabase()
    lis = Listener(ros_node, raw=False)
    link = tmp_path / "fuzz.pty"
    with SlcanAdapter(link) as adapter, NodeProcess("can_bridge", params={"channel": str(link)}) as bridge:
        bridge.wait_ready()
        # DDS discovery first: a VOLATILE topic drops what is published before the subscriber matches
        assert spin_until(ros_executor, lambda: ros_node.count_publishers("/rig/drive") > 0
                          and lis.last_diag("can_bridge") is not None, 20)
        spin_until(ros_executor, lambda: False, 0.3)
        rig = FakeRig(adapter, db, junk=junk).start()
        try:
            spin_until(ros_executor, lambda: False, 3.0)
        finally:
            rig.stop()
        n_sent = len(rig.sent)

        def settled():
            d = lis.last_diag("can_bridge")
            return d is not None and int(d[2]["rx_frames"]) == n_sent
        assert spin_until(ros_executor, settled, 15), (n_sent, lis.last_diag("can_bridge"), adapter.dropped)
        spin_until(ros_executor, lambda: False, 0.3)
        assert bridge.alive() and "Traceback" not in bridge.log(), bridge.log()
        diag = lis.last_diag("can_bridge")[2]
    assert adapter.dropped == 0, "the pty overflowed: counts below would not be comparable"
    assert n_sent > 2000 and rig.malformed > 50
    # the same frames through the plain decode path give the same verdicts (heartbeats every 100 ms,
    # so a receive delay under 0.4 s cannot change one)
    ref = RigMonitor(db, heartbeat_timeout=0.5)
    expected_drive = [s for s in (ref.feed(f) for f in rig.sent) if s is not None]
    for cause in Rejection:
        extra = rig.malformed if cause is Rejection.DECODE_ERROR else 0
        assert int(diag[f"rejected_{cause.value}"]) == ref.rejected[cause] + extra, cause
    for cause in (Rejection.UNKNOWN_ID, Rejection.WRONG_DLC, Rejection.BAD_CHECKSUM, Rejection.BAD_COUNTER,
                  Rejection.OUT_OF_RANGE, Rejection.DECODE_ERROR):
        assert ref.rejected[cause] > 10, cause
    assert diag["frame_errors"] == "0"
    # every valid drive frame came through, in order, finite and equal to what was sent
    assert int(diag["drive_published"]) == len(expected_drive), (diag, ref.drive_without_brake)
    assert len(lis.drive) == len(expected_drive)
    for got, exp in zip(lis.drive, expected_drive):
        assert math.isfinite(got.motor_speed) and math.isfinite(got.motor_torque) and math.isfinite(got.brake_torque)
        assert (got.motor_speed, got.brake_torque) == pytest.approx((exp.motor_speed, exp.brake_torque), abs=1e-9)


def test_pty_closed_under_the_bridge_and_reopened(tmp_path, ros_node, ros_executor):
    db = RigDatabase()
    lis = Listener(ros_node, raw=False)
    link = tmp_path / "lost.pty"
    params = {"channel": str(link), "reopen_initial_s": 0.05, "reopen_max_s": 0.4}
    adapter = SlcanAdapter(link)
    rig = FakeRig(adapter, db).start()
    with NodeProcess("can_bridge", params=params) as bridge:
        try:
            bridge.wait_ready()
            assert spin_until(ros_executor, lambda: len(lis.drive) > 20, 20), bridge.log()
            rig.stop()
            adapter.close()                              # unplugged: the port errors, the link is gone
            t_lost = time.time()
            assert spin_until(ros_executor, lambda: bridge_reports(lis, ERROR, "bus"), 10), lis.last_diag("can_bridge")
            assert "CAN bus lost" in bridge.log()
            spin_until(ros_executor, lambda: False, 1.5)    # a few failed attempts with backoff
            n_during = len([m for m in lis.drive if stamp(m) > t_lost])
            assert n_during == 0
            adapter = SlcanAdapter(link)                   # plugged in again: a new pty behind the same name
            rig = FakeRig(adapter, db, seed=2).start()
            t_back = time.time()
            assert spin_until(ros_executor, lambda: len([m for m in lis.drive if stamp(m) > t_back]) > 20, 20), \
                bridge.log()
            assert spin_until(ros_executor, lambda: bridge_reports(lis, OK, "reopened 1x"), 10), \
                lis.last_diag("can_bridge")
            assert "CAN bus reopened" in bridge.log()
            assert lis.last_diag("can_bridge")[2]["reopen_count"] == "1"
            # commands reach the new adapter too (the suite heartbeat is on the bus again)
            assert spin_until(ros_executor, lambda: adapter.frames_from_host > 3, 5)
            assert bridge.alive()
        finally:
            rig.stop()
            adapter.close()


def test_command_gate_caps_the_rate_and_counts_coalesced_blocks():
    from gear_dynamics.nodes.can_bridge import CommandGate
    g = CommandGate(0.01)
    assert g.due(0.0) is None                      # nothing offered
    g.offer("a")
    assert g.due(0.0) == "a"
    g.offer("b")
    g.offer("c")                                   # b replaced before it could be sent
    assert g.due(0.005) is None                    # within the 10 ms cycle
    assert g.due(0.01) == "c" and g.due(0.02) is None
    assert (g.received, g.coalesced) == (3, 1)


def test_command_frames_rate_capped_clipped_disabled_and_released(tmp_path, ros_node, ros_executor):
    db = RigDatabase()
    lis = Listener(ros_node)
    got = []                                        # (time read off the pty, decoded DampingCommand)
    link = tmp_path / "cmd.pty"
    dc = db.by_name["DampingCommand"]

    def on_frame(f):
        if f.arbitration_id == 0x200:
            got.append((f.timestamp, dc.decode(f.data, decode_choices=False)))
    with SlcanAdapter(link, on_frame=on_frame) as adapter, \
            NodeProcess("can_bridge", params={"channel": str(link), "command_timeout": 0.4}) as bridge:
        bridge.wait_ready()
        assert spin_until(ros_executor, lambda: adapter.is_open and lis.cmd_pub.get_subscription_count() > 0, 20)
        from test_can_end_to_end import damping_block
        for k in range(200):                        # 200 blocks as fast as this process publishes them
            lis.cmd_pub.publish(damping_block(10.0 + k, k))
        assert spin_until(ros_executor, lambda: got and got[-1][1]["DampingValue"] == 209.0, 10), got[-3:]
        nan_block = damping_block(math.nan, 300)
        lis.cmd_pub.publish(nan_block)
        assert spin_until(ros_executor, lambda: got[-1][1]["DampingEnabled"] == 0, 5)
        lis.cmd_pub.publish(damping_block(5e6, 301))     # beyond the DBC's 1e6
        assert spin_until(ros_executor, lambda: got[-1][1]["DampingValue"] == 1e6, 5)
        t_last = time.time()
        n_before = len(got)
        # blocks stop: after command_timeout one disabled frame lets the actuator go, then silence
        assert spin_until(ros_executor, lambda: len(got) > n_before, 5)
        spin_until(ros_executor, lambda: False, 1.0)

        def settled():
            d = lis.last_diag("can_bridge")
            return d is not None and d[2].get("commands_sent") == str(len(got)) and time.time() - t_last > 1.0
        assert spin_until(ros_executor, settled, 5), lis.last_diag("can_bridge")
        diag = lis.last_diag("can_bridge")[2]
    release = got[n_before:]
    assert len(release) == 1 and release[0][1]["DampingEnabled"] == 0 and release[0][1]["DampingValue"] == 0.0
    assert release[0][0] - t_last > 0.4 - 0.05
    clip = got[n_before - 1][1]
    assert clip["DampingSaturated"] == 1 and clip["DampingEnabled"] == 1
    sent = np.array([stamp(f) for f in lis.tx if f.id == 0x200])     # the bridge's send times
    assert len(sent) == len(got)
    assert np.min(np.diff(sent)) > 0.0099                # never faster than the DBC's 10 ms
    assert int(diag["commands_coalesced"]) > 0 and int(diag["commands_clipped"]) == 2
    # every block received was either sent or coalesced; the release frame is the bridge's own
    # (a burst of 200 can also overflow the subscription's depth before the bridge sees it)
    assert int(diag["commands_received"]) == int(diag["commands_coalesced"]) + int(diag["commands_sent"]) - 1
    values = [d["DampingValue"] for _, d in got if d["DampingEnabled"]]
    assert values[:-1] == sorted(values[:-1])             # the newest block each time, in order


@contextlib.contextmanager
def virtual_rig(ros_context, ros_node, **sim_params):
    """Rig simulator and bridge on python-can's in-process virtual bus, built in this process:
    yields (simulator, listener, executor, channel); closes both nodes after."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from gear_dynamics.nodes.can_bridge import CanBridge
    from gear_dynamics.nodes.rig_simulator import RigSimulator

    def overrides(**kw):
        return [Parameter(k, value=v) for k, v in kw.items()]
    channel = f"vcan_test_{time.monotonic_ns()}"
    sim = RigSimulator(context=ros_context, parameter_overrides=overrides(
        interface="virtual", channel=channel, profile="constant", publish_measured=False, **sim_params))
    bridge = CanBridge(context=ros_context, parameter_overrides=overrides(interface="virtual", channel=channel))
    lis = Listener(ros_node, raw=False)
    ex = SingleThreadedExecutor(context=ros_context)
    for n in (sim, bridge, ros_node):
        ex.add_node(n)
    try:
        yield sim, lis, ex, channel
    finally:
        ex.shutdown()
        for n in (sim, bridge):
            n.close()
            n.destroy_node()


def test_simulator_and_bridge_on_a_virtual_bus_in_one_process(ros_context, ros_node):
    """interface: virtual on both sides (python-can's in-process bus), the nodes built in this process."""
    from test_can_end_to_end import damping_block
    with virtual_rig(ros_context, ros_node, speed_rpm=2500.0) as (sim, lis, ex, channel):
        assert spin_until(ex, lambda: len(lis.drive) > 20, 20)
        assert all(m.motor_speed == pytest.approx(2500 * RPM, abs=1e-9) and m.source_id == channel
                   for m in lis.drive)
        lis.cmd_pub.publish(damping_block(-42.5, 0))
        assert spin_until(ex, lambda: sim.latest_command is not None and sim.latest_command.value == -42.5, 10)
        assert sim.latest_command.enabled and sim.commands_received >= 1


@pytest.mark.parametrize("unit, expected_added", [("torque", 7.5), ("force", 0.0)])
def test_a_torque_command_is_added_to_the_reported_brake_torque(ros_context, ros_node, unit, expected_added):
    """apply_command_torque: an enabled torque command over CAN adds to the brake torque the rig reports
    (a force command does not); the status frames keep flowing while commands arrive."""
    from test_can_end_to_end import damping_block

    from gear_dynamics_msgs.msg import DampingCommand
    with virtual_rig(ros_context, ros_node, speed_rpm=1000.0, brake_torque=20.0,
                     apply_command_torque=True) as (sim, lis, ex, _):
        assert spin_until(ex, lambda: len(lis.drive) > 10, 20)
        assert lis.drive[-1].brake_torque == pytest.approx(20.0, abs=0.05)
        block = damping_block(7.5, 0)
        block.unit = DampingCommand.UNIT_TORQUE if unit == "torque" else DampingCommand.UNIT_FORCE
        lis.cmd_pub.publish(block)
        assert spin_until(ex, lambda: sim.latest_command is not None, 10)
        n = len(lis.drive)
        assert spin_until(ex, lambda: len(lis.drive) > n + 10, 10)
        assert lis.drive[-1].brake_torque == pytest.approx(20.0 + expected_added, abs=0.05)
        assert sim.frame_error is None
