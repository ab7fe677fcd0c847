"""The recorder as a real process over real rclpy: SIGINT and SIGTERM lose nothing; SIGKILL then
`bag recover` keeps every message older than one second before the kill, for both independent
readers; topics appearing mid-run are recorded; QoS follows the publishers."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from ros_processes import NodeProcess
from suite_harness import Probe
from test_bag_support import read_mcap, read_rosbags
from waiting import wait_matched as wait_matched_both_sides
from waiting import wait_until

REPO = Path(__file__).resolve().parent.parent


def wait_matched(pub, timeout=20.0):
    wait_until(lambda: pub.get_subscription_count() > 0, timeout, f"the recorder's subscription to {pub.topic_name}")


def drive(i):
    from gear_dynamics_msgs.msg import DriveState
    return DriveState(motor_speed=float(i), source_id="test")


def speeds(records, topic="/rig/drive"):
    return [r[2]["motor_speed"] for r in records if r[0] == topic]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_sigint_sigterm_lose_nothing_and_new_topics_are_picked_up(tmp_path, ros_node, sig):
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from gear_dynamics import topics
    from gear_dynamics_msgs.msg import DriveState
    bag = tmp_path / "run"
    pub = ros_node.create_publisher(DriveState, topics.DRIVE, topics.qos())
    with NodeProcess("recorder", params={"output": str(bag), "regex": "/rig/.*|/late/.*",
                                         "discovery_period": 0.2}) as rec:
        rec.wait_ready()
        wait_matched(pub)
        for i in range(300):
            pub.publish(drive(i))
            time.sleep(0.002)      # pacing: a 500 Hz stream, not a burst into the queue
        # a topic that appears mid-run (best effort: the recorder must not ask for reliable)
        late = ros_node.create_publisher(DriveState, "/late/drive",
                                         QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT))
        # best effort loses what is sent before the recorder's side has matched too: give it that moment
        wait_matched_both_sides(lambda: late.get_subscription_count() > 0, 20, "the recorder's late subscription")
        for i in range(100):
            late.publish(drive(1000 + i))
            time.sleep(0.002)      # pacing, as above
        pub.wait_for_all_acked()
        probe = Probe(ros_node.context, name="probe_recorder", drive=False)    # the recorder's diagnostics
        try:
            probe.wait_for(lambda p: p.recorded() >= 300 + 95, 10, "the recorder to report 395 messages written")
        finally:
            probe.close()
        os.killpg(rec.proc.pid, sig)
        assert rec.proc.wait(20) == 0, rec.log()
    from gear_dynamics.io.bag.metadata import read_metadata
    meta = read_metadata(bag)
    qos = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"][0]["reliability"]
           for t in meta["topics_with_message_count"]}
    assert qos == {"/rig/drive": "reliable", "/late/drive": "best_effort"}
    for reader in (read_rosbags, read_mcap):
        got = reader(bag)
        assert speeds(got) == [float(i) for i in range(300)]
        late_got = speeds(got, "/late/drive")
        assert len(late_got) >= 95 and late_got == sorted(late_got)   # best effort on loopback: ~all


@pytest.mark.exclusive      # publishes on a wall-clock schedule: on a loaded machine only 106 of >300 went out
def test_sigkill_then_recover_keeps_all_but_the_last_second(tmp_path, ros_node):
    from gear_dynamics import topics
    from gear_dynamics.io.bag import recover_bag
    from gear_dynamics_msgs.msg import DriveState
    bag = tmp_path / "killed"
    pub = ros_node.create_publisher(DriveState, topics.DRIVE, topics.qos())
    sent_at = []
    with NodeProcess("recorder", params={"output": str(bag), "topics": "/rig/drive"}) as rec:
        rec.wait_ready()
        wait_matched(pub)
        stop = threading.Event()

        def publish():
            i = 0
            while not stop.is_set():
                pub.publish(drive(i))
                sent_at.append(time.monotonic())
                i += 1
                time.sleep(0.004)      # pacing: a 250 Hz stream
        th = threading.Thread(target=publish)
        th.start()
        # 300 messages sent more than a second before the kill (the last second may be lost)
        wait_until(lambda: len(sent_at) > 301 and time.monotonic() - sent_at[301] > 1.0, 60,
                   "301 messages sent more than 1 s ago")
        t_kill = time.monotonic()
        rec.kill()
        stop.set()
        th.join()
    must_have = sum(1 for t in sent_at if t < t_kill - 1.0)
    assert must_have > 300
    res = recover_bag(bag)
    assert res.files[0].rewritten
    for reader in (read_rosbags, read_mcap):
        got = speeds(reader(bag))
        assert got == [float(i) for i in range(len(got))]          # in order, nothing missing inside
        assert len(got) >= must_have, (len(got), must_have, len(sent_at))


def test_bad_parameters_are_one_line(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    for params in (["-p", "regex:=([unclosed"], ["-p", "compression:=lz5"]):
        out = subprocess.run([sys.executable, "-m", "gear_dynamics.nodes.recorder", "--ros-args",
                              "-p", f"output:={tmp_path / 'x'}", *params], capture_output=True, text=True,
                             env=env, cwd=REPO, timeout=60)
        assert out.returncode == 2 and "Traceback" not in out.stderr, out.stderr
        assert "error: node recorder" in out.stderr
