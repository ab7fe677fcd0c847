"""config/rig.dbc and gear_dynamics.io.can_codec: layout, checksum, counters, each rejection cause.

Independent answers: the CRC catalogue's check value of CRC-8/SAE-J1850, a bitwise CRC and
struct-packed bytes written here (not the codec's table-driven CRC or cantools' packing).
"""
import math
import struct
from pathlib import Path

import pytest

from gear_dynamics.io.can_codec import (
    RPM,
    BrakeStatus,
    DampingFrame,
    DriveStatus,
    FrameDecoder,
    FrameEncoder,
    Heartbeat,
    RawFrame,
    Rejection,
    RigDatabase,
    RigMonitor,
    crc8_sae_j1850,
    frame_checksum,
)


@pytest.fixture(scope="module")
def db():
    return RigDatabase()


def crc8_bitwise(data: bytes) -> int:
    crc = 0xFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def test_crc8_sae_j1850_check_value_and_bitwise_reference():
    assert crc8_sae_j1850(b"123456789") == 0x4B          # reveng catalogue: CRC-8/SAE-J1850 check
    for data in (b"", b"\x00", b"\xff" * 9, bytes(range(40))):
        assert crc8_sae_j1850(data) == crc8_bitwise(data)


def test_dbc_messages_rates_and_ranges(db):
    assert {m.name: (m.frame_id, m.length) for m in db.db.messages} == {
        "DriveMotorStatus": (0x100, 8), "BrakeStatus": (0x110, 8), "DampingCommand": (0x200, 8),
        "DriveHeartbeat": (0x701, 1), "BrakeHeartbeat": (0x702, 1), "SuiteHeartbeat": (0x710, 1)}
    assert db.cycle_time("DriveMotorStatus") == db.cycle_time("BrakeStatus") == db.cycle_time("DampingCommand") == 0.01
    assert db.cycle_time("DriveHeartbeat") == db.cycle_time("SuiteHeartbeat") == 0.1
    assert db.signal_range("DriveMotorStatus", "MotorSpeed") == (-15000.0, 15000.0)
    assert db.heartbeat_of == {"DriveMotor": "DriveHeartbeat", "Brake": "BrakeHeartbeat", "Suite": "SuiteHeartbeat"}
    for m in db.db.messages:      # every signal documented with a comment
        for s in m.signals:
            assert s.comment, f"{m.name}.{s.name} has no comment"


def test_drive_status_bytes_match_struct_packing(db):
    enc = FrameEncoder(db)
    for _ in range(5):               # advance the counter to 5
        enc.encode("DriveMotorStatus", {"MotorSpeed": 0.0, "MotorTorque": 0.0})
    f = enc.encode("DriveMotorStatus", {"MotorSpeed": 3000.5, "MotorTorque": -12.5})
    body = struct.pack("<hhH", 6001, -250, 0) + bytes([5])      # 0.5 rpm/bit, 0.05 N m/bit, counter in byte 6
    expected = body + bytes([crc8_bitwise(bytes([0x00, 0x01]) + body)])
    assert f.arbitration_id == 0x100 and f.data == expected
    out = FrameDecoder(db).decode(RawFrame(0x100, f.data, 1.0))
    # no heartbeat yet: the frame is authentic but its sender is not known to be alive
    assert out is Rejection.STALE_HEARTBEAT


def _live(db, t=0.0):
    dec = FrameDecoder(db, heartbeat_timeout=0.5, max_counter_step=3)
    enc = FrameEncoder(db)
    for sender in ("DriveMotor", "Brake", "Suite"):
        assert isinstance(dec.decode(enc.heartbeat(sender, timestamp=t)), Heartbeat)
    return dec, enc


