"""Every gear_dynamics_msgs message goes through real rclpy / Fast DDS and back.

One node publishes each message type on its own topic and subscribes to it; the
received message must equal the sent one field by field. The sent message has
every field set to a non-default value (arrays included), so a field that the
wire drops, truncates or narrows fails the test.
"""
import array
import re
from pathlib import Path

import pytest

from gear_dynamics_msgs import msg as gdm

MESSAGE_TYPES = [gdm.DriveState, gdm.MeshStateBlock, gdm.MeshAnalysis, gdm.DampingCommand, gdm.CanFrame]
MSG_DIR = Path(__file__).resolve().parent.parent / 'msg_defs' / 'msg'
BLOCK = 257  # samples per array: not a power of two, larger than a small-buffer path


def _scalar(type_name, k):
    """A non-default value of a scalar ROS type; `k` makes fields differ."""
    if type_name in ('double', 'float'):
        return 0.125 * (k + 1) * (-1) ** k  # exact in float32 too
    if type_name == 'boolean':
        return True
    if type_name == 'uint8':
        return 2  # a defined value of every uint8 enum in the package
    if type_name == 'int8':
        return -1
    if type_name == 'uint32':
        return 4_000_000_000 - k  # needs all 32 bits
    if type_name == 'uint64':
        return 2 ** 63 + 12345 + k  # needs all 64 bits
    if type_name in ('int32', 'int64', 'uint16', 'int16'):
        return 1000 + k
    if type_name == 'string':
        return f'field{k}-\u00b5'  # non-ASCII survives UTF-8 encoding
    raise TypeError(f'no test value for ROS type {type_name!r}: extend _scalar()')


def _fill(msg):
    """Set every field of `msg` (recursively) to a non-default value; return it."""
    for k, (name, type_name) in enumerate(msg.get_fields_and_field_types().items()):
        seq = re.fullmatch(r'sequence<(\w+)(?:, (\d+))?>', type_name)
        if seq:
            elem = seq.group(1)
            if seq.group(2):                       # bounded: fill to the bound
                value = [(7 * i + 1) % 256 for i in range(int(seq.group(2)))]
            elif elem == 'int8':
                value = [(-1, 0, 1)[i % 3] for i in range(BLOCK)]
            elif elem in ('double', 'float'):
                value = [k + 0.001 * i - 0.5 for i in range(BLOCK)]
            else:
                raise TypeError(f'no test value for ROS type {type_name!r}')
        elif '/' in type_name:
            if type_name == 'std_msgs/Header':
                from std_msgs.msg import Header
                value = Header(frame_id=f'frame{k}')
                value.stamp.sec = 1_700_000_000 + k
                value.stamp.nanosec = 999_999_999 - k
            else:
                pkg, _, cls = type_name.partition('/')
                module = __import__(f'{pkg}.msg', fromlist=[cls])
                value = _fill(getattr(module, cls)())
        else:
            value = _scalar(type_name, k)
        setattr(msg, name, value)
    return msg


@pytest.mark.parametrize('msg_type', MESSAGE_TYPES, ids=lambda t: t.__name__)
def test_filled_message_sets_every_field(msg_type):
    """The round-trip below is meaningful only if no field is left at its default."""
    sent, default = _fill(msg_type()), msg_type()
    for name in msg_type.get_fields_and_field_types():
        assert getattr(sent, name) != getattr(default, name), name


@pytest.mark.parametrize('msg_type', MESSAGE_TYPES, ids=lambda t: t.__name__)
def test_message_round_trip_over_dds(msg_type, ros_node, ros_executor):
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    topic = f'/test/round_trip/{msg_type.__name__}'
    sent = _fill(msg_type())
    received = rclpy.task.Future()

    def on_msg(m):
        if not received.done():
            received.set_result(m)

    sub = ros_node.create_subscription(msg_type, topic, on_msg, qos)
    pub = ros_node.create_publisher(msg_type, topic, qos)
    # Re-publish until the (locally discovered) subscription has it.
    timer = ros_node.create_timer(0.05, lambda: pub.publish(sent))
    try:
        ros_executor.spin_until_future_complete(received, timeout_sec=15.0)
        assert received.done(), f'{msg_type.__name__} not received on {topic} within 15 s'
        got = received.result()
    finally:
        ros_node.destroy_timer(timer)
        ros_node.destroy_publisher(pub)
        ros_node.destroy_subscription(sub)

    assert got is not sent
    for name, type_name in msg_type.get_fields_and_field_types().items():
        a, b = getattr(got, name), getattr(sent, name)
        if type_name.startswith('sequence<'):
            assert isinstance(a, array.array), (name, type(a))
            assert len(a) == len(b) > 0, name
            assert list(a) == list(b), name
        else:
            assert a == b, name
    assert got == sent


def test_contact_and_enum_constants():
    """The engine's per-sample contact convention and the enums' wire values."""
    assert gdm.MeshStateBlock.CONTACT_DRIVE_SIDE == 1
    assert gdm.MeshStateBlock.CONTACT_SEPARATED == 0
    assert gdm.MeshStateBlock.CONTACT_BACK_SIDE == -1
    sources = {n: getattr(gdm.DriveState, n) for n in
               ('SOURCE_UNKNOWN', 'SOURCE_CAN', 'SOURCE_TOPIC', 'SOURCE_SIMULATOR', 'SOURCE_BAG')}
    assert sorted(sources.values()) == [0, 1, 2, 3, 4]
    for n, v in sources.items():  # one meaning of `source` across messages
        assert getattr(gdm.MeshStateBlock, n) == v, n
    assert [gdm.MeshAnalysis.REGIME_UNKNOWN, gdm.MeshAnalysis.REGIME_NO_IMPACT,
            gdm.MeshAnalysis.REGIME_SINGLE_SIDED, gdm.MeshAnalysis.REGIME_DOUBLE_SIDED] == [0, 1, 2, 3]
    assert [gdm.MeshAnalysis.VERDICT_UNKNOWN, gdm.MeshAnalysis.VERDICT_STABLE,
            gdm.MeshAnalysis.VERDICT_UNSTABLE] == [0, 1, 2]
    assert {gdm.DampingCommand.UNIT_FORCE, gdm.DampingCommand.UNIT_TORQUE} == {1, 2}
    assert [gdm.CanFrame.DIRECTION_RX, gdm.CanFrame.DIRECTION_TX] == [0, 1]


@pytest.mark.parametrize('msg_type', MESSAGE_TYPES, ids=lambda t: t.__name__)
def test_definition_is_documented(msg_type):
    """Every field and constant in the .msg file carries a comment (meaning, unit)."""
    text = (MSG_DIR / f'{msg_type.__name__}.msg').read_text()
    lines = text.splitlines()
    assert lines and lines[0].startswith('# '), 'a .msg file opens with a description'
    declared = set()
    for line in lines:
        body = line.split('#', 1)[0].strip()
        if not body:
            continue
        typ, name = body.split()[:2]
        name = name.split('=')[0]
        declared.add(name)
        is_constant = '=' in body
        comment = line.split('#', 1)[1].strip() if '#' in line else ''
        # Constant lines may be grouped under a commented heading; fields may not.
        if not is_constant:
            assert len(comment) >= 10, f'field {name!r} needs a comment with meaning and unit'
    assert set(msg_type.get_fields_and_field_types()) <= declared
