"""chugo run: run a scenario through the simulator and the four control nodes.

Starts ``sensor_bridge``, ``body_estimator``, ``reference_generator``,
``traction_controller`` (parameters from ``config/controller.yaml``), optionally
``bag_recorder``, then ``vehicle_sim`` (``config/sim.yaml``), each as its own process in its
own process group, all on one ROS domain of their own (``CHUGO_DOMAIN_ID`` if set) with DDS on
loopback. Publishes the scenario's body twist on ``cmd_vel`` (Table I: 0.25 m/s forward),
watches ``sim/scenario_status`` and stops every process when the scenario ends; prints one
summary line. Ctrl-C (or SIGTERM) stops every process cleanly.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time

import yaml

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.kinematics import MODEL_NAMES
from chugo_vehicle.core.params import run_overrides
from chugo_vehicle.nodes._main import PARENT_PID_ENV, StopRequest
from chugo_vehicle.paths import config_path
from chugo_vehicle.ros_env import reserve_domain_id, ros_environment

CONTROL_NODES = ('sensor_bridge', 'body_estimator', 'reference_generator',
                 'traction_controller')
CONTROLLERS = MODEL_NAMES
INTERFACES = ('native', 'ros2_control')
ROS2_CONTROL_COMMANDS = 'effort_controller/commands'
CMD_VEL_PERIOD_S = 0.05          # 20 Hz, well inside cmd_vel_timeout_s = 0.5 s
CMD_VEL_SIM_PERIOD_NS = 50_000_000  # once the simulator runs: one cmd_vel per 50 ms of sim time
#: The streams the live-graph boundary waits for the next recorder on (the control path).
RECORDED_TOPICS = ('wheel_states', 'analog_inputs', 'passive_joint_states', 'body_tilt',
                   'body_configuration', 'wheel_references', 'wheel_effort_commands',
                   'sim/odom', 'sim/body_configuration', 'sim/wheel_ground_truth',
                   'sim/scenario_status')
CMD_VEL_STALL_S = 0.25           # no sample for this long (wall): repeat the last cmd_vel


class _Stop(Exception):
    """Raised from the spin loop once SIGINT or SIGTERM asked for a stop."""


def add_parser(subparsers) -> None:
    """Register ``chugo run``."""
    parser = subparsers.add_parser('run', help='run a scenario through the full node graph')
    parser.add_argument('scenario', help='flat, slope or step (config/scenarios.yaml)')
    parser.add_argument('--controller', default='proposed', choices=CONTROLLERS,
                        help='reference model of the reference_generator')
    parser.add_argument('--record', metavar='DIR', help='record a bag into DIR')
    parser.add_argument('--seed', type=int, default=0,
                        help='seed of the sensor noise and the physical perturbations')
    parser.add_argument('--seeds', metavar='S1,S2,...',
                        help='run one episode per seed on one live graph (the nodes reset '
                        'between episodes); with --record DIR each gets DIR/seed_<S>, '
                        'with --summary-json a list of summaries')
    parser.add_argument('--angle', type=float, metavar='DEG',
                        help='slope angle (slope only; default 45)')
    parser.add_argument('--height', type=float, metavar='M',
                        help='step or slope height (default 0.09)')
    parser.add_argument('--profile', help='physics profile of config/sim.yaml')
    parser.add_argument('--mu-static', type=float, metavar='MU',
                        help="wheel static friction (default: the profile's)")
    parser.add_argument('--mu-kinetic', type=float, metavar='MU',
                        help="wheel kinetic friction (default: the profile's, or its ratio to "
                        'static times --mu-static)')
    parser.add_argument('--traction-mu', type=float, metavar='MU',
                        help="the traction mode's floor friction mu_hat (default: the simulated "
                        "floor's static friction, i.e. the profile's or --mu-static)")
    parser.add_argument('--realtime', action='store_true',
                        help='hardware-like timing instead of lockstep')
    parser.add_argument('--interface', default='native', choices=INTERFACES,
                        help='native (wheel_states / analog_inputs / wheel_effort_commands) or '
                        'ros2_control (joint_states + imu in, a Float64MultiArray on '
                        'effort_controller/commands out; docs/interfaces.md)')
    parser.add_argument('--video', metavar='FILE',
                        help='render the run to an animated GIF (PyBullet TinyRenderer, '
                        'offscreen, side view; from the recorded bag, a temporary one '
                        'without --record)')
    parser.add_argument('--no-cmd-vel', action='store_true',
                        help='do not publish cmd_vel (another process drives)')
    parser.add_argument('--heading-gain', type=float, default=2.0, metavar='PER_S',
                        help="the driver's heading hold on runs without a yaw command: "
                        'θ̇ = k·(ψ_start − ψ) from the simulated pose; 0 = off')
    parser.add_argument('--timeout', type=float, default=900.0, metavar='S',
                        help='wall-time limit of the whole run [s]')
    parser.add_argument('--summary-json', metavar='FILE', help='also write the summary here')
    parser.add_argument('--verbose', action='store_true', help="show the nodes' output")
    parser.set_defaults(func=run)


def _domain_id() -> int:
    text = os.environ.get('CHUGO_DOMAIN_ID')
    if text:
        try:
            value = int(text)
        except ValueError:
            raise ChugoError(f'CHUGO_DOMAIN_ID must be an integer, got {text!r}') from None
        if not 0 <= value <= 232:
            raise ChugoError(f'CHUGO_DOMAIN_ID must be in 0..232, got {value}')
        return value
    # Away from the small ids people pick by hand; held until this process exits.
    return reserve_domain_id()


def _validate(args, scenarios) -> None:
    if args.scenario not in scenarios:
        raise ChugoError(f'unknown scenario {args.scenario!r} (expected one of '
                         f'{", ".join(sorted(scenarios))})')
    if args.angle is not None:
        if args.scenario != 'slope':
            raise ChugoError('--angle applies to the slope scenario only')
        if not 0.0 < args.angle < 89.0:
            raise ChugoError(f'--angle must be in (0, 89) degrees, got {args.angle}')
    if args.height is not None:
        if args.scenario == 'flat':
            raise ChugoError('--height applies to the slope and step scenarios only')
        if not 0.0 < args.height <= 1.0:
            raise ChugoError(f'--height must be in (0, 1] m, got {args.height}')
    if args.seed < 0:
        raise ChugoError(f'--seed must be >= 0, got {args.seed}')
    if getattr(args, 'seeds', None) is not None:
        args.seed_list = _seed_list(args.seeds)
    if args.timeout <= 0.0:
        raise ChugoError('--timeout must be > 0')
    for flag, value in (('--mu-static', args.mu_static), ('--mu-kinetic', args.mu_kinetic),
                        ('--traction-mu', args.traction_mu)):
        if value is not None and not 0.0 < value <= 5.0:
            raise ChugoError(f'{flag} must be in (0, 5], got {value}')
    if args.mu_static is not None and args.mu_kinetic is not None and \
            args.mu_kinetic > args.mu_static:
        raise ChugoError(f'--mu-kinetic ({args.mu_kinetic}) must not exceed --mu-static '
                         f'({args.mu_static})')
    if not 0.0 <= args.heading_gain <= 50.0:
        raise ChugoError(f'--heading-gain must be in [0, 50] 1/s, got {args.heading_gain}')
    if args.profile is not None and args.profile not in _profiles():
        raise ChugoError(f'unknown --profile {args.profile!r} (config/sim.yaml has: '
                         f'{", ".join(sorted(_profiles()))})')
    if args.record:
        _check_record_dir(Path(args.record))
        for seed in getattr(args, 'seed_list', ()):
            _check_record_dir(_episode_bag(args.record, seed))
    if args.video is not None and not str(args.video).lower().endswith('.gif'):
        raise ChugoError(f'--video {args.video}: only .gif is written')


def _episode_bag(record: str, seed: int) -> Path:
    return Path(record) / f'seed_{seed}'


def _seed_list(text: str) -> list[int]:
    try:
        seeds = [int(item) for item in text.split(',')]
    except ValueError:
        raise ChugoError(f'--seeds: expected comma-separated integers, got {text!r}') from None
    if not seeds or min(seeds) < 0:
        raise ChugoError(f'--seeds: expected integers >= 0, got {text!r}')
    return seeds


def _profiles() -> tuple:
    """Return the physics profile names of config/sim.yaml (without loading PyBullet)."""
    path = config_path('sim.yaml')
    try:
        document = yaml.safe_load(path.read_text(encoding='utf-8'))
        return tuple(document['vehicle_sim']['ros__parameters']['simulator']['profiles'])
    except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
        raise ChugoError(f'cannot read the profiles in {path}: {exc}') from None


def _check_record_dir(path: Path) -> None:
    """Refuse a --record target the recorder could not create, before any process starts."""
    if path.exists():
        if not path.is_dir():
            raise ChugoError(f'--record {path}: exists and is not a directory')
        if any(path.iterdir()):
            raise ChugoError(f'--record {path}: directory exists and is not empty')
    try:  # created here, empty, as the recorder accepts it
        path.mkdir(parents=True, exist_ok=True)
        probe = path / '.chugo-write-check'
        probe.touch()
        probe.unlink()
    except OSError as exc:
        raise ChugoError(f'--record {path}: cannot create or write it: '
                         f'{exc.strerror or exc}') from None


def _scenarios() -> dict:
    """Return scenario name → commanded twist (ẋ, ẏ, θ̇) from config/scenarios.yaml.

    Read directly (not through the simulator package, which loads PyBullet): the simulator
    node validates the file in full when it starts.
    """
    path = config_path('scenarios.yaml')
    try:
        document = yaml.safe_load(path.read_text(encoding='utf-8'))
        raw = document['scenarios']
        out = {}
        for name, scenario in raw.items():
            cmd = (scenario or {}).get('command') or {}
            out[str(name)] = tuple(float(cmd.get(k, d)) for k, d in
                                   (('vx_mps', 0.25), ('vy_mps', 0.0), ('wz_radps', 0.0)))
    except (OSError, yaml.YAMLError, KeyError, TypeError, AttributeError, ValueError) as exc:
        raise ChugoError(f'cannot read the scenarios in {path}: {exc}') from None
    return out


def _executable(name: str) -> str | None:
    path = Path(sys.prefix) / 'bin' / name
    return str(path) if path.exists() else None


class Graph:
    """The child processes of one run, each in its own process group."""

    def __init__(self, env: dict, verbose: bool):
        self.env = env
        self.verbose = verbose
        self.procs: dict[str, subprocess.Popen] = {}
        self._logs = {}

    def start(self, name: str, argv: list[str]) -> None:
        """Start one node executable."""
        exe = _executable(name)
        if exe is None:
            raise ChugoError(f'{name} is not installed in {sys.prefix}')
        # A file, not a pipe: a chatty node must never block on a full pipe.
        log = None if self.verbose else tempfile.TemporaryFile(mode='w+')
        self._logs[name] = log
        # PARENT_PID_ENV: the child dies with this process (nodes/_main.py, PR_SET_PDEATHSIG)
        env = dict(self.env, **{PARENT_PID_ENV: str(os.getpid())})
        self.procs[name] = subprocess.Popen([exe, *argv], env=env, stdout=log,
                                            stderr=subprocess.STDOUT if log else None,
                                            stdin=subprocess.DEVNULL, text=True,
                                            start_new_session=True)

    def exited(self) -> dict:
        """Return name → returncode of every child that has exited."""
        return {n: p.returncode for n, p in self.procs.items() if p.poll() is not None}

    def stop(self, timeout_s: float = 8.0, names=None) -> dict:
        """SIGINT every group (or those ``names``), wait, SIGKILL what is left.

        Returns name → output tail; stopped processes are forgotten.
        """
        procs = {n: p for n, p in self.procs.items() if names is None or n in names}
        for proc in procs.values():
            self._signal(proc, signal.SIGINT)
        deadline = time.monotonic() + timeout_s
        tails = {}
        for name, proc in procs.items():
            self.procs.pop(name)
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                self._signal(proc, signal.SIGKILL)
                proc.wait()
            # The group may still hold grandchildren: make sure none outlive the run.
            self._signal(proc, signal.SIGKILL)
            log = self._logs.get(name)
            if log is not None:
                log.seek(0)
                tails[name] = log.read().strip().splitlines()[-3:]
                log.close()
        return tails

    @staticmethod
    def _signal(proc, sig) -> None:
        try:
            os.killpg(proc.pid, sig)
        except (ProcessLookupError, PermissionError):
            pass


def _param_text(value) -> str:
    """Return a parameter value as a ``--ros-args -p`` text (YAML: true, 0.5, name)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    return repr(value) if isinstance(value, float) else str(value)


