"""Parameter specifications and validation for the control nodes (no ROS).

Each node declares the :class:`ParamSpec` list of its section in ``config/controller.yaml``;
the pure ``*_settings`` functions turn a name → value mapping into a frozen settings
dataclass or raise :class:`ChugoError` naming the offending parameter. Nodes call them at
start-up and again for every runtime change (invalid changes are rejected).
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Mapping

from chugo_vehicle.core.allocation import DEFAULT_INTEGRAL_SHARING, DEFAULT_TRACTION_MU
from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.estimator import EstimatorSettings, SPEED_RULES
from chugo_vehicle.core.kinematics import DEFAULT_ALPHA_MAX_RAD, MODEL_NAMES, ReferenceModel
from chugo_vehicle.core.pid import PidGains
from chugo_vehicle.core.sensors import ChannelCalibration, CHANNELS
from chugo_vehicle.core.validation import check_ranges, number, ParamSpec


def _num(values: Mapping[str, Any], name: str, **bounds) -> float:
    return number(values[name], f'parameter {name}', **bounds)


# ---------------------------------------------------------------- sensor_bridge
def bridge_specs() -> list[ParamSpec]:
    """Return the sensor_bridge parameters."""
    specs = [
        ParamSpec('filter_time_constant_s', 0.02, 'first-order low-pass time constant; the '
                  'angle lags by this much, the rate by about twice it [s]', 0.0, 1.0),
        ParamSpec('input_min_v', 0.0, 'lowest valid I/O card reading [V]', -15.0, 15.0),
        ParamSpec('input_max_v', 5.0, 'highest valid I/O card reading [V]', -15.0, 15.0),
        ParamSpec('max_gap_s', 0.5, 'a longer gap between samples restarts the filter [s]',
                  1e-3, 60.0),
    ]
    for ch in CHANNELS:
        specs += [
            ParamSpec(f'{ch}.offset_v', 2.5, f'{ch}: reading at angle 0 [V]', -15.0, 15.0),
            ParamSpec(f'{ch}.gain_rad_per_v', 0.5, f'{ch}: calibration gain [rad/V]',
                      1e-6, 100.0),
            ParamSpec(f'{ch}.sign', 1, f'{ch}: +1 or -1 (mounting direction)', -1, 1),
            ParamSpec(f'{ch}.min_rad', -1.2, f'{ch}: lowest plausible angle [rad]',
                      -math.pi, math.pi),
            ParamSpec(f'{ch}.max_rad', 1.2, f'{ch}: highest plausible angle [rad]',
                      -math.pi, math.pi),
        ]
    return specs


#: The package's wheel and passive joint names (docs/interfaces.md).
WHEEL_NAMES = tuple(f'wheel_{i}' for i in range(1, 8))
PASSIVE_JOINT_NAMES = ('joint_1', 'joint_2')


def bridge_interface_specs() -> list[ParamSpec]:
    """Return the sensor_bridge's input-interface parameters (read at start only)."""
    return [
        ParamSpec('interface', 'analog', 'inputs: analog (analog_inputs) or ros2_control '
                  '(joint_states and imu)', read_only=True),
        ParamSpec('wheel_joint_names', WHEEL_NAMES, "ros2_control: the robot's joint names "
                  'of wheel_1 ... wheel_7', read_only=True),
        ParamSpec('passive_joint_names', PASSIVE_JOINT_NAMES, "ros2_control: the robot's "
                  'joint names of joint_1 and joint_2', read_only=True),
    ]


@dataclass(frozen=True)
class BridgeSettings:
    """Validated sensor_bridge settings."""

    filter_time_constant_s: float
    max_gap_s: float
    channels: Mapping[str, ChannelCalibration]


