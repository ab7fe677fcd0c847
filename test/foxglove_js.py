"""Foxglove's own decoders, run under node from the tests (test/js/, installed by tools/setup.sh).

The Foxglove and Lichtblick apps read MCAP with ``@mcap/core``, parse ros2msg schemas with
``@foxglove/rosmsg`` and decode CDR with ``@foxglove/rosmsg2-serialization``; they talk to a
live server with ``@foxglove/ws-protocol``. These helpers run the scripts in test/js/ that use
exactly those packages (versions pinned by test/js/package-lock.json) and hand back what they
decoded as plain Python values (the scripts' plain.mjs: typed arrays as lists, NaN and
infinities as floats), for comparison with what rosbags decodes from the same stored schemas.
"""
from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

JS = Path(__file__).resolve().parent / "js"


def node() -> str:
    """The node executable, after checking that tools/setup.sh installed the packages."""
    exe = shutil.which("node")
    assert exe, "node is not on PATH (tools/setup.sh installs Debian's nodejs when it is missing)"
    assert (JS / "node_modules" / ".package-lock.json").is_file(), \
        "test/js/node_modules missing: run `bash tools/setup.sh` (it runs npm ci there)"
    return exe


def decode_bag(files, out: Path, timeout: float = 600) -> tuple[dict, list]:
    """Decode MCAP ``files`` with Foxglove's libraries: (summary, [record]) in file and log-time order.

    ``summary`` is {messages, decoded, failed, errors: {"topic: error": count}}; each record is
    {topic, log_time (int ns), publish_time, sequence, message (plain dict)}.
    """
    proc = subprocess.run([node(), str(JS / "decode_bag.mjs"), str(out), *map(str, files)],
                          capture_output=True, text=True, timeout=timeout, cwd=JS)
    assert proc.returncode in (0, 3), f"decode_bag.mjs failed ({proc.returncode}): {proc.stderr}"
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    records = []
    with open(out) as fh:
        for line in fh:
            rec = json.loads(line)
            rec["log_time"] = int(rec["log_time"])
            records.append(rec)
    return summary, records


def live_client(url: str, topics, *, subprotocol: str = "foxglove.sdk.v1", seconds: float = 20.0,
                min_per_topic: int = 3) -> tuple[int, dict]:
    """A FoxgloveClient on ``url``: (exit code, report) after ``min_per_topic`` decoded messages per topic."""
    proc = subprocess.run([node(), str(JS / "live_client.mjs"), url, subprotocol, str(seconds), str(min_per_topic),
                           *topics], capture_output=True, text=True, timeout=seconds + 30, cwd=JS)
    assert proc.returncode in (0, 3), f"live_client.mjs failed ({proc.returncode}): {proc.stderr}"
    return proc.returncode, json.loads(proc.stdout.strip().splitlines()[-1])


def python_decoded(bag: Path) -> list:
    """[(topic, log_time, plain message)] of a bag decoded by rosbags from the schemas stored in it
    (not from the installed types: a bag recorded before a message gained fields still decodes)."""
    from rosbags.highlevel import AnyReader
    out = []
    with AnyReader([Path(bag)]) as reader:
        for conn, log_time, raw in reader.messages():
            out.append((conn.topic, log_time, plain_rosbags(reader.deserialize(raw, conn.msgtype))))
    return out


def plain_rosbags(v):
    """A rosbags message (dataclasses, numpy arrays) as nested plain values, like plain.mjs writes them."""
    import dataclasses

    import numpy as np
    if dataclasses.is_dataclass(v):
        return {f.name: plain_rosbags(getattr(v, f.name)) for f in dataclasses.fields(v) if f.name != "__msgtype__"}
    if isinstance(v, np.ndarray):
        return [x.item() for x in v]
    if isinstance(v, (list, tuple)):
        return [plain_rosbags(x) for x in v]
    if isinstance(v, (bytes, bytearray)):
        return list(v)
    return v.item() if isinstance(v, np.generic) else v


def assert_same_as_python(records: list, bag: Path) -> int:
    """Every Foxglove-decoded record equals rosbags' decode of the same message; returns the count."""
    from test_bag_support import same
    expected = python_decoded(bag)
    key = lambda r: (r[0], r[1])  # noqa: E731  (log-time order differs from file order across topics)
    got = sorted(((r["topic"], r["log_time"], r["message"]) for r in records), key=key)
    expected.sort(key=key)
    assert len(got) == len(expected), (len(got), len(expected))
    for g, e in zip(got, expected):
        assert g[:2] == e[:2], (g[:2], e[:2])
        assert same(_floats(e[2]), _floats(g[2])), f"{g[0]} at {g[1]}: Foxglove {g[2]} != rosbags {e[2]}"
    return len(got)


def _floats(v):
    """Numbers as floats (JSON writes a float64 0.0 as 0), so values compare, not their spelling; constants
    left out (one decoder lists a type's byte constants with the fields: ROS 2 field names are lower case,
    constants upper case)."""
    if isinstance(v, dict):
        return {k: _floats(x) for k, x in v.items() if k == k.lower()}
    if isinstance(v, list):
        return [_floats(x) for x in v]
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return float(v)
    return v
