"""Read rosbag2 bags (folder with metadata.yaml, or one .mcap file) record by record.

The reader walks each MCAP file from its start (it does not need the summary, so a
bag whose writer was killed reads up to its last complete chunk) and checks what
it reads: record framing against the file size, chunk CRCs, decompression. At the
first damaged or incomplete record it stops that file and keeps a
:class:`CorruptBagError` naming the file, the byte offset and the reason in
``reader.damage``; everything before the damage has been yielded. ``strict=True``
raises it instead, after the messages before it.

Decoding uses the installed message packages (``rclpy.serialization``); a message
whose type is not installed is skipped and its type listed in ``reader.unknown_types``.
"""
from __future__ import annotations

import re
import struct
import zlib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, BinaryIO

from gear_dynamics.io.bag.metadata import (
    METADATA_FILE,
    BagError,
    MetadataError,
    TopicInfo,
    YamlMap,
    log_span_ns,
    parse_qos_yaml,
    read_metadata,
    topics_from_metadata,
)
from gear_dynamics.io.bag.schema_layout import decode_by_definition, differs_from_installed, missing_fields
from gear_dynamics.io.ros_schema import interface_class

MAGIC = b"\x89MCAP0\r\n"
# MCAP opcodes (spec: foxglove/mcap docs/specification)
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_ATTACHMENT, OP_ATTACHMENT_INDEX = 0x07, 0x08, 0x09, 0x0A
OP_STATISTICS, OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 0x0B, 0x0C, 0x0D, 0x0E, 0x0F

# a deserialized message: an instance of its generated ROS class, or (a layout other than the installed
# one) rosbags' object with the recorded fields; the generated classes ship no types (the baseline)
RosMessage = Any


class BagReadError(BagError, OSError):
    """A bag or file could not be opened at all (missing, not MCAP)."""


class CorruptBagError(BagError, ValueError):
    """A damaged or incomplete record: ``file``, byte ``offset`` and ``reason``."""

    def __init__(self, file: str | Path, offset: int, reason: str, messages_before: int = 0):
        self.file = str(file)
        self.offset = int(offset)
        self.reason = reason
        self.messages_before = messages_before
        super().__init__(f"{self.file}: damaged at byte {self.offset}: {reason}")


@dataclass
class Schema:
    id: int
    name: str
    encoding: str
    data: bytes

    @cached_property
    def definition(self) -> str:
        """The ros2msg text, decoded once per schema record (every message of the schema shares it)."""
        return self.data.decode(errors="replace") if self.encoding == "ros2msg" else ""


@dataclass
class Channel:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


@dataclass
class BagMessage:
    topic: str
    type: str                 # pkg/msg/Type (schema name)
    data: bytes               # serialized (CDR) message
    log_time: int             # receive time, ns since the epoch
    publish_time: int         # send time, ns
    sequence: int = 0
    file: str = ""
    definition: str = ""      # the schema record's ros2msg text (what the recorder wrote)


@dataclass
class FileScan:
    """What one scan of a file found (recover and info use it)."""
    path: Path
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: list[tuple[str, dict[str, str]]] = field(default_factory=list)   # (name, map) of Metadata records
    damage: CorruptBagError | None = None
    has_footer: bool = False
    profile: str = ""


# -- low-level record parsing ----------------------------------------------------------------------
RecordItem = tuple[int, bytes]                  # (opcode, body) of one record
# one message as a file holds it: (channel, its schema, sequence, log time ns, publish time ns, data)
MessageRecord = tuple[Channel, Schema | None, int, int, int, bytes]


