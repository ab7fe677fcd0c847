"""gear_model as its own process over real rclpy / Fast DDS on loopback.

The test process publishes DriveState (a Probe) and records the state stream and the
diagnostics; every assertion is on values: the stream tiles time, the online DTE equals an
offline replay of the same drive samples through the same LiveModel, and the fault
behaviour (rejected input, stale input and the safe ramp, a diverging model) is what the
node documents.
"""
import math
import threading
import time

import numpy as np
import pytest
from ros_processes import NodeProcess
from suite_harness import Probe
from waiting import wait_until

from gear_dynamics.hil.drive_input import DriveInput, DriveSample
from gear_dynamics.hil.live_model import LiveModelConfig, replay
from gear_dynamics.nodes.diagnostics import ERROR, OK, WARN

pytestmark = pytest.mark.slow

T = 5e-5          # sample period of these runs (s)
BLOCK = 0.02      # s


def _contiguous(blocks):
    """(samples, stamps ok): blocks of one mesh follow each other with no gap or overlap."""
    idx = [b.first_sample_index for b in blocks]
    n = [len(b.dte) for b in blocks]
    for k in range(1, len(blocks)):
        assert idx[k] == idx[k - 1] + n[k - 1], f"gap or overlap between blocks {k - 1} and {k}"
    t0_ns = blocks[0].header.stamp.sec * 10**9 + blocks[0].header.stamp.nanosec - round(idx[0] * T * 1e9)
    for b in blocks:
        ns = b.header.stamp.sec * 10**9 + b.header.stamp.nanosec
        assert ns == t0_ns + round(b.first_sample_index * T * 1e9)
        assert b.sample_period == T
    return sum(n), t0_ns


@pytest.fixture
def probe(ros_context):
    p = Probe(ros_context)
    yield p
    p.close()


def _start(params):
    base = {"model": "amt_two_speed", "drive_mode": "speed", "sample_period": T, "block_duration": BLOCK,
            "damping_mesh": "", "brake_dof": "gear4.theta"}
    base.update(params)
    node = NodeProcess("gear_model", params=base)
    node.wait_ready(120)
    return node


def _late_share(diag_a, diag_b) -> float:
    """The share of gear_model's blocks between two of its diagnostics that missed their deadline."""
    a, b = diag_a[3], diag_b[3]
    blocks = int(b["blocks"]) - int(a["blocks"])
    assert blocks > 0, (a, b)
    return (int(b["deadline_misses"]) - int(a["deadline_misses"])) / blocks


def _longest_pause(arrivals, t0, t1) -> float:
    """The longest time in [t0, t1) (monotonic s) in which no block arrived."""
    inside = arrivals[(arrivals >= t0) & (arrivals < t1)]
    return float(np.diff(np.concatenate([[t0], inside, [t1]])).max())


def _publish_profile(probe, speeds, rate=100.0, ahead=0.0):
    """Publish (speed rad/s, brake N m) pairs at ``rate`` Hz, stamped now + ``ahead`` s."""
    for w, brake in speeds:
        probe.drive(w, 0.0, brake, stamp_ns=probe.node.get_clock().now().nanoseconds + round(ahead * 1e9))
        time.sleep(1.0 / rate)          # the rate itself: the rig's input, time that must pass


def _stamp_ns(stamp) -> int:
    return stamp.sec * 10**9 + stamp.nanosec


def _wait_stream_past_last_input(probe, beyond=0.1, timeout=30.0):
    """Until the model's stream (mesh "first") reaches ``beyond`` s past the last drive sample's stamp:
    every sample sent has acted (input_delay 0.04 s and a 0.02 s block). Not much more: from
    input_timeout (0.5 s) past it the input is stale and the model ramps down, which a test that ends
    on the held speed must not see (0.5 s here ended one on 312.3 of 314.159 rad/s)."""
    with probe.lock:
        until_ns = _stamp_ns(probe.sent[-1].header.stamp) + round(beyond * 1e9)
    probe.wait_for(lambda p: p.states["first"] and _stamp_ns(p.states["first"][-1].header.stamp)
                   + round(len(p.states["first"][-1].dte) * T * 1e9) >= until_ns, timeout,
                   f"the stream {beyond:g} s past the last drive sample")


