"""The adapter side of the slcan (Lawicel CAN232/CANUSB ASCII) protocol on a pseudo-terminal.

Many USB-CAN adapters speak slcan over a serial port; python-can's ``slcan`` interface is the
host side. :class:`SlcanAdapter` plays the adapter: it creates a pty pair, names the slave
with a symlink (``link``), answers the host's commands as an adapter does and carries frames
both ways. The rig simulator uses it to put the dynamometer on a "CAN bus" that a separate
can_bridge process opens with ``can.Bus(interface="slcan", channel=link)``; nothing leaves
the machine (no vcan module is needed, no network).

Protocol (each command ends in CR; the adapter answers CR for OK, BEL for an error):

=========  ==============================================  ================
host sends meaning                                         adapter answers
=========  ==============================================  ================
``Sn``     bit rate n (0: 10k ... 6: 500k, 8: 1M), closed  CR (BEL if open)
``sXXYY``  BTR0/BTR1 register bit rate, channel closed     CR (BEL if open)
``O``      open the channel (normal mode)                  CR (BEL if open)
``L``      open listen-only                                CR
``C``      close the channel                               CR
``V``      hardware/software version                       ``V1013`` CR
``v``      firmware detail                                 ``vgear_dynamics`` CR
``N``      serial number                                   ``Nxxxx`` CR
``F``      status flags                                    ``F00`` CR (flags cleared)
``Zn``     timestamps on/off                               CR
``Mx/mx``  acceptance code / mask                          CR
``tiiil``  standard frame id iii, DLC l, 2l hex digits     ``z`` CR (BEL if closed)
``Tiiii..`` extended frame (8 hex id digits)               ``Z`` CR
``r/R``    remote frames                                   ``z``/``Z`` CR
=========  ==============================================  ================

Frames to the host go out as ``tiiildd..`` / ``Tiiiiiiiildd..`` (+ a 4-hex-digit millisecond
timestamp when ``Z1`` is on) and only while the channel is open, like a real adapter. The
master side is written non-blocking: a host that stops reading makes the adapter drop frames
(counted in ``dropped``), never block the simulator.
"""
from __future__ import annotations

import errno
import os
import select
import threading
import time
import tty
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Literal

if TYPE_CHECKING:
    from can.interfaces.slcan import slcanBus


def default_pty_link() -> str:
    """The rig simulator's default pty link: one per ROS domain, so parallel suites on one machine
    do not share a bus (can_bridge's default slcan channel is the same path)."""
    return f"/tmp/gear_dynamics_rig_{os.environ.get('ROS_DOMAIN_ID', '0').strip() or '0'}.pty"


BITRATES = {0: 10_000, 1: 20_000, 2: 50_000, 3: 100_000, 4: 125_000, 5: 250_000, 6: 500_000, 7: 750_000,
            8: 1_000_000, 9: 83_300}
OK = b"\r"
BELL = b"\a"
VERSION = "V1013"
SERIAL_NUMBER = "NGD01"
# the replies to the identity commands: hardware/software version, its name, serial number, status flags
IDENTITY_REPLIES = {"V": VERSION.encode() + OK, "v": b"vgear_dynamics" + OK, "N": SERIAL_NUMBER.encode() + OK,
                    "F": b"F00" + OK}


@dataclass(frozen=True)
class SlcanFrame:
    """A frame parsed from (or written to) the slcan line."""
    arbitration_id: int
    data: bytes
    is_extended: bool = False
    is_remote: bool = False
    dlc: int = 0
    timestamp: float = 0.0          # unix time the adapter received it from the host, s


