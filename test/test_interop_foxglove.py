"""Bags and the live view as the Foxglove and Lichtblick apps read them: with their own libraries.

Decoding runs under node with ``@mcap/core`` + ``@foxglove/rosmsg`` +
``@foxglove/rosmsg2-serialization`` (bags) and ``@foxglove/ws-protocol``'s FoxgloveClient
(live view), pinned by test/js/package-lock.json (test/foxglove_js.py). The values they
decode are compared with rosbags' decode of the same bytes from the same stored schemas
(rosbags' CDR reader also refuses a message with bytes past its end).
"""
from __future__ import annotations

import math
import os
import signal
import subprocess
import threading
import time
from collections import Counter
from pathlib import Path

import foxglove_js
import numpy as np
from ros_processes import NodeProcess
from suite_harness import Probe
from test_bag_recorder import wait_matched
from test_bag_support import TYPES, sample_messages

from gear_dynamics import topics
from gear_dynamics.nodes import live_view

REPO = Path(__file__).resolve().parent.parent


def mcap_files(bag: Path) -> list[Path]:
    return sorted(bag.glob("*.mcap"))


def assert_foxglove_decodes_every_message(bag: Path, tmp_path: Path) -> Counter:
    """Foxglove's libraries decode every message of the bag, equal to rosbags' decode; {topic: count}."""
    files = mcap_files(bag)
    summary, records = foxglove_js.decode_bag(files, tmp_path / "foxglove.jsonl")
    assert summary["failed"] == 0, summary["errors"]
    assert summary["decoded"] == summary["messages"] > 0
    assert foxglove_js.assert_same_as_python(records, bag) == summary["messages"]
    return Counter(r["topic"] for r in records)


def test_sample_bag_decodes_in_foxglove_with_the_values_python_reads(tmp_path):
    bag = REPO / "bags" / "sample_run"
    counts = assert_foxglove_decodes_every_message(bag, tmp_path)
    assert sum(counts.values()) == 1808


def test_an_old_bag_fails_in_foxglove_until_fix_schemas_rewrites_it(tmp_path):
    """A bag with the delimiter names gear_dynamics wrote before (MSG: pkg/msg/Type) fails in Foxglove's
    parser; `bag fix-schemas` rewrites it, every message kept, and then every message decodes."""
    import shutil

    from mcap.reader import make_reader

    from gear_dynamics.io.bag.fix_schemas import fix_schemas
    from gear_dynamics.io.bag.reader import FileScan, scan_file
    from gear_dynamics.io.bag.recover import rewrite_file
    bag = tmp_path / "old"
    shutil.copytree(REPO / "bags" / "sample_run", bag)
    f = mcap_files(bag)[0]
    scan = FileScan(f)
    messages = list(scan_file(f, scan))
    for s in scan.schemas.values():       # the old writer: no blank line, MSG: pkg/msg/Type
        text = s.data.decode().replace("\n\n" + "=" * 80, "\n" + "=" * 80)
        for dep in set(line[5:] for line in text.splitlines() if line.startswith("MSG: ")):
            pkg, typ = dep.split("/")
            text = text.replace(f"MSG: {dep}\n", f"MSG: {pkg}/msg/{typ}\n")
        s.data = text.encode()
    rewrite_file(f, scan, messages, "", next(m["serialized_metadata"] for n, m in scan.metadata if n == "rosbag2"))
    summary, _ = foxglove_js.decode_bag([f], tmp_path / "old.jsonl")
    assert summary["decoded"] == 0 and summary["failed"] == 1808
    assert any("Expected 1 top level type definition for 'std_msgs/Header'" in e for e in summary["errors"])

    res = fix_schemas(bag)
    assert list(res.rewritten) == [f.name] and len(res.rewritten[f.name]) == 5
    assert sum(assert_foxglove_decodes_every_message(bag, tmp_path).values()) == 1808
    with open(f, "rb") as fh:
        assert make_reader(fh).get_summary().statistics.message_count == 1808
    assert fix_schemas(bag).intact == [f.name]          # a second run changes nothing


