"""body_estimator: passive joints + body tilt + wheel speeds → body_configuration and odom.

Subscribes ``passive_joint_states``, ``body_tilt`` and ``wheel_states``; when the three latest
samples agree in stamp (within ``sync_tolerance_s``) it runs the ROS-free
:class:`ConfigurationEstimator` and :class:`ConfigurationOdometry` (core/) and publishes
``body_configuration`` (θa, θb, α_rear, α_middle, α_front) and ``odom``, both stamped with
the wheel sample's stamp. θb = −pitch (REP-103) of ``body_tilt``; θa = ``joint_1``.
"""
from __future__ import annotations

from collections import deque
import math

from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import JointState

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.estimator import ConfigurationEstimator
from chugo_vehicle.core.kinematics import BodyConfiguration
from chugo_vehicle.core.odometry import ConfigurationOdometry
from chugo_vehicle.core.params import estimator_settings, estimator_specs
from chugo_vehicle.core.sensors import AngleFilter
from chugo_vehicle.core.stamps import StampGuard, Verdict
from chugo_vehicle.nodes._common import (CONTROL_QOS, declare_all, Diagnostics,
                                         float_array, load_vehicle_param, named_values,
                                         offer_reset, OK, on_parameter_change, PUBLISH_QOS,
                                         stamp_to_s, WARN)
from chugo_vehicle.nodes._intra import header_copy
from chugo_vehicle.nodes._main import run_node

#: Samples kept per input stream while waiting for the other two of the same stamp.
BUFFER = 20