def encode_frame(arbitration_id: int, data: bytes, is_extended: bool = False, is_remote: bool = False,
                 dlc: int | None = None, timestamp_ms: int | None = None) -> bytes:
    """The slcan line of one classic frame (with CR)."""
    dlc = len(data) if dlc is None else dlc
    if not 0 <= dlc <= 8:
        raise ValueError(f"slcan classic frame DLC {dlc}: expected 0..8")
    if is_extended:
        head = ("R" if is_remote else "T") + f"{arbitration_id & 0x1FFFFFFF:08X}"
    else:
        head = ("r" if is_remote else "t") + f"{arbitration_id & 0x7FF:03X}"
    text = head + f"{dlc:d}" + ("" if is_remote else bytes(data).hex().upper())
    if timestamp_ms is not None:
        text += f"{timestamp_ms % 60000:04X}"
    return text.encode("ascii") + OK


def parse_frame(line: str, timestamp: float = 0.0) -> SlcanFrame:
    """A ``t/T/r/R`` line (without CR) -> SlcanFrame; ValueError if malformed."""
    kind = line[:1]
    if kind not in ("t", "T", "r", "R"):
        raise ValueError(f"not a frame command: {line[:12]!r}")
    ext = kind in ("T", "R")
    n_id = 8 if ext else 3
    if len(line) < 1 + n_id + 1:
        raise ValueError(f"frame too short: {line!r}")
    ident = int(line[1:1 + n_id], 16)
    if ident > (0x1FFFFFFF if ext else 0x7FF):
        raise ValueError(f"id {ident:X} too large")
    dlc_char = line[1 + n_id]
    if not dlc_char.isdigit() or int(dlc_char) > 8:
        raise ValueError(f"DLC {dlc_char!r}: expected 0..8")
    dlc = int(dlc_char)
    body = line[2 + n_id:]
    if kind in ("r", "R"):
        return SlcanFrame(ident, b"", ext, True, dlc, timestamp)
    if len(body) < 2 * dlc:
        raise ValueError(f"frame {line!r}: {dlc} data bytes announced, {len(body) // 2} given")
    return SlcanFrame(ident, bytes.fromhex(body[:2 * dlc]), ext, False, dlc, timestamp)