def _offline_drive_input(sent, t0_ns):
    """The node's DriveInput (its parameters in these runs) offered the samples sent, on the stream's clock."""
    di = DriveInput(max_speed=1600.0, max_torque=5000.0, input_delay=0.04, input_timeout=0.5, safe_ramp=2.0)
    for m in sent:
        di.offer(DriveSample((_stamp_ns(m.header.stamp) - t0_ns) * 1e-9, m.motor_speed, m.motor_torque,
                             m.brake_torque))
    return di


def _input_ok(p) -> bool:
    """The model runs on valid input: OK, or WARN only for a missed deadline on a loaded machine."""
    d = p.last_diag("gear_model")
    return bool(d and d[3].get("input") == "ok" and (d[1] == OK or "deadline" in d[2]))


def _input_ok_else_publish(probe) -> bool:
    """Whether the input is ok; if not, 0.1 s more of 200 rad/s first."""
    if _input_ok(probe):
        return True
    _publish_profile(probe, [(200.0, 0.0)] * 10)
    return False


def test_stream_tiles_time_and_equals_an_offline_replay(probe):
    node = _start({"input_delay": 0.04})
    try:
        probe.wait_for(lambda p: p.drive_pub.get_subscription_count() > 0 and len(p.states["first"]) > 0,
                       30, "gear_model subscribed and streaming")
        # a run-up to 3000 rpm with a brake torque step, then a hold: 6 s of stream. The samples
        # are stamped 1 s ahead (a schedule, not a measurement), so each has a second to arrive
        # before the model reaches its stamp: a loaded machine cannot make one late
        prof = [(314.159 * min(1.0, k / 300), 5.0 if k < 200 else 12.0) for k in range(600)]
        _publish_profile(probe, prof, ahead=1.0)
        _wait_stream_past_last_input(probe)
    finally:
        code = node.stop()
    assert code == 0, node.log()
    with probe.lock:
        blocks = {m: list(b) for m, b in probe.states.items()}
        sent = list(probe.sent)
    assert set(blocks) == {"first", "second"}
    n_first, t0_ns = _contiguous(blocks["first"])
    n_second, t0b = _contiguous(blocks["second"])
    assert t0_ns == t0b
    assert n_first * T >= 5.0, f"only {n_first * T:.2f} s of stream"
    diag = probe.last_diag("gear_model")
    assert diag is not None and diag[3]["late_inputs"] == "0", diag
    # offline: the same samples through the same LiveModel
    cfg = LiveModelConfig(model="amt_two_speed", drive_mode="speed", sample_period=T, block_duration=BLOCK,
                          brake_dof="gear4.theta", damping_mesh="")
    di = _offline_drive_input(sent, t0_ns)
    last = blocks["first"][-1]
    n_blocks = (last.first_sample_index + len(last.dte)) // cfg.samples_per_block
    offline = {r.first_sample_index: r for r in replay(cfg, di, 0.0, n_blocks)}
    worst = 0.0
    scale = max(np.max(np.abs(b.dte)) for b in blocks["first"])
    for b in blocks["first"]:
        ref = offline[b.first_sample_index].block.mesh("first")
        worst = max(worst, float(np.max(np.abs(np.asarray(b.dte) - ref.dte))) / scale)
        np.testing.assert_array_equal(np.asarray(b.contact_state), ref.contact)
    assert worst <= 1e-9, f"online vs offline DTE: {worst:.3g} relative"
    # the speed followed the drive: the last pinion speed is the held 314.159 rad/s
    assert blocks["first"][-1].pinion_speed[-1] == pytest.approx(314.159, rel=1e-9)


