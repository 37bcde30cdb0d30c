"""sensor_bridge: I/O card volts → calibrated, filtered passive-joint angles and body tilt.

Subscribes ``analog_inputs`` (JointState, position = volts of ``pot_joint_1``,
``pot_joint_2``, ``tilt_1``, ``tilt_2``); publishes ``passive_joint_states`` (``joint_1`` =
θa, ``joint_2`` = roll joint; position [rad], velocity [rad/s]) and ``body_tilt``
(Vector3Stamped, REP-103: x = roll, y = pitch [rad]), both with the input's stamp.

With ``interface: ros2_control`` it takes a ros2_control robot's feedback instead
(:mod:`chugo_vehicle.core.ros2_control`): ``joint_states`` (joint_state_broadcaster: every
joint in one message, any order; ``wheel_joint_names`` / ``passive_joint_names`` map the
robot's names) is republished as ``wheel_states`` (``wheel_1``…``wheel_7``, same stamp) and
its passive joints, filtered as above, as ``passive_joint_states``; ``imu`` (sensor_msgs/Imu,
imu_sensor_broadcaster, orientation of the rear body) gives ``body_tilt``. A message with a
mapped joint missing, or an Imu whose quaternion is not unit, is dropped (throttled warning).
"""
from __future__ import annotations

from geometry_msgs.msg import Vector3Stamped
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.params import (bridge_interface_specs, bridge_settings, bridge_specs,
                                       CHANNELS, WHEEL_NAMES)
from chugo_vehicle.core.ros2_control import JointMap, tilt_from_quaternion
from chugo_vehicle.core.sensors import AngleFilter
from chugo_vehicle.core.stamps import StampGuard, Verdict
from chugo_vehicle.nodes._common import (CONTROL_QOS, declare_all, Diagnostics, named_values,
                                         offer_reset, OK, on_parameter_change, publish_joint_state,
                                         PUBLISH_QOS, stamp_to_s, WARN)
from chugo_vehicle.nodes._main import run_node

#: Output joint (or tilt axis) fed by each channel.
OUTPUTS = {'pot_joint_1': 'joint_1', 'pot_joint_2': 'joint_2', 'tilt_1': 'pitch',
           'tilt_2': 'roll'}


