"""A recorded bag replayed into a fresh mesh_analyzer gives the same analyses at any playback
rate (the analyzer windows by sample time, the player sends the recorded bytes): the property
the lead's live-versus-replay comparison rests on."""
from __future__ import annotations

import subprocess
import sys
import threading
from pathlib import Path

import pytest
from ros_processes import NodeProcess
from test_bag_support import plain, same
from waiting import wait_settled, wait_until

REPO = Path(__file__).resolve().parent.parent
BAG = REPO / "bags" / "sample_run"


def replay_analyses(node, executor, rate: float) -> list:
    from rclpy.qos import QoSProfile
    from rclpy.serialization import deserialize_message

    from gear_dynamics_msgs.msg import MeshAnalysis
    got = []
    sub = node.create_subscription(MeshAnalysis, "/gear/analysis", lambda d: got.append(bytes(d)),
                                   QoSProfile(depth=1000), raw=True)
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.05)
    th = threading.Thread(target=spin, daemon=True)
    th.start()
    try:
        with NodeProcess("mesh_analyzer") as an:
            an.wait_ready(120)
            out = subprocess.run([sys.executable, "-m", "gear_dynamics.cli", "bag", "play", str(BAG), "--topics",
                                  "/gear/state", "--rate", str(rate), "--wait-for-subscribers", "30",
                                  "--require-subscribers", "--delay", "2"],
                                 capture_output=True, text=True, cwd=REPO, timeout=120)
            assert out.returncode == 0, out.stderr
            wait_until(lambda: got, 30, "a first replayed analysis")
            wait_settled(lambda: len(got), 1.0, 30, "the replayed analyses")
    finally:
        stop.set()
        th.join(5)
        node.destroy_subscription(sub)
    return [plain(deserialize_message(d, MeshAnalysis), MeshAnalysis) for d in got]


@pytest.mark.slow
def test_replay_gives_the_same_analyses_at_any_rate(ros_node, ros_executor):
    a = replay_analyses(ros_node, ros_executor, 1.0)
    b = replay_analyses(ros_node, ros_executor, 4.0)
    # an analyzer that falls behind analyses only the newest due window (its design), so on a loaded
    # machine the two runs may hold different subsets: every window both analysed must agree
    key = lambda x: (x["mesh_name"], x["header"]["stamp"]["sec"], x["header"]["stamp"]["nanosec"])  # noqa: E731
    ka, kb = {key(x): x for x in a}, {key(y): y for y in b}
    common = sorted(set(ka) & set(kb))
    assert len(common) >= 5, (len(a), len(b), len(common))
    assert key(a[0]) == key(b[0])          # both replays start their windows at the bag's first block
    for k in common:
        x, y = ka[k], kb[k]
        for k in ("dte_mean", "dte_rms", "dte_peak_to_peak", "mesh_force_mean", "mesh_force_rms", "mesh_frequency",
                  "pinion_speed_mean"):
            assert x[k] == pytest.approx(y[k], rel=1e-9, abs=1e-300), k
        assert same(x["header"], y["header"]) and x["verdict"] == y["verdict"]
        assert x["poincare_period"] == y["poincare_period"] and x["sample_count"] == y["sample_count"]