def _publish_bad_inputs(probe):
    """NaN, inf, -inf and out-of-range (> max_speed) speeds, then a NaN brake torque and a huge motor torque."""
    for bad in (math.nan, math.inf, -math.inf, 5000.0):
        probe.drive(bad)
        time.sleep(0.01)      # 10 ms apart, as a 100 Hz rig's samples: time that must pass
    probe.drive(200.0, brake_torque=math.nan)
    probe.drive(200.0, motor_torque=1e9)


def test_bad_input_is_rejected_then_stale_input_ramps_the_model_down(probe):
    node = _start({"input_timeout": 0.3, "safe_ramp": 1.0, "input_delay": 0.05, "fault_hold": 1.0})
    try:
        probe.wait_for(lambda p: p.drive_pub.get_subscription_count() > 0, 30, "gear_model subscribed")
        _publish_profile(probe, [(200.0, 0.0)] * 150)          # 1.5 s at 200 rad/s
        # and on until the model runs on the valid input (a rejection is then a new cause, published at
        # once at either level)
        wait_until(lambda: _input_ok_else_publish(probe), 20, "the model on valid input", poll=0.0,
                   detail=lambda: str(probe.last_diag("gear_model")))
        _publish_bad_inputs(probe)
        expected = {"rejected_non_finite": "4", "rejected_speed_out_of_range": "1",
                    "rejected_torque_out_of_range": "1", "rejected_inputs": "6"}
        # (right after the bad samples the node says "rejected"; a moment later, with no valid
        # sample since, "stale": both are WARN)
        probe.wait_for(lambda p: (d := p.last_diag("gear_model")) and d[1] == WARN
                       and all(d[3].get(k) == v for k, v in expected.items()), 10,
                       "WARN on rejected input, each rejection counted under its cause")
        assert any(lv == WARN and "rejected" in msg for lv, msg in probe.levels_seen("gear_model"))
        _publish_profile(probe, [(200.0, 0.0)] * 50)
        t_silent = time.monotonic()
        # the publisher goes silent: stale (hold), then the ramp to standstill over safe_ramp
        probe.wait_for(lambda p: (d := p.last_diag("gear_model")) and "stale" in d[2], 5, "WARN stale")
        assert probe.last_diag("gear_model")[1] == WARN
        probe.wait_for(lambda p: p.states["first"] and p.states["first"][-1].pinion_speed[-1] == 0.0,
                       10, "the model ramped to standstill")
        assert time.monotonic() - t_silent > 0.3 + 1.0 - 0.2      # not before timeout + ramp
        # back to valid input: the input warning clears (OK, or WARN only for a missed deadline on a
        # loaded machine)
        feeder = threading.Thread(target=_publish_profile, args=(probe, [(100.0, 0.0)] * 300))
        feeder.start()
        probe.wait_for(_input_ok, 10, "the input warning cleared")
        feeder.join()
    finally:
        assert node.stop() == 0, node.log()
    with probe.lock:
        blocks = list(probe.states["first"])
    _contiguous(blocks)
    for b in blocks:
        assert np.all(np.isfinite(b.dte)) and np.all(np.isfinite(b.pinion_speed))
    speeds = np.concatenate([b.pinion_speed for b in blocks])
    assert np.max(speeds) == pytest.approx(200.0, rel=1e-12)          # never the bad values
    # no step anywhere in the stream: a change of input is ramped over a block (400 samples) at least
    assert np.max(np.abs(np.diff(speeds))) <= 200.0 / round(BLOCK / T) * (1 + 1e-9)


