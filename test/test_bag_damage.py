"""Corrupt and truncated bags: a clear error naming the file and the byte offset, no traceback,
everything before the damage used; `bag recover` makes a cut bag readable by both independent
readers; unknown types are skipped with a warning that lists them."""
from __future__ import annotations

import random
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from test_bag_format import write_suite_bag
from test_bag_support import plain, read_mcap, read_rosbags, same

REPO = Path(__file__).resolve().parent.parent


def ours(bag):
    from gear_dynamics.io.bag import BagReader
    r = BagReader(bag)
    got = [(m.topic, m.log_time, plain(o, type(o))) for m, o in r.decoded()]
    return got, r


def is_prefix(got, sent) -> bool:
    return len(got) <= len(sent) and all(g[:2] == s[:2] and same(g[2], s[2]) for g, s in zip(got, sent))


@pytest.fixture(scope="module")
def good_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("good") / "b"
    sent = write_suite_bag(path, n=60, chunk_size=8192)
    return path, sent


def damaged_copy(good, dst, cut=None, flip=None):
    shutil.copytree(good, dst)
    f = dst / "b_0.mcap"
    data = bytearray(f.read_bytes())
    if cut is not None:
        data = data[:cut]
    if flip is not None:
        data[flip] ^= 0x5A
    f.write_bytes(bytes(data))
    return f


def test_truncated_at_random_offsets(tmp_path, good_bag):
    good, sent = good_bag
    size = (good / "b_0.mcap").stat().st_size
    rng = random.Random(7)
    counts = []
    for k, cut in enumerate(sorted(rng.sample(range(1, size - 1), 12))):
        f = damaged_copy(good, tmp_path / f"c{k}", cut=cut)
        got, r = ours(tmp_path / f"c{k}")
        assert is_prefix(got, sent)
        assert len(r.damage) == 1 and r.damage[0].file == str(f) and r.damage[0].offset <= cut
        assert f"{f}: damaged at byte {r.damage[0].offset}" in str(r.damage[0])
        counts.append(len(got))
    assert counts == sorted(counts) and counts[-1] > 0      # a later cut never keeps less


def test_flipped_bytes_never_give_wrong_values(tmp_path, good_bag):
    good, sent = good_bag
    size = (good / "b_0.mcap").stat().st_size
    rng = random.Random(11)
    detected = 0
    for k, pos in enumerate(rng.sample(range(size), 25)):
        damaged_copy(good, tmp_path / f"f{k}", flip=pos)
        got, r = ours(tmp_path / f"f{k}")
        assert is_prefix(got, sent), pos             # CRC-checked chunks: never a changed value
        detected += bool(r.damage)
    assert detected >= 15       # most bytes are in chunks, whose CRC catches any change


def test_cli_names_file_and_offset_without_traceback(tmp_path, good_bag):
    good, sent = good_bag
    size = (good / "b_0.mcap").stat().st_size
    f = damaged_copy(good, tmp_path / "cut", cut=size // 2)
    got, r = ours(tmp_path / "cut")
    for cmd in (["bag", "info", str(tmp_path / "cut")],
                ["bag", "export", str(tmp_path / "cut"), "--topic", "/rig/drive", "-o", str(tmp_path / "d.csv")]):
        out = subprocess.run([sys.executable, "-m", "gear_dynamics.cli", *cmd], capture_output=True, text=True,
                             cwd=REPO, timeout=60)
        assert out.returncode == 0 and "Traceback" not in out.stderr, out.stderr
        assert f"error: {f}: damaged at byte {r.damage[0].offset}" in out.stderr
    rows = (tmp_path / "d.csv").read_text().splitlines()
    assert len(rows) - 1 == sum(1 for t, *_ in got if t == "/rig/drive")


def test_not_a_bag_is_one_line(tmp_path):
    (tmp_path / "x.mcap").write_bytes(b"hello, not mcap")
    for cmd in (["bag", "info", str(tmp_path / "x.mcap")], ["bag", "info", str(tmp_path / "missing")],
                ["bag", "recover", str(tmp_path / "x.mcap")]):
        out = subprocess.run([sys.executable, "-m", "gear_dynamics.cli", *cmd], capture_output=True, text=True,
                             cwd=REPO, timeout=60)
        assert "Traceback" not in out.stderr and out.stderr.count("\n") <= 2, out.stderr
        assert "error:" in out.stderr and ("x.mcap" in out.stderr or "missing" in out.stderr)


def test_recover_a_cut_bag_for_both_readers(tmp_path, good_bag):
    from gear_dynamics.io.bag import recover_bag
    good, sent = good_bag
    size = (good / "b_0.mcap").stat().st_size
    damaged_copy(good, tmp_path / "r", cut=int(size * 0.6))
    (tmp_path / "r" / "metadata.yaml").unlink()        # a killed recorder leaves none
    before, _ = ours(tmp_path / "r")
    res = recover_bag(tmp_path / "r")
    assert res.messages == len(before) and res.files[0].rewritten
    for reader in (read_rosbags, read_mcap):
        got = reader(tmp_path / "r")
        assert len(got) == len(before) and is_prefix(sorted(got, key=lambda x: x[1]), sent)
    got, r = ours(tmp_path / "r")
    assert r.damage == [] and len(got) == len(before)
    again = recover_bag(tmp_path / "r")                    # an intact bag is left as it is
    assert not again.files[0].rewritten and again.messages == len(before)


def test_unknown_types_skipped_with_a_warning(tmp_path):
    from mcap.writer import Writer
    from rclpy.serialization import serialize_message

    from gear_dynamics.io.bag import BagReader
    from gear_dynamics.io.ros_schema import message_definition
    from gear_dynamics_msgs.msg import DriveState
    (tmp_path / "u").mkdir()
    with open(tmp_path / "u" / "u_0.mcap", "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="test")
        s1 = w.register_schema("gear_dynamics_msgs/msg/DriveState", "ros2msg",
                               message_definition("gear_dynamics_msgs/msg/DriveState").encode())
        s2 = w.register_schema("acme_msgs/msg/Torque", "ros2msg", b"float64 value\n")
        c1 = w.register_channel("/rig/drive", "cdr", s1, {})
        c2 = w.register_channel("/acme/torque", "cdr", s2, {})
        for i in range(10):
            w.add_message(c1, 10 + i, serialize_message(DriveState(motor_speed=float(i))), 0)
            w.add_message(c2, 10 + i, b"\x00\x01\x00\x00" + bytes(8), 0)
        w.finish()
    r = BagReader(tmp_path / "u")
    assert [o.motor_speed for _, o in r.decoded()] == [float(i) for i in range(10)]
    assert r.unknown_types == {"acme_msgs/msg/Torque": 10}
    assert "acme_msgs/msg/Torque (10 messages)" in r.unknown_types_warning()
