"""Fuzz of the bridge's decode path (RigMonitor: what can_bridge runs for every received frame).

100,000 frames in bus time: the rig's valid traffic (drive and brake status every 10 ms,
heartbeats every 100 ms) with random frames in between: random ids, DLCs and bytes, extended,
remote, error and FD frames, valid ids with wrong lengths or broken checksums, authentic frames
with out-of-range, "not available" (0x8000 / 0x7FFF) and wrapped values, replays, lost-frame
bursts (counter jumps), bursts of junk at one timestamp, and windows where the drive heartbeat
stops. Every injected frame has one intended cause; the test computes the expected count of
each cause and every drive sample that must still come through, and checks them exactly.
"""
import math
import random

import numpy as np
import pytest

from gear_dynamics.io.can_codec import (
    RPM,
    FrameEncoder,
    RawFrame,
    Rejection,
    RigDatabase,
    RigMonitor,
    frame_checksum,
)

N_FRAMES = 100_000
TIMEOUT = 0.5


def _raw_frame(db, name, raw_values, counter):
    """An authentic frame (counter + valid checksum) with raw (unscaled) signal values, unchecked."""
    m = db.by_name[name]
    vals = dict(raw_values)
    vals[db.counter_signal[name]] = counter
    vals[db.checksum_signal[name]] = 0
    data = m.encode(vals, scaling=False, strict=False)
    vals[db.checksum_signal[name]] = frame_checksum(m.frame_id, data)
    return bytes(m.encode(vals, scaling=False, strict=False))


def _next_counter(enc, name):
    c = enc._counter[name]
    enc._counter[name] = (c + 1) % 16
    return c


