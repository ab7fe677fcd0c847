"""The ros2msg schema text we write (bags, live view) is the text rosbag2's recorder writes.

Checked against schema records taken from bags that rosbag2 itself recorded
(test/data/rosbag2_schemas/), and against the rules a strict reader (Foxglove's
``@foxglove/rosmsg``) relies on: each ``MSG:`` name is spelled as a field spells it and
appears once. Foxglove's decoders themselves run in test_interop_foxglove.py.
"""
import re
from pathlib import Path

import pytest

from gear_dynamics.io import ros_schema

DATA = Path(__file__).parent / "data" / "rosbag2_schemas"
RECORDED = sorted(DATA.glob("*.msgdef"))
SEPARATOR = f"\n{ros_schema.DELIMITER}\n"


def _components(text: str) -> dict[str, str]:
    """{type name: .msg text} of a recorded definition; the top level under ''."""
    top, *deps = text.split(SEPARATOR)
    out = {"": top}
    for chunk in deps:
        head, _, body = chunk.partition("\n")
        assert head.startswith("MSG: "), head
        out[head[len("MSG: "):]] = body
    return out


@pytest.fixture
def installed_texts(monkeypatch):
    """Serve chosen .msg texts in place of the installed ones."""
    texts = {}

    def fake_msg_text(name):
        return texts[ros_schema.normalize(name)]
    monkeypatch.setattr(ros_schema, "msg_text", fake_msg_text)
    ros_schema.message_definition.cache_clear()
    yield texts
    ros_schema.message_definition.cache_clear()


@pytest.mark.parametrize("path", RECORDED, ids=[p.stem for p in RECORDED])
def test_definition_equals_the_one_rosbag2_recorded(path, installed_texts):
    recorded = path.read_text()
    parts = _components(recorded)
    assert len(parts) > 1, "a fixture without nested types tests nothing here"
    top = f"rcl_interfaces/msg/{path.stem}"
    for name, text in parts.items():
        installed_texts[ros_schema.normalize(name or top)] = text
    assert ros_schema.message_definition(top) == recorded


def test_dependencies_follow_rosbag2_naming_and_order():
    text = ("# a comment naming pkg/Fake fields\nstd_msgs/Header header\nuint8 MODE_A=1\n"
            "Point[] points\nbuiltin_interfaces/Time[<=3] stamps\nstring<=8 label\nfloat64[] x\n")
    assert ros_schema.dependencies(text, "geometry_msgs") == [
        "builtin_interfaces/Time", "geometry_msgs/Point", "std_msgs/Header"]


PUBLISHED = ["gear_dynamics_msgs/msg/DriveState", "gear_dynamics_msgs/msg/MeshStateBlock",
             "gear_dynamics_msgs/msg/MeshAnalysis", "gear_dynamics_msgs/msg/DampingCommand",
             "gear_dynamics_msgs/msg/CanFrame", "diagnostic_msgs/msg/DiagnosticArray"]


@pytest.mark.parametrize("type_name", PUBLISHED)
def test_each_nested_type_is_named_as_its_field_spells_it_and_once(type_name):
    text = ros_schema.message_definition(type_name)
    names = re.findall(r"^MSG: (\S+)$", text, flags=re.M)
    assert names, f"{type_name} has nested types"
    assert len(names) == len(set(names))
    assert not any("/msg/" in n for n in names), names
    spelled = set()
    for chunk in text.split(SEPARATOR):
        body = chunk.partition("\n")[2] if chunk.startswith("MSG: ") else chunk
        pkg = type_name.split("/")[0] if not chunk.startswith("MSG: ") else chunk[5:].split("/")[0]
        spelled.update(ros_schema.dependencies(body, pkg))
    assert set(names) == spelled
