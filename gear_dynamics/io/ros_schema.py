"""Message schemas as the ROS 2 tools store them: ``ros2msg`` definition text and RIHS01 type hashes.

Both come from the installed interface packages (``share/<pkg>/msg/<Type>.msg`` and
the ``<Type>.json`` type description rosidl generates), found through the ament
index, so the recorder (MCAP schemas), the live view (Foxglove channels) and the
bag tools describe a type exactly the same way.

The complete definition follows rosbag2's ``ros2msg`` encoding
(docs/message_definition_encoding.md in ros2/rosbag2): the top-level ``.msg`` text,
then for every dependency, depth first in order of appearance, a line of 80 ``=``,
a line ``MSG: pkg/msg/Type`` and that type's text.
"""
from __future__ import annotations

import json
import re
from functools import cache
from pathlib import Path

DELIMITER = "=" * 80
_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
               "uint32", "int64", "uint64", "string", "wstring"}


class SchemaError(LookupError):
    """A message type's definition could not be found in the installed interface packages."""


def normalize(type_name: str) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` -> ``pkg/msg/Type``."""
    parts = type_name.strip().split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    if len(parts) == 3 and parts[1] == "msg":
        return type_name.strip()
    raise SchemaError(f"{type_name!r} is not a message type name (expected pkg/msg/Type)")


def _share(pkg: str) -> Path:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    try:
        return Path(get_package_share_directory(pkg))
    except PackageNotFoundError:
        raise SchemaError(f"interface package {pkg!r} is not installed (not in the ament index)") from None


@cache
def msg_text(type_name: str) -> str:
    """The ``.msg`` text of one type, as installed."""
    pkg, _, name = normalize(type_name).split("/")
    path = _share(pkg) / "msg" / f"{name}.msg"
    if not path.is_file():
        raise SchemaError(f"no definition of {type_name}: {path.name} missing in the {pkg} share directory")
    return path.read_text()


def _field_types(text: str, pkg: str) -> list[str]:
    """Nested message types referenced by the fields of a ``.msg`` text, in order."""
    out = []
    for line in text.splitlines():
        body = line.split("#", 1)[0].strip()
        if not body or "=" in body.split()[1 if len(body.split()) > 1 else 0]:
            continue
        typ = re.sub(r"\[.*?\]$", "", body.split()[0])
        typ = typ.split("<=")[0]
        if typ in _PRIMITIVES:
            continue
        if "/" not in typ:
            typ = "std_msgs/Header" if typ == "Header" else f"{pkg}/{typ}"
        out.append(normalize(typ))
    return out


@cache
def message_definition(type_name: str) -> str:
    """The complete ``ros2msg`` definition of a type (the MCAP schema data rosbag2 writes)."""
    top = normalize(type_name)
    parts = [msg_text(top).rstrip("\n")]
    seen = {top}

    def visit(t):
        pkg = t.split("/")[0]
        for dep in _field_types(msg_text(t), pkg):
            if dep in seen:
                continue
            seen.add(dep)
            parts.append(f"{DELIMITER}\nMSG: {dep}\n{msg_text(dep).rstrip(chr(10))}")
            visit(dep)
    visit(top)
    return "\n".join(parts) + "\n"


@cache
def type_hash(type_name: str) -> str:
    """The ``RIHS01_<sha256>`` hash rosidl computed for the type (from its ``.json`` description)."""
    top = normalize(type_name)
    pkg, _, name = top.split("/")
    path = _share(pkg) / "msg" / f"{name}.json"
    if not path.is_file():
        raise SchemaError(f"no type description of {top}: {path.name} missing in the {pkg} share directory")
    for entry in json.loads(path.read_text()).get("type_hashes", []):
        if entry.get("type_name") == top:
            return entry["hash_string"]
    raise SchemaError(f"{path}: no type hash for {top}")
