"""chugo run: run a scenario through the simulator and the four control nodes.

Starts ``sensor_bridge``, ``body_estimator``, ``reference_generator``,
``traction_controller`` (parameters from ``config/controller.yaml``), optionally
``bag_recorder``, then ``vehicle_sim`` (``config/sim.yaml``), each as its own process in its
own process group, all on one ROS domain of their own (``CHUGO_DOMAIN_ID`` if set) with DDS on
loopback (:mod:`chugo_vehicle.graph.supervisor`). Drives ``cmd_vel`` with the scenario's
body twist (Table I: 0.25 m/s forward) and watches ``sim/scenario_status``
(:mod:`chugo_vehicle.graph.driver`), stops every process when the scenario ends and prints
one summary line. ``--seeds`` / ``--episodes`` run several episodes on one live graph
(:mod:`chugo_vehicle.graph.episodes`). Ctrl-C (or SIGTERM) stops every process cleanly.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
from pathlib import Path
import signal
import sys
import tempfile
import time

from chugo_vehicle.bag.topics import resolve_topic
from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.kinematics import MODEL_NAMES
from chugo_vehicle.graph.commands import default_profile, traction_mu
from chugo_vehicle.graph.driver import StopRun
from chugo_vehicle.graph.episodes import Episode, EpisodeGraph, EpisodeRefused
from chugo_vehicle.graph.supervisor import graph_domain_id
from chugo_vehicle.nodes._main import StopRequest
from chugo_vehicle.ros_env import DDS_PROFILES_ENV

CONTROLLERS = MODEL_NAMES
INTERFACES = ('native', 'ros2_control')
#: ``chugo run --control-stack`` by default (how ``chugo experiment --control-stack`` passes
#: it to the runs it starts).
CONTROL_STACK_ENV = 'CHUGO_CONTROL_STACK'
#: What an entry of ``--episodes FILE`` may set (the rest comes from the command line).
EPISODE_KEYS = ('scenario', 'seed', 'height', 'angle', 'profile', 'mu_static', 'mu_kinetic')


def add_parser(subparsers) -> None:
    """Register ``chugo run``."""
    parser = subparsers.add_parser('run', help='run a scenario through the full node graph')
    parser.add_argument('scenario', help='flat, slope or step (config/scenarios.yaml)')
    parser.add_argument('--controller', default='proposed', choices=CONTROLLERS,
                        help='reference model of the reference_generator')
    parser.add_argument('--record', metavar='DIR', help='record a bag into DIR')
    parser.add_argument('--record-topics', metavar='T1,T2,...',
                        help='with --record: record only these topics, without synthesised '
                        '/tf (default: every topic of docs/interfaces.md, and /tf); the '
                        'simulator waits for the recorder only on the topics it records')
    parser.add_argument('--seed', type=int, default=0,
                        help='seed of the sensor noise and the physical perturbations')
    episodes = parser.add_mutually_exclusive_group()
    episodes.add_argument('--seeds', metavar='S1,S2,...',
                          help='run one episode per seed on one live graph (the nodes reset '
                          'between episodes); with --record DIR each gets DIR/seed_<S>, '
                          'with --summary-json a list of summaries')
    episodes.add_argument('--episodes', metavar='FILE',
                          help='run the episodes of FILE (a JSON list of objects with any of '
                          f'{", ".join(EPISODE_KEYS)}; the rest from the command line) on '
                          'one live graph; with --record DIR episode k gets DIR/episode_<k>, '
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
    parser.add_argument('--control-stack', action='store_true',
                        default=os.environ.get(CONTROL_STACK_ENV) == '1',
                        help='run the four control nodes in one control_stack process on one '
                        'executor (same node names, topics, services and streams; cheaper in '
                        'lockstep); default on if the environment sets '
                        f'{CONTROL_STACK_ENV}=1')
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


def _live(args) -> bool:
    """Return whether ``args`` asks for episodes on a live graph."""
    return getattr(args, 'seeds', None) is not None or \
        getattr(args, 'episodes', None) is not None


def _check_episode(args, scenarios) -> None:
    """Check what one episode is (scenario, overrides, seed, friction, profile)."""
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
    for flag, value in (('--mu-static', args.mu_static), ('--mu-kinetic', args.mu_kinetic),
                        ('--traction-mu', args.traction_mu)):
        if value is not None and not 0.0 < value <= 5.0:
            raise ChugoError(f'{flag} must be in (0, 5], got {value}')
    if args.mu_static is not None and args.mu_kinetic is not None and \
            args.mu_kinetic > args.mu_static:
        raise ChugoError(f'--mu-kinetic ({args.mu_kinetic}) must not exceed --mu-static '
                         f'({args.mu_static})')
    if args.profile is not None and args.profile not in _profiles():
        raise ChugoError(f'unknown --profile {args.profile!r} (config/sim.yaml has: '
                         f'{", ".join(sorted(_profiles()))})')


def _validate(args, scenarios) -> None:
    """Check every argument before any process starts; set ``args.episode_args``."""
    _check_episode(args, scenarios)
    args.episode_args = _episode_args(args, scenarios)
    if args.timeout <= 0.0:
        raise ChugoError('--timeout must be > 0')
    if not 0.0 <= args.heading_gain <= 50.0:
        raise ChugoError(f'--heading-gain must be in [0, 50] 1/s, got {args.heading_gain}')
    if _live(args) and len({traction_mu(a) for a in args.episode_args}) > 1:
        raise ChugoError('the traction mode fixes mu_hat for the graph: its episodes need one '
                         'floor friction (or --traction-mu)')
    if args.record_topics is not None:
        args.record_topics = _record_topics(args)
    if args.record:
        _check_record_dir(Path(args.record))
        if _live(args):
            for index, episode in enumerate(args.episode_args):
                _check_record_dir(_episode_bag(args, index, episode))
    if args.video is not None:
        if _live(args):
            raise ChugoError('--video renders one run: not with --seeds / --episodes')
        if not str(args.video).lower().endswith('.gif'):
            raise ChugoError(f'--video {args.video}: only .gif is written')


def _episode_args(args, scenarios) -> list:
    """Return one namespace per episode: the command line's, updated by each entry."""
    if getattr(args, 'seeds', None) is not None:
        return [argparse.Namespace(**dict(vars(args), seed=s)) for s in _seed_list(args.seeds)]
    if getattr(args, 'episodes', None) is None:
        return [args]
    path = Path(args.episodes)
    try:
        entries = json.loads(path.read_text(encoding='utf-8'))
    except (OSError, ValueError) as exc:
        raise ChugoError(f'--episodes {path}: cannot read it: {exc}') from None
    if not isinstance(entries, list) or not entries or \
            not all(isinstance(e, dict) for e in entries):
        raise ChugoError(f'--episodes {path}: expected a non-empty JSON list of objects')
    out = []
    for index, entry in enumerate(entries):
        unknown = sorted(set(entry) - set(EPISODE_KEYS))
        if unknown:
            raise ChugoError(f'--episodes {path} entry {index}: unknown key(s) '
                             f'{", ".join(unknown)} (expected {", ".join(EPISODE_KEYS)})')
        episode = argparse.Namespace(**dict(vars(args), **entry))
        try:
            if not isinstance(episode.seed, int) or isinstance(episode.seed, bool):
                raise ChugoError(f'seed must be an integer, got {episode.seed!r}')
            for key in ('height', 'angle', 'mu_static', 'mu_kinetic'):
                value = getattr(episode, key)
                if value is not None and (isinstance(value, bool) or
                                          not isinstance(value, (int, float))):
                    raise ChugoError(f'{key} must be a number, got {value!r}')
                setattr(episode, key, None if value is None else float(value))
            _check_episode(episode, scenarios)
        except ChugoError as exc:
            raise ChugoError(f'--episodes {path} entry {index}: {exc}') from None
        out.append(episode)
    return out


