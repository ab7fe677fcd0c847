"""What a bag keeps of each message, and what the reader refuses to guess.

Sequence numbers are MCAP's uint32 (70000 and 2^32 + 5 come back as 70000 and 5, not cut to 16
bits); a recovered bag holds the original's log times, publish times, sequence numbers and bytes
(not the publish time as the log time); the files of a split bag without metadata.yaml are read in
their index order (bag_2 before bag_10), so the log times never go back; and a record that claims
more bytes than its chunk holds is reported as damage instead of being read cut short.
"""
import shutil
import struct

import pytest

from gear_dynamics.io.bag import recover_bag
from gear_dynamics.io.bag.reader import BagReader, FileScan, scan_file
from gear_dynamics.io.bag.writer import BagWriter

TOPIC, TYPE = "/probe", "std_msgs/msg/String"


def write_bag(path, messages, **kw):
    """messages: (log ns, publish ns, sequence, bytes)."""
    with BagWriter(path, **kw) as bag:
        bag.add_topic(TOPIC, TYPE, definition="string data", type_hash="")
        for lt, pt, seq, data in messages:
            bag.write(TOPIC, data, lt, publish_time_ns=pt, sequence=seq)


def read_back(path):
    return [(m.log_time, m.publish_time, m.sequence, m.data) for m in BagReader(path).messages()]


def test_sequence_numbers_are_kept_as_32_bit(tmp_path):
    write_bag(tmp_path / "b", [(1000, 900, 70000, b"a"), (2000, 1900, 2 ** 32 + 5, b"b"), (3000, 2900, 65535, b"c")])
    assert [s for _, _, s, _ in read_back(tmp_path / "b")] == [70000, 5, 65535]