def generate(seed=7):
    db = RigDatabase()
    enc = FrameEncoder(db)
    rng = random.Random(seed)
    known = set(db.by_id)
    frames, expected = [], {r: 0 for r in Rejection}
    drive_expect = []                 # (speed rad/s, torque, brake torque) of every drive frame to accept
    t = 0.0
    next_status = next_hb = 0.0
    last = {}                          # id -> last frame sent on it (for replays)
    last_drive_hb = -math.inf
    silent_until = -1.0
    pending_jump = {}                  # status message -> True: its next frame follows a counter jump
    brake_torque, brake_time = None, -math.inf

    def emit(frame, cause=None) -> bool:
        if len(frames) >= N_FRAMES:      # exactly N_FRAMES, and the bookkeeping only for those
            return False
        frames.append(frame)
        if cause is not None:
            expected[cause] += 1
        return True

    while len(frames) < N_FRAMES:
        # the rig's own traffic, on schedule
        if t >= next_hb:
            next_hb += 0.1
            if t >= silent_until:
                emit(enc.heartbeat("DriveMotor", timestamp=t))
                last_drive_hb = t
            emit(enc.heartbeat("Brake", timestamp=t))
            if rng.random() < 0.01:               # the drive goes silent (heartbeat only) for 1.2 s
                silent_until = t + 1.2
        if t >= next_status:
            next_status += 0.01
            rpm = rng.randrange(-30000, 30001) * 0.5
            torque = rng.randrange(-32000, 32001) * 0.05
            f = enc.encode("DriveMotorStatus", {"MotorSpeed": rpm, "MotorTorque": torque}, t)
            if pending_jump.pop("DriveMotorStatus", False):
                emit(f, Rejection.BAD_COUNTER)
            elif t - last_drive_hb > TIMEOUT:
                emit(f, Rejection.STALE_HEARTBEAT)
            elif emit(f) and brake_torque is not None and t - brake_time <= TIMEOUT:
                drive_expect.append((rpm * RPM, torque, brake_torque))     # no sample without a brake status
            last[0x100] = f
            bt = rng.randrange(-32000, 32001) * 0.1
            f = enc.encode("BrakeStatus", {"BrakeTorque": bt, "BrakeMode": rng.randrange(4)}, t)
            if pending_jump.pop("BrakeStatus", False):
                emit(f, Rejection.BAD_COUNTER)
            elif emit(f):
                brake_torque, brake_time = bt, t
            last[0x110] = f
        # junk between the rig's frames
        kind = rng.random()
        burst = 40 if rng.random() < 0.005 else 1          # sometimes a burst at one timestamp
        for _ in range(burst):
            k = rng.random() if burst > 1 else kind
            if k < 0.25:
                ident = rng.choice([i for i in (rng.randrange(0x800),) if i not in known] or [0x123])
                emit(RawFrame(ident, rng.randbytes(rng.randrange(9)), t), Rejection.UNKNOWN_ID)
            elif k < 0.32:
                emit(RawFrame(rng.randrange(1 << 29), rng.randbytes(rng.randrange(9)), t, is_extended=True),
                     Rejection.UNKNOWN_ID)
            elif k < 0.45:
                ident = rng.choice(sorted(known))
                n = rng.choice([x for x in range(9) if x != db.by_id[ident].length])
                emit(RawFrame(ident, rng.randbytes(n), t), Rejection.WRONG_DLC)
            elif k < 0.55:
                ident = rng.choice([0x100, 0x110, 0x200])
                data = bytearray(rng.randbytes(8))
                if data[7] == frame_checksum(ident, bytes(data)):
                    data[7] ^= 0xFF
                emit(RawFrame(ident, bytes(data), t), Rejection.BAD_CHECKSUM)
            elif k < 0.62:
                ident = rng.choice(sorted(known))
                which = rng.randrange(3)
                emit(RawFrame(ident, b"" if which == 0 else rng.randbytes(db.by_id[ident].length), t,
                              is_remote=which == 0, is_error=which == 1, is_fd=which == 2), Rejection.DECODE_ERROR)
            elif k < 0.72:
                # authentic drive frame (next counter) with a value the DBC range refuses
                pick = rng.randrange(4)
                if pick == 0:       # "not available" patterns of an int16 field
                    raw = {"MotorSpeed": rng.choice([-32768, 32767]), "MotorTorque": 0}
                elif pick == 1:     # 16384..17884 rpm wrapped around int16 to -16384..-14884 rpm... beyond -15000
                    rpm = rng.uniform(16384.5, 17880.0)
                    r = int(rpm / 0.5)
                    raw = {"MotorSpeed": ((r + 32768) % 65536) - 32768, "MotorTorque": 0}
                    if raw["MotorSpeed"] * 0.5 >= -15000:
                        raw["MotorSpeed"] = -30001
                elif pick == 2:
                    raw = {"MotorSpeed": rng.choice([1, -1]) * rng.randrange(30001, 32768), "MotorTorque": 0}
                else:
                    raw = {"MotorSpeed": 0, "MotorTorque": rng.choice([1, -1]) * rng.randrange(32001, 32768)}
                if pending_jump.pop("DriveMotorStatus", False):
                    cause = Rejection.BAD_COUNTER
                else:
                    cause = Rejection.OUT_OF_RANGE
                f = RawFrame(0x100, _raw_frame(db, "DriveMotorStatus", raw, _next_counter(enc, "DriveMotorStatus")), t)
                emit(f, cause)
                last[0x100] = f
            elif k < 0.76:
                raw = {"BrakeTorque": 0, "BrakeMode": rng.randrange(4, 16)}
                cause = Rejection.BAD_COUNTER if pending_jump.pop("BrakeStatus", False) else Rejection.OUT_OF_RANGE
                f = RawFrame(0x110, _raw_frame(db, "BrakeStatus", raw, _next_counter(enc, "BrakeStatus")), t)
                emit(f, cause)
                last[0x110] = f
            elif k < 0.80:
                state = rng.choice([s for s in range(128) if s not in (0, 4, 5, 127)])
                emit(RawFrame(rng.choice([0x701, 0x702]), bytes([state]), t), Rejection.OUT_OF_RANGE)
            elif k < 0.90:
                ident = rng.choice([0x100, 0x110])
                if ident in last:
                    old = last[ident]
                    emit(RawFrame(ident, old.data, t), Rejection.BAD_COUNTER)      # a replay
            elif k < 0.92:
                name = rng.choice(["DriveMotorStatus", "BrakeStatus"])
                if name not in pending_jump:        # two jumps could add up to a valid step
                    enc._counter[name] = (enc._counter[name] + rng.randrange(3, 14)) % 16   # frames lost
                    pending_jump[name] = True
            # else: a quiet slot
        t += 0.0005
    return db, frames, expected, drive_expect, brake_torque


@pytest.fixture(scope="module")
def fuzz():
    return generate()


def test_fuzzed_frames_never_escape_counted_by_cause_and_valid_ones_decoded(fuzz):
    db, frames, expected, drive_expect, _ = fuzz
    assert len(frames) == N_FRAMES
    mon = RigMonitor(db, heartbeat_timeout=TIMEOUT, max_counter_step=3)
    samples = []
    for f in frames:
        s = mon.feed(f)
        if s is not None:
            samples.append(s)
            assert math.isfinite(s.motor_speed) and math.isfinite(s.motor_torque)
            assert math.isfinite(s.brake_torque)
    # every cause occurred, and each exactly as often as injected
    for cause in Rejection:
        assert mon.rejected[cause] > 0, cause
    assert {r.value: n for r, n in mon.rejected.items()} == {r.value: n for r, n in expected.items()}
    # every valid drive frame between the junk came through with its values
    got = [(s.motor_speed, s.motor_torque, s.brake_torque) for s in samples]
    assert len(got) == len(drive_expect)
    assert np.array(got) == pytest.approx(np.array(drive_expect), abs=1e-9)
    assert mon.drive_without_brake == 1          # the very first drive frame, before any brake frame
    assert len(samples) > 3000
    # the monitor's state stays finite too
    assert math.isfinite(mon.drive.speed) and math.isfinite(mon.brake.torque)