class SlcanAdapter:
    """A simulated slcan USB-CAN adapter on a pty master; the slave is named by ``link``.

    ``on_frame(SlcanFrame)`` is called (from the reader thread) for every frame the host sends.
    ``send(...)`` puts a frame on the line to the host. ``close()`` removes the pty and the link,
    as unplugging the adapter would; a new SlcanAdapter on the same link plugs it in again.
    """

    def __init__(self, link: str | Path | None = None, on_frame: Callable[[SlcanFrame], object] | None = None,
                 on_command: Callable[[str], object] | None = None) -> None:
        self.on_frame = on_frame
        self.on_command = on_command       # called with each non-frame command text (for logs/tests)
        self.master, self._slave = os.openpty()
        tty.setraw(self.master)
        tty.setraw(self._slave)            # no echo, no line discipline: bytes as written
        os.set_blocking(self.master, False)
        self.slave_name = os.ttyname(self._slave)
        self.link = Path(link) if link else None
        if self.link is not None:
            self._make_link(self.link)
        self.is_open = False
        self.listen_only = False
        self.bitrate: int | None = None
        self.timestamps = False
        self.frames_from_host = 0
        self.frames_to_host = 0
        self.dropped = 0                    # frames not delivered: channel closed or host not reading
        self.errors = 0                     # commands answered with BEL
        self._closed = False
        self._wlock = threading.Lock()
        self._pending = bytearray()         # partial output when the pty buffer was full
        self._stop_r, self._stop_w = os.pipe()
        self._thread = threading.Thread(target=self._read_loop, name="slcan-adapter", daemon=True)
        self._thread.start()

    @property
    def channel(self) -> str:
        """The path a host opens: the link if one was given, else the slave device."""
        return str(self.link) if self.link is not None else self.slave_name

    def _make_link(self, link: Path) -> None:
        # replace a stale link left by a killed simulator; refuse to clobber anything that is not a link
        if link.is_symlink():
            link.unlink()
        elif link.exists():
            raise FileExistsError(f"{link} exists and is not a symlink: choose another pty_link")
        tmp = link.with_name(f".{link.name}.{os.getpid()}")
        if tmp.is_symlink():
            tmp.unlink()
        os.symlink(self.slave_name, tmp)
        os.replace(tmp, link)               # atomic: a host never sees a half-made link

    # -- to the host ---------------------------------------------------------------------------------
    def send(self, arbitration_id: int, data: bytes, is_extended: bool = False, is_remote: bool = False) -> bool:
        """Deliver a bus frame to the host; False (and counted) if the channel is closed or full."""
        if self._closed or not self.is_open:
            self.dropped += 1
            return False
        ts = int(time.monotonic() * 1000) if self.timestamps else None
        return self._write(encode_frame(arbitration_id, data, is_extended, is_remote, timestamp_ms=ts), frame=True)

    def send_raw(self, text: bytes) -> bool:
        """Write bytes to the host as they are (fuzzing malformed lines)."""
        return self._write(bytes(text), frame=True)

    def _write(self, data: bytes, frame: bool = False) -> bool:
        with self._wlock:
            if self._closed:
                return False
            if self._pending:
                # finish the partial line first, or the host would see two lines spliced
                try:
                    n = os.write(self.master, self._pending)
                    del self._pending[:n]
                except OSError:
                    pass
                if self._pending:
                    if frame:
                        self.dropped += 1
                    return False
            try:
                n = os.write(self.master, data)
            except BlockingIOError:
                n = 0
            except OSError as err:
                if err.errno in (errno.EIO, errno.EBADF):
                    return False
                raise
            if n < len(data):
                if n == 0:
                    if frame:
                        self.dropped += 1
                    return False
                self._pending.extend(data[n:])
            if frame:
                self.frames_to_host += 1
            return True

    # -- from the host -------------------------------------------------------------------------------
    def _read_loop(self) -> None:
        buf = bytearray()
        while True:
            try:
                ready, _, _ = select.select([self.master, self._stop_r], [], [], 0.5)
            except (OSError, ValueError):
                return
            if self._stop_r in ready:
                return
            if self.master not in ready:
                continue
            try:
                chunk = os.read(self.master, 4096)
            except BlockingIOError:
                continue
            except OSError:
                # EIO: no process has the slave open (our own fd keeps it open, so only at close)
                if self._closed:
                    return
                time.sleep(0.05)
                continue
            now = time.time()
            buf.extend(chunk)
            while True:
                i = buf.find(b"\r")
                if i < 0:
                    if len(buf) > 256:          # garbage without CR: a real adapter resets its buffer
                        buf.clear()
                    break
                line = bytes(buf[:i]).decode("ascii", errors="replace")
                del buf[:i + 1]
                line = line.lstrip("\n")
                self._handle(line, now)

    def _handle(self, line: str, now: float) -> None:
        reply = self._command(line, now)
        self._write(reply)

    def _command(self, line: str, now: float) -> bytes:
        """The adapter's reply to one command line from the host: a frame to send, or a setup command."""
        c = line[:1]
        if c in ("t", "T", "r", "R"):
            return self._frame_command(c, line, now)
        if self.on_command is not None:
            self.on_command(line)
        return self._setup_command(c, line)

    def _refuse(self) -> bytes:
        """A command the adapter cannot carry out now: counted, answered with BELL."""
        self.errors += 1
        return BELL

    def _frame_command(self, c: str, line: str, now: float) -> bytes:
        """A frame from the host (t/T data, r/R remote; refused unless the channel is open for sending),
        handed to ``on_frame``."""
        if not self.is_open or self.listen_only:
            return self._refuse()
        try:
            frame = parse_frame(line, now)
        except ValueError:
            return self._refuse()
        self.frames_from_host += 1
        if self.on_frame is not None:
            try:
                self.on_frame(frame)
            except Exception:       # a consumer's bug must not stop the adapter
                pass
        return b"Z\r" if c in ("T", "R") else b"z\r"

    def _setup_command(self, c: str, line: str) -> bytes:
        """Bit rate (S/s, closed channel only), open (O; L listen only), close (C), the adapter's identity
        (V, v, N, F), timestamps (Z0/Z1), acceptance filters (M/m, accepted and ignored)."""
        if c == "S" and len(line) == 2 and line[1].isdigit() and int(line[1]) in BITRATES:
            if self.is_open:
                return self._refuse()
            self.bitrate = BITRATES[int(line[1])]
            return OK
        if c == "s" and len(line) == 5:
            if self.is_open:
                return self._refuse()
            self.bitrate = None         # custom BTR timing: not a named rate
            return OK
        if line in ("O", "L"):
            if self.is_open:
                return self._refuse()
            self.is_open, self.listen_only = True, line == "L"
            return OK
        if line == "C":
            self.is_open = False
            return OK
        if line in IDENTITY_REPLIES:
            return IDENTITY_REPLIES[line]
        if c == "Z" and line in ("Z0", "Z1"):
            self.timestamps = line == "Z1"
            return OK
        if c in ("M", "m") and len(line) == 9:
            return OK
        return self._refuse()

    # -- unplug --------------------------------------------------------------------------------------
    def close(self) -> None:
        """Close the pty (the host's port errors out) and remove the link."""
        if self._closed:
            return
        with self._wlock:
            self._closed = True
        try:
            os.write(self._stop_w, b"x")
        except OSError:
            pass
        self._thread.join(2.0)
        for fd in (self.master, self._slave, self._stop_r, self._stop_w):
            try:
                os.close(fd)
            except OSError:
                pass
        if self.link is not None:
            try:
                if self.link.is_symlink() and os.readlink(self.link) == self.slave_name:
                    self.link.unlink()
            except OSError:
                pass

    def __enter__(self) -> SlcanAdapter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> Literal[False]:
        self.close()
        return False