class _Buf:
    """Bounded little-endian reads from one record body; a short read is damage, not a crash."""
    __slots__ = ("b", "i")

    def __init__(self, b: bytes) -> None:
        self.b = b
        self.i = 0

    def take(self, n: int) -> bytes:
        if n < 0 or self.i + n > len(self.b):
            raise ValueError(f"field of {n} bytes runs past the end of its record")
        out = self.b[self.i:self.i + n]
        self.i += n
        return out

    def u16(self) -> int:
        value: int = struct.unpack("<H", self.take(2))[0]
        return value

    def u32(self) -> int:
        value: int = struct.unpack("<I", self.take(4))[0]
        return value

    def u64(self) -> int:
        value: int = struct.unpack("<Q", self.take(8))[0]
        return value

    def string(self) -> str:
        return self.take(self.u32()).decode("utf-8")

    def str_map(self) -> dict[str, str]:
        end = self.u32() + self.i
        out: dict[str, str] = {}
        while self.i < end:
            k = self.string()
            out[k] = self.string()
        return out


def _parse_schema(body: bytes) -> Schema:
    b = _Buf(body)
    sid = b.u16()
    name = b.string()
    enc = b.string()
    return Schema(sid, name, enc, b.take(b.u32()))


def _parse_channel(body: bytes) -> Channel:
    b = _Buf(body)
    cid = b.u16()
    sid = b.u16()
    topic = b.string()
    enc = b.string()
    return Channel(cid, sid, topic, enc, b.str_map())


def _parse_message(body: bytes) -> tuple[int, int, int, int, bytes]:
    if len(body) < 22:
        raise ValueError("message record shorter than its fixed fields")
    cid, seq, log_time, pub_time = struct.unpack_from("<HIQQ", body)
    return cid, seq, log_time, pub_time, body[22:]


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        try:
            from compression import zstd  # Python 3.14
            out: bytes = zstd.decompress(data)
            return out
        except ImportError:
            pass
        try:
            import zstandard
            out = zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
            return out
        except ImportError:
            from backports import zstd
            out = zstd.decompress(data)
            return out
    if compression == "lz4":
        import lz4.frame
        out = lz4.frame.decompress(data)
        return out
    raise ValueError(f"unsupported chunk compression {compression!r}")


def _chunk_records(body: bytes) -> list[RecordItem]:
    """(opcode, body) of each record inside a Chunk record; CRC and framing checked."""
    b = _Buf(body)
    b.u64()
    b.u64()                       # message start/end time
    size = b.u64()
    crc = b.u32()
    compression = b.string()
    data = b.take(b.u64())
    try:
        raw = _decompress(compression, data, size)
    except ValueError:
        raise
    except Exception as err:      # the codecs raise their own types on corrupt input
        raise ValueError(f"chunk does not decompress ({compression}): {err}") from None
    if len(raw) != size:
        raise ValueError(f"chunk holds {len(raw)} bytes, its header says {size}")
    if crc and zlib.crc32(raw) != crc:
        raise ValueError("chunk CRC mismatch (bytes changed)")
    out: list[RecordItem] = []
    i = 0
    while i < len(raw):
        if i + 9 > len(raw):
            raise ValueError("record header cut inside chunk")
        op, length = struct.unpack_from("<BQ", raw, i)
        if i + 9 + length > len(raw):
            raise ValueError(f"record of {length} bytes runs past the end of its chunk")
        out.append((op, raw[i + 9:i + 9 + length]))
        i += 9 + length
    return out


def _record_items(op: int, body: bytes) -> list[RecordItem]:
    """(opcode, body) of the records a top-level record holds: a chunk's records, the record itself
    where it carries content, none for the index and summary records (rebuilt from the content)."""
    if op == OP_CHUNK:
        return _chunk_records(body)
    if op in (OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_METADATA, OP_HEADER, OP_FOOTER):
        return [(op, body)]
    if op in (OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_ATTACHMENT, OP_ATTACHMENT_INDEX, OP_STATISTICS,
              OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END) or op >= 0x80:
        return []
    raise ValueError(f"unknown record opcode 0x{op:02x}")


