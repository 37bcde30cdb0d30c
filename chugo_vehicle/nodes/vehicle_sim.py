"""``vehicle_sim``: the PyBullet stand-in for the prototype's hardware (a thin adapter).

Publishes (``docs/interfaces.md``): ``clock``, ``wheel_states``, ``analog_inputs``,
``robot_description`` (transient local), and the ground truth ``sim/odom``,
``sim/body_configuration``, ``sim/wheel_ground_truth`` (only while it has a reader: a
recorder), ``sim/scenario_status``.
Subscribes ``wheel_effort_commands`` (and ``cmd_vel`` with ``lockstep_cmd_period_s``).

Lockstep (default): each sample (stamp t) is published, then the simulator steps one control
period as soon as a valid command stamped t arrives (from the subscription callback). A
steady-clock timer of ``lockstep_timeout_s`` counts a missed cycle, holds the last command and
steps. Real-time: a steady-clock timer at the control rate steps with the latest command.
In lockstep, sample 0 waits (at most ``graph_wait_s``) until every expected reader is matched
(``min_subscribers``, ``min_analog_subscribers``, ``min_truth_subscribers``), so no sample is
lost to discovery; with ``lockstep_cmd_period_s`` a sample that crosses a multiple of that
period also waits for the driver's ``cmd_vel`` stamped with it. When the scenario ends the
final status is published and, with ``exit_on_end``, the node shuts down (exit code 0).
``~/reset_episode`` (std_srvs/Trigger) starts a new episode from the episode parameters
(docs/nodes.md, "Episodes on a live graph"). Parameters, their validation and the simulator
they build: ``sim/node_params.py`` (ROS-free).
"""
from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.kinematics import BodyConfiguration
from chugo_vehicle.nodes._common import (CONTROL_QOS, declare_all, named_values,
                                         ns_to_stamp, publish_joint_state, PUBLISH_QOS,
                                         stamp_to_ns, steady_clock)
from chugo_vehicle.nodes._main import run_node
from chugo_vehicle.nodes._ros2_control import Ros2ControlFace
from chugo_vehicle.sim.node_params import (body_twist, build_simulator, EPISODE_PARAMETERS,
                                           MODES, param_specs, PARAMETERS, SimNodeParams,
                                           validate)
from chugo_vehicle.sim.simulator import RunState

__all__ = ['MODES', 'PARAMETERS', 'SimNodeParams', 'VehicleSimNode', 'build_simulator',
           'main', 'validate']

#: robot_description: reliable, transient local (late joiners get the URDF).
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: [s] wall time sample 0 waits once its readers are discovered, so that the reliable
#: endpoints are matched both ways (not again for the same endpoints at a reset)
SETTLE_S = 0.3
LEVELS = {RunState.RUNNING: DiagnosticStatus.OK, RunState.SUCCESS: DiagnosticStatus.OK,
          RunState.TIMEOUT: DiagnosticStatus.WARN, RunState.FAILURE: DiagnosticStatus.ERROR}