def test_a_diverging_model_resets_goes_error_and_keeps_running(probe, tmp_path):
    """A copy of amt_two_speed whose runaway limit (150 rad/s) a 200 rad/s drive exceeds."""
    from pathlib import Path
    text = (Path(__file__).resolve().parent.parent / "config/models/amt_two_speed.yaml").read_text()
    assert "runaway_limit: 1.0e+6" in text
    model = tmp_path / "amt_runaway.yaml"
    model.write_text(text.replace("runaway_limit: 1.0e+6", "runaway_limit: 150.0"))
    node = _start({"model": str(model), "fault_hold": 1.0, "input_delay": 0.05})
    try:
        probe.wait_for(lambda p: p.drive_pub.get_subscription_count() > 0, 30, "gear_model subscribed")
        _publish_profile(probe, [(min(200.0, 2.0 * k), 0.0) for k in range(150)])
        probe.wait_for(lambda p: (d := p.last_diag("gear_model")) and d[1] == ERROR, 10, "ERROR on divergence")
        d = probe.last_diag("gear_model")
        assert "diverged" in d[2] and int(d[3]["divergences"]) >= 1, d
        assert "reset" in node.log() and "input.theta_dot" in node.log()
        feeder = threading.Thread(target=_publish_profile, args=(probe, [(100.0, 0.0)] * 400))
        feeder.start()
        probe.wait_for(lambda p: (d := p.last_diag("gear_model")) and d[1] != ERROR and d[3]["input"] == "ok",
                       10, "the ERROR cleared after the fault hold")
        feeder.join()
        assert node.alive()
    finally:
        assert node.stop() == 0, node.log()
    with probe.lock:
        blocks = list(probe.states["first"])
    _contiguous(blocks)
    speeds = np.concatenate([b.pinion_speed for b in blocks])
    assert np.all(np.isfinite(speeds)) and np.max(np.abs(speeds)) <= 150.0
    assert speeds[-1] == pytest.approx(100.0, rel=1e-12)


def _damping_block(first_index, values):
    from gear_dynamics_msgs.msg import DampingCommand
    msg = DampingCommand(sample_period=T, first_sample_index=first_index, mesh_name="first", enabled=True,
                         unit=DampingCommand.UNIT_FORCE, command_limit=math.inf, rate_limit=math.inf)
    msg.command = [float(v) for v in values]
    msg.displacement_term = [0.0] * len(values)
    msg.velocity_term = [float(v) for v in values]
    return msg


CMD_BLOCK = 400   # samples per damping command block


def _command_a_burst_ahead(probe, cmd_pub):
    """0.1 s of a 600 Hz, 40 N force from 0.4 s ahead of the model on, then nothing: (its first sample
    index, the command blocks as (first index, values, enabled))."""
    with probe.lock:
        now_index = probe.states["first"][-1].first_sample_index
    n = CMD_BLOCK
    start = now_index + 8000
    sent_cmds = []
    for k in range(5):
        first = start + k * n
        values = 40.0 * np.sin(2 * np.pi * 600.0 * T * (first + np.arange(n)))
        cmd_pub.publish(_damping_block(first, values))
        sent_cmds.append((first, values, True))
    return start, sent_cmds


def _replays_with_and_without(blocks, sent, t0_ns, sent_cmds):
    """The offline replay of the same drive samples with the commands and without: first index -> result."""
    cfg = LiveModelConfig(model="amt_two_speed", drive_mode="speed", sample_period=T, block_duration=BLOCK,
                          brake_dof="gear4.theta", damping_mesh="first", actuation_delay=0.06)
    n_blocks = (blocks[-1].first_sample_index + len(blocks[-1].dte)) // cfg.samples_per_block
    with_cmd = {r.first_sample_index: r for r in replay(cfg, _offline_drive_input(sent, t0_ns), 0.0, n_blocks,
                                                         sent_cmds)}
    without = {r.first_sample_index: r for r in replay(cfg, _offline_drive_input(sent, t0_ns), 0.0, n_blocks)}
    return with_cmd, without