def _apply_records(scan: FileScan, items: list[RecordItem]) -> list[MessageRecord]:
    """Enter schemas, channels, metadata, the header's profile and the footer into ``scan``; returns the
    messages as (channel, schema, sequence, log time, publish time, data). ValueError on a message whose
    channel was never declared."""
    msgs: list[MessageRecord] = []
    for iop, ibody in items:
        if iop == OP_SCHEMA:
            s = _parse_schema(ibody)
            scan.schemas[s.id] = s
        elif iop == OP_CHANNEL:
            c = _parse_channel(ibody)
            scan.channels[c.id] = c
        elif iop == OP_MESSAGE:
            cid, seq, lt, pt, data = _parse_message(ibody)
            ch = scan.channels.get(cid)
            if ch is None:
                raise ValueError(f"message on channel {cid}, which no channel record declared")
            msgs.append((ch, scan.schemas.get(ch.schema_id), seq, lt, pt, data))
        elif iop == OP_METADATA:
            b = _Buf(ibody)
            scan.metadata.append((b.string(), b.str_map()))
        elif iop == OP_HEADER:
            scan.profile = _Buf(ibody).string()
        elif iop == OP_FOOTER:
            scan.has_footer = True
    return msgs


def scan_file(path: str | Path, scan: FileScan | None = None, strict: bool = False) -> Iterator[MessageRecord]:
    """Yield the MessageRecord of each message of one MCAP file, in file order.

    Fills ``scan`` (schemas, channels, metadata records, damage, footer) as it goes.
    """
    path = Path(path)
    scan = scan if scan is not None else FileScan(path)
    try:
        f = open(path, "rb")
    except OSError as err:
        raise BagReadError(f"{path}: cannot open: {err.strerror or err}") from None
    with f:
        size = path.stat().st_size
        magic = f.read(8)
        if magic != MAGIC:
            scan.damage = CorruptBagError(path, 0, "not an MCAP file (bad magic)" if len(magic) == 8
                                          else "file shorter than the MCAP magic")
            if strict:
                raise scan.damage
            return
        yield from _scan_records(f, path, size, scan)
    if scan.damage is not None and strict:
        raise scan.damage


def _scan_records(f: BinaryIO, path: Path, size: int, scan: FileScan) -> Iterator[MessageRecord]:
    """The messages of the records after the magic, each record used once it parsed completely; the first
    damage (a missing footer, a truncated or unparsable record, bytes after the footer) goes into ``scan``
    and ends the scan."""
    count = 0
    offset = 8
    while True:
        if offset == size:
            scan.damage = CorruptBagError(path, offset, "ends without a footer (the writer did not close the "
                                          "file; `gear-dynamics bag recover` rebuilds it)", count)
            break
        head = f.read(9)
        if len(head) < 9:
            scan.damage = CorruptBagError(path, offset, "truncated inside a record header", count)
            break
        op, length = struct.unpack("<BQ", head)
        if offset + 9 + length > size:
            scan.damage = CorruptBagError(path, offset, f"record (opcode 0x{op:02x}) of {length} bytes runs past "
                                          f"the end of the file ({size} bytes): truncated", count)
            break
        body = f.read(length)
        try:
            msgs = _apply_records(scan, _record_items(op, body))
        except (ValueError, UnicodeDecodeError) as err:
            scan.damage = CorruptBagError(path, offset, str(err), count)
            break
        # A record is used only once it parsed completely: a damaged chunk yields nothing.
        for m in msgs:
            count += 1
            yield m
        offset += 9 + length
        if scan.has_footer:
            scan.damage = _trailing_magic_damage(path, f.read(len(MAGIC) + 1), offset, size, count)
            break


def _trailing_magic_damage(path: Path, tail: bytes, offset: int, size: int, count: int) -> CorruptBagError | None:
    """After the footer a file holds exactly the closing magic; a byte short (or more) is damage."""
    if tail == MAGIC and offset + len(MAGIC) == size:
        return None
    # ``tail``: up to one byte past the magic, so an appended file reads as the magic and a byte more
    left = f"{size - offset} bytes, the magic and more" if tail[:len(MAGIC)] == MAGIC else f"{size - offset} bytes"
    return CorruptBagError(path, offset, f"after the footer: {left} instead of the {len(MAGIC)}-byte closing "
                           "MCAP magic (the file was cut or appended to)", count)