def test_roundtrip_of_every_message(db):
    dec, enc = _live(db)
    d = dec.decode(enc.encode("DriveMotorStatus", {"MotorSpeed": 12000.0, "MotorTorque": 250.05}, 0.01))
    assert isinstance(d, DriveStatus)
    assert d.speed == pytest.approx(12000 * 2 * math.pi / 60) and d.torque == pytest.approx(250.05)
    b = dec.decode(enc.encode("BrakeStatus", {"BrakeTorque": -31.4, "BrakeMode": 2}, 0.01))
    assert isinstance(b, BrakeStatus) and b.torque == pytest.approx(-31.4) and b.mode == 2
    frame, clipped = enc.damping_command(-1234.567, 1, True, saturated=False, timestamp=0.02)
    c = dec.decode(frame)
    assert isinstance(c, DampingFrame) and not clipped
    assert (c.value, c.unit, c.enabled, c.saturated) == (pytest.approx(-1234.567), 1, True, False)


def test_frames_encoded_without_a_time_are_unstamped_and_judged_at_one_instant(db):
    """No timestamp given: every frame is stamped 0.0 (RawFrame's and python-can's "no time"), whichever
    encoder method made it, so a decoder fed such a stream sees its frames at one instant: a status
    right after its sender's heartbeat is live even under a 50 ms heartbeat timeout."""
    enc = FrameEncoder(db)
    status = enc.encode("BrakeStatus", {"BrakeTorque": 5.0, "BrakeMode": 1})
    frames = [enc.heartbeat("Brake"), status, enc.damping_command(10.0, 1, True)[0]]
    assert [f.timestamp for f in frames] == [0.0, 0.0, 0.0]
    assert status == RawFrame(0x110, status.data)
    dec = FrameDecoder(db, heartbeat_timeout=0.05)
    assert isinstance(dec.decode(frames[0]), Heartbeat) and isinstance(dec.decode(status), BrakeStatus)


def test_damping_command_clips_to_dbc_range_and_disables_non_finite(db):
    dec, enc = _live(db)
    frame, clipped = enc.damping_command(5e6, 2, True)
    c = dec.decode(RawFrame(frame.arbitration_id, frame.data, 0.01))
    assert clipped and c.value == 1e6 and c.saturated and c.enabled and c.unit == 2
    for bad in (math.nan, math.inf):
        frame, clipped = enc.damping_command(bad, 1, True)
        c = dec.decode(RawFrame(frame.arbitration_id, frame.data, 0.02))
        assert clipped and c.value == 0.0 and not c.enabled
    frame, clipped = enc.damping_command(17.0, 1, False)
    c = dec.decode(RawFrame(frame.arbitration_id, frame.data, 0.03))
    assert not clipped and c.value == 0.0 and not c.enabled     # disabled: the actuator holds 0
    with pytest.raises(ValueError):
        enc.damping_command(1.0, 3, True)


def test_a_damping_command_at_the_dbcs_limits_is_sent_as_is_and_not_flagged_saturated(db):
    dec, enc = _live(db)
    lo, hi = db.signal_range("DampingCommand", "DampingValue")
    for value in (lo, hi):
        frame, clipped = enc.damping_command(value, 1, True)
        c = dec.decode(RawFrame(frame.arbitration_id, frame.data, 0.01))
        assert not clipped and c.value == value and not c.saturated and c.enabled and c.unit == 1


def test_a_frame_encoded_without_a_counter_is_the_first_frame_of_a_counter_sequence(db):
    values = {"BrakeTorque": 12.5, "BrakeMode": 1}
    assert db.encode("BrakeStatus", values) == FrameEncoder(db).encode("BrakeStatus", values).data
    assert db.encode("BrakeStatus", values) != db.encode("BrakeStatus", values, counter=1)