def bridge_settings(values: Mapping[str, Any]) -> BridgeSettings:
    """Validate sensor_bridge parameter values."""
    check_ranges(bridge_specs(), values)
    lo, hi = _num(values, 'input_min_v'), _num(values, 'input_max_v')
    channels = {}
    for ch in CHANNELS:
        sign = values[f'{ch}.sign']
        if sign not in (1, -1) or isinstance(sign, bool):
            raise ChugoError(f'parameter {ch}.sign: must be 1 or -1, got {sign!r}')
        channels[ch] = ChannelCalibration(
            offset_v=_num(values, f'{ch}.offset_v'),
            gain_rad_per_v=_num(values, f'{ch}.gain_rad_per_v', positive=True),
            sign=int(sign), min_rad=_num(values, f'{ch}.min_rad'),
            max_rad=_num(values, f'{ch}.max_rad'), min_v=lo, max_v=hi).validate(ch)
    return BridgeSettings(filter_time_constant_s=_num(values, 'filter_time_constant_s',
                                                      low=0.0),
                          max_gap_s=_num(values, 'max_gap_s', positive=True),
                          channels=channels)


# ---------------------------------------------------------------- body_estimator
def estimator_specs() -> list[ParamSpec]:
    """Return the body_estimator parameters."""
    return [
        ParamSpec('sync_tolerance_s', 0.002, 'joint, tilt and wheel samples within this '
                  'of each other form one synchronised sample [s]', 0.0, 1.0),
        ParamSpec('geometry_sigma_m', 0.004, 'trust in "the rear axle lies on the trail" [m]',
                  1e-5, 1.0),
        ParamSpec('odometry_sigma_m', 0.02, 'trust in the odometric middle-axle position [m]',
                  1e-5, 1.0),
        ParamSpec('search_window_m', 0.03, 'half-width of the rear-link position search [m]',
                  1e-4, 0.5),
        ParamSpec('speed_rule', 'slowest', 'middle-axle speed from the groups: median of '
                  'three, or the slower rear-link group (docs/estimator.md)',
                  choices=SPEED_RULES),
        ParamSpec('front_chord_m', 0.02, 'trail chord giving the front axle direction of '
                  'travel [m]', 1e-3, 0.2),
        ParamSpec('input_lag_s', 0.01, 'lag of the bridged angles the estimator undoes '
                  '(at most the bridge filter time constant) [s]', 0.0, 1.0),
        ParamSpec('odom_frame_id', 'odom', 'frame of the odometry pose', read_only=True),
        ParamSpec('base_frame_id', 'base_link', 'child frame of the odometry',
                  read_only=True),
        ParamSpec('max_wheel_speed_radps', 200.0, 'wheel speeds beyond this are garbage '
                  '[rad/s]', 1.0, 1e4),
    ]


@dataclass(frozen=True)
class EstimatorNodeSettings:
    """Validated body_estimator settings."""

    sync_tolerance_s: float
    estimator: EstimatorSettings
    odom_frame_id: str
    base_frame_id: str
    max_wheel_speed_radps: float


def estimator_settings(values: Mapping[str, Any]) -> EstimatorNodeSettings:
    """Validate body_estimator parameter values."""
    check_ranges(estimator_specs(), values)
    settings = EstimatorSettings(
        geometry_sigma_m=_num(values, 'geometry_sigma_m', positive=True),
        odometry_sigma_m=_num(values, 'odometry_sigma_m', positive=True),
        search_window_m=_num(values, 'search_window_m', positive=True),
        front_chord_m=_num(values, 'front_chord_m', positive=True),
        speed_rule=str(values['speed_rule']),
        input_lag_s=_num(values, 'input_lag_s', low=0.0)).validate()
    for name in ('odom_frame_id', 'base_frame_id'):
        if not isinstance(values[name], str) or not values[name]:
            raise ChugoError(f'parameter {name}: expected a non-empty string')
    return EstimatorNodeSettings(
        sync_tolerance_s=_num(values, 'sync_tolerance_s', low=0.0), estimator=settings,
        odom_frame_id=values['odom_frame_id'], base_frame_id=values['base_frame_id'],
        max_wheel_speed_radps=_num(values, 'max_wheel_speed_radps', positive=True))


# ---------------------------------------------------------------- reference_generator
MODELS = MODEL_NAMES
#: traction_controller allocation rules: none (eq. 19 only) | load (core/allocation.py).
ALLOCATIONS = ('none', 'load')


def allocation_for(model: str) -> str:
    """Return the traction_controller ``allocation`` a controller mode needs."""
    return 'load' if ReferenceModel.parse(model) is ReferenceModel.TRACTION else 'none'


