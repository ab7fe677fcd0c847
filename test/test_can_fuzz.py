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


class FuzzedBus:
    """The bus traffic being generated, in bus time, and its bookkeeping: the frames, how many of each
    rejection cause were injected, the drive samples that must come through, and the rig's state those
    depend on (the drive's last heartbeat, the last brake status, counter jumps pending).

    Every draw comes from the one ``random.Random(seed)`` in a fixed order: a seed gives the same frames
    every time (and the same as the single 122-line generator this replaced)."""

    def __init__(self, seed):
        self.db = RigDatabase()
        self.enc = FrameEncoder(self.db)
        self.rng = random.Random(seed)
        self.known = set(self.db.by_id)
        self.frames, self.expected = [], {r: 0 for r in Rejection}
        self.drive_expect = []              # (speed rad/s, torque, brake torque) of every drive frame to accept
        self.t = 0.0
        self.next_status = self.next_hb = 0.0
        self.last = {}                      # id -> last frame sent on it (for replays)
        self.last_drive_hb = -math.inf
        self.silent_until = -1.0
        self.pending_jump = {}              # status message -> True: its next frame follows a counter jump
        self.brake_torque, self.brake_time = None, -math.inf

    def emit(self, frame, cause=None) -> bool:
        """Append ``frame``, counting its intended rejection ``cause``; False once N_FRAMES are out
        (exactly N_FRAMES, and the bookkeeping only for those)."""
        if len(self.frames) >= N_FRAMES:
            return False
        self.frames.append(frame)
        if cause is not None:
            self.expected[cause] += 1
        return True

    def step(self):
        """One 0.5 ms slot: the rig's own traffic when it is due, then junk (or a quiet slot)."""
        if self.t >= self.next_hb:
            self.next_hb += 0.1
            self.heartbeats()
        if self.t >= self.next_status:
            self.next_status += 0.01
            self.drive_status()
            self.brake_status()
        self.junk_slot()
        self.t += 0.0005

    def heartbeats(self):
        """Both heartbeats, the drive's not while it is silent; 1 in 100 times it goes silent for 1.2 s."""
        t = self.t
        if t >= self.silent_until:
            self.emit(self.enc.heartbeat("DriveMotor", timestamp=t))
            self.last_drive_hb = t
        self.emit(self.enc.heartbeat("Brake", timestamp=t))
        if self.rng.random() < 0.01:
            self.silent_until = t + 1.2

    def drive_status(self):
        """A valid drive status: accepted (a sample, once a fresh brake status is known) unless it follows
        a counter jump or the drive's heartbeat is stale."""
        rng, t = self.rng, self.t
        rpm = rng.randrange(-30000, 30001) * 0.5
        torque = rng.randrange(-32000, 32001) * 0.05
        f = self.enc.encode("DriveMotorStatus", {"MotorSpeed": rpm, "MotorTorque": torque}, t)
        if self.pending_jump.pop("DriveMotorStatus", False):
            self.emit(f, Rejection.BAD_COUNTER)
        elif t - self.last_drive_hb > TIMEOUT:
            self.emit(f, Rejection.STALE_HEARTBEAT)
        elif self.emit(f) and self.brake_torque is not None and t - self.brake_time <= TIMEOUT:
            self.drive_expect.append((rpm * RPM, torque, self.brake_torque))   # no sample without a brake status
        self.last[0x100] = f

    def brake_status(self):
        """A valid brake status: accepted (the brake torque later drive samples carry) unless after a jump."""
        bt = self.rng.randrange(-32000, 32001) * 0.1
        f = self.enc.encode("BrakeStatus", {"BrakeTorque": bt, "BrakeMode": self.rng.randrange(4)}, self.t)
        if self.pending_jump.pop("BrakeStatus", False):
            self.emit(f, Rejection.BAD_COUNTER)
        elif self.emit(f):
            self.brake_torque, self.brake_time = bt, self.t
        self.last[0x110] = f

    def junk_slot(self):
        """One junk frame of a random kind, or 1 in 200 times a burst of 40 at one timestamp."""
        kind = self.rng.random()
        burst = 40 if self.rng.random() < 0.005 else 1
        for _ in range(burst):
            self.junk(self.rng.random() if burst > 1 else kind)

    def junk(self, k):
        """The junk of kind ``k`` (uniform in [0, 1): the share of each kind is its interval's width)."""
        for upper, inject in ((0.25, self.unknown_id), (0.32, self.unknown_extended_id), (0.45, self.wrong_dlc),
                              (0.55, self.bad_checksum), (0.62, self.undecodable), (0.72, self.drive_out_of_range),
                              (0.76, self.brake_out_of_range), (0.80, self.bad_heartbeat_state),
                              (0.90, self.replay), (0.92, self.lost_frames)):
            if k < upper:
                inject()
                return
        # else: a quiet slot

    def unknown_id(self):
        rng = self.rng
        ident = rng.choice([i for i in (rng.randrange(0x800),) if i not in self.known] or [0x123])
        self.emit(RawFrame(ident, rng.randbytes(rng.randrange(9)), self.t), Rejection.UNKNOWN_ID)

    def unknown_extended_id(self):
        rng = self.rng
        self.emit(RawFrame(rng.randrange(1 << 29), rng.randbytes(rng.randrange(9)), self.t, is_extended=True),
                  Rejection.UNKNOWN_ID)

    def wrong_dlc(self):
        ident = self.rng.choice(sorted(self.known))
        n = self.rng.choice([x for x in range(9) if x != self.db.by_id[ident].length])
        self.emit(RawFrame(ident, self.rng.randbytes(n), self.t), Rejection.WRONG_DLC)

    def bad_checksum(self):
        ident = self.rng.choice([0x100, 0x110, 0x200])
        data = bytearray(self.rng.randbytes(8))
        if data[7] == frame_checksum(ident, bytes(data)):
            data[7] ^= 0xFF
        self.emit(RawFrame(ident, bytes(data), self.t), Rejection.BAD_CHECKSUM)

    def undecodable(self):
        """A remote, error or FD frame on a known id."""
        ident = self.rng.choice(sorted(self.known))
        which = self.rng.randrange(3)
        self.emit(RawFrame(ident, b"" if which == 0 else self.rng.randbytes(self.db.by_id[ident].length), self.t,
                           is_remote=which == 0, is_error=which == 1, is_fd=which == 2), Rejection.DECODE_ERROR)

    def drive_out_of_range(self):
        """An authentic drive frame (next counter) with a value the DBC range refuses."""
        raw = _out_of_range_drive_values(self.rng)
        cause = Rejection.BAD_COUNTER if self.pending_jump.pop("DriveMotorStatus", False) else Rejection.OUT_OF_RANGE
        f = RawFrame(0x100, _raw_frame(self.db, "DriveMotorStatus", raw, _next_counter(self.enc, "DriveMotorStatus")),
                     self.t)
        self.emit(f, cause)
        self.last[0x100] = f

    def brake_out_of_range(self):
        """An authentic brake frame (next counter) with a brake mode beyond the DBC's 0-3."""
        raw = {"BrakeTorque": 0, "BrakeMode": self.rng.randrange(4, 16)}
        cause = Rejection.BAD_COUNTER if self.pending_jump.pop("BrakeStatus", False) else Rejection.OUT_OF_RANGE
        f = RawFrame(0x110, _raw_frame(self.db, "BrakeStatus", raw, _next_counter(self.enc, "BrakeStatus")), self.t)
        self.emit(f, cause)
        self.last[0x110] = f

    def bad_heartbeat_state(self):
        state = self.rng.choice([s for s in range(128) if s not in (0, 4, 5, 127)])
        self.emit(RawFrame(self.rng.choice([0x701, 0x702]), bytes([state]), self.t), Rejection.OUT_OF_RANGE)

    def replay(self):
        """The last status frame sent on an id, again (nothing before the first)."""
        ident = self.rng.choice([0x100, 0x110])
        if ident in self.last:
            self.emit(RawFrame(ident, self.last[ident].data, self.t), Rejection.BAD_COUNTER)

    def lost_frames(self):
        """A status message's counter jumps by 3-13 (frames lost): its next frame is a BAD_COUNTER."""
        name = self.rng.choice(["DriveMotorStatus", "BrakeStatus"])
        if name not in self.pending_jump:        # two jumps could add up to a valid step
            self.enc._counter[name] = (self.enc._counter[name] + self.rng.randrange(3, 14)) % 16
            self.pending_jump[name] = True