def test_each_rejection_cause(db):
    dec, enc = _live(db)
    good = enc.encode("DriveMotorStatus", {"MotorSpeed": 100.0, "MotorTorque": 1.0}, 0.01)
    assert isinstance(dec.decode(good), DriveStatus)
    cases = [
        (RawFrame(0x123, bytes(8), 0.02), Rejection.UNKNOWN_ID),
        (RawFrame(0x100, good.data, 0.02, is_extended=True), Rejection.UNKNOWN_ID),
        (RawFrame(0x100, good.data[:7], 0.02), Rejection.WRONG_DLC),
        (RawFrame(0x100, good.data + b"\x00", 0.02), Rejection.WRONG_DLC),
        (RawFrame(0x100, b"", 0.02, is_remote=True), Rejection.DECODE_ERROR),
        (RawFrame(0x100, good.data, 0.02, is_fd=True), Rejection.DECODE_ERROR),
        (RawFrame(0x100, good.data[:7] + bytes([good.data[7] ^ 0x01]), 0.02), Rejection.BAD_CHECKSUM),
        (RawFrame(0x100, good.data, 0.02), Rejection.BAD_COUNTER),           # a replay: same counter
    ]
    for frame, cause in cases:
        assert dec.decode(frame) is cause, (frame, cause)
    # 16000 rpm is beyond the DBC range (raw 32000 fits int16): authentic frame, value refused
    m = db.by_name["DriveMotorStatus"]
    raw = {"MotorSpeed": 16000.0, "MotorTorque": 0.0, "DriveCounter": 1, "DriveChecksum": 0}
    data = m.encode(raw, strict=False)
    raw["DriveChecksum"] = frame_checksum(0x100, data)
    assert dec.decode(RawFrame(0x100, m.encode(raw, strict=False), 0.03)) is Rejection.OUT_OF_RANGE
    # a BrakeMode not in the value table (4..15 fit the 4 bits)
    bm = db.by_name["BrakeStatus"]
    raw = {"BrakeTorque": 0.0, "BrakeMode": 7, "BrakeCounter": 0, "BrakeChecksum": 0}
    raw["BrakeChecksum"] = frame_checksum(0x110, bm.encode(raw, strict=False))
    assert dec.decode(RawFrame(0x110, bm.encode(raw, strict=False), 0.03)) is Rejection.OUT_OF_RANGE
    # a heartbeat state that is not an NMT state
    assert dec.decode(RawFrame(0x701, bytes([9]), 0.03)) is Rejection.OUT_OF_RANGE
    expected = {Rejection.UNKNOWN_ID: 2, Rejection.WRONG_DLC: 2, Rejection.DECODE_ERROR: 2,
                Rejection.BAD_CHECKSUM: 1, Rejection.BAD_COUNTER: 1, Rejection.OUT_OF_RANGE: 3,
                Rejection.STALE_HEARTBEAT: 0}
    assert dec.rejected == expected


def test_rolling_counter_wraps_tolerates_small_gaps_and_resyncs_after_a_jump(db):
    dec, enc = _live(db)
    t = 0.0
    for _ in range(40):                      # wraps 15 -> 0 twice
        t += 0.01
        assert isinstance(dec.decode(enc.encode("BrakeStatus", {"BrakeTorque": 1.0, "BrakeMode": 1}, t)), BrakeStatus)
    enc._counter["BrakeStatus"] += 2         # two frames lost: step 3 is still accepted
    t += 0.01
    assert isinstance(dec.decode(enc.encode("BrakeStatus", {"BrakeTorque": 1.0, "BrakeMode": 1}, t)), BrakeStatus)
    enc._counter["BrakeStatus"] += 5         # six lost: that frame is refused, the next one is fine
    t += 0.01
    assert dec.decode(enc.encode("BrakeStatus", {"BrakeTorque": 1.0, "BrakeMode": 1}, t)) is Rejection.BAD_COUNTER
    t += 0.01
    assert isinstance(dec.decode(enc.encode("BrakeStatus", {"BrakeTorque": 1.0, "BrakeMode": 1}, t)), BrakeStatus)
    assert dec.rejected[Rejection.BAD_COUNTER] == 1