class VehicleSimNode(Node):
    """Adapter between :class:`VehicleSimulator` and the ROS graph."""

    def __init__(self):
        super().__init__('vehicle_sim')
        self.params = validate(declare_all(self, param_specs()))
        self.add_on_set_parameters_callback(self._refuse_changes)
        self.sim = build_simulator(self.params)
        self.episode = 0              # episodes started by ~/reset_episode
        self._exit_timer = None
        self._new_episode()
        reliable, latched = CONTROL_QOS, LATCHED_QOS
        self._clock_pub = self.create_publisher(ClockMsg, 'clock', PUBLISH_QOS)
        self._face = None              # ros2_control mode: nodes/_ros2_control.py
        self._command_topic = 'wheel_effort_commands'
        if self.params.interface == 'ros2_control':
            self._face = Ros2ControlFace(self.sim.wheel_names)
            self._command_topic = self.params.command_topic
            self._wheel_pub = self.create_publisher(JointState, 'joint_states', PUBLISH_QOS)
            self._analog_pub = self.create_publisher(Imu, 'imu', PUBLISH_QOS)
            self.create_subscription(Float64MultiArray, self._command_topic,
                                     self._on_array_command, reliable)
        else:
            self._wheel_pub = self.create_publisher(JointState, 'wheel_states', PUBLISH_QOS)
            self._analog_pub = self.create_publisher(JointState, 'analog_inputs',
                                                     PUBLISH_QOS)
            self.create_subscription(JointState, 'wheel_effort_commands', self._on_command,
                                     reliable)
        self._desc_pub = self.create_publisher(String, 'robot_description', latched)
        self._odom_pub = self.create_publisher(Odometry, 'sim/odom', PUBLISH_QOS)
        self._config_pub = self.create_publisher(JointState, 'sim/body_configuration',
                                                 PUBLISH_QOS)
        self._truth_pub = self.create_publisher(JointState, 'sim/wheel_ground_truth',
                                                PUBLISH_QOS)
        self._status_pub = self.create_publisher(DiagnosticStatus, 'sim/scenario_status',
                                                 PUBLISH_QOS)
        self._cmd_period_ns = int(round(self.params.lockstep_cmd_period_s * 1e9)) \
            if self.params.mode == 'lockstep' else 0
        self._step_ns = int(round(1e9 / self.params.control_rate_hz))
        if self._cmd_period_ns > 0:
            self.create_subscription(TwistStamped, 'cmd_vel', self._on_cmd_vel, reliable)
        self._steady = steady_clock()
        period = self.params.lockstep_timeout_s if self.params.mode == 'lockstep' \
            else 1.0 / self.params.control_rate_hz
        self._timer = self.create_timer(period, self._on_timer, clock=self._steady)
        self._timer.cancel()
        self._first_timer = self.create_timer(
            max(1e-3, min(self.params.first_sample_wait_s, self.params.lockstep_timeout_s)),
            self._on_first_timer, clock=self._steady)
        self._first_timer.cancel()
        self._build_messages()
        self._desc_pub.publish(String(data=self.sim.urdf))
        self.get_logger().info(
            f'scenario {self.sim.scenario.name} ({self.sim.scenario.terrain.kind}), '
            f'profile {self.sim.config.profile} (wheel mu {self.sim.config.wheel_mu}), '
            f'{self.params.mode}, {self.params.control_rate_hz:g} Hz control / '
            f'{self.params.physics_rate_hz:g} Hz physics, seed {self.params.seed}'
            + ('' if self.sim.gui or not self.params.gui else ', no display: headless'))
        # Sample 0 goes out once the controller can hear it and answer (or after
        # graph_wait_s), so that every run starts from the same first answered sample: a
        # sample published before its readers are matched is lost.
        self._graph_deadline = time.monotonic() + (
            self.params.graph_wait_s if self.params.mode == 'lockstep' else 0.0)
        self._graph_ready_since = None
        self._settled_endpoints = None   # the readers and writers the last episode began with
        self._start_timer = self.create_timer(0.02, self._on_start_timer,
                                              clock=self._steady)
        self.create_service(Trigger, '~/reset_episode', self._on_reset_episode)

    def _new_episode(self):
        """Zero the per-episode counters and the lockstep state."""
        self.missed_cycles = 0
        self.rejected_commands = 0
        self.stale_commands = 0       # valid, but answering an older sample
        self.missed_cmd_vel = 0       # promised driver commands that did not come
        self._torque_ready = False    # lockstep: this sample's torques are applied
        self._cmd_stamps = set()      # stamps [ns] of driver commands received
        self._ended_published = False

    def _on_reset_episode(self, request, response):
        """Start a new episode from the current parameters (``~/reset_episode``).

        The simulator is rebuilt exactly as at start-up, so an episode on a live node equals
        the same episode on a fresh one; sample 0 goes out as at start-up (once the readers
        are matched). A parameter set that does not build (an unknown scenario or profile,
        say) is refused with the reason and the current simulator stays.
        """
        values = {name: self.get_parameter(name).value for name in PARAMETERS}
        try:
            params = validate(values)
            sim = build_simulator(params)
        except ChugoError as exc:
            response.success, response.message = False, f'episode refused: {exc}'
            self.get_logger().warn(response.message)
            return response
        self._start_timer.cancel()
        self._timer.cancel()
        self._first_timer.cancel()
        if self._exit_timer is not None:
            self._exit_timer.cancel()
        self.sim.close()
        self.sim, self.params = sim, params
        self.episode += 1
        self._new_episode()
        self._build_messages()
        self._desc_pub.publish(String(data=self.sim.urdf))
        self.get_logger().info(
            f'episode {self.episode}: scenario {sim.scenario.name}, profile '
            f'{sim.config.profile} (wheel mu {sim.config.wheel_mu}), seed {params.seed}')
        self._graph_deadline = time.monotonic() + (
            params.graph_wait_s if params.mode == 'lockstep' else 0.0)
        self._graph_ready_since = None
        if self._settled_endpoints is not None and \
                self._endpoints() == self._settled_endpoints:
            # the very endpoints the last episode started with, matched both ways since
            self._graph_ready_since = time.monotonic() - SETTLE_S
        self._start_timer.reset()
        response.success = True
        response.message = f'episode {self.episode} started'
        return response

    def _start_reader_here(self) -> bool:
        """Return whether ``start_reader`` (if set) reads ``sim/odom``.

        The counts alone let any reader of the truth stand in for the driver that holds
        sample 0 by subscribing last: the run then started before the driver listened and
        waited ``lockstep_timeout_s`` at the first command boundary for its command.
        """
        name = self.params.start_reader
        return not name or any(info.node_name == name for info in
                               self.get_subscriptions_info_by_topic(self._odom_pub.topic_name))

    def _on_start_timer(self):
        now = time.monotonic()
        ready = self._wheel_pub.get_subscription_count() >= self.params.min_subscribers and \
            self._analog_pub.get_subscription_count() >= \
            self.params.min_analog_subscribers and \
            min(self._odom_pub.get_subscription_count(),
                self._config_pub.get_subscription_count()) >= \
            self.params.min_truth_subscribers and \
            self.count_publishers(self._command_topic) > 0 and self._start_reader_here()
        if not ready:
            self._graph_ready_since = None
        elif self._graph_ready_since is None:
            self._graph_ready_since = now
        settled = ready and now - self._graph_ready_since >= SETTLE_S
        if not (settled or now >= self._graph_deadline):
            return
        self._start_timer.cancel()
        self._settled_endpoints = self._endpoints() if settled else None
        if not settled and self.params.mode == 'lockstep':   # realtime starts at once
            self.get_logger().warn(
                f'no controller after {self.params.graph_wait_s} s: starting anyway')
        self._publish(self.sim.sample())
        self._timer.reset()
        if self.params.mode == 'lockstep' and self._face is None and \
                self.sim.sample().stamp_ns == 0:
            wait = self.params.first_sample_wait_s
            if wait <= 0.0:          # no answer is coming: zero torques, and on
                self._advance()
            elif self.params.lockstep_timeout_s > wait:
                self._first_timer.reset()

    def _endpoints(self) -> frozenset:
        """Return the GIDs of the readers sample 0 waits for and of the command's writers."""
        readers = (self._wheel_pub, self._analog_pub, self._odom_pub, self._config_pub)
        out = {(pub.topic_name, bytes(info.endpoint_gid)) for pub in readers
               for info in self.get_subscriptions_info_by_topic(pub.topic_name)}
        command = self.resolve_topic_name(self._command_topic)
        out.update((command, bytes(info.endpoint_gid))
                   for info in self.get_publishers_info_by_topic(command))
        return frozenset(out)

    def _on_first_timer(self):
        """Sample 0 unanswered (no stamp-0 answer comes): the missed cycle, without 2 s."""
        self._first_timer.cancel()
        if self.sim.status.ended or self.sim.sample().stamp_ns != 0 or self._torque_ready:
            return
        self.missed_cycles += 1
        self.get_logger().info(
            f'no command for sample 0 within {self.params.first_sample_wait_s} s (the '
            'stamp policy rejects stamp 0): holding the zero torques (1 missed)')
        self._advance()

    def _refuse_changes(self, changes):
        names = [p.name for p in changes
                 if p.name in PARAMETERS and p.name not in EPISODE_PARAMETERS]
        if names:
            return SetParametersResult(successful=False,
                                       reason=f'{names} are read at start only')
        values = {name: self.get_parameter(name).value for name in PARAMETERS}
        values.update({p.name: p.value for p in changes if p.name in PARAMETERS})
        try:
            validate(values)
        except (ChugoError, TypeError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    # -------------------------------------------------------------- commands
    def _parse(self, msg):
        """Return the efforts in the simulator's wheel order (ChugoError if malformed)."""
        return named_values(msg, self.sim.wheel_names, 'effort')

    def _on_command(self, msg):
        try:
            tau = self._parse(msg)
        except ChugoError as exc:
            self.rejected_commands += 1
            self.get_logger().warn(f'wheel_effort_commands dropped: {exc}',
                                   throttle_duration_sec=2.0)
            return
        if np.any(np.abs(tau) > self.sim.torque_limit_nm):
            self.get_logger().warn(
                f'wheel torque beyond the motor limit ±{self.sim.torque_limit_nm} N·m '
                'clamped', throttle_duration_sec=2.0)
        stamp_ns = stamp_to_ns(msg.header.stamp)
        if self.params.mode == 'realtime':
            self.sim.apply_torques(tau)
            return
        if stamp_ns != self.sim.sample().stamp_ns or self.sim.status.ended or \
                self._torque_ready:
            self.stale_commands += 1     # late (the timeout handled it) or a second answer
            return
        self.sim.apply_torques(tau)
        self._torque_ready = True
        self._advance_if_answered()

    def _on_array_command(self, msg):
        """ros2_control mode: the first valid array after sample t answers t."""
        try:
            tau = self._face.parse_command(msg)
        except ChugoError as exc:
            self.rejected_commands += 1
            self.get_logger().warn(f'{self._command_topic} dropped: {exc}',
                                   throttle_duration_sec=2.0)
            return
        if self.params.mode == 'realtime':
            self.sim.apply_torques(tau)
            return
        if self.sim.status.ended or self._torque_ready:
            self.stale_commands += 1
            return
        self.sim.apply_torques(tau)
        self._torque_ready = True
        self._advance_if_answered()

    def _on_cmd_vel(self, msg):
        if len(self._cmd_stamps) > 1000:  # stamps far ahead of the simulation: garbage
            self._cmd_stamps.clear()
        self._cmd_stamps.add(stamp_to_ns(msg.header.stamp))
        if self._torque_ready:
            self._advance_if_answered()

    def _needs_cmd(self, stamp_ns: int) -> bool:
        """Return whether the driver promised a command stamped with this sample."""
        period = self._cmd_period_ns
        return period > 0 and stamp_ns > 0 and \
            stamp_ns // period > (stamp_ns - self._step_ns) // period

    def _advance_if_answered(self):
        """Step once this sample has its torques and, if promised, its driver command."""
        stamp_ns = self.sim.sample().stamp_ns
        if self._needs_cmd(stamp_ns) and stamp_ns not in self._cmd_stamps:
            return
        self._cmd_stamps = {s for s in self._cmd_stamps if s > stamp_ns}
        self._advance()

    def _on_timer(self):
        if self.sim.status.ended:
            return
        if self.params.mode == 'lockstep':
            if self._torque_ready:
                self.missed_cmd_vel += 1
                self.get_logger().warn(
                    f'no cmd_vel stamped t = {self.sim.t_s:.3f} s within '
                    f'{self.params.lockstep_timeout_s} s: going on without it '
                    f'({self.missed_cmd_vel} missed)', throttle_duration_sec=5.0)
            else:
                self.missed_cycles += 1
                self.get_logger().warn(
                    f'no command for t = {self.sim.t_s:.3f} s within '
                    f'{self.params.lockstep_timeout_s} s: holding the last one '
                    f'({self.missed_cycles} missed)', throttle_duration_sec=5.0)
        self._advance()

    def _advance(self):
        self._torque_ready = False
        sample = self.sim.step()
        self._publish(sample)
        if self.params.mode == 'lockstep':
            self._timer.reset()

    # -------------------------------------------------------------- publishing
    def _build_messages(self):
        """Build the per-sample messages once (names set once); :meth:`_publish` refills."""
        names = list(self.sim.wheel_names)
        self._clock_msg = ClockMsg()
        self._wheels_msg = JointState(name=names)
        self._analog_msg = JointState(name=list(self.sim.analog_names))
        self._q_msg = JointState(name=list(BodyConfiguration.NAMES))
        self._ground_msg = JointState(name=names)
        self._odom_msg = Odometry()
        self._odom_msg.header.frame_id = 'world'
        self._odom_msg.child_frame_id = 'base_link'

    def _publish(self, sample):
        # Messages built once and refilled; arrays assigned as array('d') (the generated
        # setters check a list element by element): the same values, less Python per sample.
        stamp = ns_to_stamp(sample.stamp_ns)
        self._clock_msg.clock = stamp
        self._clock_pub.publish(self._clock_msg)
        if self._face is not None:     # ros2_control mode
            self._wheel_pub.publish(self._face.joint_states(stamp, sample))
            self._analog_pub.publish(self._face.imu(stamp, sample))
        else:
            publish_joint_state(self._wheel_pub, self._wheels_msg, stamp,
                                sample.wheel_position_rad, sample.wheel_velocity_radps,
                                sample.wheel_effort_nm)
            publish_joint_state(self._analog_pub, self._analog_msg, stamp, sample.analog_v)
        truth = sample.truth
        self._odom_pub.publish(self._odometry(stamp, truth))
        publish_joint_state(self._config_pub, self._q_msg, stamp,
                            truth.configuration.as_array())
        if self._truth_pub.get_subscription_count() > 0:   # read by recorders only
            publish_joint_state(self._truth_pub, self._ground_msg, stamp,
                                truth.contact_angle_rad, truth.axle_speed_mps,
                                truth.normal_force_n)
        status = self.sim.status
        if status.ended or sample.step % 10 == 0:
            self._publish_status(sample, status)
        if status.ended and not self._ended_published:
            self._ended_published = True
            self.get_logger().info(f'scenario ended at t = {status.t_s:.2f} s: '
                                   f'{status.text} (missed cycles {self.missed_cycles})')
            if self.params.exit_on_end:
                self._timer.cancel()
                self._exit_timer = self.create_timer(0.5, self._shutdown,
                                                     clock=self._steady)

    def _publish_status(self, sample, status):
        msg = DiagnosticStatus(level=LEVELS[status.state], name='vehicle_sim: scenario',
                               message=status.text, hardware_id=self.sim.vehicle.name)
        values = {'scenario': self.sim.scenario.name, 'profile': self.sim.config.profile,
                  't_s': f'{sample.t_s:.3f}', 'stamp_ns': str(sample.stamp_ns),
                  'progress_m': f'{status.progress_m:.4f}', 'steps': str(sample.step),
                  'missed_cycles': str(self.missed_cycles),
                  'rejected_commands': str(self.rejected_commands),
                  'stale_commands': str(self.stale_commands),
                  'missed_cmd_vel': str(self.missed_cmd_vel),
                  'wheel_mu': f'{self.sim.config.wheel_mu:g}', 'episode': str(self.episode)}
        msg.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        self._status_pub.publish(msg)

    def _odometry(self, stamp, truth):
        msg = self._odom_msg
        msg.header.stamp = stamp
        pose = msg.pose.pose
        pose.position.x, pose.position.y, pose.position.z = truth.base_position_m.tolist()
        (pose.orientation.x, pose.orientation.y, pose.orientation.z,
         pose.orientation.w) = truth.base_orientation_xyzw.tolist()
        lin, ang = body_twist(truth)             # twist in base_link (child)
        twist = msg.twist.twist
        twist.linear.x, twist.linear.y, twist.linear.z = lin.tolist()
        twist.angular.x, twist.angular.y, twist.angular.z = ang.tolist()
        return msg

    def _shutdown(self):
        self._exit_timer.cancel()
        self.context.try_shutdown()

    def destroy_node(self):
        """Close the simulator, then destroy the node."""
        sim = getattr(self, 'sim', None)
        if sim is not None:
            sim.close()
        super().destroy_node()


def main(args=None) -> int:
    """Run the ``vehicle_sim`` node."""
    return run_node(VehicleSimNode, args=args)


if __name__ == '__main__':
    raise SystemExit(main())