def traction_mu(args) -> float | None:
    """Return the traction mode's μ̂: ``--traction-mu``, else the simulated floor's μs.

    The operator of a real robot sets it for the floor; in simulation the floor is the
    profile (with ``--mu-static``), without the seed's perturbation. ``None`` for the
    other modes (controller.yaml's value stands).
    """
    if args.controller != 'traction':
        return None
    if args.traction_mu is not None:
        return args.traction_mu
    from chugo_vehicle.sim.config import load_sim_config
    from chugo_vehicle.sim.node_params import DEFAULTS
    profile = args.profile or DEFAULTS['profile']
    return load_sim_config(profile=profile, mu_static=args.mu_static,
                           mu_kinetic=args.mu_kinetic).wheel_mu_static


def _node_args(params_file: Path, *overrides: str) -> list[str]:
    argv = ['--ros-args', '--params-file', str(params_file)]
    for item in overrides:
        argv += ['-p', item]
    return argv


def _sim_args(args) -> list[str]:
    live = getattr(args, 'seeds', None) is not None   # episodes on a live graph
    overrides = [f'scenario:={args.scenario}', f'seed:={args.seed}',
                 f'mode:={"realtime" if args.realtime else "lockstep"}',
                 f'exit_on_end:={"false" if live else "true"}']
    if args.profile:
        overrides.append(f'profile:={args.profile}')
    if args.height is not None:
        key = 'slope_height_m' if args.scenario == 'slope' else 'step_height_m'
        overrides.append(f'{key}:={args.height!r}')
    if args.angle is not None:
        overrides.append(f'slope_angle_deg:={args.angle!r}')
    if args.mu_static is not None:
        overrides.append(f'wheel_mu_static:={args.mu_static!r}')
    if args.mu_kinetic is not None:
        overrides.append(f'wheel_mu_kinetic:={args.mu_kinetic!r}')
    if args.interface == 'ros2_control':
        overrides += ['interface:=ros2_control', f'command_topic:={ROS2_CONTROL_COMMANDS}']
    if not args.no_cmd_vel:  # lockstep waits for our driver's stamped commands too
        overrides.append(f'lockstep_cmd_period_s:={CMD_VEL_SIM_PERIOD_NS / 1e9!r}')
    # config/sim.yaml also holds the non-ROS `simulator:` section rcl cannot parse; the node
    # reads that file itself, so only overrides go on its command line.
    argv = ['--ros-args']
    for item in overrides:
        argv += ['-p', item]
    return argv


