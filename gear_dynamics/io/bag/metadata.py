"""rosbag2 bag metadata: ``metadata.yaml`` (version 9, as Jazzy writes it) and QoS profiles.

A bag is a folder holding ``metadata.yaml`` and ``NAME_0.mcap``, ``NAME_1.mcap``, ...
The YAML layout follows rosbag2's ``rosbag2_storage/src/rosbag2_storage/metadata_io.cpp``
and ``yaml.hpp`` at version 9: ``rosbag2_bagfile_information`` with the storage
identifier, the files with their start, duration and count, and per topic its name,
type, ``cdr`` serialization, the offered QoS profiles as a list of mappings with
string enum names (``reliability: reliable``) and the ``type_description_hash``.
The same mapping, without the top-level key, is the ``serialized_metadata`` of the
``rosbag2`` metadata record inside each MCAP file.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from gear_dynamics.errors import GearDynamicsError

if TYPE_CHECKING:
    from rclpy.qos import QoSProfile

METADATA_FILE = "metadata.yaml"
VERSION = 9
ROS_DISTRO = "jazzy"
# rclpy/rmw "infinite" duration as rosbag2 writes it: INT64_MAX ns split into sec/nsec.
INFINITE = {"sec": 9223372036, "nsec": 854775807}

# a mapping as YAML holds it (metadata.yaml, a QoS profile): its values are whatever the file has
YamlMap = dict[str, Any]


class BagError(GearDynamicsError):
    """Base class of every bag error; ``str()`` is one line naming the file."""


class MetadataError(BagError, ValueError):
    """metadata.yaml is missing, unreadable or not a rosbag2 bag description."""


@dataclass
class TopicInfo:
    """One recorded topic: what ``topics_with_message_count`` holds for it."""
    name: str
    type: str
    serialization_format: str = "cdr"
    offered_qos_profiles: list[YamlMap] = field(default_factory=list)   # QoS mappings (qos_dict form)
    type_description_hash: str = ""
    message_count: int = 0


@dataclass
class FileInfo:
    path: str                 # relative to the bag folder
    starting_time_ns: int = 0
    duration_ns: int = 0
    message_count: int = 0


def default_qos(reliable: bool = True, transient_local: bool = False, depth: int = 10) -> YamlMap:
    return {"history": "keep_last", "depth": depth, "reliability": "reliable" if reliable else "best_effort",
            "durability": "transient_local" if transient_local else "volatile",
            "deadline": dict(INFINITE), "lifespan": dict(INFINITE), "liveliness": "automatic",
            "liveliness_lease_duration": dict(INFINITE), "avoid_ros_namespace_conventions": False}


def _duration_dict(d: Any) -> dict[str, int]:
    ns = int(d.nanoseconds)
    if ns <= 0 or ns >= 9223372036854775807:
        return dict(INFINITE)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def qos_dict(profile: QoSProfile) -> YamlMap:
    """An rclpy ``QoSProfile`` as the mapping rosbag2 (version 9) stores."""
    def name(policy: Any) -> str:
        text: str = policy.name.lower()
        return text
    return {"history": name(profile.history), "depth": int(profile.depth), "reliability": name(profile.reliability),
            "durability": name(profile.durability), "deadline": _duration_dict(profile.deadline),
            "lifespan": _duration_dict(profile.lifespan), "liveliness": name(profile.liveliness),
            "liveliness_lease_duration": _duration_dict(profile.liveliness_lease_duration),
            "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions)}


def qos_yaml(profiles: list[YamlMap]) -> str:
    """The ``offered_qos_profiles`` string of an MCAP channel (YAML of the list)."""
    if not profiles:
        return ""
    text: str = yaml.safe_dump(list(profiles), default_flow_style=False, sort_keys=False)
    return text.strip()


def parse_qos_yaml(text: str) -> list[YamlMap]:
    """Inverse of :func:`qos_yaml`; tolerant: anything unparsable gives ``[]``."""
    if not text:
        return []
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        return []
    return [v for v in value if isinstance(v, dict)] if isinstance(value, list) else []


def qos_profile(d: YamlMap) -> QoSProfile:
    """An rclpy QoSProfile from a stored mapping (string names or rosbag2 v8 integers)."""
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

    def policy(enum: Any, key: str, default: str, other: str) -> Any:
        """The stored policy if it is ``default`` or ``other`` (the two a player can offer), else ``default``."""
        v = d.get(key, default)
        try:
            p = enum(v) if isinstance(v, int) else enum[str(v).upper()]
        except (KeyError, ValueError):
            p = None
        return p if p in (enum[default.upper()], enum[other.upper()]) else enum[default.upper()]

    def duration(key: str) -> Any:
        v = d.get(key) or {}
        ns = int(v.get("sec", 0)) * 1_000_000_000 + int(v.get("nsec", 0))
        return Duration(nanoseconds=0 if ns >= 9223372036854775807 else ns)

    history = policy(HistoryPolicy, "history", "keep_last", "keep_all")
    reliability = policy(ReliabilityPolicy, "reliability", "reliable", "best_effort")
    durability = policy(DurabilityPolicy, "durability", "volatile", "transient_local")
    liveliness = policy(LivelinessPolicy, "liveliness", "automatic", "manual_by_topic")
    return QoSProfile(history=history, depth=max(1, int(d.get("depth", 10) or 10)), reliability=reliability,
                      durability=durability, deadline=duration("deadline"), lifespan=duration("lifespan"),
                      liveliness=liveliness, liveliness_lease_duration=duration("liveliness_lease_duration"))


def metadata_dict(topics: list[TopicInfo], files: list[FileInfo], compression_format: str = "",
                  compression_mode: str = "", custom_data: dict[str, str] | None = None) -> YamlMap:
    """The ``rosbag2_bagfile_information`` mapping (version 9)."""
    starts = [f.starting_time_ns for f in files if f.message_count]
    ends = [f.starting_time_ns + f.duration_ns for f in files if f.message_count]
    start = min(starts) if starts else 0
    return {
        "version": VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": (max(ends) - start) if ends else 0},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(f.message_count for f in files),
        "topics_with_message_count": [
            {"topic_metadata": {"name": t.name, "type": t.type, "serialization_format": t.serialization_format,
                                "offered_qos_profiles": list(t.offered_qos_profiles),
                                "type_description_hash": t.type_description_hash},
             "message_count": t.message_count} for t in topics],
        "compression_format": compression_format,
        "compression_mode": compression_mode,
        "relative_file_paths": [f.path for f in files],
        "files": [{"path": f.path, "starting_time": {"nanoseconds_since_epoch": f.starting_time_ns},
                   "duration": {"nanoseconds": f.duration_ns}, "message_count": f.message_count} for f in files],
        "custom_data": dict(custom_data or {}),
        "ros_distro": ROS_DISTRO,
    }


def dump_info(info: YamlMap) -> str:
    """YAML text of the inner mapping (the MCAP ``rosbag2`` record's ``serialized_metadata``)."""
    text: str = yaml.safe_dump(info, default_flow_style=False, sort_keys=False)
    return text


def write_metadata(folder: str | Path, info: YamlMap) -> Path:
    """Write ``metadata.yaml`` atomically (a reader never sees half a file)."""
    path = Path(folder) / METADATA_FILE
    tmp = path.with_suffix(".yaml.tmp")
    tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}, default_flow_style=False,
                                  sort_keys=False))
    os.replace(tmp, path)
    return path