def test_a_repeated_counter_is_refused_up_to_the_timeout_and_accepted_as_is_after_a_longer_silence(db):
    dec, enc = _live(db, t=1.0)
    first = enc.encode("BrakeStatus", {"BrakeTorque": 1.0, "BrakeMode": 1}, 1.0)
    assert isinstance(dec.decode(first), BrakeStatus)
    dec.decode(enc.heartbeat("Brake", timestamp=1.5))
    # the same counter exactly heartbeat_timeout (0.5 s) later: a frozen sender, not a silence longer than 0.5 s
    assert dec.decode(RawFrame(first.arbitration_id, first.data, 1.5)) is Rejection.BAD_COUNTER
    dec.decode(enc.heartbeat("Brake", timestamp=1.75))
    assert isinstance(dec.decode(RawFrame(first.arbitration_id, first.data, 1.75)), BrakeStatus)   # 0.75 s after


def test_each_accepted_frame_is_counted_once_under_its_message_name(db):
    dec, enc = _live(db)
    dec.decode(enc.encode("BrakeStatus", {"BrakeTorque": 1.0, "BrakeMode": 1}, 0.1))
    dec.decode(enc.encode("DriveMotorStatus", {"MotorSpeed": 1.0, "MotorTorque": 0.0}, 0.1))
    dec.decode(enc.encode("DriveMotorStatus", {"MotorSpeed": 1.0, "MotorTorque": 0.0}, 0.2))
    assert {k: v for k, v in dec.accepted.items() if v} == {
        "DriveHeartbeat": 1, "BrakeHeartbeat": 1, "SuiteHeartbeat": 1, "BrakeStatus": 1, "DriveMotorStatus": 2}
    assert dec.total_rejected() == 0


def test_a_source_checkout_reads_its_own_dbc():
    import gear_dynamics
    from gear_dynamics.io.can_codec import default_dbc_path
    assert default_dbc_path() == Path(gear_dynamics.__file__).resolve().parents[1] / "config" / "rig.dbc"


def test_stale_or_non_operational_heartbeat_rejects_status_frames(db):
    dec, enc = _live(db, t=0.0)
    values = {"MotorSpeed": 500.0, "MotorTorque": 0.0}
    assert isinstance(dec.decode(enc.encode("DriveMotorStatus", values, 0.5)), DriveStatus)
    assert dec.decode(enc.encode("DriveMotorStatus", values, 0.51)) is Rejection.STALE_HEARTBEAT
    dec.decode(enc.heartbeat("DriveMotor", state=127, timestamp=0.6))     # pre-operational
    assert dec.decode(enc.encode("DriveMotorStatus", values, 0.61)) is Rejection.STALE_HEARTBEAT
    dec.decode(enc.heartbeat("DriveMotor", timestamp=0.7))
    assert isinstance(dec.decode(enc.encode("DriveMotorStatus", values, 0.71)), DriveStatus)
    assert dec.rejected[Rejection.STALE_HEARTBEAT] == 2


