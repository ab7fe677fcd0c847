"""``bag import-can``: a dynamometer CAN log from another tool -> a bag like a live run's.

    gear-dynamics bag import-can run.blf --dbc config/rig.dbc -o bags/run_blf

The log is read by python-can's readers (``can.LogReader``: Vector ASC and BLF,
candump ``.log``, python-can CSV, PCAN TRC). Every frame becomes a CanFrame on
``/rig/can/rx``, and every drive-status frame the rig codec accepts
(:class:`gear_dynamics.io.can_codec.RigMonitor`: checksum, rolling counter, range,
heartbeat) a DriveState on ``/rig/drive``, built as can_bridge builds them live, so
replaying the bag drives the suite as the rig did. Log and header times are the
frames' bus times; a log with relative times (ASC without a date, times below
10^9 s) is shifted to ``start_time`` (unix s).
"""
from __future__ import annotations

from pathlib import Path

from gear_dynamics.io.bag.metadata import BagError, qos_dict
from gear_dynamics.io.bag.writer import BagWriter

RELATIVE_LIMIT = 1e9     # timestamps below this (~2001-09-09) are relative to the log start


class ImportCanError(BagError, ValueError):
    """The log could not be read (unknown format, unreadable, no frames)."""


def _stamp(t: float):
    from builtin_interfaces.msg import Time
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def import_can_log(log, out, dbc=None, channel: str | None = None, frame_id: str = "rig",
                   start_time: float = 0.0, heartbeat_timeout: float = 0.5, max_counter_step: int = 3,
                   compression: str = "none") -> dict:
    """Write the bag; returns {frames, drive_states, rejected: {cause: n}, path}."""
    import can
    from rclpy.serialization import serialize_message

    from gear_dynamics.io.can_codec import RawFrame, RigDatabase, RigMonitor
    from gear_dynamics.nodes import topics
    from gear_dynamics_msgs.msg import CanFrame, DriveState

    log = Path(log)
    if not log.is_file():
        raise ImportCanError(f"{log}: no such CAN log")
    try:
        db = RigDatabase(dbc)
    except Exception as err:      # cantools raises its own parse errors
        raise ImportCanError(f"{dbc}: cannot load the DBC: {str(err).splitlines()[0]}") from None
    monitor = RigMonitor(db, heartbeat_timeout, max_counter_step)
    channel = channel or log.name
    kwargs = {"relative_timestamp": False} if log.suffix.lower() == ".asc" else {}
    try:
        reader = can.LogReader(str(log), **kwargs)
    except (ValueError, NotImplementedError) as err:
        raise ImportCanError(f"{log}: {err} (readable: .asc .blf .log .csv .trc)") from None
    n_frames = n_drive = 0
    with BagWriter(out, compression=compression) as bag:
        bag.add_topic(topics.CAN_RX, "gear_dynamics_msgs/msg/CanFrame", [qos_dict(topics.qos(500))])
        bag.add_topic(topics.DRIVE, "gear_dynamics_msgs/msg/DriveState", [qos_dict(topics.qos())])
        offset = None
        try:
            for msg in reader:
                if offset is None:
                    offset = start_time if (msg.timestamp or 0.0) < RELATIVE_LIMIT else 0.0
                frame = RawFrame.from_can(msg)
                t = frame.timestamp + offset
                if offset:
                    frame = RawFrame(frame.arbitration_id, frame.data, t, frame.is_extended, frame.is_remote,
                                     frame.is_error, frame.is_fd)
                m = CanFrame()
                m.header.stamp = _stamp(t)
                m.header.frame_id = channel
                m.id = frame.arbitration_id
                m.is_extended, m.is_remote, m.is_error, m.is_fd = (frame.is_extended, frame.is_remote,
                                                                   frame.is_error, frame.is_fd)
                m.data = bytes(frame.data[:64])
                m.dlc = len(m.data)
                m.direction = CanFrame.DIRECTION_RX
                ns = int(round(t * 1e9))
                bag.write(topics.CAN_RX, serialize_message(m), ns)
                n_frames += 1
                sample = monitor.feed(frame)
                if sample is not None:
                    d = DriveState()
                    d.header.stamp = _stamp(sample.timestamp)
                    d.header.frame_id = frame_id
                    d.source = DriveState.SOURCE_CAN
                    d.source_id = channel
                    d.motor_speed, d.motor_torque, d.brake_torque = (sample.motor_speed, sample.motor_torque,
                                                                      sample.brake_torque)
                    bag.write(topics.DRIVE, serialize_message(d), ns)
                    n_drive += 1
        except (ValueError, OSError, EOFError) as err:
            raise ImportCanError(f"{log}: unreadable after {n_frames} frames: {str(err).splitlines()[0]}") from None
    if n_frames == 0:
        raise ImportCanError(f"{log}: no CAN frames in the log")
    rejected = {getattr(k, "value", str(k)): v for k, v in monitor.rejected.items() if v}
    return {"frames": n_frames, "drive_states": n_drive, "rejected": rejected, "path": Path(out)}