def read_metadata(folder: str | Path) -> YamlMap:
    """The ``rosbag2_bagfile_information`` mapping of a bag folder."""
    path = Path(folder) / METADATA_FILE
    try:
        doc = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise MetadataError(f"{path}: no metadata.yaml (not a rosbag2 bag folder; `gear-dynamics bag recover` "
                            "rebuilds it from the .mcap files)") from None
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        raise MetadataError(f"{path}: unreadable: {str(err).splitlines()[0]}") from None
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise MetadataError(f"{path}: rosbag2_bagfile_information missing: expected a rosbag2 metadata file")
    return info


def log_span_ns(info: YamlMap | None) -> tuple[int, int] | None:
    """(first, last) log time in ns of the messages a metadata mapping describes; None without one
    (a lone .mcap file) or when it gives no time."""
    if info is None:
        return None
    try:
        start = int(info["starting_time"]["nanoseconds_since_epoch"])
        length = int(info["duration"]["nanoseconds"])
    except (KeyError, TypeError, ValueError):
        return None
    return (start, start + length) if start > 0 and length >= 0 else None


def topics_from_metadata(info: YamlMap) -> list[TopicInfo]:
    out: list[TopicInfo] = []
    for entry in info.get("topics_with_message_count") or []:
        tm = entry.get("topic_metadata") or {}
        qos = tm.get("offered_qos_profiles") or []
        if isinstance(qos, str):          # version <= 8 stored a YAML string
            qos = parse_qos_yaml(qos)
        out.append(TopicInfo(tm.get("name", ""), tm.get("type", ""), tm.get("serialization_format", "cdr"),
                             qos, tm.get("type_description_hash", ""), int(entry.get("message_count", 0))))
    return out
