"""/tf and /tf_static for recorded bags, synthesised from the topics a bag already holds.

``tf2_msgs`` is not on PyPI, so no node here can publish a TFMessage; the recorder instead
feeds every recorded message to :class:`TfSynthesizer` (ROS-free: CDR in, CDR out through
rosbags' serializer and its Jazzy type store, which has ``tf2_msgs/msg/TFMessage``) and writes
what it returns next to it, with the same log time:

* ``/robot_description`` (the URDF) → ``/tf_static``: every fixed joint, once;
* ``/sim/odom`` (ground truth) → ``/tf`` ``world → base_link``; its first pose (x, y, z, yaw)
  also gives ``/tf_static`` ``world → odom``, where the estimator's odometry starts;
* ``/odom`` (the estimator) → ``/tf`` ``odom → base_link_estimate``: a frame of its own, since
  in a tf tree ``base_link`` can have one parent only and the truth already is it (a bag of a
  real robot, without ``/sim/odom``, still shows the estimate under ``odom``);
* ``/wheel_states`` and ``/passive_joint_states`` → ``/tf``: the URDF's revolute and
  continuous joints at the measured angles (origin · rotation about the joint axis).

Every transform carries the stamp of the message it came from.

Cost: the recorder feeds every message through here, so the odometry and joint states are
read (:mod:`chugo_vehicle.bag.fast_decode`) and TFMessage is written with ``struct`` straight
on little-endian CDR (what Fast DDS sends), the URDF's frame names encoded once; other
encodings go through rosbags. The bytes are
those rosbags' serializer writes (test/test_bag_tf.py), the maths in the same operation
order as before, so the numbers are bit for bit the same.
"""
from __future__ import annotations

import functools
import math
import struct
import xml.etree.ElementTree as ET

import numpy as np

from chugo_vehicle.bag.fast_decode import decode_joint_state, decode_odometry
from chugo_vehicle.core.errors import ChugoError

TF_TYPE = 'tf2_msgs/msg/TFMessage'
ODOM_CHILD = 'base_link_estimate'


@functools.lru_cache(maxsize=1)
def _store():
    from rosbags.typesys import get_typestore, Stores
    return get_typestore(Stores.ROS2_JAZZY)


def tf_definition() -> tuple[str, str]:
    """Return (full concatenated ros2msg definition, RIHS01 type hash) of TFMessage."""
    store = _store()
    definition, _ = store.generate_msgdef(TF_TYPE, ros_version=2)
    return definition, store.hash_rihs01(TF_TYPE)