def test_a_recovered_bag_holds_the_original_times_sequences_and_bytes(tmp_path):
    sent = [(1_000_000 * k + 17, 1_000_000 * k - 333_000, 65530 + k, bytes([k % 256]) * (k % 7 + 1))
            for k in range(1, 3001)]
    write_bag(tmp_path / "b", sent, chunk_size=4096)
    (f,) = sorted((tmp_path / "b").glob("*.mcap"))
    data = f.read_bytes()
    f.write_bytes(data[:len(data) * 2 // 3])         # the writer was killed: no summary, no footer
    (tmp_path / "b" / "metadata.yaml").unlink()
    res = recover_bag(tmp_path / "b")
    got = read_back(tmp_path / "b")
    assert res.files[0].rewritten and 1000 < len(got) < len(sent)
    assert got == sent[:len(got)]                    # log time, publish time, sequence and bytes as written
    meta = BagReader(tmp_path / "b").metadata
    assert meta["message_count"] == len(got)
    (entry,) = meta["files"]                          # the file's span in log time, not in publish time
    assert entry["starting_time"]["nanoseconds_since_epoch"] == got[0][0]
    assert entry["duration"]["nanoseconds"] == got[-1][0] - got[0][0]


def test_split_files_without_metadata_are_read_in_index_order(tmp_path):
    sent = [(10_000_000 * k, 10_000_000 * k, k, b"x") for k in range(24)]
    write_bag(tmp_path / "b", sent, max_file_duration=0.015)
    files = sorted((tmp_path / "b").glob("*.mcap"))
    assert len(files) >= 11                          # bag_10.mcap sorts before bag_2.mcap as text
    (tmp_path / "b" / "metadata.yaml").unlink()
    got = read_back(tmp_path / "b")
    assert [lt for lt, *_ in got] == [lt for lt, *_ in sent]


def _chunk(data: bytes):
    """Offset of the first Chunk record's body and its length (top-level records after the magic)."""
    i = 8
    while i < len(data):
        op, length = struct.unpack_from("<BQ", data, i)
        if op == 0x06:
            return i + 9, length
        i += 9 + length
    raise AssertionError("no chunk")


def test_a_record_longer_than_its_chunk_is_damage_not_a_short_message(tmp_path):
    write_bag(tmp_path / "b", [(1000 * k, 1000 * k, k, b"payload-%d" % k) for k in range(1, 6)])
    (f,) = sorted((tmp_path / "b").glob("*.mcap"))
    data = bytearray(f.read_bytes())
    body, _ = _chunk(bytes(data))
    struct.pack_into("<I", data, body + 24, 0)             # CRC 0: not computed (the spec's 'no CRC')
    n = struct.unpack_from("<I", data, body + 28)[0]       # compression name (empty: uncompressed)
    assert n == 0
    records = body + 32 + 8
    size = struct.unpack_from("<Q", data, body + 32)[0]
    i, last = records, None
    while i < records + size:                              # the last record of the chunk (a message)
        last = i
        i += 9 + struct.unpack_from("<Q", data, i + 1)[0]
    length = struct.unpack_from("<Q", data, last + 1)[0]
    struct.pack_into("<Q", data, last + 1, length + 1)     # one byte more than the chunk holds
    shutil.rmtree(tmp_path / "b")
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    scan = FileScan(bad)
    got = list(scan_file(bad, scan))
    assert scan.damage is not None and "runs past the end of its chunk" in str(scan.damage)
    assert [m[5] for m in got if m[5].startswith(b"payload-5")] == []      # never read cut short


def test_an_empty_private_record_ending_a_chunk_is_skipped_not_damage(tmp_path):
    """MCAP leaves opcodes 0x80-0xff to applications, and a reader skips records it does not know. One
    with an empty body as a chunk's last 9 bytes is a whole record, not a record header cut short."""
    f = _two_messages_and_after_them_in_their_chunk(tmp_path, struct.pack("<BQ", 0x80, 0))
    scan = FileScan(f)
    assert [m[5] for m in scan_file(f, scan)] == [b"a", b"b"] and scan.damage is None


def _two_messages_and_after_them_in_their_chunk(tmp_path, extra: bytes):
    """A one-chunk file of messages b"a", b"b" with ``extra`` appended to its chunk's records."""
    write_bag(tmp_path / "b", [(1000, 1000, 1, b"a"), (2000, 2000, 2, b"b")])
    (f,) = sorted((tmp_path / "b").glob("*.mcap"))
    data = bytearray(f.read_bytes())
    body, length = _chunk(bytes(data))
    size = struct.unpack_from("<Q", data, body + 32)[0]    # the records (uncompressed: no name)
    assert struct.unpack_from("<I", data, body + 28)[0] == 0 and body + 40 + size == body + length
    data[body + length:body + length] = extra
    struct.pack_into("<Q", data, body - 8, length + len(extra))     # the chunk record's length
    struct.pack_into("<QI", data, body + 16, size + len(extra), 0)  # uncompressed size; CRC 0 (not computed)
    struct.pack_into("<Q", data, body + 32, size + len(extra))
    f.write_bytes(bytes(data))
    return f


@pytest.mark.parametrize(("extra", "damage"), [
    (struct.pack("<BQ", 0x05, 12) + bytes(12), "message record shorter than its fixed fields"),
    (bytes(8), "record header cut inside chunk")], ids=["short-message", "cut-header"])
def test_a_chunk_ending_in_a_short_message_record_or_a_cut_record_header_is_damage(tmp_path, extra, damage):
    """A message record needs its 22 bytes of channel, sequence and times; a record header, 9 bytes. Short
    ones are the chunk's damage (none of its messages used), not a struct error escaping the reader."""
    f = _two_messages_and_after_them_in_their_chunk(tmp_path, extra)
    scan = FileScan(f)
    assert list(scan_file(f, scan)) == [] and damage in str(scan.damage)


@pytest.mark.parametrize("junk", [b"# not a bag\n" * 4, b"\x89MCA"], ids=["text", "cut-in-magic"])
def test_a_split_bags_file_that_is_not_mcap_is_damage_with_none_of_its_messages_used(tmp_path, junk):
    from gear_dynamics.io.bag.reader import damage_report
    sent = [(10_000_000 * k, 10_000_000 * k, k, b"x%d" % k) for k in range(6)]
    write_bag(tmp_path / "b", sent, max_file_duration=0.025)
    files = sorted((tmp_path / "b").glob("*.mcap"), key=lambda p: int(p.stem.rsplit("_", 1)[1]))
    assert len(files) >= 2
    files[-1].write_bytes(junk)                           # a text file, or one cut inside the magic
    reader = BagReader(tmp_path / "b")
    got = [m.data for m in reader.messages()]
    assert 0 < len(got) < len(sent) and got == [d for *_, d in sent[:len(got)]]
    (d,) = reader.damage
    assert d.file == str(files[-1]) and d.offset == 0 and d.messages_before == 0
    assert damage_report(reader.damage)[0].endswith("; the 0 messages before it are used")


def test_a_file_cut_just_after_a_whole_chunk_yields_the_chunk_and_lacks_only_its_footer(tmp_path):
    """The writer killed between two records: the last record ends on the file's last byte. It is
    whole, so its messages are read; what is missing is the footer, not part of the record."""
    write_bag(tmp_path / "b", [(1000 * k, 1000 * k, k, b"m%d" % k) for k in range(1, 6)])
    (f,) = sorted((tmp_path / "b").glob("*.mcap"))
    body, length = _chunk(f.read_bytes())
    f.write_bytes(f.read_bytes()[:body + length])
    scan = FileScan(f)
    assert [m[5] for m in scan_file(f, scan)] == [b"m1", b"m2", b"m3", b"m4", b"m5"]
    assert scan.damage.offset == body + length and "ends without a footer" in scan.damage.reason


def test_the_damage_after_the_footer_says_what_is_there(tmp_path):
    """Cut by a byte, the closing magic is short; appended to, the magic is there and more after it."""
    write_bag(tmp_path / "b", [(1000, 1000, 1, b"a")])
    (f,) = sorted((tmp_path / "b").glob("*.mcap"))
    data = f.read_bytes()
    for name, body, told in (("cut", data[:-1], "7 bytes instead of the 8-byte closing MCAP magic"),
                             ("appended", data + b"extra", "13 bytes, the magic and more instead of the 8-byte")):
        (tmp_path / f"{name}.mcap").write_bytes(body)
        reader = BagReader(tmp_path / f"{name}.mcap")
        assert [m.data for m in reader.messages()] == [b"a"]
        assert len(reader.damage) == 1 and told in str(reader.damage[0]), (name, reader.damage)


@pytest.mark.parametrize("cut", [1, 5])
def test_a_file_cut_at_its_closing_magic_is_damaged(tmp_path, cut):
    write_bag(tmp_path / "b", [(1000, 1000, 1, b"a")])
    (f,) = sorted((tmp_path / "b").glob("*.mcap"))
    f.write_bytes(f.read_bytes()[:-cut])
    scan = FileScan(f)
    assert [m[5] for m in scan_file(f, scan)] == [b"a"]
    assert scan.damage is not None and "closing" in str(scan.damage)


def test_a_topic_added_twice_is_one_topic_and_closing_twice_is_harmless(tmp_path):
    with BagWriter(tmp_path / "b") as bag:
        for _ in range(2):
            bag.add_topic(TOPIC, TYPE, definition="string data", type_hash="")
        bag.write(TOPIC, b"a", 1000)
        bag.close()
        bag.close()
    r = BagReader(tmp_path / "b")
    assert list(r.topics()) == [TOPIC] and r.topics()[TOPIC].message_count == 1
    assert len({m.topic for m in r.messages()}) == 1
    (f,) = sorted((tmp_path / "b").glob("*.mcap"))
    scan = FileScan(f)
    list(scan_file(f, scan))
    assert len(scan.channels) == 1                  # one MCAP channel, not one per add_topic call


def _payload_offset(data: bytes, payload: bytes) -> int:
    i = data.find(payload)
    assert i > 0
    return i


def test_a_changed_byte_inside_a_chunk_is_a_crc_mismatch(tmp_path):
    write_bag(tmp_path / "b", [(1000 * k, 1000 * k, k, b"payload-%d" % k) for k in range(1, 6)])
    (f,) = sorted((tmp_path / "b").glob("*.mcap"))
    data = bytearray(f.read_bytes())
    data[_payload_offset(bytes(data), b"payload-3")] ^= 0x01             # 'p' -> 'q', framing intact
    f.write_bytes(bytes(data))
    scan = FileScan(f)
    got = [m[5] for m in scan_file(f, scan)]
    assert scan.damage is not None and "CRC mismatch" in str(scan.damage)
    assert b"qayload-3" not in got


@pytest.mark.parametrize("compression", ["zstd", "none"])
def test_recover_keeps_the_chunk_compression_and_takes_a_single_file(tmp_path, compression):
    from gear_dynamics.io.bag.recover import chunk_compression
    sent = [(1_000_000 * k, 1_000_000 * k, k, b"x" * 50) for k in range(1, 2001)]
    write_bag(tmp_path / "b", sent, compression=compression, chunk_size=4096)
    (f,) = sorted((tmp_path / "b").glob("*.mcap"))
    f.write_bytes(f.read_bytes()[:f.stat().st_size // 2])
    res = recover_bag(f)                                     # the .mcap file itself, not its folder
    assert res.path == tmp_path / "b" and res.files[0].rewritten
    assert chunk_compression(f) == ("zstd" if compression == "zstd" else "")
    got = read_back(tmp_path / "b")
    assert got == sent[:len(got)] and len(got) > 100


def test_a_size_limited_bag_starts_a_file_per_message_and_leaves_no_empty_file(tmp_path):
    write_bag(tmp_path / "b", [(1000 * k, 1000 * k, k, b"m%d" % k) for k in range(1, 4)], max_file_size=1)
    r = BagReader(tmp_path / "b")
    counts = [f["message_count"] for f in r.metadata["files"]]
    assert counts == [1, 1, 1]
    assert [m.data for m in r.messages()] == [b"m1", b"m2", b"m3"]


def test_recover_counts_each_topic_and_refuses_a_folder_without_mcap_files(tmp_path):
    from gear_dynamics.io.bag.recover import RecoverError
    sent = [(1_000_000 * k, 1_000_000 * k, k, b"y" * 20) for k in range(1, 1001)]
    write_bag(tmp_path / "b", sent, chunk_size=2048)
    (f,) = sorted((tmp_path / "b").glob("*.mcap"))
    f.write_bytes(f.read_bytes()[:f.stat().st_size * 3 // 4])
    recover_bag(tmp_path / "b")
    n = len(read_back(tmp_path / "b"))
    assert BagReader(tmp_path / "b").topics()[TOPIC].message_count == n > 100
    (tmp_path / "empty").mkdir()
    with pytest.raises(RecoverError, match="no .mcap files"):
        recover_bag(tmp_path / "empty")


def test_a_message_written_without_a_sequence_has_sequence_0_and_a_closed_bag_takes_no_more(tmp_path):
    from gear_dynamics.io.bag.writer import BagWriteError
    with BagWriter(tmp_path / "b") as bag:
        bag.add_topic(TOPIC, TYPE, definition="string data", type_hash="")
        bag.write(TOPIC, b"a", 1000)
    with pytest.raises(BagWriteError, match="write after close"):
        bag.write(TOPIC, b"b", 2000)
    assert read_back(tmp_path / "b") == [(1000, 1000, 0, b"a")]     # publish time = log time, sequence 0


def test_a_message_on_a_topic_never_added_is_refused_and_leaves_the_bag_as_it_was(tmp_path):
    from gear_dynamics.io.bag.writer import BagWriteError
    with BagWriter(tmp_path / "b") as bag:
        bag.add_topic(TOPIC, TYPE, definition="string data", type_hash="")
        bag.write(TOPIC, b"a", 1000)
        with pytest.raises(BagWriteError, match="topic /other was not added"):
            bag.write("/other", b"x", 1500)
        bag.write(TOPIC, b"b", 2000)
        assert bag.message_count == 2
    assert [d for *_, d in read_back(tmp_path / "b")] == [b"a", b"b"]
    assert BagReader(tmp_path / "b").metadata["message_count"] == 2


def _cut_foreign_mcap(path):
    """An MCAP file as another tool writes it (zstd chunks, a String topic, a schemaless JSON topic and a metadata
    record between the messages), its writer killed before the summary: cut after the last message."""
    from mcap.writer import Writer
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=1024)
        w.start(profile="ros2", library="test")
        sid = w.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
        typed = w.register_channel("/typed", "cdr", sid)
        loose = w.register_channel("/loose", "json", 0)
        w.add_metadata("rig", {"serial": "A7"})
        for k in range(1, 301):
            w.add_message(typed, 1000 * k, b"t%d" % k, 1000 * k, k)
            w.add_message(loose, 1000 * k, b'{"k": %d}' % k, 1000 * k, k)
        size = f.tell()
        w.finish()
    path.write_bytes(path.read_bytes()[:size - 100])


def test_recover_keeps_a_schemaless_channel_and_the_files_own_metadata_records(tmp_path):
    from gear_dynamics.io.bag.recover import chunk_compression
    f = tmp_path / "b" / "b_0.mcap"
    f.parent.mkdir()
    _cut_foreign_mcap(f)
    recover_bag(f)
    scan = FileScan(f)
    got = list(scan_file(f, scan))
    assert scan.damage is None and len(got) > 400
    schemas = {c.topic: c.schema_id for c in scan.channels.values()}
    assert schemas["/loose"] == 0 and scan.schemas[schemas["/typed"]].name == "std_msgs/msg/String"
    assert [name for name, _ in scan.metadata].count("rosbag2") == 1
    assert ("rig", {"serial": "A7"}) in scan.metadata
    assert chunk_compression(f) == "zstd"                   # the mcap library's default, kept


def test_the_chunk_compression_of_a_file_without_chunks_is_none(tmp_path):
    from mcap.writer import Writer

    from gear_dynamics.io.bag.recover import chunk_compression
    f = tmp_path / "flat.mcap"
    with open(f, "wb") as out:
        w = Writer(out, use_chunking=False)
        w.start(profile="ros2", library="test")
        w.add_message(w.register_channel("/loose", "json", 0), 1000, b"{}", 1000, 1)
        w.finish()
    assert chunk_compression(f) == ""


def test_bytes_written_grows_with_the_files_and_is_their_size_once_closed(tmp_path):
    bag = BagWriter(tmp_path / "b", max_file_duration=0.01, chunk_size=1024)
    bag.add_topic(TOPIC, TYPE, definition="string data", type_hash="")
    sizes = []
    for k in range(40):
        bag.write(TOPIC, b"z" * 200, 1_000_000 * k)
        sizes.append(bag.bytes_written())
    assert sizes == sorted(sizes) and sizes[-1] > 4000                   # never backwards, chunks on disk
    bag.close()
    files = sorted((tmp_path / "b").glob("*.mcap"))
    assert len(files) == 4 and bag.bytes_written() == sum(f.stat().st_size for f in files) > sizes[-1]


def _recoverable(bag_folder, tmp_path):
    """Messages a recover finds in a copy of the bag's open file now (as if the recorder died here)."""
    (f,) = sorted(bag_folder.glob("*.mcap"))
    copy = tmp_path / "copy" / f.name
    shutil.rmtree(copy.parent, ignore_errors=True)
    copy.parent.mkdir()
    shutil.copy(f, copy)
    return recover_bag(copy).files[0].messages


def test_a_message_older_than_the_flush_period_is_on_disk(tmp_path):
    import time
    bag = BagWriter(tmp_path / "b", flush_period=0.3)
    bag.add_topic(TOPIC, TYPE, definition="string data", type_hash="")
    t0 = time.monotonic()
    bag.write(TOPIC, b"a", 1000)
    bag.flush_if_due()
    if time.monotonic() - t0 < 0.3:                      # (a machine too slow for 0.3 s proves nothing here)
        assert _recoverable(tmp_path / "b", tmp_path) == 0       # in the chunk being built: not yet on disk
    time.sleep(0.35)                                      # the flush period itself passing, nothing awaited
    bag.flush_if_due()
    assert _recoverable(tmp_path / "b", tmp_path) == 1
    bag.write(TOPIC, b"b", 2000)
    time.sleep(0.35)                                      # the flush period passing again
    bag.write(TOPIC, b"c", 3000)                          # a write after the period flushes by itself
    assert _recoverable(tmp_path / "b", tmp_path) == 3
    bag.close()
    bag.flush()                                           # a timer firing after close: harmless
    assert [m.data for m in BagReader(tmp_path / "b").messages()] == [b"a", b"b", b"c"]


def test_by_default_a_message_is_on_disk_half_a_second_after_it_was_written(tmp_path):
    """The writer's default flush period is the recorder's SIGKILL loss bound, 0.5 s (docs/bags.md)."""
    import time
    bag = BagWriter(tmp_path / "b")
    bag.add_topic(TOPIC, TYPE, definition="string data", type_hash="")
    t0 = time.monotonic()
    bag.write(TOPIC, b"a", 1000)
    time.sleep(0.3)                                      # less than the default period passing
    bag.flush_if_due()
    if time.monotonic() - t0 < 0.45:                     # (a machine too slow for this proves nothing here)
        assert _recoverable(tmp_path / "b", tmp_path) == 0
    time.sleep(max(0.0, 0.52 - (time.monotonic() - t0)))  # and on past the default 0.5 s
    bag.flush_if_due()
    assert _recoverable(tmp_path / "b", tmp_path) == 1
    bag.close()


@pytest.mark.parametrize("extra, files", [(0, 2), (1, 1)])
def test_a_file_that_has_reached_max_file_size_is_split_before_the_next_message(tmp_path, extra, files):
    """As rosbag2's writer (split once the file size >= max_bagfile_size): a file exactly at the limit
    gets no more messages, one a byte short of it does."""
    def record(path, max_file_size=0):
        with BagWriter(path, max_file_size=max_file_size) as bag:
            bag.add_topic(TOPIC, TYPE, definition="string data", type_hash="")
            bag.write(TOPIC, b"a", 1000)
            bag.flush()                                  # the first message's chunk on disk
            size = bag.bytes_written()
            bag.write(TOPIC, b"b", 2000)
        return size
    size = record(tmp_path / "probe")
    assert record(tmp_path / "b", size + extra) == size
    assert len(list((tmp_path / "b").glob("*.mcap"))) == files
    assert [m.data for m in BagReader(tmp_path / "b").messages()] == [b"a", b"b"]


def test_an_attachment_record_is_skipped_not_damage(tmp_path):
    from mcap.writer import Writer
    f = tmp_path / "att.mcap"
    with open(f, "wb") as out:
        w = Writer(out)
        w.start(profile="ros2", library="test")
        w.add_attachment(1000, 1000, "calibration.yaml", "text/yaml", b"k: 1\n")
        w.add_message(w.register_channel("/loose", "json", 0), 2000, b"{}", 2000, 1)
        w.finish()
    scan = FileScan(f)
    assert [m[5] for m in scan_file(f, scan)] == [b"{}"] and scan.damage is None


def test_a_strict_scan_raises_the_damage_after_yielding_what_came_before_it(tmp_path):
    from gear_dynamics.io.bag.reader import CorruptBagError
    write_bag(tmp_path / "b", [(1000, 1000, 1, b"a")])
    (f,) = sorted((tmp_path / "b").glob("*.mcap"))
    f.write_bytes(f.read_bytes()[:-1])                    # one byte of the closing magic missing
    got = []
    with pytest.raises(CorruptBagError, match="closing"):
        for m in scan_file(f, FileScan(f), strict=True):
            got.append(m[5])
    assert got == [b"a"]
