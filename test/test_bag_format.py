"""Bags we write open in two independent readers with every message decoded to the values sent;
the rosbag2 layout facts (metadata.yaml v9, ros2 profile, ros2msg schemas, channel metadata, the
rosbag2 record); splits; bags written by other tools read through our reader and `bag info`."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from test_bag_support import TYPES, plain, read_mcap, read_rosbags, same, sample_messages

N = 40


def write_suite_bag(path, n=N, **kw):
    """n rounds of one message per suite topic; returns [(topic, log_time, plain)] as sent."""
    from rclpy.serialization import serialize_message

    from gear_dynamics.io.bag import BagWriter, default_qos
    sent = []
    with BagWriter(path, **kw) as bag:
        for topic, typ in TYPES.items():
            bag.add_topic(topic, typ, [default_qos(depth=200 if topic == "/gear/state" else 50)])
        for i in range(n):
            for j, (topic, msg) in enumerate(sample_messages(i).items()):
                t = 1_700_000_000_000_000_000 + i * 10_000_000 + j
                bag.write(topic, serialize_message(msg), t)
                sent.append((topic, t, plain(msg, type(msg))))
    return sent


def assert_same(got, sent):
    assert len(got) == len(sent)
    for (gt, glt, gm), (st, slt, sm) in zip(sorted(got, key=lambda x: x[1]), sent):
        assert (gt, glt) == (st, slt)
        assert same(gm, sm), (gt, gm, sm)


def test_both_readers_decode_every_message_to_the_values_sent(tmp_path):
    sent = write_suite_bag(tmp_path / "b")
    assert_same(read_rosbags(tmp_path / "b"), sent)
    assert_same(read_mcap(tmp_path / "b"), sent)


def test_our_reader_decodes_the_same(tmp_path):
    from gear_dynamics.io.bag import BagReader
    sent = write_suite_bag(tmp_path / "b")
    r = BagReader(tmp_path / "b")
    got = [(m.topic, m.log_time, plain(obj, type(obj))) for m, obj in r.decoded()]
    assert_same(got, sent)
    assert r.damage == [] and r.unknown_types == {}


def test_rosbag2_layout(tmp_path):
    from mcap.reader import make_reader

    from gear_dynamics.io.ros_schema import message_definition, type_hash
    write_suite_bag(tmp_path / "run")
    meta = yaml.safe_load((tmp_path / "run" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap" and meta["ros_distro"] == "jazzy"
    assert meta["relative_file_paths"] == ["run_0.mcap"]
    assert meta["message_count"] == N * len(TYPES)
    assert meta["files"][0]["message_count"] == N * len(TYPES)
    assert meta["duration"]["nanoseconds"] == (N - 1) * 10_000_000 + len(TYPES) - 1
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert set(topics) == set(TYPES)
    for name, t in topics.items():
        tm = t["topic_metadata"]
        assert t["message_count"] == N and tm["type"] == TYPES[name] and tm["serialization_format"] == "cdr"
        assert tm["type_description_hash"] == type_hash(TYPES[name])
        assert tm["offered_qos_profiles"][0]["reliability"] == "reliable"
    with open(tmp_path / "run" / "run_0.mcap", "rb") as f:
        r = make_reader(f)
        assert r.get_header().profile == "ros2"
        summary = r.get_summary()
        for ch in summary.channels.values():
            schema = summary.schemas[ch.schema_id]
            assert ch.message_encoding == "cdr" and schema.encoding == "ros2msg"
            assert schema.name == TYPES[ch.topic]
            assert schema.data.decode() == message_definition(TYPES[ch.topic])
            assert ch.metadata["topic_type_hash"] == type_hash(TYPES[ch.topic])
            qos = yaml.safe_load(ch.metadata["offered_qos_profiles"])
            assert qos[0]["reliability"] == "reliable" and qos[0]["history"] == "keep_last"
        records = [m for m in r.iter_metadata() if m.name == "rosbag2"]
        assert len(records) == 1
        inner = yaml.safe_load(records[0].metadata["serialized_metadata"])
        assert inner["message_count"] == N * len(TYPES) and inner["version"] == 9


def test_definition_text_appends_dependencies_as_rosbag2_does():
    from gear_dynamics.io.ros_schema import message_definition
    text = message_definition("gear_dynamics_msgs/msg/MeshStateBlock")
    parts = text.split("\n" + "=" * 80 + "\n")
    # named as the fields spell them (rosbag2's recorder; Foxglove's parser needs exactly this)
    assert [p.splitlines()[0] for p in parts[1:]] == ["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]
    assert parts[0].endswith("\n")                      # the .msg text as installed, then the newline


@pytest.mark.parametrize("split", [{"max_file_size": 70_000}, {"max_file_duration": 0.1}])
def test_split_bags_read_whole(tmp_path, split):
    sent = write_suite_bag(tmp_path / "s", n=80, chunk_size=4096, **split)
    files = sorted((tmp_path / "s").glob("*.mcap"))
    assert 3 <= len(files) <= 10, len(files)
    meta = yaml.safe_load((tmp_path / "s" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["relative_file_paths"] == [f"s_{k}.mcap" for k in range(len(files))]
    assert sum(f["message_count"] for f in meta["files"]) == len(sent)
    if "max_file_duration" in split:
        assert all(f["duration"]["nanoseconds"] < 100_000_000 for f in meta["files"])
    assert_same(read_rosbags(tmp_path / "s"), sent)
    assert_same(read_mcap(tmp_path / "s"), sent)


def test_zstd_chunks(tmp_path):
    sent = write_suite_bag(tmp_path / "z", compression="zstd")
    from mcap.reader import make_reader
    with open(tmp_path / "z" / "z_0.mcap", "rb") as f:
        assert {c.compression for c in make_reader(f).get_summary().chunk_indexes} == {"zstd"}
    assert_same(read_rosbags(tmp_path / "z"), sent)
    assert_same(read_mcap(tmp_path / "z"), sent)


def test_writer_refuses_a_used_folder_and_bad_compression(tmp_path):
    from gear_dynamics.io.bag import BagWriteError, BagWriter
    write_suite_bag(tmp_path / "b", n=1)
    with pytest.raises(BagWriteError, match="not empty"):
        BagWriter(tmp_path / "b")
    with pytest.raises(BagWriteError, match="compression 'lz5'"):
        BagWriter(tmp_path / "c", compression="lz5")


# -- bags made by other tools ----------------------------------------------------------------------
def write_rosbags_bag(path, n=25):
    """A bag written by rosbags' own Writer (rosbag2 v9, mcap storage), custom types from our .msg text."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from gear_dynamics.io.ros_schema import message_definition
    ts = get_typestore(Stores.ROS2_JAZZY)
    for t in ("DriveState", "MeshStateBlock"):
        ts.register(get_types_from_msg(message_definition(f"gear_dynamics_msgs/msg/{t}"),
                                       f"gear_dynamics_msgs/msg/{t}"))
    Drive = ts.types["gear_dynamics_msgs/msg/DriveState"]
    Block = ts.types["gear_dynamics_msgs/msg/MeshStateBlock"]
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    import numpy as np
    sent = []
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        cd = w.add_connection("/rig/drive", Drive.__msgtype__, typestore=ts)
        cb = w.add_connection("/gear/state", Block.__msgtype__, typestore=ts)
        for i in range(n):
            t = 1_700_000_000_000_000_000 + i * 20_000_000
            h = Header(stamp=Time(sec=1_700_000_000 + i // 50, nanosec=(i % 50) * 20_000_000), frame_id="rig")
            d = Drive(header=h, source=2, source_id="other", motor_speed=10.0 * i, motor_torque=1.0,
                      brake_torque=0.5)
            arr = np.arange(8, dtype=np.float64) + i
            b = Block(header=h, sample_period=1e-3, first_sample_index=8 * i, source=2, model_name="x",
                      mesh_name="m", dte=arr, dte_rate=arr, mesh_force=arr, pinion_speed=arr, gear_speed=arr,
                      mesh_phase=arr, contact_state=np.ones(8, dtype=np.int8))
            w.write(cd, t, ts.serialize_cdr(d, Drive.__msgtype__))
            w.write(cb, t + 1, ts.serialize_cdr(b, Block.__msgtype__))
            sent.append(("/rig/drive", t, 10.0 * i))
            sent.append(("/gear/state", t + 1, float(i)))
    return sent


def write_handmade_mcap(path, n=30):
    """An MCAP made by hand with the mcap library in the rosbag2 layout (no metadata.yaml)."""
    from mcap.writer import Writer
    from rclpy.serialization import serialize_message

    from gear_dynamics.io.ros_schema import message_definition
    from gear_dynamics_msgs.msg import DriveState
    path.mkdir()
    with open(path / "hand_0.mcap", "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="hand")
        sid = w.register_schema("gear_dynamics_msgs/msg/DriveState", "ros2msg",
                                message_definition("gear_dynamics_msgs/msg/DriveState").encode())
        cid = w.register_channel("/rig/drive", "cdr", sid, {"offered_qos_profiles": ""})
        for i in range(n):
            w.add_message(cid, 1_700_000_000_000_000_000 + i * 10_000_000,
                          serialize_message(DriveState(motor_speed=float(i))), 0)
        w.finish()


def test_rosbags_writer_bag_reads_and_passes_info(tmp_path):
    from gear_dynamics.io.bag import BagReader
    from gear_dynamics.io.bag.info import bag_info, format_info
    sent = write_rosbags_bag(tmp_path / "rb")
    r = BagReader(tmp_path / "rb")
    got = []
    for m, obj in r.decoded():
        got.append((m.topic, m.log_time, obj.motor_speed if m.topic == "/rig/drive" else obj.dte[0]))
    assert got == sent
    info = bag_info(tmp_path / "rb")
    assert info.topics["/rig/drive"].count == 25 and info.topics["/gear/state"].count == 25
    assert info.topics["/rig/drive"].rate_hz == pytest.approx(50.0)
    assert "gear_dynamics_msgs/msg/MeshStateBlock" in format_info(info)


def test_handmade_mcap_reads_and_passes_info(tmp_path):
    from gear_dynamics.io.bag import BagReader
    from gear_dynamics.io.bag.info import bag_info
    write_handmade_mcap(tmp_path / "hand")
    r = BagReader(tmp_path / "hand")
    assert [obj.motor_speed for _, obj in r.decoded()] == [float(i) for i in range(30)]
    info = bag_info(tmp_path / "hand" / "hand_0.mcap")
    assert info.topics["/rig/drive"].count == 30 and not info.metadata_present
    assert info.duration_s == pytest.approx(0.29)


def test_info_reports_gaps(tmp_path):
    from rclpy.serialization import serialize_message

    from gear_dynamics.io.bag import BagWriter
    from gear_dynamics.io.bag.info import bag_info
    from gear_dynamics_msgs.msg import DriveState
    with BagWriter(tmp_path / "g") as bag:
        bag.add_topic("/rig/drive", "gear_dynamics_msgs/msg/DriveState")
        t = 1_700_000_000_000_000_000
        for i in range(100):
            t += 10_000_000 if i != 50 else 400_000_000       # one 0.4 s hole at 100 Hz
            bag.write("/rig/drive", serialize_message(DriveState()), t)
    s = bag_info(tmp_path / "g").topics["/rig/drive"]
    assert s.gap_count == 1
    assert s.gaps[0][1] == pytest.approx(0.4) and s.gaps[0][0] == pytest.approx(0.49)
    assert s.median_interval_s == pytest.approx(0.01)


def test_cli_info_prints_topics(tmp_path):
    import subprocess
    import sys
    write_suite_bag(tmp_path / "b", n=5)
    out = subprocess.run([sys.executable, "-m", "gear_dynamics.cli", "bag", "info", str(tmp_path / "b")],
                         capture_output=True, text=True, cwd=Path(__file__).resolve().parent.parent, timeout=60)
    assert out.returncode == 0, out.stderr
    for topic, typ in TYPES.items():
        line = next(ln for ln in out.stdout.splitlines() if ln.startswith(topic + " "))
        assert typ in line and " 5 " in line