#: ``chugo run``'s driver, in lockstep: one stamped cmd_vel per this much sim time, and the
#: simulator waits for each before its next sample (vehicle_sim ``lockstep_cmd_period_s``).
LOCKSTEP_CMD_PERIOD_S = 0.05
#: ``chugo run``'s driver node (graph/driver.py): the simulator's ``start_reader``. Its late
#: ``sim/odom`` reader holds sample 0 until the rest of the graph is up; no other reader of
#: ``sim/odom`` may stand in for it.
DRIVER_NODE = 'chugo_run'
#: ``chugo run`` in lockstep: the wall-time bound of the control nodes' waits for a message of
#: the same cycle (the reference generator's ``cmd_wait_s``, the controller's
#: ``reference_wait_s``). In lockstep these waits end when the message arrives, never by the
#: bound, unless a message is lost or the host stalls; a bound the host can exceed makes the
#: run depend on the host's load. A reliable sample lost on the way reaches its reader only
#: when the writer repeats it, which took about 5 s here (docs/bags.md, "Nothing lost"), so
#: the bound lies above that repair time.
LOCKSTEP_WAIT_S = 8.0
#: ``chugo run`` in lockstep: vehicle_sim's ``lockstep_timeout_s`` (config/sim.yaml: 2 s, for
#: graphs started by hand), above the control nodes' bound so that their late answer, not the
#: simulator's miss, decides a cycle. A child that dies ends the run at once (graph/episodes.py).
LOCKSTEP_TIMEOUT_S = 10.0


def run_overrides(node: str, controller: str, *, stamped_cmd_vel: bool = True,
                  realtime: bool = False, traction_mu: float | None = None) -> dict:
    """Return the parameters ``chugo run`` gives control node ``node`` beyond controller.yaml.

    The one home of that rule: the node graph (cli/run.py) and the core engine
    (eval/pipeline.py) both read it. ``traction_mu`` is the floor friction the traction
    mode's allocation assumes (``None``: controller.yaml's value).
    """
    out = {}
    if node == 'reference_generator':
        out['model'] = controller
        if stamped_cmd_vel:                 # the run's driver stamps each command
            out['use_stamped_cmd_vel'] = True
            if not realtime:                # ... one per LOCKSTEP_CMD_PERIOD_S of sim time
                out['lockstep_cmd_period_s'] = LOCKSTEP_CMD_PERIOD_S
                out['cmd_wait_s'] = LOCKSTEP_WAIT_S
    elif node == 'traction_controller':
        out['allocation'] = allocation_for(controller)
        if traction_mu is not None and out['allocation'] == 'load':
            out['traction_mu'] = float(traction_mu)
        # hardware timing: never wait; lockstep: a bound the host's load does not reach
        out['reference_wait_s'] = 0.02 if realtime else LOCKSTEP_WAIT_S
    return out


def reference_specs() -> list[ParamSpec]:
    """Return the reference_generator parameters (limits: 0 means off)."""
    return [
        ParamSpec('model', 'proposed', 'K(q) from: proposed (estimate) | fixed (flat) | '
                  'oracle (simulator ground truth) | traction (as proposed)', choices=MODELS),
        ParamSpec('alpha_max_rad', DEFAULT_ALPHA_MAX_RAD, 'proposed/traction: contact angles '
                  'are clipped to ± this for the references (pi/2 = off) [rad]', 0.01,
                  math.pi / 2, read_only=True),
        ParamSpec('use_stamped_cmd_vel', False, 'cmd_vel is geometry_msgs/TwistStamped',
                  read_only=True),
        ParamSpec('cmd_vel_timeout_s', 0.5, 'older cmd_vel gives zero references [s]',
                  1e-3, 60.0),
        ParamSpec('lockstep_cmd_period_s', 0.0, 'stamped cmd_vel, lockstep: a command comes '
                  'stamped at every multiple of this; a sample after one waits (wall, at most '
                  'cmd_wait_s) until that command is here (0 = off) [s]', 0.0, 10.0,
                  read_only=True),
        ParamSpec('cmd_wait_s', 0.5, 'longest wall wait of a sample for its stamped command '
                  '[s]', 0.0, 10.0),
        ParamSpec('cmd_linear_max_mps', 2.0, 'a cmd_vel faster than this is rejected as '
                  'garbage [m/s]', 1e-3, 100.0),
        ParamSpec('cmd_angular_max_radps', 6.0, 'a cmd_vel yaw rate beyond this is rejected '
                  '[rad/s]', 1e-3, 100.0),
        ParamSpec('max_linear_velocity_mps', 0.0, 'clamp |ẋ|, |ẏ| (0 = off) [m/s]', 0.0, 100.0),
        ParamSpec('max_angular_velocity_radps', 0.0, 'clamp |θ̇| (0 = off) [rad/s]',
                  0.0, 100.0),
        ParamSpec('max_linear_accel_mps2', 0.0, 'rate limit on ẋ, ẏ (0 = off) [m/s²]',
                  0.0, 1000.0),
        ParamSpec('max_angular_accel_radps2', 0.0, 'rate limit on θ̇ (0 = off) [rad/s²]',
                  0.0, 1000.0),
        ParamSpec('min_cos', 0.2, 'smallest |cos| in a K(q) ratio before it is clamped',
                  0.01, 0.99, read_only=True),
    ]


