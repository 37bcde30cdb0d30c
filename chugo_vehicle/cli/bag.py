"""``chugo bag info|play|record``: inspect, replay and record rosbag2-compatible MCAP bags."""
from __future__ import annotations

import argparse
import math
from pathlib import Path
import sys

from chugo_vehicle.bag.info import format_info
from chugo_vehicle.bag.reader import open_bag
from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.kinematics import MODEL_NAMES


def add_parser(subparsers) -> None:
    """Register ``bag`` and its ``info``, ``play`` and ``record`` subcommands."""
    parser = subparsers.add_parser('bag', help='inspect, play and record MCAP bags',
                                   description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest='bag_command', metavar='BAG_COMMAND')
    parser.set_defaults(func=lambda args: _usage(parser))

    info = commands.add_parser('info', help='print topics, counts, duration, size of a bag')
    info.add_argument('bag', help='bag directory or .mcap file')
    info.set_defaults(func=run_info)

    play = commands.add_parser('play', help='replay a bag with its original timing and QoS')
    play.add_argument('bag', help='bag directory or .mcap file')
    play.add_argument('--rate', '-r', type=float, default=1.0, help='rate factor (default 1)')
    play.add_argument('--loop', '-l', action='store_true', help='loop forever')
    play.add_argument('--start-offset', type=float, default=0.0, metavar='S',
                      help='skip S seconds of bag time at the start')
    play.add_argument('--topics', nargs='+', default=[], metavar='TOPIC',
                      help='play only these topics')
    play.add_argument('--remap', '-m', nargs='+', default=[], metavar='FROM:=TO',
                      help='remap topics')
    play.add_argument('--clock', action='store_true', help='publish clock from bag time')
    play.add_argument('--clock-rate', type=float, default=100.0, metavar='HZ',
                      help='clock publishing rate (default 100 Hz)')
    play.add_argument('--delay', type=float, default=0.5, metavar='S',
                      help='wait S seconds before playing (discovery)')
    play.add_argument('--lockstep', nargs='+', default=[], metavar='TOPIC',
                      help='lockstep replay: pause at each recorded TOPIC message until the '
                           'live graph answers it (same header stamp); TOPICs are not replayed')
    play.add_argument('--lockstep-timeout', type=float, default=2.0, metavar='S',
                      help='lockstep: wait at most S seconds per answer (default 2)')
    play.set_defaults(func=run_play)

    reindex = commands.add_parser('reindex',
                                  help='rewrite a bag that was not closed cleanly (summary, '
                                       'metadata.yaml); keeps the original as .unclosed')
    reindex.add_argument('bag', help='bag directory')
    reindex.set_defaults(func=run_reindex)

    check = commands.add_parser('replay-check',
                                help='replay a run into fresh control nodes (lockstep) and '
                                     'compare their outputs with the recorded ones')
    check.add_argument('bag', help='bag of a chugo run (control path recorded)')
    check.add_argument('--controller', default='proposed',
                       choices=MODEL_NAMES,
                       help='reference model the run used')
    check.add_argument('--tolerance', type=float, default=1e-9,
                       help='max abs difference accepted (default 1e-9)')
    check.add_argument('--output', '-o', default='', metavar='DIR',
                       help='where to record the live outputs (default: a temp dir)')
    check.add_argument('--domain', type=int, default=None,
                       help='ROS domain for the replay (default: a free one of 110..229)')
    check.add_argument('--sync', nargs='+', default=['wheel_effort_commands'], metavar='TOPIC',
                       help='recorded outputs the replay waits for (default '
                            'wheel_effort_commands, as the simulator does)')
    check.add_argument('--trigger', default='wheel_states', metavar='TOPIC',
                       help='wait for the answers to each replayed sample of TOPIC, as the '
                            "simulator does (default wheel_states; '' = sync on the recorded "
                            'answers instead)')
    check.add_argument('--strict', action='store_true',
                       help='strictly sequential replay: no input of bag time T before every '
                            'recorded answer stamped before T has come back')
    check.set_defaults(func=run_replay_check)

    record = commands.add_parser('record', help='record topics into a new bag directory')
    record.add_argument('topics', nargs='*', metavar='TOPIC',
                        help='topics to record (default: every topic of docs/interfaces.md)')
    record.add_argument('--all', '-a', action='store_true', help='record every topic')
    record.add_argument('--output', '-o', default='', metavar='DIR',
                        help='bag directory to create (default rosbag2_<date>-<time>)')
    record.add_argument('--compression', choices=('zstd', 'lz4', 'none'), default='zstd')
    record.add_argument('--flush-period', type=float, default=0.5, metavar='S',
                        help='max age of unflushed data (default 0.5 s)')
    record.set_defaults(func=run_record)


