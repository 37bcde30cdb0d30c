"""The recorder's and the player's parameters (:class:`ParamSpec` lists) and settings."""
from __future__ import annotations

from dataclasses import dataclass
import time
from typing import Any, Mapping

from chugo_vehicle.bag.writer import COMPRESSIONS, WriterOptions
from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.validation import check_ranges, ParamSpec


def default_bag_name(now: float | None = None) -> str:
    """Return rosbag2's default bag name for a recording started now."""
    return time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S', time.localtime(now))


@dataclass(frozen=True)
class RecorderConfig:
    """What and where the recorder records."""

    output: str
    name: str
    topics: tuple
    all_topics: bool
    discovery_period_s: float
    writer: WriterOptions
    complete_wait_s: float = 10.0
    synthesize_tf: bool = True


def recorder_specs() -> list[ParamSpec]:
    """Return the bag_recorder parameters."""
    return [
        ParamSpec('output', '', 'bag directory to create (default rosbag2_<date>-<time>)'),
        ParamSpec('name', '', 'base name of the MCAP file NAME_0.mcap (default: the '
                  'directory name)'),
        ParamSpec('topics', (), 'topics to record; empty = every topic of '
                  'docs/interfaces.md'),
        ParamSpec('all_topics', False, 'record every topic in the graph'),
        ParamSpec('synthesize_tf', True, 'also write /tf and /tf_static computed from the '
                  'recorded robot_description, odometry and joint states'),
        ParamSpec('discovery_period_s', 0.5, 'graph re-check period [s]', 0.05, 10.0),
        ParamSpec('flush_period_s', 0.5, 'max age of unflushed data [s]', 0.05, 1.0),
        ParamSpec('complete_wait_s', 10.0, 'under sim time, the longest wait at a close for '
                  "streams short of the bag's end [s] (0: none)", 0.0, 60.0),
        ParamSpec('end_stamp_s', 0.0, 'the stamp the open bag ends at, when the caller knows '
                  'it (set at run time before a stop or switch; 0: unknown) [s]', 0.0, 1e9),
        ParamSpec('compression', 'zstd', 'MCAP chunk compression',
                  choices=tuple(COMPRESSIONS)),
        ParamSpec('chunk_size_bytes', 1024 * 1024, 'uncompressed chunk size [bytes]',
                  1024, 1 << 30),
    ]


def recorder_settings(values: Mapping[str, Any]) -> RecorderConfig:
    """Return the recorder settings, or raise ChugoError naming the bad parameter."""
    check_ranges(recorder_specs(), values)
    output = (values['output'] or '').strip() or default_bag_name()
    name = (values['name'] or '').strip()
    if '/' in name:
        raise ChugoError(f'parameter name must be a file name without "/", not {name!r}')
    if values['compression'] not in COMPRESSIONS:
        raise ChugoError(f'parameter compression must be one of {sorted(COMPRESSIONS)}')
    writer = WriterOptions(compression=values['compression'],
                           chunk_size=int(values['chunk_size_bytes']),
                           flush_period_s=float(values['flush_period_s'])).validate()
    return RecorderConfig(
        output=output, name=name, topics=tuple(t for t in (values['topics'] or []) if t),
        all_topics=bool(values['all_topics']),
        discovery_period_s=float(values['discovery_period_s']), writer=writer,
        complete_wait_s=float(values['complete_wait_s']),
        synthesize_tf=bool(values['synthesize_tf']))


@dataclass(frozen=True)
class PlayerConfig:
    """What the player replays and how."""

    bag: str
    rate: float
    loop: bool
    start_offset_s: float
    topics: tuple
    publish_clock: bool
    clock_rate_hz: float
    delay_s: float
    tick_s: float
    exit_when_done: bool
    lockstep_topics: tuple
    lockstep_strict: bool
    lockstep_trigger: str
    lockstep_timeout_s: float
    min_subscribers: int


def player_specs() -> list[ParamSpec]:
    """Return the bag_player parameters."""
    return [
        ParamSpec('bag', '', 'bag directory or .mcap file to play'),
        ParamSpec('rate', 1.0, 'playback rate factor', 0.01, 100.0),
        ParamSpec('loop', False, 'restart from the beginning when done'),
        ParamSpec('start_offset_s', 0.0, 'skip this much bag time at the start [s]', 0.0, 1e9),
        ParamSpec('topics', (), 'topics to play (as recorded); empty = all'),
        ParamSpec('publish_clock', False, 'publish clock from bag time (a recorded clock '
                  'topic is then not replayed)'),
        ParamSpec('clock_rate_hz', 100.0, 'clock publishing rate [Hz]', 1.0, 1000.0),
        ParamSpec('delay_s', 0.5, 'wait before playing, for discovery [s]', 0.0, 60.0),
        ParamSpec('min_subscribers', 0, 'after delay_s, also wait (at most 30 s) until every '
                  'volatile topic has this many matched subscribers', 0, 100),
        ParamSpec('tick_s', 0.002, 'scheduling period [s]', 0.0005, 0.1),
        ParamSpec('exit_when_done', True, 'exit after the last message (unless looping)'),
        ParamSpec('lockstep_topics', (), 'lockstep replay: at each recorded message of these '
                  'topics wait for the live one with the same header stamp (they are not '
                  'replayed); empty = timed replay'),
        ParamSpec('lockstep_trigger', '', 'lockstep: after the samples of the bag time of each '
                  'message on this topic, wait for the live answers on lockstep_topics stamped '
                  'like it (as the simulator waits for its command); empty = sync on the '
                  'recorded answers'),
        ParamSpec('lockstep_strict', False, 'lockstep: publish no input of bag time T before '
                  'every recorded answer stamped before T has arrived live (a strictly '
                  'sequential replay)'),
        ParamSpec('lockstep_timeout_s', 2.0, 'lockstep: wall time to wait for an answer [s]',
                  0.01, 60.0),
    ]


def player_settings(values: Mapping[str, Any]) -> PlayerConfig:
    """Return the player settings, or raise ChugoError naming the bad parameter."""
    check_ranges(player_specs(), values)
    bag = (values['bag'] or '').strip()
    if not bag:
        raise ChugoError('parameter bag (a bag directory or .mcap file) is required')
    return PlayerConfig(
        bag=bag, rate=float(values['rate']), loop=bool(values['loop']),
        start_offset_s=float(values['start_offset_s']),
        topics=tuple(t for t in (values['topics'] or []) if t),
        publish_clock=bool(values['publish_clock']),
        clock_rate_hz=float(values['clock_rate_hz']), delay_s=float(values['delay_s']),
        tick_s=float(values['tick_s']), exit_when_done=bool(values['exit_when_done']),
        lockstep_topics=tuple(t.strip() for t in (values['lockstep_topics'] or [])
                              if t.strip()),
        lockstep_strict=bool(values['lockstep_strict']),
        lockstep_trigger=(values['lockstep_trigger'] or '').strip(),
        lockstep_timeout_s=float(values['lockstep_timeout_s']),
        min_subscribers=int(values['min_subscribers']))
