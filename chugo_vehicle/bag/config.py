"""Validated settings of the recorder and the player (built from node parameters)."""
from __future__ import annotations

from dataclasses import dataclass
import math
import time

from chugo_vehicle.bag.writer import COMPRESSIONS, WriterOptions
from chugo_vehicle.core.errors import ChugoError


def default_bag_name(now: float | None = None) -> str:
    """Return rosbag2's default bag name for a recording started now."""
    return time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S', time.localtime(now))


def _in_range(name: str, value, low: float, high: float) -> float:
    value = float(value)
    if not math.isfinite(value) or not low <= value <= high:
        raise ChugoError(f'parameter {name} must be in [{low}, {high}], not {value}')
    return value


@dataclass(frozen=True)
class RecorderConfig:
    """What and where the recorder records."""

    output: str
    name: str
    topics: tuple
    all_topics: bool
    discovery_period_s: float
    writer: WriterOptions


def validate_recorder(output: str, name: str, topics, all_topics: bool,
                      discovery_period_s: float, flush_period_s: float, compression: str,
                      chunk_size_bytes: int) -> RecorderConfig:
    """Return the recorder settings, or raise ChugoError naming the bad parameter."""
    output = (output or '').strip() or default_bag_name()
    name = (name or '').strip()
    if '/' in name:
        raise ChugoError(f'parameter name must be a file name without "/", not {name!r}')
    if compression not in COMPRESSIONS:
        raise ChugoError(f'parameter compression must be one of {sorted(COMPRESSIONS)}')
    writer = WriterOptions(compression=compression, chunk_size=int(chunk_size_bytes),
                           flush_period_s=_in_range('flush_period_s', flush_period_s,
                                                    0.05, 1.0)).validate()
    return RecorderConfig(
        output=output, name=name, topics=tuple(t for t in (topics or []) if t),
        all_topics=bool(all_topics),
        discovery_period_s=_in_range('discovery_period_s', discovery_period_s, 0.05, 10.0),
        writer=writer)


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
    lockstep_topics: tuple = ()
    lockstep_strict: bool = False
    lockstep_trigger: str = ''
    lockstep_timeout_s: float = 2.0


def validate_player(bag: str, rate: float, loop: bool, start_offset_s: float, topics,
                    publish_clock: bool, clock_rate_hz: float, delay_s: float, tick_s: float,
                    exit_when_done: bool, lockstep_topics=(), lockstep_strict: bool = False,
                    lockstep_trigger: str = '',
                    lockstep_timeout_s: float = 2.0) -> PlayerConfig:
    """Return the player settings, or raise ChugoError naming the bad parameter."""
    if not (bag or '').strip():
        raise ChugoError('parameter bag (a bag directory or .mcap file) is required')
    return PlayerConfig(
        bag=bag.strip(), rate=_in_range('rate', rate, 0.01, 100.0), loop=bool(loop),
        start_offset_s=_in_range('start_offset_s', start_offset_s, 0.0, 1e9),
        topics=tuple(t for t in (topics or []) if t), publish_clock=bool(publish_clock),
        clock_rate_hz=_in_range('clock_rate_hz', clock_rate_hz, 1.0, 1000.0),
        delay_s=_in_range('delay_s', delay_s, 0.0, 60.0),
        tick_s=_in_range('tick_s', tick_s, 0.0005, 0.1), exit_when_done=bool(exit_when_done),
        lockstep_topics=tuple(t.strip() for t in (lockstep_topics or []) if t.strip()),
        lockstep_strict=bool(lockstep_strict),
        lockstep_trigger=(lockstep_trigger or '').strip(),
        lockstep_timeout_s=_in_range('lockstep_timeout_s', lockstep_timeout_s, 0.01, 60.0))
