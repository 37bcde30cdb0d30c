"""``vehicle_sim``: the PyBullet stand-in for the prototype's hardware (a thin adapter).

Publishes (``docs/interfaces.md``): ``clock``, ``wheel_states``, ``analog_inputs``,
``robot_description`` (transient local), and the ground truth ``sim/odom``,
``sim/body_configuration``, ``sim/wheel_ground_truth``, ``sim/scenario_status``.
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
"""
from __future__ import annotations

from dataclasses import dataclass
import math
import time

import numpy as np

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.nodes._main import run_node

MODES = ('lockstep', 'realtime')


@dataclass(frozen=True)
class SimNodeParams:
    """The node's validated parameters."""

    scenario: str = 'step'
    profile: str = 'paper'
    mode: str = 'lockstep'
    seed: int = 0
    control_rate_hz: float = 100.0
    physics_rate_hz: float = 300.0
    lockstep_timeout_s: float = 0.5
    graph_wait_s: float = 5.0
    min_subscribers: int = 1
    min_analog_subscribers: int = 1
    min_truth_subscribers: int = 0
    lockstep_cmd_period_s: float = 0.0
    step_height_m: float | None = None
    slope_angle_deg: float | None = None
    slope_height_m: float | None = None
    wheel_model: str | None = None
    wheel_mu_static: float | None = None
    wheel_mu_kinetic: float | None = None
    gui: bool = False
    exit_on_end: bool = True
    sim_config_file: str | None = None
    scenarios_file: str | None = None


# name: (default, description, (min, max) or None)
PARAMETERS = {
    'scenario': ('step', 'scenario name in config/scenarios.yaml (flat, slope, step)', None),
    'profile': ('paper', 'physics profile in config/sim.yaml (paper, calibrated, climbing)',
                None),
    'mode': ('lockstep', 'lockstep (step on the stamped answer) or realtime', None),
    'seed': (0, 'seed of the sensor noise and of the physical perturbations',
             (0, 2 ** 31 - 1)),
    'control_rate_hz': (100.0, 'control (sample) rate [Hz]', (1.0, 1000.0)),
    'physics_rate_hz': (300.0, 'physics rate [Hz], an integer multiple of the control rate',
                        (1.0, 10000.0)),
    'lockstep_timeout_s': (0.5, 'wall time to wait for a command before a missed cycle [s]',
                           (0.001, 60.0)),
    'graph_wait_s': (5.0, 'lockstep: before sample 0, wait at most this long [s, wall] for '
                     'the readers the min_*subscribers parameters ask for and a '
                     'wheel_effort_commands publisher',
                     (0.0, 60.0)),
    'min_subscribers': (1, 'lockstep: wheel_states subscribers (controller, estimator, '
                        'recorder, ...) to wait for before sample 0', (0, 100)),
    'min_analog_subscribers': (1, 'lockstep: analog_inputs subscribers (sensor bridge, '
                               'recorder, ...) to wait for before sample 0', (0, 100)),
    'min_truth_subscribers': (0, 'lockstep: sim/odom and sim/body_configuration subscribers '
                              '(a driver, recorder, ...) to wait for before sample 0', (0, 100)),
    'lockstep_cmd_period_s': (0.0, 'lockstep: also wait for a cmd_vel (TwistStamped) stamped '
                              'with each sample that crosses a multiple of this period [s] '
                              '(a driver that promises one); 0 = off', (0.0, 10.0)),
    'step_height_m': (-1.0, 'step height override [m]; < 0 keeps the scenario value',
                      (-1.0, 1.0)),
    'slope_angle_deg': (-1.0, 'slope angle override [deg]; < 0 keeps the scenario value',
                        (-1.0, 89.0)),
    'slope_height_m': (-1.0, 'slope height override [m]; < 0 keeps the scenario value',
                       (-1.0, 1.0)),
    'wheel_model': ('', 'wheel collision model override (sphere, cylinder); empty = profile',
                    None),
    'wheel_mu_static': (-1.0, 'wheel static friction override; < 0 keeps the profile value',
                        (-1.0, 5.0)),
    'wheel_mu_kinetic': (-1.0, 'wheel kinetic friction override; < 0 keeps the profile value '
                         '(or its ratio to static, if only the static one is given)',
                         (-1.0, 5.0)),
    'gui': (False, 'open a PyBullet window (needs a display)', None),
    'exit_on_end': (True, 'shut down (exit 0) once the scenario has ended', None),
    'sim_config_file': ('', 'path of sim.yaml; empty = the installed config', None),
    'scenarios_file': ('', 'path of scenarios.yaml; empty = the installed config', None),
    # ros2_control interface mode (nodes/_ros2_control.py)
    'interface': ('native', 'native (wheel_states, analog_inputs, wheel_effort_commands) or '
                  'ros2_control (joint_states, imu, a Float64MultiArray of efforts)', None),
    'command_topic': ('effort_controller/commands', 'ros2_control: the effort array topic',
                      None),
}