class _Watcher:
    """The run's own rclpy node: cmd_vel publisher and scenario-status listener."""

    def __init__(self, domain_id: int, command, publish_cmd: bool, heading_gain: float = 0.0,
                 stop=None):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticStatus
        from geometry_msgs.msg import TwistStamped
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        self.context = Context()
        from rclpy.signals import SignalHandlerOptions
        # Our own handlers (StopRequest) set a flag that spin() turns into _Stop; rclpy's
        # would raise KeyboardInterrupt anywhere — once inside a destructor, where Python
        # swallowed it and the run went on.
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.stop = stop
        self.node = rclpy.create_node('chugo_run', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.status = None
        self.values = {}
        self.node.create_subscription(DiagnosticStatus, 'sim/scenario_status',
                                      self._on_status, qos)
        # TwistStamped, stamped with the sample it was computed from (the reference
        # generator runs with use_stamped_cmd_vel and applies it from the next sample on).
        self._cmd_pub = self.node.create_publisher(TwistStamped, 'cmd_vel', qos)
        self._cmd_msg = TwistStamped()
        self._cmd_msg.header.frame_id = 'base_link'
        self._twist = self._cmd_msg.twist
        self._twist.linear.x, self._twist.linear.y, self._twist.angular.z = \
            (float(v) for v in command)
        self._publish_cmd = publish_cmd
        self._command0 = tuple(float(v) for v in command)
        self._last_cmd = 0.0
        # Estimator error against the simulator's ground truth, matched by stamp.
        from sensor_msgs.msg import JointState
        self._estimates = {}
        self.alpha_errors = []          # (|Δα_rear|, |Δα_middle|, |Δα_front|) [rad]
        self.node.create_subscription(JointState, 'body_configuration',
                                      lambda m: self._on_configuration(m, False), qos)
        self.node.create_subscription(JointState, 'sim/body_configuration',
                                      lambda m: self._on_configuration(m, True), qos)
        # The driver keeps the heading it started with (as sim/harness.py's tracker does):
        # it looks at the vehicle (sim/odom), it is not part of the controller under test.
        # Once samples flow it publishes on the simulator's samples, not on wall time, so a
        # lockstep run gets the same commands at the same samples whatever the machine's
        # speed (runs repeat and replay sample for sample).
        self._heading_gain = heading_gain if command[2] == 0.0 else 0.0
        self._yaw0 = None
        self._yaw = None
        self._last_odom_ns = None   # stamp of the newest sim/odom sample (None: none yet)
        from nav_msgs.msg import Odometry
        self.node.create_subscription(Odometry, 'sim/odom', self._on_odom, qos)

    def new_episode(self) -> None:
        """Forget the last episode: status, α errors, heading, the command's stamp."""
        from builtin_interfaces.msg import Time
        self.status = None
        self.values = {}
        self._estimates = {}
        self.alpha_errors = []
        self._yaw0 = self._yaw = self._last_odom_ns = None
        self._cmd_msg.header.stamp = Time()
        self._twist.linear.x, self._twist.linear.y, self._twist.angular.z = self._command0
        self._last_cmd = 0.0

    def call(self, srv_type, name: str, request, timeout_s: float = 10.0):
        """Call a service and return its response (ChugoError if none in time)."""
        client = self.node.create_client(srv_type, name)
        try:
            deadline = time.monotonic() + timeout_s
            while not client.service_is_ready():
                if time.monotonic() > deadline:
                    raise ChugoError(f'service {name} not available')
                self.spin(0.05)
            future = client.call_async(request)
            while not future.done():
                if time.monotonic() > deadline:
                    raise ChugoError(f'service {name}: no answer within {timeout_s:g} s')
                self.spin(0.01)
            return future.result()
        finally:
            self.node.destroy_client(client)

    def _on_configuration(self, msg, truth: bool) -> None:
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        names = list(msg.name)
        try:
            values = [msg.position[names.index(n)] for n in
                      ('alpha_rear', 'alpha_middle', 'alpha_front')]
        except (ValueError, IndexError):
            return
        other = self._estimates.pop(key, None)
        if other is None:
            self._estimates[key] = (truth, values)
            if len(self._estimates) > 200:
                self._estimates.pop(next(iter(self._estimates)))
        elif other[0] != truth:
            self.alpha_errors.append([abs(a - b) for a, b in zip(values, other[1])])

    def alpha_error_summary(self) -> dict | None:
        """Return mean / p95 / max |α̂ − α| per group [deg] over the matched samples."""
        if not self.alpha_errors:
            return None
        import numpy as np
        err = np.degrees(np.array(self.alpha_errors))
        return {'samples': int(err.shape[0]),
                **{f'{stat}_deg': dict(zip(('rear', 'middle', 'front'),
                                           (round(float(v), 2) for v in values)))
                   for stat, values in (('mean', err.mean(axis=0)),
                                        ('p95', np.percentile(err, 95, axis=0)),
                                        ('max', err.max(axis=0)))}}

    def _on_odom(self, msg) -> None:
        o = msg.pose.pose.orientation
        self._yaw = math.atan2(2.0 * (o.w * o.z + o.x * o.y), 1.0 - 2.0 * (o.y * o.y + o.z * o.z))
        if self._yaw0 is None:
            self._yaw0 = self._yaw
        # On the samples that cross a multiple of CMD_VEL_SIM_PERIOD_NS (never stamp 0, which
        # TwistStamped reads as "unstamped"); the simulator, told the same period, waits
        # for this command before the next sample, so every run applies it at the same one.
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        previous, self._last_odom_ns = self._last_odom_ns, stamp_ns
        if self._publish_cmd and previous is not None and \
                stamp_ns // CMD_VEL_SIM_PERIOD_NS > previous // CMD_VEL_SIM_PERIOD_NS:
            self._cmd_msg.header.stamp = msg.header.stamp
            self._command()
            self._publish()

    def _command(self):
        if self._heading_gain > 0.0 and self._yaw is not None:
            error = math.remainder(self._yaw0 - self._yaw, 2.0 * math.pi)
            self._twist.angular.z = max(-1.0, min(1.0, self._heading_gain * error))
        return self._twist

    def _publish(self) -> None:
        self._cmd_pub.publish(self._cmd_msg)
        self._last_cmd = time.monotonic()

    def _on_status(self, msg) -> None:
        self.status = msg.message
        self.values = {kv.key: kv.value for kv in msg.values}

    def cmd_matched(self) -> int:
        """Return how many subscriptions our cmd_vel publisher is matched with."""
        return self._cmd_pub.get_subscription_count()

    def subscribers(self, topic: str) -> int:
        """Return how many subscriptions ``topic`` has in the graph."""
        return self.node.count_subscribers(topic)

    def spin(self, seconds: float) -> None:
        """Process callbacks for ``seconds``; keep cmd_vel alive while no samples arrive.

        Before the first sample cmd_vel goes out at 20 Hz wall time (so the first reference
        already has it); afterwards on the samples that cross a multiple of 50 ms of sim
        time (:meth:`_on_odom`), and only when samples stall is the last command repeated
        unchanged.
        """
        end = time.monotonic() + seconds
        while True:
            if self.stop is not None and self.stop.requested:
                raise _Stop()
            now = time.monotonic()
            period = CMD_VEL_PERIOD_S if self._last_odom_ns is None else CMD_VEL_STALL_S
            if self._publish_cmd and now - self._last_cmd >= period:
                self._publish()  # before the first sample: stamp 0 = "now"
            if now >= end:
                return
            self.executor.spin_once(timeout_sec=min(0.01, end - now))

    def close(self) -> None:
        """Publish a zero twist and shut the context down."""
        try:
            from geometry_msgs.msg import TwistStamped
            if self._publish_cmd:
                self._cmd_pub.publish(TwistStamped())
            self.executor.shutdown(timeout_sec=0.5)
            self.node.destroy_node()
        finally:
            import rclpy
            rclpy.try_shutdown(context=self.context)


def _outcome(status: str | None) -> tuple[str, str]:
    if not status:
        return 'error', 'no scenario status received'
    head, _, reason = status.partition(':')
    return head.strip(), reason.strip()


def run(args) -> int:
    """Run one scenario; return 0 once it has ended (whatever the outcome)."""
    scenarios = _scenarios()
    _validate(args, scenarios)
    command = scenarios[args.scenario]
    video_tmp = None
    if args.video and not args.record:       # the video is rendered from a recording
        video_tmp = tempfile.TemporaryDirectory(prefix='chugo_video_bag_')
        args.record = str(Path(video_tmp.name) / 'bag')
    domain = _domain_id()
    env = ros_environment(domain)
    os.environ.update({k: env[k] for k in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID',
                                           'AMENT_PREFIX_PATH')})
    controller_yaml = config_path('controller.yaml')
    graph = Graph(env, args.verbose)
    watcher = None
    start = time.monotonic()
    stop = StopRequest()  # SIGINT / SIGTERM → a flag the spin loop turns into _Stop
    stop.install()
    seeds = getattr(args, 'seed_list', None) or [args.seed]
    live = getattr(args, 'seeds', None) is not None
    if live:
        args.seed = seeds[0]
    summaries = []
    summary = {'scenario': args.scenario, 'controller': args.controller, 'seed': args.seed,
               'interface': args.interface,
               'domain_id': domain, 'profile': args.profile}
    record = _episode_bag(args.record, args.seed) if live and args.record else args.record
    code = 0
    try:
        watcher = _Watcher(domain, command, not args.no_cmd_vel, args.heading_gain, stop)
        for name in CONTROL_NODES:
            overrides = ['use_sim_time:=true'] + [
                f'{key}:={_param_text(value)}' for key, value in run_overrides(
                    name, args.controller, stamped_cmd_vel=not args.no_cmd_vel,
                    realtime=args.realtime, traction_mu=traction_mu(args)).items()]
            if args.interface == 'ros2_control' and name == 'sensor_bridge':
                overrides.append('interface:=ros2_control')
            if args.interface == 'ros2_control' and name == 'traction_controller':
                overrides.append(f'effort_array_topic:={ROS2_CONTROL_COMMANDS}')
            graph.start(name, _node_args(controller_yaml, *overrides))
        listeners = 2          # body_estimator and traction_controller on wheel_states
        ros2_control = args.interface == 'ros2_control'
        # what the simulator publishes: read by the bridge (and the recorder) natively, by
        # the bridge alone in ros2_control mode (which republishes wheel_states)
        raw_topic = 'joint_states' if ros2_control else 'analog_inputs'
        if args.record:
            if _executable('bag_recorder') is None:
                print('chugo run: warning: bag_recorder is not installed; not recording',
                      file=sys.stderr)
                record = None
            else:
                recorder = ['--ros-args', '-p', 'use_sim_time:=true']
                graph.start('bag_recorder', recorder + ['-p', f'output:={record}'])
                listeners += 1     # nothing the simulator publishes may go unrecorded

        def wait_for_graph():
            # The simulator publishes its first sample at start-up: bring the graph up first.
            _wait(lambda: watcher.subscribers('wheel_states') >= listeners
                  and watcher.subscribers(raw_topic) >= 1
                  and watcher.subscribers('body_configuration') >= 1
                  and watcher.subscribers('wheel_references') >= 1
                  # matched TwistStamped readers: the reference generator, and the recorder
                  # once it has switched from the contract's Twist to what we publish
                  and (args.no_cmd_vel or watcher.cmd_matched() >= listeners - 1),
                  watcher, graph, 30.0, 'the control nodes did not come up')
            watcher.spin(0.5)

        wait_for_graph()
        # analog_inputs: the sensor bridge and the recorder (a recorder alone once let the
        # first samples go out before the bridge was matched, so runs started differently)
        graph.start('vehicle_sim', _sim_args(args) + [
            '-p', f'min_subscribers:={1 if ros2_control else listeners}',
            '-p', f'min_analog_subscribers:={1 if ros2_control else listeners - 1}',
            # and this run's driver (sim/odom: heading hold, samples; ground truth: α error)
            '-p', f'min_truth_subscribers:={listeners - 1}'])
        from std_srvs.srv import Trigger
        for episode, seed in enumerate(seeds):
            if episode > 0:
                summaries.append(summary)
                summary = dict(summary, seed=seed)
                record = _episode_bag(args.record, seed) if record else None
                _next_episode(watcher, graph, seed, record, recorder if record else None)
                wait_for_graph()
                response = watcher.call(Trigger, '/vehicle_sim/reset_episode',
                                        Trigger.Request())
                if not response.success:
                    raise ChugoError(f'vehicle_sim refused episode {episode}: '
                                     f'{response.message}')
                episode_start = time.monotonic()
            else:
                episode_start = start
            _wait_for_end(watcher, graph, start, args.timeout, str(episode) if live else None)
            if record:
                watcher.spin(0.3)   # the last sample's answers reach the bag before it closes
            outcome, reason = _outcome(watcher.status)
            summary.update(outcome=outcome, reason=reason, status=watcher.status,
                           **{k: watcher.values.get(k) for k in
                              ('t_s', 'progress_m', 'missed_cycles', 'missed_cmd_vel',
                               'rejected_commands',
                               'profile', 'wheel_mu', 'steps')})
            if summary.get('profile') is None:
                summary['profile'] = args.profile
            summary['alpha_error'] = watcher.alpha_error_summary()
            summary['wall_s'] = round(time.monotonic() - episode_start, 3)
            if record:
                summary['bag'] = str(record)
            if live:
                _print_summary(args, summary)
    except (KeyboardInterrupt, _Stop):
        summary.update(outcome='interrupted', reason='interrupted')
        code = 130
    except ChugoError as exc:
        summary.update(outcome='error', reason=str(exc))
        code = 1
    finally:
        # the children are stopped in order (SIGINT, SIGKILL after 8 s): not interruptible
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        tails = graph.stop()
        if watcher is not None:
            watcher.close()
        stop.restore()
    if not live:
        summary['wall_s'] = round(time.monotonic() - start, 3)
        if args.video and code == 0:
            summary['video'] = _render_video(args)
        if video_tmp is not None:
            video_tmp.cleanup()
        elif args.record:
            summary['bag'] = str(args.record)
    summaries.append(summary)
    if args.summary_json:
        document = summaries if live else summary
        Path(args.summary_json).write_text(json.dumps(document, indent=2) + '\n')
    if code == 1:
        detail = '; '.join(f'{n}: {t[-1]}' for n, t in tails.items() if t)
        print(f'chugo run: error: {summary["reason"]}' + (f' ({detail})' if detail else ''),
              file=sys.stderr)
        return 1
    if code == 130:
        print('chugo run: interrupted; every process stopped', file=sys.stderr)
        return 130
    if not live:
        _print_summary(args, summary)
    return 0