def unreadable_damage(path: str | Path) -> CorruptBagError | None:
    """The damage of a file from which not one record can be used (not MCAP, cut inside the magic or its
    first records), else None. Reads only up to the first message."""
    scan = FileScan(Path(path))
    for _ in scan_file(path, scan):
        return None
    if scan.damage is not None and not (scan.schemas or scan.channels or scan.metadata):
        return scan.damage
    return None


def _statistics_span_ns(path: Path) -> tuple[int, int] | None:
    """A file's (message_start_time, message_end_time) from its summary's Statistics record, or None
    (no summary, no statistics, no message, or damage: the summary is optional in MCAP)."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    try:
        with open(path, "rb") as f:
            stats = getattr(make_reader(f).get_summary(), "statistics", None)
    except (McapError, OSError, ValueError, struct.error, EOFError):
        return None
    if stats is None or stats.message_count == 0:
        return None
    return stats.message_start_time, stats.message_end_time


# -- decoding ---------------------------------------------------------------------------------------
message_class = interface_class     # the installed class of pkg/msg/Type, or None


def decode(msg: BagMessage) -> RosMessage | None:
    """The deserialized message, or None if its type is not installed. A message whose recorded layout
    differs from the installed type's is decoded by its own schema (``schema_layout``)."""
    cls = message_class(msg.type)
    if cls is None:
        return None
    if msg.definition and differs_from_installed(msg.type, msg.definition):
        return decode_by_definition(msg.data, msg.type, msg.definition)
    from rclpy.serialization import deserialize_message
    return deserialize_message(msg.data, cls)


def _definition(schema: Schema | None) -> str:
    return "" if schema is None else schema.definition


# -- bags -------------------------------------------------------------------------------------------
def _file_index(p: Path) -> tuple[int, str]:
    m = re.search(r"_(\d+)\.mcap$", p.name)
    return (int(m.group(1)) if m else -1, p.name)