def test_monitor_drive_samples_need_a_brake_status_and_go_stale(db):
    loose = RigMonitor(db, heartbeat_timeout=0.5, require_brake=False)
    mon = RigMonitor(db, heartbeat_timeout=0.5)
    enc = FrameEncoder(db)
    assert mon.drive_stale(0.0) == "no drive heartbeat yet"
    for s in ("DriveMotor", "Brake"):
        f = enc.heartbeat(s, timestamp=0.0)
        mon.feed(f)
        loose.feed(f)
    f = enc.encode("DriveMotorStatus", {"MotorSpeed": 6000.0, "MotorTorque": 9.7}, 0.01)
    assert mon.feed(f) is None and mon.drive_without_brake == 1     # no brake status known yet
    s = loose.feed(f)
    assert s.motor_speed == pytest.approx(6000 * RPM) and s.motor_torque == pytest.approx(9.7)
    assert math.isnan(s.brake_torque)        # DriveState: a value not available is NaN, never 0
    mon.feed(enc.encode("BrakeStatus", {"BrakeTorque": 27.3, "BrakeMode": 1}, 0.02))
    s = mon.feed(enc.encode("DriveMotorStatus", {"MotorSpeed": 6000.0, "MotorTorque": 9.7}, 0.03))
    assert s.brake_torque == pytest.approx(27.3) and s.timestamp == 0.03
    assert mon.drive_stale(0.1) is None
    assert mon.drive_stale(0.6).startswith("drive heartbeat stale")
    mon.feed(enc.heartbeat("DriveMotor", timestamp=0.59))
    mon.feed(enc.heartbeat("Brake", timestamp=0.59))
    mon.feed(enc.encode("BrakeStatus", {"BrakeTorque": 27.3, "BrakeMode": 1}, 0.59))
    assert mon.drive_stale(0.6).startswith("drive status stale")     # heartbeat alone is not enough
    assert mon.feed(enc.encode("DriveMotorStatus", {"MotorSpeed": 10.0, "MotorTorque": 0.0}, 0.595)) is not None
    assert mon.drive_stale(0.6) is None
    assert mon.drive_stale(1.2).startswith("drive heartbeat stale")


def test_missing_or_broken_dbc_is_one_config_error(tmp_path):
    from gear_dynamics.errors import ConfigError
    with pytest.raises(ConfigError, match="expected an existing DBC file"):
        RigDatabase(tmp_path / "nope.dbc")
    bad = tmp_path / "bad.dbc"
    bad.write_text('VERSION ""\nBO_ 256 X: 8 A\n SG_ S : 0|16@1- (0.5,0) [0|1] "" B\nthis is not dbc\n')
    with pytest.raises(ConfigError, match="bad.dbc"):
        RigDatabase(bad)


def test_every_name_the_codec_uses_is_in_the_shipped_dbc_and_a_renamed_signal_is_refused(db, tmp_path):
    from gear_dynamics.errors import ConfigError
    from gear_dynamics.io.can_codec import MOTOR_TORQUE, RIG_SIGNALS, default_dbc_path
    for message, signals in RIG_SIGNALS.items():
        assert set(signals) <= {s.name for s in db.by_name[message].signals}
    renamed = tmp_path / "renamed.dbc"
    renamed.write_text(default_dbc_path().read_text().replace(f" SG_ {MOTOR_TORQUE} ", " SG_ MotorTorqueNm "))
    with pytest.raises(ConfigError, match=r"renamed\.dbc.*DriveMotorStatus\.signals.*missing MotorTorque"):
        RigDatabase(renamed)


def test_cycle_times_come_from_the_dbc_and_a_message_without_one_is_refused(db, tmp_path):
    from gear_dynamics.io.can_codec import default_dbc_path
    assert db.cycle_time("DriveMotorStatus") == 0.01 and db.cycle_time("DriveHeartbeat") == 0.1
    text = default_dbc_path().read_text().replace('BA_ "GenMsgCycleTime" BO_ 256 10;\n', "")
    (tmp_path / "rig.dbc").write_text(text)
    with pytest.raises(ValueError, match="DriveMotorStatus has no GenMsgCycleTime"):
        RigDatabase(tmp_path / "rig.dbc").cycle_time("DriveMotorStatus")


def test_a_frame_keeps_its_fields_through_python_can_a_log_starting_at_zero_seconds_included():
    """A CAN log's times are often relative (an ASC or candump log starts at 0.000 s): the first
    frame, stamped 0.0, must stay at 0.0 (not be moved after the frames that follow it)."""
    from gear_dynamics.io.can_codec import RawFrame
    frames = [RawFrame(0x123, b"\x01\x02", 0.0), RawFrame(0x18FF0001, bytes(range(8)), 0.05, is_extended=True),
              RawFrame(0x7FF, b"", 3.5, is_remote=True)]
    assert [RawFrame.from_can(f.to_can()) for f in frames] == frames