def _print_summary(args, summary) -> None:
    seed = f' seed {summary["seed"]}' if getattr(args, 'seeds', None) is not None else ''
    print(f'chugo run {args.scenario} --controller {args.controller}{seed}: '
          f'{summary["outcome"]}'
          + (f' ({summary["reason"]})' if summary['reason'] else '')
          + f' at t = {summary.get("t_s")} s sim, progress {summary.get("progress_m")} m, '
          f'missed cycles {summary.get("missed_cycles")}, wall {summary["wall_s"]:.1f} s',
          flush=True)


def _wait_for_end(watcher, graph, start, timeout_s, episode) -> None:
    """Spin until the scenario status (of ``episode``, if given) reports an end."""
    while True:
        watcher.spin(0.1)
        current = episode is None or watcher.values.get('episode', '0') == episode
        outcome, _ = _outcome(watcher.status)
        if current and watcher.status is not None and outcome != 'running':
            return
        dead = graph.exited()
        if dead:
            if 'vehicle_sim' in dead and watcher.status and outcome != 'running':
                return
            raise ChugoError(f'process(es) exited early: {dead}')
        if time.monotonic() - start > timeout_s:
            raise ChugoError(f'no scenario end within --timeout {timeout_s:g} s')


def _next_episode(watcher, graph, seed: int, record, recorder) -> None:
    """Cross the episode boundary on a live graph (docs/nodes.md, "Episodes").

    The recorder (if any) closes its bag (the last answers have drained into it); the
    driver, then every control node (``~/reset``) forget the episode; the simulator gets the
    next seed; a new recorder starts on the next bag. The caller then waits for the graph and calls
    ``/vehicle_sim/reset_episode``.
    """
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    from std_srvs.srv import Trigger
    if recorder is not None:
        # every topic the recorder reads must have it back before the next sample 0
        before = {t: watcher.subscribers(t) for t in RECORDED_TOPICS}
        graph.stop(names=('bag_recorder',))
        # the graph forgets the old recorder before the new one may count as matched
        _wait(lambda: all(watcher.subscribers(t) < n for t, n in before.items()), watcher,
              graph, 10.0, 'the stopped bag_recorder stays in the graph')
    watcher.new_episode()
    for name in CONTROL_NODES:
        response = watcher.call(Trigger, f'/{name}/reset', Trigger.Request())
        if not response.success:
            raise ChugoError(f'{name} did not reset: {response.message}')
    request = SetParameters.Request(parameters=[Parameter('seed', value=seed)
                                                .to_parameter_msg()])
    result = watcher.call(SetParameters, '/vehicle_sim/set_parameters', request).results[0]
    if not result.successful:
        raise ChugoError(f'vehicle_sim refused seed {seed}: {result.reason}')
    if recorder is not None:
        graph.start('bag_recorder', recorder + ['-p', f'output:={record}'])
        _wait(lambda: all(watcher.subscribers(t) >= n for t, n in before.items()), watcher,
              graph, 30.0, 'the next bag_recorder did not come up')


def _render_video(args) -> dict:
    """Render the recorded run to ``args.video``; return frames, render time and path."""
    from chugo_vehicle.sim.config import load_scenario
    from chugo_vehicle.sim.video import render_gif
    key = 'slope_height_m' if args.scenario == 'slope' else 'step_height_m'
    overrides = {key: args.height} if args.height is not None else {}
    if args.angle is not None:
        overrides['slope_angle_deg'] = args.angle
    try:
        info = render_gif(args.record, load_scenario(args.scenario, None, **overrides),
                          args.video)
    except ChugoError as exc:
        print(f'chugo run: warning: no video: {exc}', file=sys.stderr)
        return {'error': str(exc)}
    print(f'chugo run: video {info["path"]} ({info["frames"]} frames, rendered in '
          f'{info["render_s"]:.1f} s)')
    return info


def _wait(predicate, watcher, graph, timeout_s, why) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if graph.exited():
            raise ChugoError(f'{why}: exited {graph.exited()}')
        if time.monotonic() > deadline:
            raise ChugoError(why)
        watcher.spin(0.1)