def _episode_bag(args, index: int, episode) -> Path:
    """Return the bag of one episode of a live graph under ``--record``."""
    name = f'seed_{episode.seed}' if args.seeds is not None else f'episode_{index}'
    return Path(args.record) / name


def _seed_list(text: str) -> list[int]:
    try:
        seeds = [int(item) for item in text.split(',')]
    except ValueError:
        raise ChugoError(f'--seeds: expected comma-separated integers, got {text!r}') from None
    if not seeds or min(seeds) < 0:
        raise ChugoError(f'--seeds: expected integers >= 0, got {text!r}')
    return seeds


def _profiles() -> tuple:
    """Return the physics profile names of config/sim.yaml."""
    from chugo_vehicle.sim.config import profile_names
    return profile_names()


def _record_topics(args) -> tuple:
    """Return the topics of ``--record-topics`` (relative names, in order, once each)."""
    if not args.record:
        raise ChugoError('--record-topics needs --record DIR')
    if args.video is not None:
        raise ChugoError('--video renders from a whole recording: not with --record-topics')
    topics = []
    for name in (n.strip() for n in args.record_topics.split(',')):
        if not name:
            continue
        try:
            name = resolve_topic(name).lstrip('/')     # the recorder's own name rule
        except ChugoError:
            raise ChugoError(f'--record-topics: {name!r} is not a topic name') from None
        if name not in topics:
            topics.append(name)
    if not topics:
        raise ChugoError('--record-topics: no topic given')
    return tuple(topics)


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
    """Return scenario name → commanded twist (ẋ, ẏ, θ̇) (config/scenarios.yaml)."""
    from chugo_vehicle.sim.config import load_scenarios
    return {name: scenario.command for name, scenario in load_scenarios().items()}