def _usage(parser: argparse.ArgumentParser) -> int:
    parser.print_help(sys.stderr)
    return 2


def run_info(args) -> int:
    """Print the description of a bag; exit 1 if it is damaged or was not closed cleanly."""
    reader = open_bag(args.bag)
    reader.verify()
    print(format_info(reader))
    for problem in dict.fromkeys(reader.problems):
        print(f'chugo: warning: {problem}', file=sys.stderr)
    return 0 if reader.closed_cleanly else 1


def run_reindex(args) -> int:
    """Rewrite an unclosed or truncated bag into a clean one."""
    from chugo_vehicle.bag.reindex import reindex
    directory, count = reindex(args.bag)
    print(f'reindexed {directory}: {count} messages kept')
    return 0


def _string_array(values) -> str:
    for value in values:
        if any(c in value for c in ',[]"\'') or not value.strip():
            raise ChugoError(f'invalid topic name {value!r}')
    return '[' + ', '.join(values) + ']'


def _finite(name: str, value: float) -> float:
    if not math.isfinite(value):
        raise ChugoError(f'{name} must be a finite number')
    return value


def run_play(args) -> int:
    """Replay a bag through the bag_player node."""
    open_bag(args.bag)  # fail on bad input before starting ROS
    ros_args = ['--ros-args',
                '-p', f'bag:={Path(args.bag).resolve()}',
                '-p', f'rate:={_finite("--rate", args.rate)!r}',
                '-p', f'loop:={str(bool(args.loop)).lower()}',
                '-p', f'start_offset_s:={_finite("--start-offset", args.start_offset)!r}',
                '-p', f'publish_clock:={str(bool(args.clock)).lower()}',
                '-p', f'clock_rate_hz:={_finite("--clock-rate", args.clock_rate)!r}',
                '-p', f'delay_s:={_finite("--delay", args.delay)!r}']
    if args.topics:
        ros_args += ['-p', f'topics:={_string_array(args.topics)}']
    if args.lockstep:
        ros_args += ['-p', f'lockstep_topics:={_string_array(args.lockstep)}',
                     '-p', f'lockstep_timeout_s:='
                           f'{_finite("--lockstep-timeout", args.lockstep_timeout)!r}']
    for rule in args.remap:
        if ':=' not in rule:
            raise ChugoError(f'remap rule {rule!r} must look like FROM:=TO')
        ros_args += ['-r', rule]
    from chugo_vehicle.nodes import bag_player
    return bag_player.main(['chugo-bag-play', *ros_args])


def run_record(args) -> int:
    """Record topics through the bag_recorder node until Ctrl-C."""
    ros_args = ['--ros-args',
                '-p', f'compression:={args.compression}',
                '-p', f'flush_period_s:={_finite("--flush-period", args.flush_period)!r}',
                '-p', f'all_topics:={str(bool(args.all)).lower()}']
    if args.output:
        ros_args += ['-p', f'output:={Path(args.output).resolve()}']
    if args.topics:
        ros_args += ['-p', f'topics:={_string_array(args.topics)}']
    from chugo_vehicle.nodes import bag_recorder
    return bag_recorder.main(['chugo-bag-record', *ros_args])


def run_replay_check(args) -> int:
    """Replay a run in lockstep into the control nodes; exit 0 if reproduced within tolerance."""
    from chugo_vehicle.bag.replay_check import format_result, run_replay_check as check
    if args.domain is not None and not 0 <= args.domain <= 232:
        raise ChugoError(f'--domain must be in 0..232, not {args.domain}')
    # no --domain: run_replay_check reserves a free one for the replay
    result = check(args.bag, controller=args.controller, output=args.output or None,
                   domain_id=args.domain, sync_topics=tuple(args.sync), strict=args.strict,
                   trigger=args.trigger)
    print(format_result(result))
    ok = result.within(_finite('--tolerance', args.tolerance))
    print(f'replay {"reproduces" if ok else "does NOT reproduce"} the recording within '
          f'{args.tolerance:g} (live outputs in {result.output})')
    return 0 if ok else 1