def _quat_rpy(r: float, p: float, y: float) -> tuple:
    cr, sr, cp, sp = math.cos(r / 2), math.sin(r / 2), math.cos(p / 2), math.sin(p / 2)
    cy, sy = math.cos(y / 2), math.sin(y / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


def _unit_axis(axis) -> tuple:
    axis = np.asarray(axis, dtype=float)
    axis = axis / (np.linalg.norm(axis) or 1.0)
    return float(axis[0]), float(axis[1]), float(axis[2])


def _quat_axis(unit_axis, angle: float) -> tuple:
    s = math.sin(angle / 2)
    return (unit_axis[0] * s, unit_axis[1] * s, unit_axis[2] * s, math.cos(angle / 2))


def _quat_mul(a, b) -> tuple:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


def parse_urdf_joints(urdf: str) -> dict:
    """Return joint name → (type, parent, child, xyz, quaternion xyzw, unit axis) of a URDF."""
    try:
        root = ET.fromstring(urdf)
    except ET.ParseError as exc:
        raise ChugoError(f'robot_description is not valid XML: {exc}') from None
    joints = {}
    for joint in root.iter('joint'):
        try:
            origin = joint.find('origin')
            xyz = [float(v) for v in (origin.get('xyz', '0 0 0') if origin is not None
                                      else '0 0 0').split()]
            rpy = [float(v) for v in (origin.get('rpy', '0 0 0') if origin is not None
                                      else '0 0 0').split()]
            axis = joint.find('axis')
            axis = [float(v) for v in (axis.get('xyz') if axis is not None else '1 0 0').split()]
            joints[joint.get('name')] = (joint.get('type'), joint.find('parent').get('link'),
                                         joint.find('child').get('link'), tuple(xyz[:3]),
                                         _quat_rpy(*rpy), _unit_axis(axis))
        except (AttributeError, TypeError, ValueError, IndexError) as exc:
            raise ChugoError(f'robot_description: bad joint {joint.get("name")!r}: {exc}') \
                from None
    return joints


# ------------------------------------------------------------ CDR (little endian)
# Read with bag/fast_decode.py; written here (alignment counts from the end of the 4-byte
# encapsulation header, as CDR does).
_HEADER = b'\x00\x01\x00\x00'
_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')
_POSE = struct.Struct('<7d')


def _odometry_fields(data, type_name) -> tuple:
    """Return (sec, nanosec, frame_id, child_frame_id, (x, y, z, qx, qy, qz, qw))."""
    msg = decode_odometry(data)
    return _decoded_odometry(_store().deserialize_cdr(bytes(data), type_name)
                             if msg is None else msg)


def _joint_state_fields(data, type_name) -> tuple:
    """Return (sec, nanosec, names, positions)."""
    msg = decode_joint_state(data)
    return _decoded_joint_state(_store().deserialize_cdr(bytes(data), type_name)
                                if msg is None else msg)


def _decoded_odometry(msg) -> tuple:
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    return (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id,
            msg.child_frame_id, (p.x, p.y, p.z, o.x, o.y, o.z, o.w))


def _decoded_joint_state(msg) -> tuple:
    return (msg.header.stamp.sec, msg.header.stamp.nanosec, list(msg.name),
            [float(v) for v in msg.position])


def _put_string(out: bytearray, encoded: bytes) -> None:
    out += bytes(-(len(out) - 4) % 4)
    out += _U32.pack(len(encoded) + 1)
    out += encoded
    out += b'\x00'


def _tf_cdr(transforms) -> bytes:
    """Serialise a TFMessage of (sec, nanosec, parent, child, 7 floats) transforms.

    ``parent`` and ``child`` are UTF-8 encoded frame names.
    """
    out = bytearray(_HEADER)
    out += _U32.pack(len(transforms))
    for sec, nanosec, parent, child, values in transforms:
        out += bytes(-(len(out) - 4) % 4)
        out += _STAMP.pack(sec, nanosec)
        _put_string(out, parent)
        _put_string(out, child)
        out += bytes(-(len(out) - 4) % 8)
        out += _POSE.pack(*values)
    return bytes(out)


def _pose(xyz, q) -> tuple:
    return (float(xyz[0]), float(xyz[1]), float(xyz[2]),
            float(q[0]), float(q[1]), float(q[2]), float(q[3]))


class TfSynthesizer:
    """Turns recorded CDR messages into (topic, TFMessage CDR) pairs (see module doc)."""

    def __init__(self):
        self.joints = {}
        self._moving = {}               # joint name -> (parent, child (encoded), xyz, q, axis)
        self._static = {}               # child frame -> transform tuple (the /tf_static set)
        self._world_odom_done = False

    def _static_message(self) -> tuple[str, bytes]:
        return '/tf_static', _tf_cdr(list(self._static.values()))

    def on_message(self, topic: str, type_name: str, data: bytes) -> list:
        """Return the (``/tf`` or ``/tf_static``, CDR bytes) pairs one recorded message gives.

        Messages it cannot decode give nothing (the recording itself is not affected).
        """
        handler = _HANDLERS.get((topic, type_name))
        if handler is None:
            return []
        try:
            return handler(self, data, type_name)
        except Exception:  # noqa: B902 - a bad message only loses its transforms
            return []

    # ------------------------------------------------------------ handlers
    def _on_description(self, data, type_name) -> list:
        text = _store().deserialize_cdr(bytes(data), type_name).data
        self.joints = parse_urdf_joints(text)
        self._moving = {}
        for name, (kind, parent, child, xyz, q, axis) in self.joints.items():
            if kind == 'fixed':
                self._static[child] = (0, 0, parent.encode(), child.encode(), _pose(xyz, q))
            elif kind in ('revolute', 'continuous'):
                self._moving[name] = (parent.encode(), child.encode(), xyz, q, axis)
        return [self._static_message()] if self._static else []

    def _on_truth(self, data, type_name) -> list:
        sec, nanosec, frame_id, child, (x, y, z, qx, qy, qz, qw) = \
            _odometry_fields(data, type_name)
        out = []
        if not self._world_odom_done:
            self._world_odom_done = True
            yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
            self._static['odom'] = (sec, nanosec, b'world', b'odom',
                                    _pose((x, y, z), _quat_rpy(0.0, 0.0, yaw)))
            out.append(self._static_message())
        out.append(('/tf', _tf_cdr([(sec, nanosec, (frame_id or 'world').encode(),
                                     (child or 'base_link').encode(),
                                     (x, y, z, qx, qy, qz, qw))])))
        return out

    def _on_odom(self, data, type_name) -> list:
        sec, nanosec, frame_id, _, pose = _odometry_fields(data, type_name)
        return [('/tf', _tf_cdr([(sec, nanosec, (frame_id or 'odom').encode(),
                                  ODOM_CHILD.encode(), pose)]))]

    def _on_joints(self, data, type_name) -> list:
        if not self._moving:
            return []
        sec, nanosec, names, positions = _joint_state_fields(data, type_name)
        transforms = []
        for name, angle in zip(names, positions):
            joint = self._moving.get(name)
            if joint is None or not math.isfinite(angle):
                continue
            parent, child, xyz, q, axis = joint
            transforms.append((sec, nanosec, parent, child,
                               _pose(xyz, _quat_mul(q, _quat_axis(axis, float(angle))))))
        return [('/tf', _tf_cdr(transforms))] if transforms else []


_JOINTS = 'sensor_msgs/msg/JointState'
_HANDLERS = {
    ('/robot_description', 'std_msgs/msg/String'): TfSynthesizer._on_description,
    ('/sim/odom', 'nav_msgs/msg/Odometry'): TfSynthesizer._on_truth,
    ('/odom', 'nav_msgs/msg/Odometry'): TfSynthesizer._on_odom,
    ('/wheel_states', _JOINTS): TfSynthesizer._on_joints,
    ('/passive_joint_states', _JOINTS): TfSynthesizer._on_joints,
}
