"""The ``vehicle_sim`` node's parameters, their validation and the simulator they build.

ROS-free: the node (``nodes/vehicle_sim.py``) declares :data:`SPECS`, turns the values
into :class:`SimNodeParams` with :func:`validate` and builds the :class:`VehicleSimulator`
with :func:`build_simulator`; ``eval/pipeline.py`` builds the same simulator without ROS.
:func:`body_twist` expresses the world-frame truth twist in ``base_link`` (nav_msgs/Odometry's
convention: the twist is in the child frame).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.validation import check_ranges, is_integer_multiple, number, ParamSpec
from chugo_vehicle.core.vehicle import load_vehicle
from chugo_vehicle.paths import config_path
from chugo_vehicle.sim.config import load_scenario, load_sim_config
from chugo_vehicle.sim.simulator import VehicleSimulator
from chugo_vehicle.sim.urdf import WHEEL_MODELS

MODES = ('lockstep', 'realtime')
INTERFACES = ('native', 'ros2_control')
#: What may change between episodes on a live node (set them, then call ``~/reset_episode``);
#: every other parameter is read at start only.
EPISODE_PARAMETERS = ('scenario', 'profile', 'seed', 'step_height_m', 'slope_angle_deg',
                      'slope_height_m', 'wheel_model', 'wheel_mu_static', 'wheel_mu_kinetic')


@dataclass(frozen=True)
class SimNodeParams:
    """The node's validated parameters (defaults: :data:`SPECS`)."""

    scenario: str
    profile: str
    mode: str
    seed: int
    control_rate_hz: float
    physics_rate_hz: float
    lockstep_timeout_s: float
    first_sample_wait_s: float
    graph_wait_s: float
    min_subscribers: int
    min_analog_subscribers: int
    min_truth_subscribers: int
    start_reader: str
    lockstep_cmd_period_s: float
    step_height_m: float | None
    slope_angle_deg: float | None
    slope_height_m: float | None
    wheel_model: str | None
    wheel_mu_static: float | None
    wheel_mu_kinetic: float | None
    gui: bool
    exit_on_end: bool
    sim_config_file: str | None
    scenarios_file: str | None
    interface: str
    command_topic: str


#: The node's parameters: nodes/vehicle_sim.py declares them (nodes/_common.declare_all).
SPECS = (
    ParamSpec('scenario', 'step', 'scenario name in scenarios_file (config/scenarios.yaml)'),
    ParamSpec('profile', 'paper', 'physics profile: a name under simulator.profiles in '
              'sim_config_file (config/sim.yaml)'),
    ParamSpec('mode', 'lockstep', 'lockstep (step on the stamped answer) or realtime',
              choices=MODES),
    ParamSpec('seed', 0, 'seed of the sensor noise and of the physical perturbations',
              0, 2 ** 31 - 1),
    ParamSpec('control_rate_hz', 100.0, 'control (sample) rate [Hz]', 1.0, 1000.0),
    ParamSpec('physics_rate_hz', 300.0, 'physics rate [Hz], an integer multiple of the '
              'control rate', 1.0, 10000.0),
    ParamSpec('lockstep_timeout_s', 2.0, 'wall time to wait for a command before a missed '
              'cycle [s]', 0.001, 60.0),
    ParamSpec('first_sample_wait_s', 0.05, 'lockstep: wall time to wait for an answer to '
              'sample 0 before stepping on with zero torques (a missed cycle) [s]; the '
              "package's nodes never answer it (stamp 0 reads as unstamped); 0 = step on at "
              'once, not counted as missed', 0.0, 60.0),
    ParamSpec('graph_wait_s', 5.0, 'lockstep: before sample 0, wait at most this long '
              '[s, wall] for the readers the min_*subscribers parameters ask for and a '
              'wheel_effort_commands publisher', 0.0, 60.0),
    ParamSpec('min_subscribers', 1, 'lockstep: wheel_states subscribers (controller, '
              'estimator, recorder, ...) to wait for before sample 0', 0, 100),
    ParamSpec('min_analog_subscribers', 1, 'lockstep: analog_inputs subscribers (sensor '
              'bridge, recorder, ...) to wait for before sample 0', 0, 100),
    ParamSpec('min_truth_subscribers', 0, 'lockstep: sim/odom and sim/body_configuration '
              'subscribers (a driver, recorder, ...) to wait for before sample 0', 0, 100),
    ParamSpec('start_reader', '', 'lockstep: sample 0 also waits for a sim/odom reader of '
              'the node of this name (a driver that holds sample 0 by subscribing last; '
              'other readers do not count for it); empty = readers by count only'),
    ParamSpec('lockstep_cmd_period_s', 0.0, 'lockstep: also wait for a cmd_vel '
              '(TwistStamped) stamped with each sample that crosses a multiple of this '
              'period [s] (a driver that promises one); 0 = off', 0.0, 10.0),
    ParamSpec('step_height_m', -1.0, 'step height override [m]; < 0 keeps the scenario '
              'value', -1.0, 1.0),
    ParamSpec('slope_angle_deg', -1.0, 'slope angle override [deg]; < 0 keeps the scenario '
              'value', -1.0, 89.0),
    ParamSpec('slope_height_m', -1.0, 'slope height override [m]; < 0 keeps the scenario '
              'value', -1.0, 1.0),
    ParamSpec('wheel_model', '', 'wheel collision model override (one of: '
              f'{", ".join(WHEEL_MODELS)}); empty = the profile value'),
    ParamSpec('wheel_mu_static', -1.0, 'wheel static friction override; < 0 keeps the '
              'profile value', -1.0, 5.0),
    ParamSpec('wheel_mu_kinetic', -1.0, 'wheel kinetic friction override; < 0 keeps the '
              'profile value (or its ratio to static, if only the static one is given)',
              -1.0, 5.0),
    ParamSpec('gui', False, 'open a PyBullet window (needs a display)'),
    ParamSpec('exit_on_end', True, 'shut down (exit 0) once the scenario has ended'),
    ParamSpec('sim_config_file', '', 'path of sim.yaml; empty = the installed config'),
    ParamSpec('scenarios_file', '', 'path of scenarios.yaml; empty = the installed config'),
    # ros2_control interface mode (nodes/_ros2_control.py)
    ParamSpec('interface', 'native', 'native (wheel_states, analog_inputs, '
              'wheel_effort_commands) or ros2_control (joint_states, imu, a '
              'Float64MultiArray of efforts)', choices=INTERFACES),
    ParamSpec('command_topic', 'effort_controller/commands', 'ros2_control: the effort '
              'array topic'),
)
#: Name → spec, in declaration order.
PARAMETERS = {spec.name: spec for spec in SPECS}
#: Name → declared default (what a node started without overrides has).
DEFAULTS = {spec.name: spec.default for spec in SPECS}
#: Overrides of this kind: < 0 means "keep the scenario's or the profile's value".
_OPTIONAL = ('step_height_m', 'slope_angle_deg', 'slope_height_m', 'wheel_mu_static',
             'wheel_mu_kinetic')