def test_damping_commands_act_at_their_sample_plus_the_actuation_delay(probe):
    """Commands for samples ahead of the model (as a controller's are, by the actuation delay)
    act sample-exact: the online DTE equals the offline replay with the same commands, and
    differs from the replay without them."""
    from gear_dynamics import topics
    from gear_dynamics_msgs.msg import DampingCommand
    cmd_pub = probe.node.create_publisher(DampingCommand, topics.DAMPING_CMD, topics.qos())
    node = _start({"damping_mesh": "first", "actuation_delay": 0.06, "input_delay": 0.04})
    try:
        probe.wait_for(lambda p: p.drive_pub.get_subscription_count() > 0 and cmd_pub.get_subscription_count() > 0
                       and len(p.states["first"]) > 0, 30, "gear_model subscribed and streaming")
        feeder = threading.Thread(target=_publish_profile, args=(probe, [(250.0, 5.0)] * 400), kwargs={"ahead": 1.0})
        feeder.start()
        time.sleep(1.0)          # 1 s into the feed (time that must pass): the commands land mid-run
        start, sent_cmds = _command_a_burst_ahead(probe, cmd_pub)
        feeder.join()
        _wait_stream_past_last_input(probe)
    finally:
        assert node.stop() == 0, node.log()
    with probe.lock:
        blocks = list(probe.states["first"])
        sent = list(probe.sent)
    _, t0_ns = _contiguous(blocks)
    d = probe.last_diag("gear_model")[3]
    assert d["late_command_samples"] == "0" and d["late_inputs"] == "0", d
    with_cmd, without = _replays_with_and_without(blocks, sent, t0_ns, sent_cmds)
    scale = max(np.max(np.abs(b.dte)) for b in blocks)
    worst = max(float(np.max(np.abs(np.asarray(b.dte) - with_cmd[b.first_sample_index].block.mesh("first").dte)))
                for b in blocks) / scale
    effect = max(float(np.max(np.abs(with_cmd[i].block.mesh("first").dte - without[i].block.mesh("first").dte)))
                 for i in with_cmd) / scale
    assert worst <= 1e-9, f"online vs offline with the same commands: {worst:.3g}"
    assert effect > 1e-3, f"the commands did not act: {effect:.3g}"
    # the force acted from sample index + 1200 (0.06 s) on: before it the runs are identical
    applied = [i for i in with_cmd if np.any(with_cmd[i].damping != 0.0)]
    assert min(applied) <= start + 1200 < min(applied) + CMD_BLOCK
    first_block = with_cmd[min(applied)]
    k0 = start + 1200 - first_block.first_sample_index
    assert np.all(first_block.damping[:k0] == 0.0)
    assert first_block.damping[k0] == pytest.approx(40.0 * math.sin(2 * math.pi * 600.0 * T * start), abs=1e-12)


def _held(stop, speed, brake):
    """(speed, brake) pairs until ``stop`` is set: a feed as long as the test needs it."""
    while not stop.is_set():
        yield speed, brake


def _kill_mid_feed(probe, others):
    """Feed 300 rad/s; once the analyzer and the controller answer it (their first analysis and command:
    their numba functions compiled, which on a cold cache takes the machine for seconds), a 3 s window, the
    kill of ``others``, a 4 s window (the windows are measurements: their time must pass). The model's
    diagnostics and the monotonic times at the edges."""
    stop = threading.Event()
    with probe.lock:
        answered = len(probe.analyses), len(probe.commands)
    feeder = threading.Thread(target=_publish_profile, args=(probe, _held(stop, 300.0, 5.0)))
    feeder.start()
    try:
        probe.wait_for(lambda p: len(p.analyses) > answered[0] and len(p.commands) > answered[1], 120,
                       "the analyzer's and the controller's first answers to the feed")
        time.sleep(1.0)          # the suite running on the feed before the first window
        diag_before, t_before = probe.last_diag("gear_model"), time.monotonic()
        time.sleep(3.0)          # the window before the kill
        diag_kill, t_kill = probe.last_diag("gear_model"), time.monotonic()
        for o in others:
            o.kill()
        time.sleep(4.0)          # the window after it
        t_end = time.monotonic()
        diag_end = probe.last_diag("gear_model")
    finally:
        stop.set()
        feeder.join()
    return (diag_before, diag_kill, diag_end), (t_before, t_kill, t_end)