def test_a_bag_the_recorder_writes_decodes_in_foxglove_and_rosbags(tmp_path, ros_node):
    """Every suite message type, live through rclpy into the recorder, with NaN, infinity and empty
    float64[] fields (rclpy's serialize_message pads those with bytes rosbags refuses; the wire does not)."""
    from gear_dynamics.io.bag.metadata import default_qos, qos_profile
    from gear_dynamics.io.bag.reader import message_class
    bag = tmp_path / "rec"
    pubs = {t: ros_node.create_publisher(message_class(ty), t, qos_profile(default_qos())) for t, ty in TYPES.items()}
    with NodeProcess("recorder", params={"output": str(bag), "topics": ",".join(TYPES)}) as rec:
        rec.wait_ready()
        for p in pubs.values():
            wait_matched(p)
        for i in range(12):
            msgs = sample_messages(i)
            if i % 3 == 0:                   # empty sequences and non-finite values
                a = msgs["/gear/analysis"]
                a.dominant_orders, a.dominant_frequencies, a.dominant_amplitudes = [], [], []
                a.largest_lyapunov_exponent, a.zero_one_test_k = math.nan, -math.inf
                c = msgs["/gear/damping_cmd"]
                c.command, c.displacement_term, c.velocity_term = [], [], []
            for t, m in msgs.items():
                pubs[t].publish(m)
            time.sleep(0.01)                 # pacing: 100 sets a second, not one burst
        for p in pubs.values():
            p.wait_for_all_acked()
        probe = Probe(ros_node.context, name="probe_recorder", drive=False)    # the recorder's diagnostics
        n = 12 * len(TYPES)
        try:
            probe.wait_for(lambda p: p.recorded() >= n, 10, f"the recorder to report {n} messages written")
        finally:
            probe.close()
        os.killpg(rec.proc.pid, signal.SIGINT)
        assert rec.proc.wait(20) == 0, rec.log()
    counts = assert_foxglove_decodes_every_message(bag, tmp_path)
    assert all(counts[t] == 12 for t in TYPES if t != topics.DIAGNOSTICS), counts
    assert counts[topics.DIAGNOSTICS] >= 12            # ours and the recorder's own


# ------------------------------------------------------------------ the live view

LIVE_TOPICS = (topics.STATE, topics.ANALYSIS, topics.DAMPING_CMD, topics.DRIVE, topics.DIAGNOSTICS)


def _publish_suite(ros_node, stop: threading.Event, sent: dict) -> None:
    """The suite's topics at 20 Hz from this process (the live view adds its own /diagnostics)."""
    from gear_dynamics.io.bag.metadata import default_qos, qos_profile
    from gear_dynamics.io.bag.reader import message_class
    pubs = {t: ros_node.create_publisher(message_class(TYPES[t]), t, qos_profile(default_qos()))
            for t in LIVE_TOPICS if t != topics.DIAGNOSTICS}
    i = 0
    while not stop.is_set():
        for t, m in sample_messages(i, n=64).items():
            if t in pubs:
                pubs[t].publish(m)
                sent.setdefault(t, []).append(m)
        i += 1
        time.sleep(0.05)          # the 20 Hz rate itself


def _served(port_proc) -> str:
    from test_node_live_view import served_port
    return f"ws://127.0.0.1:{served_port(port_proc)}"