class SensorBridge(Node):
    """Calibrate and filter the potentiometers and tilt meters."""

    def __init__(self):
        super().__init__('sensor_bridge')
        self._specs = bridge_specs()
        self.settings = bridge_settings(declare_all(self, self._specs))
        self._filters = {}
        self._make_filters()
        # interface mode and ros2_control joint names: read at start only
        io = declare_all(self, bridge_interface_specs())
        self.interface = io['interface']
        wheels = list(WHEEL_NAMES)
        joints = JointMap(io['wheel_joint_names'], io['passive_joint_names'])
        on_parameter_change(self, self._specs, bridge_settings, self._apply)
        self.diag = Diagnostics(self, 'joint_states' if self.interface == 'ros2_control'
                                else 'analog_inputs')
        self._stamps = StampGuard()        # the one stamp policy (core/stamps.py)
        self._joints_pub = self.create_publisher(JointState, 'passive_joint_states',
                                                 PUBLISH_QOS)
        self._tilt_pub = self.create_publisher(Vector3Stamped, 'body_tilt', PUBLISH_QOS)
        if self.interface == 'ros2_control':
            self._map = joints
            self._wheels_pub = self.create_publisher(JointState, 'wheel_states', PUBLISH_QOS)
            self._wheels_msg = JointState(name=wheels)
            self.create_subscription(JointState, 'joint_states', self._on_joint_states,
                                     CONTROL_QOS)
            self.create_subscription(Imu, 'imu', self._on_imu, CONTROL_QOS)
            self._imu_stamps = StampGuard()
        elif self.interface == 'analog':
            self.create_subscription(JointState, 'analog_inputs', self._on_analog,
                                     CONTROL_QOS)
        else:
            raise ChugoError(f"parameter interface: 'analog' or 'ros2_control', got "
                             f'{self.interface!r}')
        self.diag.values['filter_lag_s'] = self.settings.filter_time_constant_s
        # Outgoing messages, built once and refilled per sample (names set once).
        self._joints_msg = JointState(name=['joint_1', 'joint_2'])
        self._tilt_msg = Vector3Stamped()
        self._tilt_msg.header.frame_id = 'base_link'
        offer_reset(self, self.reset_episode)

    def reset_episode(self):
        """Forget the timeline and the filters (the episode boundary, ``~/reset``)."""
        self._stamps.reset()
        self._make_filters()

    def _make_filters(self):
        self._filters = {ch: AngleFilter(self.settings.filter_time_constant_s,
                                         self.settings.max_gap_s) for ch in CHANNELS}

    def _apply(self, settings):
        filters_change = (settings.filter_time_constant_s !=
                          self.settings.filter_time_constant_s
                          or settings.max_gap_s != self.settings.max_gap_s)
        self.settings = settings
        if filters_change:
            self._make_filters()
        self.diag.values['filter_lag_s'] = settings.filter_time_constant_s

    # ---------------------------------------------------------------- ros2_control
    def _checked(self, guard, t, stream):
        verdict = guard.check(t)
        if verdict in (Verdict.INVALID, Verdict.DROP):
            raise ChugoError(guard.reason)
        if verdict is Verdict.RESTART:
            channels = ('pot_joint_1', 'pot_joint_2') if stream == 'joint_states' else \
                ('tilt_1', 'tilt_2')
            for ch in channels:
                self._filters[ch].reset()
            self.diag.count('resets')

    def _drop(self, stream, exc):
        self.diag.drop(f'bad_{stream}', str(exc))
        self.diag.set_status(WARN, f'dropping {stream}: {exc}')

    def _on_joint_states(self, msg: JointState):
        self.diag.tick('joint_states')
        t = stamp_to_s(msg.header.stamp)
        try:
            pos, vel, eff, passive = self._map.split(msg.name, msg.position, msg.velocity,
                                                     msg.effort)
            self._checked(self._stamps, t, 'joint_states')
        except ChugoError as exc:
            self._drop('joint_states', exc)
            return
        self._wheels_msg.header.frame_id = msg.header.frame_id
        publish_joint_state(self._wheels_pub, self._wheels_msg, msg.header.stamp, pos, vel,
                            eff if eff is not None else [])
        j1 = self._filters['pot_joint_1'].update(t, float(passive[0]))
        j2 = self._filters['pot_joint_2'].update(t, float(passive[1]))
        self._joints_msg.header.frame_id = msg.header.frame_id
        publish_joint_state(self._joints_pub, self._joints_msg, msg.header.stamp,
                            [j1[0], j2[0]], [j1[1], j2[1]])
        self.diag.count('published')
        if self.diag.level != OK:
            self.diag.set_status(OK, 'ok')

    def _on_imu(self, msg: Imu):
        self.diag.tick('imu')
        t = stamp_to_s(msg.header.stamp)
        o = msg.orientation
        try:
            roll, pitch = tilt_from_quaternion(o.x, o.y, o.z, o.w)
            self._checked(self._imu_stamps, t, 'imu')
        except ChugoError as exc:
            self._drop('imu', exc)
            return
        tilt = self._tilt_msg
        tilt.header.stamp = msg.header.stamp
        tilt.vector.x = self._filters['tilt_2'].update(t, roll)[0]
        tilt.vector.y = self._filters['tilt_1'].update(t, pitch)[0]
        self._tilt_pub.publish(tilt)

    # ---------------------------------------------------------------- analog
    def _on_analog(self, msg: JointState):
        self.diag.tick('analog_inputs')
        t = stamp_to_s(msg.header.stamp)
        try:
            volts = named_values(msg, CHANNELS, 'position')
            angles = {ch: self.settings.channels[ch].to_angle(float(v))
                      for ch, v in zip(CHANNELS, volts)}
            verdict = self._stamps.check(t)
            if verdict in (Verdict.INVALID, Verdict.DROP):
                raise ChugoError(self._stamps.reason)
        except ChugoError as exc:
            self.diag.drop('bad_analog_inputs', str(exc))
            self.diag.set_status(WARN, f'dropping analog_inputs: {exc}')
            return
        if verdict is Verdict.RESTART:
            for f in self._filters.values():
                f.reset()
            self.diag.count('resets')
        out = {OUTPUTS[ch]: self._filters[ch].update(t, a) for ch, a in angles.items()}
        self._joints_msg.header.frame_id = msg.header.frame_id
        publish_joint_state(self._joints_pub, self._joints_msg, msg.header.stamp,
                            [out['joint_1'][0], out['joint_2'][0]],
                            [out['joint_1'][1], out['joint_2'][1]])
        tilt = self._tilt_msg
        tilt.header.stamp = msg.header.stamp
        tilt.vector.x = out['roll'][0]
        tilt.vector.y = out['pitch'][0]
        self._tilt_pub.publish(tilt)
        self.diag.count('published')
        if self.diag.level != OK:
            self.diag.set_status(OK, 'ok')


def main(args=None) -> int:
    """Run the sensor_bridge node."""
    return run_node(SensorBridge, args=args)