def quaternion_rpy(roll: float, pitch: float, yaw: float):
    """Return (x, y, z, w) of the ZYX rotation yaw·pitch·roll."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


class BodyEstimator(Node):
    """Estimate the body configuration online and integrate configuration-aware odometry."""

    def __init__(self):
        super().__init__('body_estimator')
        self.vehicle = load_vehicle_param(self)
        self.wheel_names = self.vehicle.wheel_names
        self._specs = estimator_specs()
        self.settings = estimator_settings(declare_all(self, self._specs))
        self.estimator = ConfigurationEstimator(self.vehicle, self.settings.estimator)
        self.odometry = ConfigurationOdometry(self.vehicle)
        # One Kinematics for the singularity flag and the odometry: its last-q memo makes
        # the odometry's K(q) of the same sample free.
        self.kinematics = self.odometry.kinematics
        self._rates = [AngleFilter(0.02) for _ in BodyConfiguration.NAMES]
        on_parameter_change(self, self._specs, estimator_settings, self._apply)
        self.diag = Diagnostics(self, 'wheel_states')
        self.diag.refresh.append(self._refresh_values)
        self._last_values = None           # (q values, trail correction) of the last update
        self._config_msg = JointState(name=list(BodyConfiguration.NAMES))
        self._config_msg.header.frame_id = 'base_link'
        self._odom_msg = Odometry()
        self._alpha_middle = 0.0
        # Recent samples per stream, oldest first: in lockstep the simulator may publish
        # wheel_states(t+1) before the bridge's joints(t) arrive, so match by stamp.
        self._joints = deque(maxlen=BUFFER)     # (t, theta_a, theta_a_rate)
        self._tilt = deque(maxlen=BUFFER)       # (t, theta_b, roll)
        self._wheels = deque(maxlen=BUFFER)     # (t, omega, header)
        self._last_t = None
        # The one stamp policy (core/stamps.py), one guard per input stream.
        self._stamps = {'passive_joint_states': StampGuard(), 'body_tilt': StampGuard(),
                        'wheel_states': StampGuard()}
        self._config_pub = self.create_publisher(JointState, 'body_configuration',
                                                 PUBLISH_QOS)
        self._odom_pub = self.create_publisher(Odometry, 'odom', PUBLISH_QOS)
        self.create_subscription(JointState, 'passive_joint_states', self._on_joints,
                                 CONTROL_QOS)
        self.create_subscription(Vector3Stamped, 'body_tilt', self._on_tilt, CONTROL_QOS)
        self.create_subscription(JointState, 'wheel_states', self._on_wheels, CONTROL_QOS)
        offer_reset(self, self.reset_episode)

    def _apply(self, settings):
        if settings.estimator != self.settings.estimator:
            # Changing the estimator's tuning restarts its trail (documented).
            self.estimator = ConfigurationEstimator(self.vehicle, settings.estimator)
        self.settings = settings

    # ---------------------------------------------------------------- inputs
    def _check_stamp(self, stream: str, t: float, buffer) -> None:
        """Apply the stamp policy to a checked sample; raise ChugoError to drop it."""
        guard = self._stamps[stream]
        verdict = guard.check(t)
        if verdict in (Verdict.INVALID, Verdict.DROP):
            raise ChugoError(guard.reason)
        if verdict is Verdict.RESTART:
            buffer.clear()
            if stream == 'wheel_states':
                self._restart()

    def _on_joints(self, msg: JointState):
        self.diag.tick('passive_joint_states')
        try:
            t = stamp_to_s(msg.header.stamp)
            pos = named_values(msg, ('joint_1', 'joint_2'), 'position')
            vel = named_values(msg, ('joint_1', 'joint_2'), 'velocity', required=False)
            limit = self.vehicle.pitch_joint
            if not limit.lower_rad - 0.2 <= pos[0] <= limit.upper_rad + 0.2:
                raise ChugoError(f'joint_1 {pos[0]:.3f} rad outside its range')
            self._check_stamp('passive_joint_states', t, self._joints)
        except ChugoError as exc:
            self.diag.drop('bad_passive_joint_states', str(exc))
            return
        self._joints.append((t, float(pos[0]), 0.0 if vel is None else float(vel[0])))
        self._try_update()

    def _on_tilt(self, msg: Vector3Stamped):
        self.diag.tick('body_tilt')
        v = msg.vector
        try:
            t = stamp_to_s(msg.header.stamp)
            if not all(math.isfinite(a) for a in (v.x, v.y, v.z)):
                raise ChugoError('non-finite tilt')
            if abs(v.x) > math.pi / 2 or abs(v.y) > math.pi / 2:
                raise ChugoError(f'tilt ({v.x:.3f}, {v.y:.3f}) rad out of range')
            self._check_stamp('body_tilt', t, self._tilt)
        except ChugoError as exc:
            self.diag.drop('bad_body_tilt', str(exc))
            return
        self._tilt.append((t, -float(v.y), float(v.x)))     # θb = −pitch (REP-103)
        self._try_update()

    def _on_wheels(self, msg: JointState):
        self.diag.tick('wheel_states')
        try:
            t = stamp_to_s(msg.header.stamp)
            omega = named_values(msg, self.wheel_names, 'velocity')
            limit = self.settings.max_wheel_speed_radps     # |ω| > limit, finite ω
            if omega.max() > limit or omega.min() < -limit:
                raise ChugoError('wheel speed beyond max_wheel_speed_radps')
            self._check_stamp('wheel_states', t, self._wheels)
        except ChugoError as exc:
            self.diag.drop('bad_wheel_states', str(exc))
            return
        self._wheels.append((t, omega, header_copy(msg.header)))   # kept: a copy (_intra)
        self._try_update()

    # ---------------------------------------------------------------- update
    def _match(self, stream, t):
        tol = self.settings.sync_tolerance_s
        return next((item for item in stream if abs(item[0] - t) <= tol), None)

    def _try_update(self):
        """Process, oldest first, every wheel sample whose joint and tilt samples are in.

        Output stamps only increase: a processed sample and every older one leave the
        buffer (an older one still unmatched is superseded).
        """
        done = 0
        for index, wheels in enumerate(list(self._wheels)):
            t = wheels[0]
            if self._last_t is not None and t <= self._last_t:
                done = index + 1              # superseded
                continue
            joints, tilt = self._match(self._joints, t), self._match(self._tilt, t)
            if joints is None or tilt is None:
                continue
            done = index + 1
            self._update(wheels, joints, tilt)
        for _ in range(done):
            self._wheels.popleft()

    def reset_episode(self):
        """Forget every stream's timeline and samples (the episode boundary, ``~/reset``)."""
        for guard in self._stamps.values():
            guard.reset()
        for buffer in (self._joints, self._tilt, self._wheels):
            buffer.clear()
        self._last_values = None
        self._restart()

    def _restart(self):
        """Start over on a new timeline of wheel samples (the stamp policy's restart)."""
        self._last_t = None
        self.estimator.reset()
        self.odometry.reset()
        for f in self._rates:
            f.reset()
        self.diag.count('resets')

    def _update(self, wheels, joints, tilt):
        t, omega, header = wheels
        self._last_t = t
        theta_a, theta_b = joints[1], tilt[1]
        try:
            estimate = self.estimator.update(t, theta_a, theta_b, omega)
            q = estimate.q
            near = self.kinematics.inverse(q).near_singular
            odom = self.odometry.update(t, omega, q)
        except ChugoError as exc:
            self.diag.drop('estimator_rejected', str(exc))
            return
        values = [q.theta_a, q.theta_b, q.alpha_rear, q.alpha_middle, q.alpha_front]
        rates = [f.update(t, v)[1] for f, v in zip(self._rates, values)]
        rates[0] = joints[2]
        out = self._config_msg
        out.header.stamp = header.stamp
        out.position = float_array(values)
        out.velocity = float_array(rates)
        out.effort = float_array([1.0 if near else 0.0])
        self._config_pub.publish(out)
        self._alpha_middle = q.alpha_middle
        self._odom_pub.publish(self._odometry_msg(header.stamp, odom, theta_b, tilt[2]))
        self.diag.count('published')
        if near:
            self.diag.count('near_singular')
        self._last_values = (values, estimate.correction_m)
        self.diag.set_status(WARN if near else OK,
                             'near-singular configuration' if near else 'ok')

    def _refresh_values(self):
        """Format the last update's α and trail correction for the diagnostics report."""
        if self._last_values is None:
            return
        values, correction = self._last_values
        self.diag.values['alpha_deg'] = ', '.join(f'{math.degrees(a):.1f}' for a in values[2:])
        self.diag.values['trail_correction_m'] = f'{correction:.4f}'

    def _odometry_msg(self, stamp, odom, theta_b, roll) -> Odometry:
        # One message, refilled per sample (publish serialises it before returning).
        msg = self._odom_msg
        msg.header.stamp = stamp
        msg.header.frame_id = self.settings.odom_frame_id
        msg.child_frame_id = self.settings.base_frame_id
        p = msg.pose.pose.position
        p.x, p.y, p.z = odom.x_m, odom.y_m, odom.z_m
        x, y, z, w = quaternion_rpy(roll, -theta_b, odom.yaw_rad)
        o = msg.pose.pose.orientation
        o.x, o.y, o.z, o.w = x, y, z, w
        msg.pose.covariance = odom.pose_covariance.ravel()
        # Twist in the child frame (base_link pitches with the rear body, θb): the middle
        # axle moves along α_middle, i.e. at α_middle − θb from base_link's x axis.
        v_fwd, v_lat, yaw_rate = odom.twist.tolist()
        rel = self._alpha_middle - theta_b
        lin = msg.twist.twist.linear
        lin.x, lin.y, lin.z = v_fwd * math.cos(rel), v_lat, v_fwd * math.sin(rel)
        msg.twist.twist.angular.z = yaw_rate
        msg.twist.covariance = odom.twist_covariance.ravel()
        return msg


def main(args=None) -> int:
    """Run the body_estimator node."""
    return run_node(BodyEstimator, args=args)