@dataclass(frozen=True)
class ReferenceSettings:
    """Validated reference_generator settings."""

    model: ReferenceModel
    use_stamped_cmd_vel: bool
    cmd_vel_timeout_s: float
    lockstep_cmd_period_s: float
    cmd_wait_s: float
    cmd_linear_max_mps: float
    cmd_angular_max_radps: float
    max_linear_velocity_mps: float
    max_angular_velocity_radps: float
    max_linear_accel_mps2: float
    max_angular_accel_radps2: float
    min_cos: float
    alpha_max_rad: float


def reference_settings(values: Mapping[str, Any]) -> ReferenceSettings:
    """Validate reference_generator parameter values."""
    check_ranges(reference_specs(), values)
    if not isinstance(values['use_stamped_cmd_vel'], bool):
        raise ChugoError('parameter use_stamped_cmd_vel: expected true or false')
    names = [s.name for s in reference_specs()
             if s.name not in ('model', 'use_stamped_cmd_vel')]
    nums = {n: _num(values, n, low=0.0) for n in names}
    return ReferenceSettings(model=ReferenceModel.parse(values['model']),
                             use_stamped_cmd_vel=values['use_stamped_cmd_vel'], **nums)


# ---------------------------------------------------------------- traction_controller
def controller_specs(torque_limit_nm: float) -> list[ParamSpec]:
    """Return the traction_controller parameters (τmax capped by the motor's limit)."""
    return [
        ParamSpec('kp', 0.3, 'proportional gain of eq. (17) [N·m/(rad/s)]', 0.0, 100.0),
        # kp and ki: chosen by bench/tune_controller.py (docs/tuning.md).
        ParamSpec('ki', 30.0, 'integral gain of eq. (17) [N·m/rad]', 0.0, 1000.0),
        ParamSpec('kd', 0.0, 'derivative gain of eq. (17), on the filtered measurement '
                  '[N·m·s/(rad/s)]', 0.0, 10.0),
        ParamSpec('derivative_filter_s', 0.02, 'time constant of the measurement filter '
                  'the derivative acts on [s]', 0.0, 1.0),
        ParamSpec('torque_max_nm', float(torque_limit_nm), 'τmax of eq. (18); default and '
                  'upper bound: the motor limit in vehicle.yaml [N·m]', 1e-3,
                  float(torque_limit_nm)),
        ParamSpec('reference_timeout_s', 0.05, 'a reference older than this (vs. the wheel '
                  'sample) gives zero torque [s]', 1e-3, 10.0),
        ParamSpec('sensor_timeout_s', 0.25, 'no wheel_states for this long (node time: '
                  'wall, or sim time under use_sim_time) publishes zero torque [s]', 1e-3, 10.0),
        ParamSpec('reference_wait_s', 0.2, 'how long a wheel sample may wait for the '
                  "previous sample's reference (wall time) [s]", 0.0, 10.0),
        ParamSpec('control_period_s', 0.01, 'nominal control period [s]', 1e-4, 1.0),
        ParamSpec('max_wheel_speed_radps', 200.0, 'wheel speeds or references beyond this '
                  'are garbage [rad/s]', 1.0, 1e4),
        ParamSpec('stop_decel_radps2', 15.0, 'with stale references and fresh wheel_states '
                  'the reference ramps to 0 at this wheel deceleration [rad/s^2]', 0.1, 1e4),
        ParamSpec('allocation', 'none', 'torque allocation before eq. (19): none | load '
                  '(keep each wheel inside traction_mu * N_hat; the traction mode)',
                  choices=ALLOCATIONS),
        ParamSpec('traction_mu', DEFAULT_TRACTION_MU, 'mu_hat of the load allocation '
                  '(default: Table I static friction)', 0.01, 5.0),
        ParamSpec('integral_sharing', DEFAULT_INTEGRAL_SHARING, 'allocation load: per '
                  "control step, move this fraction of each tangent set's integral torques "
                  'to their load-proportional split (0 = per-wheel integrators)', 0.0, 1.0),
        ParamSpec('configuration_timeout_s', 0.05, 'allocation load: a body_configuration '
                  'older than this (vs. the wheel sample) falls back to eq. (19) [s]',
                  1e-3, 10.0),
    ]