def validate(raw: dict) -> SimNodeParams:
    """Build :class:`SimNodeParams` from raw parameter values (pure; raises ChugoError)."""
    def optional(name):
        value = float(raw[name])
        return None if value < 0.0 else value

    for name in ('control_rate_hz', 'physics_rate_hz', 'lockstep_timeout_s', 'graph_wait_s',
                 'step_height_m', 'lockstep_cmd_period_s',
                 'slope_angle_deg', 'slope_height_m', 'wheel_mu_static', 'wheel_mu_kinetic'):
        value = raw[name]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                not math.isfinite(value):
            raise ChugoError(f'parameter {name}: expected a finite number, got {value!r}')
    if raw['mode'] not in MODES:
        raise ChugoError(f'parameter mode: must be one of {MODES}, got {raw["mode"]!r}')
    if not str(raw['scenario']).strip():
        raise ChugoError('parameter scenario: must not be empty')
    if raw['seed'] < 0:
        raise ChugoError(f'parameter seed: must be >= 0, got {raw["seed"]}')
    if raw['lockstep_timeout_s'] <= 0.0 or raw['control_rate_hz'] <= 0.0:
        raise ChugoError('parameters lockstep_timeout_s and control_rate_hz must be > 0')
    ratio = raw['physics_rate_hz'] / raw['control_rate_hz']
    if ratio < 1.0 or abs(ratio - round(ratio)) > 1e-9:
        raise ChugoError(f'parameter physics_rate_hz ({raw["physics_rate_hz"]}) must be an '
                         f'integer multiple of control_rate_hz ({raw["control_rate_hz"]})')
    return SimNodeParams(
        scenario=str(raw['scenario']).strip(), profile=str(raw['profile']).strip(),
        mode=raw['mode'], seed=int(raw['seed']),
        control_rate_hz=float(raw['control_rate_hz']),
        physics_rate_hz=float(raw['physics_rate_hz']),
        lockstep_timeout_s=float(raw['lockstep_timeout_s']),
        graph_wait_s=float(raw['graph_wait_s']), min_subscribers=int(raw['min_subscribers']),
        min_analog_subscribers=int(raw['min_analog_subscribers']),
        min_truth_subscribers=int(raw['min_truth_subscribers']),
        lockstep_cmd_period_s=float(raw['lockstep_cmd_period_s']),
        step_height_m=optional('step_height_m'), slope_angle_deg=optional('slope_angle_deg'),
        slope_height_m=optional('slope_height_m'),
        wheel_model=str(raw['wheel_model']).strip() or None,
        wheel_mu_static=optional('wheel_mu_static'),
        wheel_mu_kinetic=optional('wheel_mu_kinetic'),
        gui=bool(raw['gui']), exit_on_end=bool(raw['exit_on_end']),
        sim_config_file=str(raw['sim_config_file']).strip() or None,
        scenarios_file=str(raw['scenarios_file']).strip() or None)


