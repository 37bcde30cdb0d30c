"""The struct decoders of bag/fast_decode.py read what mcap-ros2-support reads, to the bit.

The CDR comes from rclpy's own serializer (the Fast DDS type support the nodes publish with),
over random contents: empty and long sequences, unequal lengths, unicode names, any float.
"""
from __future__ import annotations

import math
import struct

from hypothesis import given, settings, strategies as st
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory
import pytest

from chugo_vehicle.bag.definitions import message_definition
from chugo_vehicle.bag.fast_decode import decode_joint_state, decode_odometry, DecoderFactory

JOINT_STATE = 'sensor_msgs/msg/JointState'
ODOMETRY = 'nav_msgs/msg/Odometry'

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
texts = st.text(alphabet=st.characters(blacklist_categories=('Cs',), blacklist_characters='\0'),
                max_size=12)
stamps = st.tuples(st.integers(-2**31, 2**31 - 1), st.integers(0, 2**32 - 1))


def _schema(type_name: str, schema_id: int = 1) -> Schema:
    return Schema(id=schema_id, name=type_name, encoding='ros2msg',
                  data=message_definition(type_name).encode('utf-8'))


def _generic(type_name: str):
    return Ros2DecoderFactory().decoder_for('cdr', _schema(type_name))


def _plain(value):
    """Return a decoded message as nested dicts and lists (floats compared by their bits)."""
    if hasattr(value, '_fields'):                  # the struct path's named tuples
        return {k: _plain(getattr(value, k)) for k in value._fields}
    if isinstance(value, float):
        return ('f', struct.pack('<d', value))
    if isinstance(value, (int, str)) or value is None:
        return value
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    names = getattr(value, '__slots__', None) or \
        [k for k in vars(value) if not k.startswith('_')]
    return {k: _plain(getattr(value, k)) for k in names}


def _stamp(header, stamp):
    header.stamp.sec, header.stamp.nanosec = stamp


@settings(max_examples=200, deadline=None)
@given(stamp=stamps, frame=texts, names=st.lists(texts, max_size=9),
       position=st.lists(floats, max_size=9), velocity=st.lists(floats, max_size=9),
       effort=st.lists(floats, max_size=9))
def test_joint_state_decodes_as_mcap_ros2_does(stamp, frame, names, position, velocity,
                                               effort):
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    msg = JointState(name=names, position=position, velocity=velocity, effort=effort)
    _stamp(msg.header, stamp)
    msg.header.frame_id = frame
    data = serialize_message(msg)
    fast = decode_joint_state(data)
    assert _plain(fast) == _plain(_generic(JOINT_STATE)(data))
    assert fast.name == names and len(fast.position) == len(position)


@settings(max_examples=100, deadline=None)
@given(stamp=stamps, frame=texts, child=texts, values=st.lists(floats, min_size=13, max_size=13),
       covariance=st.lists(floats, min_size=72, max_size=72))
def test_odometry_decodes_as_mcap_ros2_does(stamp, frame, child, values, covariance):
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    msg = Odometry(child_frame_id=child)
    _stamp(msg.header, stamp)
    msg.header.frame_id = frame
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z, q.x, q.y, q.z, q.w = values[:7]
    t = msg.twist.twist
    t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z = values[7:]
    msg.pose.covariance, msg.twist.covariance = covariance[:36], covariance[36:]
    data = serialize_message(msg)
    fast = decode_odometry(data)
    assert _plain(fast) == _plain(_generic(ODOMETRY)(data))
    assert fast.pose.pose.position.x == values[0] or math.isnan(values[0])


def test_other_encodings_and_types_go_to_mcap_ros2():
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    data = bytearray(serialize_message(JointState(name=['a'], position=[1.0])))
    data[1] = 0x00                      # big-endian CDR: not for the struct path
    assert decode_joint_state(bytes(data)) is None
    factory = DecoderFactory()
    # the factory's decoder for a fast type still decodes that (wrongly, as a big-endian
    # stream: the point is which decoder answers) through mcap_ros2, without raising here
    decoder = factory.decoder_for('cdr', _schema(JOINT_STATE))
    assert decoder is not None
    # a type without a fast path is mcap_ros2's own decoder
    twist = _schema('geometry_msgs/msg/Twist', schema_id=2)
    generic = factory.decoder_for('cdr', twist)
    assert generic is Ros2DecoderFactory.decoder_for(factory, 'cdr', twist)
    assert factory.decoder_for('json', _schema(JOINT_STATE, schema_id=3)) is None


def test_truncated_data_raises_as_a_damaged_message():
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    data = serialize_message(JointState(name=['wheel_1', 'wheel_2'], velocity=[1.0, 2.0]))
    # cut in the header, the name count, a name, the velocity values (the last 4 bytes of
    # rclpy's data are padding: cutting them leaves the message whole)
    for cut in (6, 14, 20, 34, 70):
        with pytest.raises((struct.error, ValueError)):
            decode_joint_state(data[:cut])
