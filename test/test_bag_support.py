"""Shared by the bag tests: sample messages of every suite type, and two independent readers.

The readers are the ones the issue names: ``rosbags`` (AnyReader, which reads a bag
folder through metadata.yaml and decodes with the schemas stored in the MCAP) and
the ``mcap`` library's reader with ``mcap-ros2-support``'s decoder (per file, from
the MCAP summary). Neither shares code with gear_dynamics.io.bag.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

TYPES = {
    "/rig/drive": "gear_dynamics_msgs/msg/DriveState",
    "/gear/state": "gear_dynamics_msgs/msg/MeshStateBlock",
    "/gear/analysis": "gear_dynamics_msgs/msg/MeshAnalysis",
    "/gear/damping_cmd": "gear_dynamics_msgs/msg/DampingCommand",
    "/rig/can/rx": "gear_dynamics_msgs/msg/CanFrame",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}


def sample_messages(i: int, n: int = 16) -> dict:
    """One message per suite topic, all fields set, distinct per i (numbers exactly representable)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    from gear_dynamics_msgs.msg import CanFrame, DampingCommand, DriveState, MeshAnalysis, MeshStateBlock
    rng = np.random.default_rng(i)
    sec, nsec = 1_700_000_000 + i, (i * 7_919) % 1_000_000_000

    def stamp(m):
        m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
        m.header.frame_id = f"f{i}"
        return m
    d = stamp(DriveState(source=DriveState.SOURCE_CAN, source_id="can0", motor_speed=100.0 + i,
                         motor_torque=-2.5 * i, brake_torque=math.nan if i % 5 == 0 else 1.25 * i))
    arrays = {k: rng.normal(size=n).tolist() for k in ("dte", "dte_rate", "mesh_force", "pinion_speed",
                                                         "gear_speed", "mesh_phase")}
    b = stamp(MeshStateBlock(sample_period=1e-4, first_sample_index=i * n, source=MeshStateBlock.SOURCE_SIMULATOR,
                             model_name="amt_two_speed", mesh_name="stage1",
                             contact_state=rng.integers(-1, 2, size=n).tolist(), **arrays))
    a = stamp(MeshAnalysis(window_duration=0.5, sample_count=5000 + i, model_name="m", mesh_name="stage1",
                           dte_mean=1e-6 * i, dte_rms=2e-7, dominant_orders=[23.0, 46.0 + i],
                           dominant_frequencies=[383.3, 766.6], dominant_amplitudes=[1e-6, 2e-7],
                           largest_lyapunov_exponent=-3.5, zero_one_test_k=0.01, poincare_period=1,
                           contact_regime=MeshAnalysis.REGIME_NO_IMPACT, verdict=MeshAnalysis.VERDICT_STABLE,
                           verdict_reason="period-1, no impact"))
    c = stamp(DampingCommand(sample_period=1e-4, first_sample_index=i * n, mesh_name="stage1", enabled=True,
                             unit=DampingCommand.UNIT_FORCE, command_limit=math.inf, rate_limit=1e6,
                             command=rng.normal(size=n).tolist(), displacement_term=rng.normal(size=n).tolist(),
                             velocity_term=rng.normal(size=n).tolist(), displacement_gain=1e7,
                             velocity_gain=200.0, displacement_delay=2e-4, velocity_delay=3e-4))
    f = stamp(CanFrame(id=0x100 + i % 3, dlc=8, data=bytes(rng.integers(0, 256, size=8).tolist()),
                       direction=CanFrame.DIRECTION_RX))
    g = DiagnosticArray(status=[DiagnosticStatus(level=b"\x01", name=f"node{i}: task", message="ok",
                                                 hardware_id="hw", values=[KeyValue(key="k", value=str(i))])])
    g.header.stamp.sec = sec
    return {"/rig/drive": d, "/gear/state": b, "/gear/analysis": a, "/gear/damping_cmd": c, "/rig/can/rx": f,
            "/diagnostics": g}


def plain(obj, cls):
    """A message (rclpy, rosbags or mcap_ros2 object) as nested Python values, walked by the rclpy class."""
    from gear_dynamics.io.bag.reader import message_class
    out = {}
    for name, typ in cls.get_fields_and_field_types().items():
        v = getattr(obj, name)
        base = typ.split("<")[1].split(",")[0].rstrip(">") if typ.startswith("sequence<") else typ
        if "/" in base:
            pkg, msg = base.split("/")
            sub = message_class(f"{pkg}/msg/{msg}")
            out[name] = [plain(x, sub) for x in v] if typ.startswith("sequence<") else plain(v, sub)
        elif typ.startswith("sequence<") or "[" in typ:
            out[name] = [float(x) if isinstance(x, (float, np.floating)) else int(x) for x in list(v)]
        elif typ == "octet":
            out[name] = v[0] if isinstance(v, (bytes, bytearray)) else int(v)
        elif isinstance(v, (bytes, bytearray)):
            out[name] = list(v)
        else:
            out[name] = v.item() if isinstance(v, np.generic) else v
    return out


def same(a, b) -> bool:
    """Equal, with NaN equal to NaN."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def read_rosbags(bag) -> list:
    """[(topic, log_time, plain message)] through rosbags' AnyReader."""
    from rosbags.highlevel import AnyReader

    from gear_dynamics.io.bag.reader import message_class
    out = []
    with AnyReader([Path(bag)]) as r:
        for conn, t, raw in r.messages():
            msg = r.deserialize(raw, conn.msgtype)
            out.append((conn.topic, t, plain(msg, message_class(conn.msgtype))))
    return out


def read_mcap(bag) -> list:
    """[(topic, log_time, plain message)] through mcap + mcap-ros2-support, file by file (summary-indexed)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from gear_dynamics.io.bag.reader import message_class
    bag = Path(bag)
    files = sorted(bag.glob("*.mcap"), key=lambda p: int(p.stem.rsplit("_", 1)[1])) if bag.is_dir() else [bag]
    out = []
    for f in files:
        with open(f, "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            assert reader.get_header().profile == "ros2"
            for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
                out.append((channel.topic, message.log_time, plain(decoded, message_class(schema.name))))
    return out