@pytest.mark.exclusive      # counts deadline misses: another worker's numba compile made 65 of 200 late
def test_gear_model_keeps_real_time_when_analyzer_and_controller_are_killed(probe):
    """Killed subscribers (SIGKILL: no goodbye to DDS) lose no sample, do not hold up the probe's
    stream and do not put the model behind real time.

    The last rests on topics.STATE_DEPTH: at depth 200 the writer's history was full of blocks
    the dead readers never acknowledged ~2 s after the kill, and delivery paused for seconds
    (this test then failed 2 of 6 fresh-clone runs; bench/bench_subscriber_kill.py measures it).
    At depth 1000 one fresh-clone run saw a 1.02 s pause (cause not established; 1 s is the
    default port health-check timeout of Fast DDS's shared-memory transport, a suspect), so the
    bound is 1.5 s: under the 2+ s pauses of depth 200, and far under the 10 s the depth holds.
    The bound is on what the kill adds to the longest pause of the same run's 3 s before it: a
    machine too slow for real time (a CI run: 251 late blocks before the kill) pauses before it too.
    A killed reader does cost the writer (Fast DDS's own open issue eProsima/Fast-DDS#5469: a
    `kill -9` of one subscriber affects the others), so deadline misses are counted, not bounded.
    """
    model = _start({"damping_mesh": "first"})
    others = [NodeProcess("mesh_analyzer"), NodeProcess("delay_controller")]
    try:
        for o in others:
            o.wait_ready(120)
        probe.wait_for(lambda p: p.drive_pub.get_subscription_count() > 0, 30, "gear_model subscribed")
        (diag_before, diag_kill, diag_end), (t_before, t_kill, t_end) = _kill_mid_feed(probe, others)
        assert model.alive()
    finally:
        for o in others:
            o.stop()
        assert model.stop() == 0, model.log()
    with probe.lock:
        blocks = list(probe.states["first"])
        arrivals = np.array(probe.arrivals["first"])
    _contiguous(blocks)                                   # nothing lost
    pause_before, pause = _longest_pause(arrivals, t_before, t_kill), _longest_pause(arrivals, t_kill, t_end)
    assert pause <= 1.5 + pause_before, (f"no block reached the probe for {pause:.2f} s in the 4 s after "
                                         f"the kill ({pause_before:.2f} s at most in the 3 s before)")
    # the model's own clock (its diagnostics): the kill does not put it behind real time (lag = the wall
    # clock - the last block's end: late blocks make it a few ms; behind, it grows with every block, 0.2 s
    # in 4 s at a 5 % deficit). Bounded is what the 4 s after the kill add to the lag beyond the trend of
    # the same run's 3 s before it: a machine too slow for real time falls behind before the kill too (a
    # fresh-clone run with every kernel compiling beside it: 82 % of the blocks late before the kill, lag
    # 0.36 s at the end). Late blocks are not bounded: what a dead reader costs the writer's publish
    # (median 1.3-4 ms a block before, ~8 ms after) makes up to half of them late on a loaded machine
    # (0 % before, 47 % after at load 3.7 here)
    assert diag_kill[0] - diag_before[0] >= 2.0 and diag_end[0] - diag_kill[0] >= 3.0
    late = (_late_share(diag_before, diag_kill), _late_share(diag_kill, diag_end))
    lag = [float(d[3]["lag_s"]) for d in (diag_before, diag_kill, diag_end)]
    trend = max(0.0, lag[1] - lag[0]) * (diag_end[0] - diag_kill[0]) / (diag_kill[0] - diag_before[0])
    assert lag[2] - lag[1] <= 0.25 + trend, ("lag before, at, after the kill", lag, "late before/after", late)