def param_specs() -> list[ParamSpec]:
    """Return the :class:`ParamSpec` list the node declares."""
    return list(SPECS)


def validate(raw: dict) -> SimNodeParams:
    """Build :class:`SimNodeParams` from raw parameter values (pure; raises ChugoError)."""
    check_ranges(SPECS, raw)
    floats = {name: number(raw[name], f'parameter {name}')
              for name in ('control_rate_hz', 'physics_rate_hz', 'lockstep_timeout_s',
                           'first_sample_wait_s', 'graph_wait_s', 'lockstep_cmd_period_s',
                           *_OPTIONAL)}
    optional = {name: None if floats[name] < 0.0 else floats[name] for name in _OPTIONAL}
    if not str(raw['scenario']).strip():
        raise ChugoError('parameter scenario: must not be empty')
    if not is_integer_multiple(floats['physics_rate_hz'], floats['control_rate_hz']):
        raise ChugoError(f'parameter physics_rate_hz ({raw["physics_rate_hz"]}) must be an '
                         f'integer multiple of control_rate_hz ({raw["control_rate_hz"]})')
    return SimNodeParams(
        scenario=str(raw['scenario']).strip(), profile=str(raw['profile']).strip(),
        mode=str(raw['mode']).strip().lower(), seed=int(raw['seed']),
        control_rate_hz=floats['control_rate_hz'], physics_rate_hz=floats['physics_rate_hz'],
        lockstep_timeout_s=floats['lockstep_timeout_s'],
        first_sample_wait_s=floats['first_sample_wait_s'],
        graph_wait_s=floats['graph_wait_s'],
        min_subscribers=int(raw['min_subscribers']),
        min_analog_subscribers=int(raw['min_analog_subscribers']),
        min_truth_subscribers=int(raw['min_truth_subscribers']),
        start_reader=str(raw['start_reader']).strip(),
        lockstep_cmd_period_s=floats['lockstep_cmd_period_s'],
        wheel_model=str(raw['wheel_model']).strip() or None,
        gui=bool(raw['gui']), exit_on_end=bool(raw['exit_on_end']),
        sim_config_file=str(raw['sim_config_file']).strip() or None,
        scenarios_file=str(raw['scenarios_file']).strip() or None,
        interface=str(raw['interface']).strip().lower(),
        command_topic=str(raw['command_topic']).strip(), **optional)


def build_simulator(params: SimNodeParams):
    """Return the :class:`VehicleSimulator` the parameters describe (ROS-free)."""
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


def rotation_matrix(q_xyzw) -> np.ndarray:
    """Return the rotation matrix of a unit quaternion (x, y, z, w): body → world."""
    x, y, z, w = q_xyzw
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def body_twist(truth) -> tuple[np.ndarray, np.ndarray]:
    """Return the truth's (linear, angular) velocity in ``base_link`` (world → body)."""
    rot = rotation_matrix(truth.base_orientation_xyzw)
    return (rot.T @ truth.base_linear_velocity_mps, rot.T @ truth.base_angular_velocity_radps)