def test_foxglove_client_decodes_every_suite_topic_from_live_view(ros_node):
    stop, sent = threading.Event(), {}
    th = threading.Thread(target=_publish_suite, args=(ros_node, stop, sent), daemon=True)
    with NodeProcess("live_view", params={"port": 0, "discovery_period": 0.2}) as lv:
        lv.wait_ready()
        th.start()
        try:
            rc, report = foxglove_js.live_client(_served(lv), LIVE_TOPICS, subprotocol=live_view.SUBPROTOCOL,
                                                 seconds=40, min_per_topic=5)
        finally:
            stop.set()
            th.join()
        assert rc == 0, f"{report}\n{lv.log()}"
    assert report["subprotocol"] == live_view.SUBPROTOCOL
    for t in LIVE_TOPICS:
        got = report["topics"][t]
        assert got["errors"] == {} and got["decoded"] >= 5, (t, got)
        assert got["schemaName"] == TYPES[t]
    state = report["topics"][topics.STATE]["last"]
    for f in ("dte", "dte_rate", "mesh_force", "pinion_speed", "gear_speed", "mesh_phase"):
        assert len(state[f]) == 64 and np.isfinite(state[f]).all(), f
    published = {m.first_sample_index: m for m in sent[topics.STATE]}
    np.testing.assert_array_equal(state["dte"], published[state["first_sample_index"]].dte)
    cmd = report["topics"][topics.DAMPING_CMD]["last"]
    assert len(cmd["command"]) == 64 and np.isfinite(cmd["command"]).all()
    drive = report["topics"][topics.DRIVE]["last"]
    assert drive["source_id"] == "can0" and drive["motor_speed"] >= 100.0
    analysis = report["topics"][topics.ANALYSIS]["last"]
    assert analysis["dominant_orders"][0] == 23.0 and analysis["verdict_reason"] == "period-1, no impact"
    names = [s["name"] for s in report["topics"][topics.DIAGNOSTICS]["last"]["status"]]
    assert names, "diagnostics with their status entries"


def test_a_client_offering_only_the_older_subprotocol_is_refused_as_documented():
    """Lichtblick before late 2025 and older Foxglove apps offer only foxglove.websocket.v1 (also the
    default of @foxglove/ws-protocol's FoxgloveClient). foxglove-sdk's server accepts foxglove.sdk.v1
    alone (docs/live_view.md): such a client gets HTTP 400, and this test notices if that changes."""
    with NodeProcess("live_view", params={"port": 0, "discovery_period": 0.2}) as lv:
        lv.wait_ready()
        url = _served(lv)
        proc = subprocess.run([foxglove_js.node(), str(foxglove_js.JS / "live_client.mjs"), url,
                               "foxglove.websocket.v1", "5", "1", topics.DIAGNOSTICS],
                              capture_output=True, text=True, timeout=60, cwd=foxglove_js.JS)
    assert proc.returncode == 2 and "Unexpected server response: 400" in proc.stderr, proc.stderr


# ------------------------------------------------------------------ the layout

def test_every_layout_path_resolves_against_the_definitions_foxglove_parses(tmp_path):
    """config/foxglove_layout.json's message paths, walked over @foxglove/rosmsg's parse of the schema
    text each topic is advertised and recorded with (test_foxglove_layout.py walks our .msg files)."""
    import json

    from test_foxglove_layout import NUMERIC, load_layout, message_paths, suite_topic_types

    from gear_dynamics.io.ros_schema import message_definition
    layout = load_layout()
    variables = layout["globalVariables"]
    types = suite_topic_types()
    paths = sorted({p for cfg in layout["configById"].values() for _, p in message_paths(cfg)})
    assert len(paths) >= 20
    spec = {"schemas": {t: {"name": ty, "text": message_definition(ty)} for t, ty in types.items()},
            "paths": paths + ["/gear/state.dtee[:]", "/gear/state.dte.x"]}
    (tmp_path / "in.json").write_text(json.dumps(spec))
    proc = subprocess.run([foxglove_js.node(), str(foxglove_js.JS / "layout_paths.mjs"), str(tmp_path / "in.json")],
                          capture_output=True, text=True, timeout=60, cwd=foxglove_js.JS)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout)
    assert "error" in got["/gear/state.dtee[:]"] and "error" in got["/gear/state.dte.x"]   # it can fail
    bad = {p: r for p, r in got.items() if p in paths and "error" in r}
    assert not bad and not any(k.startswith("schema of") for k in got), bad or got
    for panel_id, cfg in layout["configById"].items():
        if panel_id.split("!")[0] == "Plot":
            for _, p in message_paths(cfg):
                assert got[p]["type"] in NUMERIC and not got[p]["isArray"], (panel_id, p, got[p])
    assert {v for v in variables} and all("$" + v in " ".join(paths) for v in variables)
