"""`bag export` (blocks flattened to one row per sample, CSV and NPZ) and `bag import-can`
(Vector ASC and BLF, candump logs written by python-can -> the /rig/can/rx and /rig/drive a live
run has, values as encoded)."""
from __future__ import annotations

import csv
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_bag_format import write_suite_bag
from test_bag_support import sample_messages

REPO = Path(__file__).resolve().parent.parent
N = 12


def cli(*args):
    return subprocess.run([sys.executable, "-m", "gear_dynamics.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=REPO, timeout=120)


@pytest.fixture(scope="module")
def suite_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("exp") / "b"
    write_suite_bag(path, n=N)
    return path


def expected_block_rows(topic, fields):
    rows = []
    for i in range(N):
        m = sample_messages(i)[topic]
        t0 = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        for k in range(len(getattr(m, fields[0]))):
            rows.append([t0 + k * m.sample_period, m.first_sample_index + k] + [getattr(m, f)[k] for f in fields])
    return rows


def test_export_state_blocks_csv_one_row_per_sample(suite_bag, tmp_path):
    out = cli("bag", "export", suite_bag, "--topic", "/gear/state", "--fields", "dte", "mesh_force",
              "contact_state", "-o", tmp_path / "s.csv")
    assert out.returncode == 0, out.stderr
    with open(tmp_path / "s.csv") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["time", "sample_index", "log_time", "dte", "mesh_force", "contact_state"]
    want = expected_block_rows("/gear/state", ["dte", "mesh_force", "contact_state"])
    assert len(rows) - 1 == len(want) == N * 16
    for r, w in zip(rows[1:], want):
        assert float(r[0]) == pytest.approx(w[0], abs=1e-6) and int(r[1]) == w[1]
        assert float(r[3]) == w[2] and float(r[4]) == w[3] and int(r[5]) == w[4]   # repr round-trips exactly


def test_export_npz_and_per_message_topics(suite_bag, tmp_path):
    from gear_dynamics.io.bag.export import export_bag
    res = export_bag(suite_bag, "/gear/damping_cmd", tmp_path / "c.npz", fields=["command", "velocity_term"])
    z = np.load(tmp_path / "c.npz")
    want = np.array(expected_block_rows("/gear/damping_cmd", ["command", "velocity_term"]))
    assert res["rows"] == len(want)
    np.testing.assert_array_equal(z["command"], want[:, 2])
    np.testing.assert_array_equal(z["velocity_term"], want[:, 3])
    np.testing.assert_array_equal(z["sample_index"], want[:, 1].astype(np.uint64))
    export_bag(suite_bag, "/rig/drive", tmp_path / "d.npz")
    d = np.load(tmp_path / "d.npz")
    sent = [sample_messages(i)["/rig/drive"] for i in range(N)]
    np.testing.assert_array_equal(d["motor_speed"], [m.motor_speed for m in sent])
    np.testing.assert_array_equal(np.isnan(d["brake_torque"]), [math.isnan(m.brake_torque) for m in sent])
    export_bag(suite_bag, "/rig/can/rx", tmp_path / "f.csv")
    with open(tmp_path / "f.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["data"] for r in rows] == [bytes(sample_messages(i)["/rig/can/rx"].data).hex() for i in range(N)]


def test_export_errors_are_one_line(suite_bag, tmp_path):
    for args, text in ((["--topic", "/nope", "-o", tmp_path / "x.csv"], "no topic /nope"),
                       (["--topic", "/rig/drive", "--fields", "torque", "-o", tmp_path / "x.csv"], "no field torque"),
                       (["--topic", "/rig/drive", "-o", tmp_path / "x.txt"], "format 'txt'")):
        out = cli("bag", "export", suite_bag, *args)
        assert out.returncode == 2 and text in out.stderr and "Traceback" not in out.stderr, out.stderr


# -- CAN logs ---------------------------------------------------------------------------------------
def rig_frames():
    """A drive run as the rig sends it: heartbeats, brake and drive status with counters and checksums."""
    from gear_dynamics.io.can_codec import FrameEncoder, RigDatabase
    enc = FrameEncoder(RigDatabase())
    t0 = 1_700_000_000.0
    frames, drive = [], []
    for k in range(60):
        t = t0 + k * 0.01
        if k % 10 == 0:
            frames += [enc.heartbeat("DriveMotor", timestamp=t), enc.heartbeat("Brake", timestamp=t)]
        frames.append(enc.encode("BrakeStatus", {"BrakeTorque": 10.0 + k, "BrakeMode": 1}, timestamp=t + 0.001))
        frames.append(enc.encode("DriveMotorStatus", {"MotorSpeed": 1000.0 + 2 * k, "MotorTorque": 0.5 * k},
                                 timestamp=t + 0.002))
        drive.append((t + 0.002, (1000.0 + 2 * k) * 2 * math.pi / 60, 0.5 * k, 10.0 + k))
    return frames, drive


@pytest.mark.parametrize("ext", [".asc", ".blf", ".log"])
def test_import_can_logs(tmp_path, ext):
    import can

    from gear_dynamics.io.bag import BagReader
    frames, drive = rig_frames()
    writer = {".asc": can.ASCWriter, ".blf": can.BLFWriter, ".log": can.CanutilsLogWriter}[ext]
    log = tmp_path / f"run{ext}"
    w = writer(str(log))
    for f in frames:
        w.on_message_received(f.to_can())
    w.stop()
    out = cli("bag", "import-can", log, "--dbc", REPO / "config" / "rig.dbc", "-o", tmp_path / "bag")
    assert out.returncode == 0, out.stderr
    assert f"{len(frames)} frames on /rig/can/rx, {len(drive)} DriveState" in out.stdout
    r = BagReader(tmp_path / "bag")
    rx = [(m, o) for m, o in r.decoded(["/rig/can/rx"])]
    assert [(o.id, bytes(o.data)) for _, o in rx] == [(f.arbitration_id, f.data) for f in frames]
    got = [o for _, o in r.decoded(["/rig/drive"])]
    assert len(got) == len(drive)
    for o, (t, speed, torque, brake) in zip(got, drive):
        assert o.header.stamp.sec + o.header.stamp.nanosec * 1e-9 == pytest.approx(t, abs=2e-6)
        assert o.motor_speed == pytest.approx(speed, rel=1e-12) and o.motor_torque == pytest.approx(torque, abs=1e-9)
        assert o.brake_torque == pytest.approx(brake, abs=1e-9)
        assert o.source == o.SOURCE_CAN and o.source_id == log.name
    topics = r.topics()
    assert topics["/rig/drive"].type == "gear_dynamics_msgs/msg/DriveState"


def test_import_can_rejects_what_the_bridge_rejects(tmp_path):
    """A frame with a broken checksum gives no DriveState (as can_bridge would publish none)."""
    import can

    from gear_dynamics.io.bag.import_can import import_can_log
    from gear_dynamics.io.can_codec import RawFrame
    frames, drive = rig_frames()
    bad = [i for i, f in enumerate(frames) if f.arbitration_id == 256][5]
    f = frames[bad]
    frames[bad] = RawFrame(f.arbitration_id, f.data[:7] + bytes([f.data[7] ^ 0xFF]), f.timestamp)
    w = can.CanutilsLogWriter(str(tmp_path / "x.log"))
    for fr in frames:
        w.on_message_received(fr.to_can())
    w.stop()
    res = import_can_log(tmp_path / "x.log", tmp_path / "b")
    assert res["frames"] == len(frames) and res["drive_states"] == len(drive) - 1
    assert res["rejected"] == {"bad_checksum": 1}


def test_import_can_bad_input(tmp_path):
    (tmp_path / "x.xyz").write_text("nothing")
    for args in ([tmp_path / "missing.asc", "-o", tmp_path / "b1"], [tmp_path / "x.xyz", "-o", tmp_path / "b2"]):
        out = cli("bag", "import-can", *args)
        assert out.returncode == 2 and "Traceback" not in out.stderr and "error:" in out.stderr, out.stderr