# ----------------------------------------------------------------------------- host side

def buffered_slcan_bus(channel: str, bitrate: int = 500000, sleep_after_open: float = 0.05,
                       **kwargs: object) -> slcanBus:
    """python-can's slcan bus reading the serial line in chunks instead of one byte per call.

    python-can's ``slcanBus._read`` reads one byte per ``serial.read(1)`` (a system call and a
    select each), which caps a host at a few thousand frames/s of CPU. This subclass reads all
    waiting bytes at once, hands python-can the first complete line and queues the rest in the
    bus's own line queue (``_recv_internal`` takes queued lines first), so framing, parsing and
    errors stay python-can's. bench/bench_can.py compares both.

    With nothing waiting it waits for the first byte in one ``select`` on the port for the whole
    receive timeout: the serial port's own timeout (python-can's default 1 ms) would wake the
    reader a thousand times a second on a quiet bus.
    """
    from can.interfaces.slcan import slcanBus

    class BufferedSlcanBus(slcanBus):  # type: ignore[misc]  # python-can is in the baseline (no types): Any
        def _read(self, timeout: float | None) -> str | None:
            import serial
            deadline = serial.Timeout(timeout)
            port = self.serialPortOrig
            fd = getattr(port, "fd", None)       # a posix port (a pty, a tty); a URL port has none
            while True:
                try:
                    waiting = port.in_waiting
                    if not waiting and fd is not None and not select.select([fd], [], [], deadline.time_left())[0]:
                        return None
                    chunk = port.read(max(1, waiting))
                except (OSError, serial.SerialException) as err:
                    from can.exceptions import CanOperationError
                    raise CanOperationError(f"Could not read from serial device: {err}") from err
                if chunk:
                    self._buffer.extend(chunk)
                    lines: list[str] = []
                    start = 0
                    buf = self._buffer
                    for i, b in enumerate(buf):
                        if b == 0x0D or b == 0x07:          # CR ends a line, BEL is an error reply
                            lines.append(buf[start:i + 1].decode(errors="replace"))
                            start = i + 1
                    if lines:
                        del buf[:start]
                        for line in lines[1:]:
                            self._queue.put(line)
                        return lines[0]
                if deadline.expired():
                    return None

    return BufferedSlcanBus(channel=channel, bitrate=bitrate, sleep_after_open=sleep_after_open, **kwargs)
