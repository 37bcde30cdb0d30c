"""ros2_control conventions, ROS-free: joint maps, effort arrays, IMU tilt (docs/interfaces.md).

* ``joint_states`` (joint_state_broadcaster style): every joint in one message, in any order;
  :class:`JointMap` picks the seven wheels and the two passive joints out of it by the names
  the parameters give (the robot's URDF names) and returns them in the package's order
  (``wheel_1``…``wheel_7``, ``joint_1``, ``joint_2``).
* ``effort_controller/commands`` (forward_command_controller style): a bare array of efforts
  in the controller's ``joints`` order; :func:`effort_array` and :func:`parse_effort_array`
  go between it and the package's wheel order.
* ``imu`` (imu_sensor_broadcaster style): the rear body's orientation quaternion;
  :func:`tilt_from_quaternion` gives REP-103 roll and pitch.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from chugo_vehicle.core.errors import ChugoError

#: Largest accepted | |q| − 1 | of an IMU orientation.
QUATERNION_TOLERANCE = 1e-3


def _names(names: Sequence[str], what: str, count: int) -> tuple:
    names = tuple(str(n).strip() for n in names)
    if len(names) != count or not all(names):
        raise ChugoError(f'{what}: expected {count} non-empty joint names, got {list(names)}')
    if len(set(names)) != len(names):
        raise ChugoError(f'{what}: duplicate joint names in {list(names)}')
    return names


class JointMap:
    """The robot's joint names of the wheels and of the two passive joints."""

    def __init__(self, wheel_joints: Sequence[str], passive_joints: Sequence[str],
                 n_wheels: int = 7):
        self.wheels = _names(wheel_joints, 'wheel_joint_names', n_wheels)
        self.passive = _names(passive_joints, 'passive_joint_names', 2)
        if set(self.wheels) & set(self.passive):
            raise ChugoError('wheel_joint_names and passive_joint_names overlap')

    def split(self, names: Sequence[str], position: Sequence[float],
              velocity: Sequence[float], effort: Sequence[float] = ()):
        """Return (wheel position, wheel velocity, wheel effort or None, passive position).

        Extra joints in the message are ignored. :raises ChugoError: a mapped joint missing,
        duplicate names, a length mismatch or a non-finite value.
        """
        names = list(names)
        if len(set(names)) != len(names):
            raise ChugoError('duplicate joint names in joint_states')
        index = {n: i for i, n in enumerate(names)}
        missing = [n for n in self.wheels + self.passive if n not in index]
        if missing:
            raise ChugoError(f'joint_states lacks the mapped joints {missing}')
        if len(position) != len(names) or len(velocity) != len(names):
            raise ChugoError(f'joint_states: {len(names)} names, {len(position)} positions, '
                             f'{len(velocity)} velocities')
        if effort and len(effort) != len(names):
            raise ChugoError(f'joint_states: {len(names)} names, {len(effort)} efforts')
        wheel_idx = [index[n] for n in self.wheels]
        passive_idx = [index[n] for n in self.passive]
        pos = np.asarray(position, dtype=float)
        vel = np.asarray(velocity, dtype=float)
        out = (pos[wheel_idx], vel[wheel_idx],
               np.asarray(effort, dtype=float)[wheel_idx] if effort else None,
               pos[passive_idx])
        for part in out:
            if part is not None and not np.all(np.isfinite(part)):
                raise ChugoError('non-finite value in joint_states')
        return out


def command_order(command_joints: Sequence[str], wheel_joints: Sequence[str]) -> np.ndarray:
    """Return, per entry of the controller's ``joints`` list, the wheel index it drives.

    :raises ChugoError: a command joint that is no wheel, or not every wheel commanded once.
    """
    command_joints = tuple(command_joints)
    wheel_joints = tuple(wheel_joints)
    unknown = [n for n in command_joints if n not in wheel_joints]
    if unknown:
        raise ChugoError(f'command_joints {unknown} are not in wheel_joint_names '
                         f'{list(wheel_joints)}')
    if sorted(command_joints) != sorted(wheel_joints):
        raise ChugoError(f'command_joints {list(command_joints)} must name every wheel '
                         f'{list(wheel_joints)} once')
    return np.array([wheel_joints.index(n) for n in command_joints], dtype=int)


def effort_array(torque_nm: np.ndarray, order: np.ndarray) -> list:
    """Return the wheel torques (wheel order) in the controller's ``joints`` order."""
    return [float(v) for v in np.asarray(torque_nm, dtype=float)[order]]


def parse_effort_array(data: Sequence[float], order: np.ndarray) -> np.ndarray:
    """Return the wheel torques (wheel order) of a command array in ``joints`` order.

    :raises ChugoError: wrong length or a non-finite value.
    """
    if len(data) != len(order):
        raise ChugoError(f'expected {len(order)} efforts, got {len(data)}')
    values = np.asarray(data, dtype=float)
    if not np.all(np.isfinite(values)):
        raise ChugoError(f'non-finite effort in {values.tolist()}')
    torque = np.empty(len(order))
    torque[order] = values
    return torque


def tilt_from_quaternion(x: float, y: float, z: float, w: float,
                         tolerance: float = QUATERNION_TOLERANCE) -> tuple[float, float]:
    """Return REP-103 (roll, pitch) [rad] of an orientation (ZYX Euler angles).

    :raises ChugoError: a non-finite or non-unit quaternion (| |q| − 1 | > tolerance).
    """
    q = (float(x), float(y), float(z), float(w))
    if not all(math.isfinite(v) for v in q):
        raise ChugoError('non-finite orientation')
    norm = math.sqrt(sum(v * v for v in q))
    if abs(norm - 1.0) > tolerance:
        raise ChugoError(f'orientation is not a unit quaternion (|q| = {norm:.6f})')
    x, y, z, w = (v / norm for v in q)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    return roll, pitch