def _out_of_range_drive_values(rng):
    """Raw drive values the DBC range refuses: a "not available" pattern, a wrapped speed, or a speed or
    torque beyond its range."""
    pick = rng.randrange(4)
    if pick == 0:       # "not available" patterns of an int16 field
        return {"MotorSpeed": rng.choice([-32768, 32767]), "MotorTorque": 0}
    if pick == 1:       # 16384..17884 rpm wrapped around int16 to -16384..-14884 rpm... beyond -15000
        rpm = rng.uniform(16384.5, 17880.0)
        r = int(rpm / 0.5)
        raw = {"MotorSpeed": ((r + 32768) % 65536) - 32768, "MotorTorque": 0}
        if raw["MotorSpeed"] * 0.5 >= -15000:
            raw["MotorSpeed"] = -30001
        return raw
    if pick == 2:
        return {"MotorSpeed": rng.choice([1, -1]) * rng.randrange(30001, 32768), "MotorTorque": 0}
    return {"MotorSpeed": 0, "MotorTorque": rng.choice([1, -1]) * rng.randrange(32001, 32768)}


def generate(seed=7):
    """N_FRAMES frames of fuzzed traffic: (database, frames, expected count per cause, the drive samples
    that must come through, the last brake torque)."""
    bus = FuzzedBus(seed)
    while len(bus.frames) < N_FRAMES:
        bus.step()
    return bus.db, bus.frames, bus.expected, bus.drive_expect, bus.brake_torque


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