def _episodes(args, scenarios) -> list[Episode]:
    """Return the episodes of this run (one, without ``--seeds`` / ``--episodes``)."""
    named = [a.profile for a in args.episode_args]
    default = default_profile() if len(named) > 1 and None in named else None
    out = []
    for index, a in enumerate(args.episode_args):
        bag = None
        if args.record:
            bag = _episode_bag(args, index, a) if _live(args) else Path(args.record)
        out.append(Episode(a.scenario, a.seed, scenarios[a.scenario], a.profile or default,
                           a.height, a.angle, a.mu_static, a.mu_kinetic, bag))
    return out


def run(args) -> int:
    """Run one scenario (or the episodes of a live graph); return 0 once it has ended."""
    scenarios = _scenarios()
    _validate(args, scenarios)
    live = _live(args)
    video_tmp = None
    if args.video and not args.record:       # the video is rendered from a recording
        video_tmp = tempfile.TemporaryDirectory(prefix='chugo_video_bag_')
        args.record = str(Path(video_tmp.name) / 'bag')
    episodes = _episodes(args, scenarios)
    domain = graph_domain_id()
    stop = StopRequest()  # SIGINT / SIGTERM → a flag the spin loop turns into StopRun
    graph = EpisodeGraph(args, domain, stop)
    os.environ.update({k: graph.supervisor.env[k] for k in (
        'ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID', 'AMENT_PREFIX_PATH',
        DDS_PROFILES_ENV) if k in graph.supervisor.env})
    stop.install()
    summaries = []

    def fresh_summary(episode):
        return {'scenario': episode.scenario, 'controller': args.controller,
                'seed': episode.seed, 'interface': args.interface, 'domain_id': domain,
                'profile': episode.profile}

    summary = fresh_summary(episodes[0])
    code = 0
    try:
        if not graph.bring_up(args.episode_args[0], episodes[0], live):
            episodes = [dataclasses.replace(e, bag=None) for e in episodes]
        accepted = 0           # the simulator's number of the current episode
        for index, episode in enumerate(episodes):
            episode_start = graph.started
            if index > 0:
                summaries.append(summary)
                summary = fresh_summary(episode)
                episode_start = time.monotonic()
                try:
                    graph.begin(episode)
                except EpisodeRefused as exc:
                    # the graph stays usable: this episode is an error, the next one runs
                    summary.update(outcome='error', reason=f'episode {index}: {exc}',
                                   refused=True,
                                   wall_s=round(time.monotonic() - episode_start, 3))
                    _episode_done(args, summaries, summary)
                    continue
                accepted += 1
            summary.update(graph.finish(episode, str(accepted) if live else None,
                                        episode_start))
            if summary.get('profile') is None:
                summary['profile'] = episode.profile
            if live:
                if episode.bag is not None:
                    summary['bag'] = str(episode.bag)
                _episode_done(args, summaries, summary)
    except (KeyboardInterrupt, StopRun):
        summary.update(outcome='interrupted', reason='interrupted')
        code = 130
    except ChugoError as exc:
        summary.update(outcome='error', reason=str(exc))
        code = 1
    finally:
        # the children are stopped in order (SIGINT, SIGKILL after 8 s): not interruptible
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        tails = graph.close()
        stop.restore()
    if not live:
        summary['wall_s'] = round(time.monotonic() - graph.started, 3)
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


def _episode_done(args, summaries, summary) -> None:
    """Report one episode of a live graph: the summaries so far, then its line.

    ``--summary-json`` is written first, so that a reader of the output may take the line
    as "the file holds this episode" (:func:`chugo_vehicle.eval.episode.run_live`).
    """
    if args.summary_json:    # replaced whole: a reader never sees half a file
        path = Path(args.summary_json)
        part = path.with_name(path.name + '.part')
        part.write_text(json.dumps(summaries + [summary], indent=2) + '\n')
        os.replace(part, path)
    _print_summary(args, summary)


def _print_summary(args, summary) -> None:
    seed = f' seed {summary["seed"]}' if _live(args) else ''
    t_s = f' at t = {summary.get("t_s")} s sim, progress {summary.get("progress_m")} m, ' \
        f'missed cycles {summary.get("missed_cycles")},' if 'status' in summary else ','
    print(f'chugo run {summary["scenario"]} --controller {args.controller}{seed}: '
          f'{summary["outcome"]}'
          + (f' ({summary["reason"]})' if summary['reason'] else '')
          + f'{t_s} wall {summary["wall_s"]:.1f} s', flush=True)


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
