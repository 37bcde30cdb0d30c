"""Decode the evaluation's two message types from little-endian CDR with ``struct`` (no ROS).

``mcap_ros2``'s decoder interprets the stored schema field by field and reads a float64
sequence one element at a time; an evaluation reads about 3700 ``JointState`` and
``Odometry`` messages per 5 s run, and that took 0.25-0.28 s of CPU per bag (a live graph's
whole episode costs 4-5 CPU-s), 0.10-0.12 s with this module. The layouts of
``sensor_msgs/msg/JointState`` and ``nav_msgs/msg/Odometry`` are fixed by their ROS 2
definitions, so the two are read here with one ``struct`` call per field or sequence, into
named tuples with the same attributes and values as ``mcap_ros2``'s objects (lists of floats,
strings, ``header.stamp.sec`` / ``nanosec``).

CDR (OMG CDR 1, what Fast DDS writes for ROS 2): a 4-byte encapsulation header; then every
primitive aligned to its size, counted from the end of that header; a string is a uint32
length (its terminating NUL included), the bytes and the NUL; a sequence is a uint32 count,
then its elements (a float64 sequence aligned to 8 only when it has elements, as
``mcap_ros2`` reads it); a fixed array has no count. Anything else — big-endian data, a
parameter-list encapsulation, another type — goes to ``mcap_ros2``'s decoder
(:class:`DecoderFactory`), and truncated data raises ``struct.error`` or ``ValueError`` as
that decoder's does.
"""
from __future__ import annotations

from collections import namedtuple
import struct

from mcap_ros2.decoder import DecoderFactory as _Ros2DecoderFactory

_U32 = struct.Struct('<I').unpack_from
_STAMP = struct.Struct('<iI').unpack_from
_POINT = struct.Struct('<3d').unpack_from
_QUATERNION = struct.Struct('<4d').unpack_from
_COVARIANCE = struct.Struct('<36d').unpack_from
#: the encapsulation id of plain little-endian CDR (CDR_LE), the only one read here
_LITTLE = (b'\x00\x01',)


# The decoded messages: named tuples with the fields of their ROS types (read-only; what
# mcap_ros2's decoded objects are read for: attributes).
Time = namedtuple('Time', 'sec nanosec')
Header = namedtuple('Header', 'stamp frame_id')
JointState = namedtuple('JointState', 'header name position velocity effort')
Vector = namedtuple('Vector', 'x y z')                  # Point and Vector3
Quaternion = namedtuple('Quaternion', 'x y z w')
Pose = namedtuple('Pose', 'position orientation')
Twist = namedtuple('Twist', 'linear angular')
PoseWithCovariance = namedtuple('PoseWithCovariance', 'pose covariance')
TwistWithCovariance = namedtuple('TwistWithCovariance', 'twist covariance')
Odometry = namedtuple('Odometry', 'header child_frame_id pose twist')


def _align(offset: int, size: int) -> int:
    """Return ``offset`` moved up to a multiple of ``size`` past the encapsulation header."""
    return offset + (-(offset - 4)) % size


def _string(data, offset: int) -> tuple[str, int]:
    """Return (the string at ``offset``, the offset after it)."""
    offset = _align(offset, 4)
    (length,) = _U32(data, offset)
    offset += 4
    end = offset + length
    if end > len(data):
        raise ValueError(f'CDR string of {length} bytes runs past the end of the data')
    if length <= 1:          # writers differ on "" (length 0 or 1): as mcap_ros2 reads it
        return '', end
    return bytes(data[offset:end - 1]).decode('utf-8'), end


def _floats(data, offset: int) -> tuple[list, int]:
    """Return (the float64 sequence at ``offset``, the offset after it)."""
    offset = _align(offset, 4)
    (count,) = _U32(data, offset)
    offset += 4
    if not count:
        return [], offset
    offset = _align(offset, 8)
    return list(struct.unpack_from(f'<{count}d', data, offset)), offset + 8 * count


def _header(data) -> tuple[Header, int]:
    sec, nanosec = _STAMP(data, 4)
    frame_id, offset = _string(data, 12)
    return Header(Time(sec, nanosec), frame_id), offset


def decode_joint_state(data) -> JointState | None:
    """Return the JointState in little-endian CDR ``data``, or None for another encoding."""
    if bytes(data[:2]) not in _LITTLE:
        return None
    header, offset = _header(data)
    offset = _align(offset, 4)
    (count,) = _U32(data, offset)
    offset += 4
    names = []
    for _ in range(count):
        name, offset = _string(data, offset)
        names.append(name)
    position, offset = _floats(data, offset)
    velocity, offset = _floats(data, offset)
    effort, offset = _floats(data, offset)
    return JointState(header, names, position, velocity, effort)


def decode_odometry(data) -> Odometry | None:
    """Return the Odometry in little-endian CDR ``data``, or None for another encoding."""
    if bytes(data[:2]) not in _LITTLE:
        return None
    header, offset = _header(data)
    child, offset = _string(data, offset)
    offset = _align(offset, 8)
    position = Vector(*_POINT(data, offset))
    orientation = Quaternion(*_QUATERNION(data, offset + 24))
    pose_cov = list(_COVARIANCE(data, offset + 56))
    offset += 56 + 288
    linear = Vector(*_POINT(data, offset))
    angular = Vector(*_POINT(data, offset + 24))
    twist_cov = list(_COVARIANCE(data, offset + 48))
    return Odometry(header, child, PoseWithCovariance(Pose(position, orientation), pose_cov),
                    TwistWithCovariance(Twist(linear, angular), twist_cov))


#: schema name → fast decoder (None: not this encoding)
DECODERS = {'sensor_msgs/msg/JointState': decode_joint_state,
            'nav_msgs/msg/Odometry': decode_odometry}


class DecoderFactory(_Ros2DecoderFactory):
    """``mcap_ros2``'s decoder factory with the fast path for :data:`DECODERS`' types."""

    def decoder_for(self, message_encoding: str, schema):
        """Return a decoder for the schema (the fast one first, ``mcap_ros2``'s behind it)."""
        generic = super().decoder_for(message_encoding, schema)
        fast = DECODERS.get(schema.name) if schema is not None else None
        if generic is None or fast is None:
            return generic

        def decode(data: bytes):
            message = fast(data)
            return generic(data) if message is None else message
        return decode


__all__ = ['DecoderFactory', 'decode_joint_state', 'decode_odometry', 'DECODERS']
