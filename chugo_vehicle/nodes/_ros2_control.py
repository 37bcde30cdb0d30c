"""vehicle_sim's ros2_control face: joint_states + imu out, a Float64MultiArray of efforts in.

What a ros2_control robot with joint_state_broadcaster, imu_sensor_broadcaster and an
effort_controllers/JointGroupEffortController would show the graph (docs/interfaces.md):

* ``joint_states``: all nine joints in one message (the seven wheels: position, velocity,
  effort; the two passive joints: position and a finite-difference velocity, effort 0);
* ``imu``: sensor_msgs/Imu of the rear body (``base_link``): orientation and angular
  velocity from the simulation, no covariance (−1 on the acceleration: not provided);
* ``effort_controller/commands``: std_msgs/Float64MultiArray in ``command_joints`` order.

Lockstep without a stamp: the array carries no header, so the simulator takes the first
valid array that arrives after it published sample t as the answer to t (arrival order within
the lockstep barrier — one sample is in flight at a time, and the controller answers each
sample exactly once). A late answer to an older sample after a missed cycle is therefore
taken for the next one: in this mode a missed cycle can shift one command by a period.
"""
from __future__ import annotations

import numpy as np

from chugo_vehicle.core.ros2_control import command_order, parse_effort_array

PASSIVE_JOINTS = ('joint_1', 'joint_2')


class Ros2ControlFace:
    """Builds the feedback messages and parses the command arrays of one simulator."""

    def __init__(self, wheel_names, wheel_joints=None, passive_joints=PASSIVE_JOINTS,
                 command_joints=None):
        from sensor_msgs.msg import Imu, JointState
        self._JointState, self._Imu = JointState, Imu
        self.wheel_joints = list(wheel_joints or wheel_names)
        self.passive_joints = list(passive_joints)
        self.order = command_order(command_joints or self.wheel_joints, self.wheel_joints)
        self._prev = None          # (t [s], passive angles)

    def joint_states(self, stamp, sample):
        """Return the joint_states message of a :class:`SimSample`."""
        truth = sample.truth
        passive = np.array([truth.theta_a, truth.roll_joint_2])
        t = sample.stamp_ns * 1e-9
        rate = np.zeros(2)
        if self._prev is not None and t > self._prev[0]:
            rate = (passive - self._prev[1]) / (t - self._prev[0])
        self._prev = (t, passive)
        msg = self._JointState(
            name=self.wheel_joints + self.passive_joints,
            position=sample.wheel_position_rad.tolist() + passive.tolist(),
            velocity=sample.wheel_velocity_radps.tolist() + rate.tolist(),
            effort=sample.wheel_effort_nm.tolist() + [0.0, 0.0])
        msg.header.stamp = stamp
        return msg

    def imu(self, stamp, sample):
        """Return the rear body's sensor_msgs/Imu of a :class:`SimSample`."""
        truth = sample.truth
        msg = self._Imu()
        msg.header.stamp = stamp
        msg.header.frame_id = 'base_link'
        o = msg.orientation
        o.x, o.y, o.z, o.w = (float(v) for v in truth.base_orientation_xyzw)
        x, y, z, w = truth.base_orientation_xyzw
        rot = np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        a = msg.angular_velocity
        a.x, a.y, a.z = (float(v) for v in rot.T @ truth.base_angular_velocity_radps)
        msg.linear_acceleration_covariance[0] = -1.0
        return msg

    def parse_command(self, msg) -> np.ndarray:
        """Return the wheel torques (wheel order) of an effort array; ChugoError if bad."""
        return parse_effort_array(msg.data, self.order)
