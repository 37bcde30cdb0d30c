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
"""
from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET

import numpy as np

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


def _quat_rpy(r: float, p: float, y: float) -> np.ndarray:
    cr, sr, cp, sp = math.cos(r / 2), math.sin(r / 2), math.cos(p / 2), math.sin(p / 2)
    cy, sy = math.cos(y / 2), math.sin(y / 2)
    return np.array([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy])


def _quat_axis(axis, angle: float) -> np.ndarray:
    axis = np.asarray(axis, dtype=float)
    axis = axis / (np.linalg.norm(axis) or 1.0)
    s = math.sin(angle / 2)
    return np.array([axis[0] * s, axis[1] * s, axis[2] * s, math.cos(angle / 2)])


def _quat_mul(a, b) -> np.ndarray:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz])


def parse_urdf_joints(urdf: str) -> dict:
    """Return joint name → (type, parent, child, xyz, quaternion xyzw, axis) of a URDF."""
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
                                         joint.find('child').get('link'), xyz,
                                         _quat_rpy(*rpy), axis)
        except (AttributeError, TypeError, ValueError) as exc:
            raise ChugoError(f'robot_description: bad joint {joint.get("name")!r}: {exc}') \
                from None
    return joints


class TfSynthesizer:
    """Turns recorded CDR messages into (topic, TFMessage CDR) pairs (see module doc)."""

    def __init__(self):
        self.joints = {}
        self._static = {}               # child frame -> TransformStamped (the /tf_static set)
        self._world_odom_done = False

    def _transform(self, stamp, parent: str, child: str, xyz, q):
        store = _store()
        msgs = store.types
        header = msgs['std_msgs/msg/Header'](stamp=stamp, frame_id=parent)
        transform = msgs['geometry_msgs/msg/Transform'](
            translation=msgs['geometry_msgs/msg/Vector3'](x=float(xyz[0]), y=float(xyz[1]),
                                                          z=float(xyz[2])),
            rotation=msgs['geometry_msgs/msg/Quaternion'](x=float(q[0]), y=float(q[1]),
                                                          z=float(q[2]), w=float(q[3])))
        return msgs['geometry_msgs/msg/TransformStamped'](header=header, child_frame_id=child,
                                                          transform=transform)

    def _tf(self, transforms) -> bytes:
        store = _store()
        msg = store.types[TF_TYPE](transforms=list(transforms))
        return bytes(store.serialize_cdr(msg, TF_TYPE))

    def _static_message(self) -> tuple[str, bytes]:
        return '/tf_static', self._tf(self._static.values())

    def on_message(self, topic: str, type_name: str, data: bytes) -> list:
        """Return the (``/tf`` or ``/tf_static``, CDR bytes) pairs one recorded message gives.

        Messages it cannot decode give nothing (the recording itself is not affected).
        """
        handler = _HANDLERS.get((topic, type_name))
        if handler is None:
            return []
        try:
            msg = _store().deserialize_cdr(bytes(data), type_name)
            return handler(self, msg)
        except Exception:  # noqa: B902 - a bad message only loses its transforms
            return []

    # ------------------------------------------------------------ handlers
    def _on_description(self, msg) -> list:
        self.joints = parse_urdf_joints(msg.data)
        stamp = _store().types['builtin_interfaces/msg/Time'](sec=0, nanosec=0)
        for name, (kind, parent, child, xyz, q, _) in self.joints.items():
            if kind == 'fixed':
                self._static[child] = self._transform(stamp, parent, child, xyz, q)
        return [self._static_message()] if self._static else []

    def _on_truth(self, msg) -> list:
        p, o = msg.pose.pose.position, msg.pose.pose.orientation
        out = []
        if not self._world_odom_done:
            self._world_odom_done = True
            yaw = math.atan2(2.0 * (o.w * o.z + o.x * o.y), 1.0 - 2.0 * (o.y * o.y + o.z * o.z))
            self._static['odom'] = self._transform(msg.header.stamp, 'world', 'odom',
                                                   (p.x, p.y, p.z), _quat_rpy(0.0, 0.0, yaw))
            out.append(self._static_message())
        out.append(('/tf', self._tf([self._transform(
            msg.header.stamp, msg.header.frame_id or 'world', msg.child_frame_id or 'base_link',
            (p.x, p.y, p.z), (o.x, o.y, o.z, o.w))])))
        return out

    def _on_odom(self, msg) -> list:
        p, o = msg.pose.pose.position, msg.pose.pose.orientation
        return [('/tf', self._tf([self._transform(msg.header.stamp, msg.header.frame_id or
                                                  'odom', ODOM_CHILD, (p.x, p.y, p.z),
                                                  (o.x, o.y, o.z, o.w))]))]

    def _on_joints(self, msg) -> list:
        transforms = []
        for name, angle in zip(msg.name, msg.position):
            joint = self.joints.get(name)
            if joint is None or joint[0] not in ('revolute', 'continuous') or \
                    not math.isfinite(angle):
                continue
            _, parent, child, xyz, q, axis = joint
            transforms.append(self._transform(msg.header.stamp, parent, child, xyz,
                                              _quat_mul(q, _quat_axis(axis, float(angle)))))
        return [('/tf', self._tf(transforms))] if transforms else []


_JOINTS = 'sensor_msgs/msg/JointState'
_HANDLERS = {
    ('/robot_description', 'std_msgs/msg/String'): TfSynthesizer._on_description,
    ('/sim/odom', 'nav_msgs/msg/Odometry'): TfSynthesizer._on_truth,
    ('/odom', 'nav_msgs/msg/Odometry'): TfSynthesizer._on_odom,
    ('/wheel_states', _JOINTS): TfSynthesizer._on_joints,
    ('/passive_joint_states', _JOINTS): TfSynthesizer._on_joints,
}