def build_simulator(params: SimNodeParams):
    """Return the :class:`VehicleSimulator` the parameters describe (ROS-free)."""
    from chugo_vehicle.core.vehicle import load_vehicle
    from chugo_vehicle.paths import config_path
    from chugo_vehicle.sim.config import load_scenario, load_sim_config
    from chugo_vehicle.sim.simulator import VehicleSimulator

    overrides = {'physics_rate_hz': params.physics_rate_hz,
                 'control_rate_hz': params.control_rate_hz}
    if params.wheel_model is not None:
        overrides['wheel_model'] = params.wheel_model
    config = load_sim_config(params.sim_config_file, params.profile,
                             mu_static=params.wheel_mu_static,
                             mu_kinetic=params.wheel_mu_kinetic, **overrides)
    scenario = load_scenario(params.scenario, params.scenarios_file,
                             step_height_m=params.step_height_m,
                             slope_angle_deg=params.slope_angle_deg,
                             slope_height_m=params.slope_height_m)
    vehicle = load_vehicle(config_path('vehicle.yaml'))
    return VehicleSimulator(vehicle, config, scenario, seed=params.seed, gui=params.gui)


def _make_node_class():
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
    from nav_msgs.msg import Odometry
    from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                    SetParametersResult)
    from rclpy.clock import Clock, ClockType
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock as ClockMsg
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from chugo_vehicle.core.kinematics import BodyConfiguration
    from chugo_vehicle.sim.simulator import RunState

    levels = {RunState.RUNNING: DiagnosticStatus.OK, RunState.SUCCESS: DiagnosticStatus.OK,
              RunState.TIMEOUT: DiagnosticStatus.WARN, RunState.FAILURE: DiagnosticStatus.ERROR}

    def stamp_of(ns: int):
        from builtin_interfaces.msg import Time
        return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    class VehicleSimNode(Node):
        """Adapter between :class:`VehicleSimulator` and the ROS graph."""

        def __init__(self):
            super().__init__('vehicle_sim')
            raw = {}
            for name, (default, text, bounds) in PARAMETERS.items():
                descriptor = ParameterDescriptor(description=text)
                if bounds is not None and isinstance(default, float):
                    descriptor.floating_point_range = [FloatingPointRange(
                        from_value=bounds[0], to_value=bounds[1], step=0.0)]
                elif bounds is not None:
                    descriptor.integer_range = [IntegerRange(
                        from_value=bounds[0], to_value=bounds[1], step=1)]
                raw[name] = self.declare_parameter(name, default, descriptor).value
            self.params = validate(raw)
            self.add_on_set_parameters_callback(self._refuse_changes)
            self.sim = build_simulator(self.params)
            self.missed_cycles = 0
            self.rejected_commands = 0
            self.stale_commands = 0       # valid, but answering an older sample
            self.missed_cmd_vel = 0       # promised driver commands that did not come
            self._torque_ready = False    # lockstep: this sample's torques are applied
            self._cmd_stamps = set()      # stamps [ns] of driver commands received
            self._ended_published = False
            reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
            latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
            self._clock_pub = self.create_publisher(ClockMsg, 'clock', reliable)
            self._face = None              # ros2_control mode: nodes/_ros2_control.py
            self._command_topic = 'wheel_effort_commands'
            if raw['interface'] == 'ros2_control':
                from sensor_msgs.msg import Imu
                from std_msgs.msg import Float64MultiArray

                from chugo_vehicle.nodes._ros2_control import Ros2ControlFace
                self._face = Ros2ControlFace(self.sim.wheel_names)
                self._command_topic = raw['command_topic']
                self._wheel_pub = self.create_publisher(JointState, 'joint_states', reliable)
                self._analog_pub = self.create_publisher(Imu, 'imu', reliable)
                self.create_subscription(Float64MultiArray, self._command_topic,
                                         self._on_array_command, reliable)
            elif raw['interface'] != 'native':
                raise ChugoError(f"parameter interface: 'native' or 'ros2_control', got "
                                 f"{raw['interface']!r}")
            else:
                self._wheel_pub = self.create_publisher(JointState, 'wheel_states', reliable)
                self._analog_pub = self.create_publisher(JointState, 'analog_inputs',
                                                         reliable)
                self.create_subscription(JointState, 'wheel_effort_commands',
                                         self._on_command, reliable)
            self._desc_pub = self.create_publisher(String, 'robot_description', latched)
            self._odom_pub = self.create_publisher(Odometry, 'sim/odom', reliable)
            self._config_pub = self.create_publisher(JointState, 'sim/body_configuration',
                                                     reliable)
            self._truth_pub = self.create_publisher(JointState, 'sim/wheel_ground_truth',
                                                    reliable)
            self._status_pub = self.create_publisher(DiagnosticStatus, 'sim/scenario_status',
                                                     reliable)
            self._cmd_period_ns = int(round(self.params.lockstep_cmd_period_s * 1e9)) \
                if self.params.mode == 'lockstep' else 0
            self._step_ns = int(round(1e9 / self.params.control_rate_hz))
            if self._cmd_period_ns > 0:
                from geometry_msgs.msg import TwistStamped
                self.create_subscription(TwistStamped, 'cmd_vel', self._on_cmd_vel, reliable)
            self._steady = Clock(clock_type=ClockType.STEADY_TIME)
            period = self.params.lockstep_timeout_s if self.params.mode == 'lockstep' \
                else 1.0 / self.params.control_rate_hz
            self._timer = self.create_timer(period, self._on_timer, clock=self._steady)
            self._timer.cancel()
            self._desc_pub.publish(String(data=self.sim.urdf))
            self.get_logger().info(
                f'scenario {self.sim.scenario.name} ({self.sim.scenario.terrain.kind}), '
                f'profile {self.sim.config.profile} (wheel mu {self.sim.config.wheel_mu}), '
                f'{self.params.mode}, {self.params.control_rate_hz:g} Hz control / '
                f'{self.params.physics_rate_hz:g} Hz physics, seed {self.params.seed}'
                + ('' if self.sim.gui or not self.params.gui else ', no display: headless'))
            # Sample 0 goes out once the controller can hear it and answer (or after
            # graph_wait_s): a sample published before discovery is lost, which made runs
            # start with a varying number of missed cycles and broke repeatability.
            self._graph_deadline = time.monotonic() + (
                self.params.graph_wait_s if self.params.mode == 'lockstep' else 0.0)
            self._graph_ready_since = None
            self._start_timer = self.create_timer(0.02, self._on_start_timer,
                                                  clock=self._steady)

        def _on_start_timer(self):
            now = time.monotonic()
            ready = self._wheel_pub.get_subscription_count() >= self.params.min_subscribers and \
                self._analog_pub.get_subscription_count() >= \
                self.params.min_analog_subscribers and \
                min(self._odom_pub.get_subscription_count(),
                    self._config_pub.get_subscription_count()) >= \
                self.params.min_truth_subscribers and \
                self.count_publishers(self._command_topic) > 0
            if ready and self._graph_ready_since is None:
                self._graph_ready_since = now
            # a short grace after discovery so the reliable endpoints are matched both ways
            settled = ready and now - self._graph_ready_since >= 0.3
            if not (settled or now >= self._graph_deadline):
                return
            self._start_timer.cancel()
            if not settled:
                self.get_logger().warn(
                    f'no controller after {self.params.graph_wait_s} s: starting anyway')
            self._publish(self.sim.sample())
            self._timer.reset()

        def _refuse_changes(self, changes):
            names = [p.name for p in changes if p.name in PARAMETERS]
            if names:
                return SetParametersResult(successful=False,
                                           reason=f'{names} are read at start only')
            return SetParametersResult(successful=True)

        # -------------------------------------------------------------- commands
        def _parse(self, msg):
            names = list(self.sim.wheel_names)
            if sorted(msg.name) != sorted(names) or len(msg.name) != len(names):
                raise ChugoError(f'expected wheel names {names}, got {list(msg.name)}')
            if len(msg.effort) != len(msg.name):
                raise ChugoError(f'{len(msg.effort)} efforts for {len(msg.name)} names')
            order = {n: i for i, n in enumerate(msg.name)}
            tau = np.array([msg.effort[order[n]] for n in names], dtype=float)
            if not np.all(np.isfinite(tau)):
                raise ChugoError(f'non-finite effort in {tau.tolist()}')
            return tau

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
            stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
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
            stamp = msg.header.stamp
            if len(self._cmd_stamps) > 1000:  # stamps far ahead of the simulation: garbage
                self._cmd_stamps.clear()
            self._cmd_stamps.add(stamp.sec * 1_000_000_000 + stamp.nanosec)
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
        def _publish(self, sample):
            stamp = stamp_of(sample.stamp_ns)
            self._clock_pub.publish(ClockMsg(clock=stamp))
            names = list(self.sim.wheel_names)
            if self._face is not None:     # ros2_control mode
                self._wheel_pub.publish(self._face.joint_states(stamp, sample))
                self._analog_pub.publish(self._face.imu(stamp, sample))
            else:
                wheels = JointState(name=names, position=sample.wheel_position_rad.tolist(),
                                    velocity=sample.wheel_velocity_radps.tolist(),
                                    effort=sample.wheel_effort_nm.tolist())
                wheels.header.stamp = stamp
                self._wheel_pub.publish(wheels)
                analog = JointState(name=list(self.sim.analog_names),
                                    position=sample.analog_v.tolist())
                analog.header.stamp = stamp
                self._analog_pub.publish(analog)
            truth = sample.truth
            self._odom_pub.publish(self._odometry(stamp, truth))
            q = JointState(name=list(BodyConfiguration.NAMES),
                           position=truth.configuration.as_array().tolist())
            q.header.stamp = stamp
            self._config_pub.publish(q)
            ground = JointState(name=names, position=truth.contact_angle_rad.tolist(),
                                velocity=truth.axle_speed_mps.tolist(),
                                effort=truth.normal_force_n.tolist())
            ground.header.stamp = stamp
            self._truth_pub.publish(ground)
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
            msg = DiagnosticStatus(level=levels[status.state], name='vehicle_sim: scenario',
                                   message=status.text, hardware_id=self.sim.vehicle.name)
            values = {'scenario': self.sim.scenario.name, 'profile': self.sim.config.profile,
                      't_s': f'{sample.t_s:.3f}', 'stamp_ns': str(sample.stamp_ns),
                      'progress_m': f'{status.progress_m:.4f}', 'steps': str(sample.step),
                      'missed_cycles': str(self.missed_cycles),
                      'rejected_commands': str(self.rejected_commands),
                      'stale_commands': str(self.stale_commands),
                      'missed_cmd_vel': str(self.missed_cmd_vel),
                      'wheel_mu': f'{self.sim.config.wheel_mu:g}'}
            msg.values = [KeyValue(key=k, value=v) for k, v in values.items()]
            self._status_pub.publish(msg)

        def _odometry(self, stamp, truth):
            msg = Odometry()
            msg.header.stamp = stamp
            msg.header.frame_id = 'world'
            msg.child_frame_id = 'base_link'
            pose = msg.pose.pose
            pose.position.x, pose.position.y, pose.position.z = truth.base_position_m.tolist()
            (pose.orientation.x, pose.orientation.y, pose.orientation.z,
             pose.orientation.w) = truth.base_orientation_xyzw.tolist()
            x, y, z, w = truth.base_orientation_xyzw
            rot = np.array([
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
            lin = rot.T @ truth.base_linear_velocity_mps      # twist in base_link (child)
            ang = rot.T @ truth.base_angular_velocity_radps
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

    return VehicleSimNode


def main(args=None) -> int:
    """Run the ``vehicle_sim`` node."""
    return run_node(lambda: _make_node_class()(), args=args)


if __name__ == '__main__':
    raise SystemExit(main())