class BagReader:
    """A bag folder (metadata.yaml + .mcap files) or a single .mcap file."""

    def __init__(self, path: str | Path, strict: bool = False) -> None:
        self.path = Path(path)
        self.strict = strict
        self.damage: list[CorruptBagError] = []
        self.unknown_types: dict[str, int] = {}
        self.older_layouts: dict[str, str] = {}      # type -> the bag's definition, where it differs
        self.metadata: YamlMap | None = None
        if self.path.is_dir():
            meta = self.path / METADATA_FILE
            if meta.exists():
                self.metadata = read_metadata(self.path)
                rel = (self.metadata.get("relative_file_paths")
                       or [f.get("path") for f in self.metadata.get("files") or []])
                self.files = [self.path / r for r in rel if r]
                missing = [str(p) for p in self.files if not p.exists()]
                if missing:
                    raise MetadataError(f"{meta}: lists files that are missing: {', '.join(missing)}")
                bad = [p.name for p in self.files if p.suffix != ".mcap"]
                if bad or self.metadata.get("storage_identifier", "mcap") != "mcap":
                    raise BagReadError(f"{meta}: storage {self.metadata.get('storage_identifier')!r} "
                                       f"({', '.join(bad) or 'no files'}): only mcap bags are supported")
            else:
                self.files = sorted(self.path.glob("*.mcap"), key=_file_index)
            if not self.files:
                raise BagReadError(f"{self.path}: no .mcap files in the bag folder")
        elif self.path.is_file():
            self.files = [self.path]
        else:
            raise BagReadError(f"{self.path}: no such bag (folder or .mcap file)")
        self.scans: list[FileScan] = []

    def log_span_ns(self) -> tuple[int, int] | None:
        """(first, last) message log time in ns: metadata.yaml's, else (a lone .mcap, a folder without
        metadata) the files' MCAP statistics records; None when neither says (a file cut before its
        summary, which is then read to its damage as it is)."""
        span = log_span_ns(self.metadata)
        if span is not None or self.metadata is not None:
            return span
        spans = [s for s in map(_statistics_span_ns, self.files) if s is not None]
        if len(spans) < len(self.files):         # a file without statistics: the span is not known
            return None
        return min(s[0] for s in spans), max(s[1] for s in spans)

    def check_readable(self) -> None:
        """BagReadError when no file of the bag holds one usable record (random bytes, a file cut to a
        few bytes, a text file named .mcap): such a bag is bad input, not a damaged bag to read up to
        the damage."""
        damage = [unreadable_damage(p) for p in self.files]
        if all(d is not None for d in damage):
            raise BagReadError(f"{self.path}: nothing readable in the bag: " + "; ".join(str(d) for d in damage))

    def topics(self) -> dict[str, TopicInfo]:
        """Topics by name: from metadata.yaml when there is one, else from the files' channels."""
        if self.metadata is not None:
            return {t.name: t for t in topics_from_metadata(self.metadata)}
        out: dict[str, TopicInfo] = {}
        for path in self.files:
            scan = FileScan(path)
            for _ in scan_file(path, scan):
                pass
            for ch in scan.channels.values():
                if ch.topic not in out:
                    schema = scan.schemas.get(ch.schema_id)
                    out[ch.topic] = TopicInfo(ch.topic, schema.name if schema else "", ch.message_encoding,
                                              parse_qos_yaml(ch.metadata.get("offered_qos_profiles", "")),
                                              ch.metadata.get("topic_type_hash", ""))
        return out

    def messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None,
                 end_ns: int | None = None) -> Iterator[BagMessage]:
        """Every message (BagMessage), file after file, in file (= log time) order."""
        wanted = set(topics) if topics else None
        self.damage = []
        self.scans = []
        for path in self.files:
            scan = FileScan(path)
            self.scans.append(scan)
            try:
                for ch, schema, seq, lt, pt, data in scan_file(path, scan, strict=self.strict):
                    if wanted is not None and ch.topic not in wanted:
                        continue
                    if (start_ns is not None and lt < start_ns) or (end_ns is not None and lt > end_ns):
                        continue
                    yield BagMessage(ch.topic, schema.name if schema else "", data, lt, pt, seq, str(path),
                                     _definition(schema))
            finally:
                if scan.damage is not None:
                    self.damage.append(scan.damage)

    def decoded(self, topics: Iterable[str] | None = None, start_ns: int | None = None,
                end_ns: int | None = None) -> Iterator[tuple[BagMessage, RosMessage]]:
        """(BagMessage, message object) for every message whose type is installed."""
        for m in self.messages(topics, start_ns, end_ns):
            obj = decode(m)
            if obj is None:
                self.unknown_types[m.type] = self.unknown_types.get(m.type, 0) + 1
                continue
            if m.definition and differs_from_installed(m.type, m.definition):
                self.older_layouts.setdefault(m.type, m.definition)
            yield m, obj

    def older_layouts_warning(self) -> str | None:
        """One line naming each type the bag records in another layout than the installed one."""
        if not self.older_layouts:
            return None
        parts = []
        for t, definition in sorted(self.older_layouts.items()):
            missing = missing_fields(t, definition)
            parts.append(f"{t} (without {', '.join(missing)})" if missing else t)
        return (f"{self.path}: recorded in another layout than the installed type, read by the bag's own "
                f"schema: {'; '.join(parts)}")

    def unknown_types_warning(self) -> str | None:
        if not self.unknown_types:
            return None
        listed = ", ".join(f"{t} ({n} messages)" for t, n in sorted(self.unknown_types.items()))
        return f"{self.path}: skipped messages of types not installed here: {listed}"


def damage_report(damage: list[CorruptBagError]) -> list[str]:
    """One line per damaged file, for the CLI."""
    return [f"{d}; the {d.messages_before} messages before it are used" for d in damage]


__all__ = ["BagMessage", "BagReadError", "BagReader", "CorruptBagError", "FileScan", "decode", "message_class",
           "scan_file", "damage_report"]