def command_specs(wheel_names) -> list[ParamSpec]:
    """Return the traction_controller's ros2_control output parameters (read at start only).

    ``command_joints`` defaults to the declared ``wheel_joint_names``: declare
    :func:`command_joints_spec` after these.
    """
    return [
        ParamSpec('wheel_joint_names', tuple(wheel_names), "ros2_control: the robot's joint "
                  'names of the wheels, in the order of the vehicle description', read_only=True),
        ParamSpec('effort_array_topic', '', 'ros2_control: also publish the torques as a '
                  'std_msgs/Float64MultiArray on this topic; empty = off', read_only=True),
    ]


def command_joints_spec(wheel_joints) -> ParamSpec:
    """Return the ``command_joints`` parameter (default: the declared wheel joint names)."""
    return ParamSpec('command_joints', tuple(wheel_joints), 'ros2_control: the joint order '
                     'of the effort array (the JointGroupEffortController joints)',
                     read_only=True)


def default_pid_gains(torque_limit_nm: float) -> PidGains:
    """Return the traction_controller's declared default gains (τmax = the motor limit).

    One source for the node, the ROS-free harness and the benchmarks.
    """
    defaults = {s.name: s.default for s in controller_specs(torque_limit_nm)}
    return controller_settings(defaults, torque_limit_nm).gains


@dataclass(frozen=True)
class ControllerSettings:
    """Validated traction_controller settings."""

    gains: PidGains
    reference_timeout_s: float
    sensor_timeout_s: float
    reference_wait_s: float
    control_period_s: float
    max_wheel_speed_radps: float
    stop_decel_radps2: float
    allocation: str
    traction_mu: float
    integral_sharing: float
    configuration_timeout_s: float


def controller_settings(values: Mapping[str, Any], torque_limit_nm: float) \
        -> ControllerSettings:
    """Validate traction_controller parameter values."""
    check_ranges(controller_specs(torque_limit_nm), values)
    gains = PidGains(kp=_num(values, 'kp', low=0.0), ki=_num(values, 'ki', low=0.0),
                     kd=_num(values, 'kd', low=0.0),
                     torque_max_nm=_num(values, 'torque_max_nm', positive=True,
                                        high=torque_limit_nm),
                     derivative_filter_s=_num(values, 'derivative_filter_s', low=0.0))
    return ControllerSettings(
        gains=gains.validate(),
        reference_timeout_s=_num(values, 'reference_timeout_s', positive=True),
        sensor_timeout_s=_num(values, 'sensor_timeout_s', positive=True),
        reference_wait_s=_num(values, 'reference_wait_s', low=0.0),
        control_period_s=_num(values, 'control_period_s', positive=True),
        max_wheel_speed_radps=_num(values, 'max_wheel_speed_radps', positive=True),
        stop_decel_radps2=_num(values, 'stop_decel_radps2', positive=True),
        allocation=str(values['allocation']).strip().lower(),
        traction_mu=_num(values, 'traction_mu', positive=True),
        integral_sharing=_num(values, 'integral_sharing', low=0.0, high=1.0),
        configuration_timeout_s=_num(values, 'configuration_timeout_s', positive=True))
