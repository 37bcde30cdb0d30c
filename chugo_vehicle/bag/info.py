"""Summarize a bag the way ``ros2 bag info`` does, plus compression and clean-close state."""
from __future__ import annotations

from datetime import datetime, timezone

from chugo_vehicle.bag.reader import BagReader


def human_size(size: int) -> str:
    """Return a byte count as ``ros2 bag info`` prints it (B, KiB, MiB, GiB)."""
    value = float(size)
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if value < 1024.0 or unit == 'GiB':
            return f'{value:.0f} {unit}' if unit == 'B' else f'{value:.1f} {unit}'
        value /= 1024.0
    return f'{value:.1f} GiB'


def _stamp(ns: int | None) -> str:
    if ns is None:
        return '-'
    when = datetime.fromtimestamp(ns / 1e9, tz=timezone.utc)
    return f'{when:%b %d %Y %H:%M:%S}.{ns % 10**9:09d} ({ns // 10**9}.{ns % 10**9:09d})'


def format_info(reader: BagReader) -> str:
    """Return the multi-line description of an opened bag."""
    start, end = reader.start_ns, reader.end_ns
    duration = (end - start) if start is not None else 0
    size = sum(s.size for s in reader.file_summaries)
    compression = sorted({c for s in reader.file_summaries for c in s.compression}) or ['none']
    chunks = sum(s.chunk_count for s in reader.file_summaries)
    distro = reader.metadata.ros_distro if reader.metadata is not None else ''
    if not distro:
        for summary in reader.file_summaries:
            text = summary.rosbag2_metadata.get('serialized_metadata', '')
            if 'ros_distro:' in text:
                distro = text.split('ros_distro:', 1)[1].split()[0]
    if reader.closed_cleanly:
        state = 'yes'
    else:
        state = 'NO (not closed cleanly or damaged; data recovered up to the end or the damage)'
    readable = ''
    if reader.readable_count is not None and reader.readable_count != reader.message_count:
        readable = f' ({reader.readable_count} readable)'
    lines = [
        f'Files:             {", ".join(f.name for f in reader.files)}',
        f'Bag size:          {human_size(size)}',
        'Storage id:        mcap',
        f'ROS Distro:        {distro or "unknown"}',
        f'Duration:          {duration // 10**9}.{duration % 10**9:09d}s',
        f'Start:             {_stamp(start)}',
        f'End:               {_stamp(end)}',
        f'Messages:          {reader.message_count}{readable}',
        f'Compression:       {", ".join(compression)} (chunked, {chunks} chunks)',
        f'Closed cleanly:    {state}',
    ]
    topics = sorted(reader.topics.values(), key=lambda t: t.name)
    width = max((len(t.name) for t in topics), default=0)
    for index, topic in enumerate(topics):
        label = 'Topic information: ' if index == 0 else ' ' * 19
        qos = topic.offered_qos_profiles[0] if topic.offered_qos_profiles else None
        qos_text = f'{qos.reliability}/{qos.durability}' if qos else 'no QoS'
        lines.append(f'{label}Topic: {topic.name:<{width}} | Type: {topic.type_name} | '
                     f'Count: {topic.message_count} | Serialization Format: '
                     f'{topic.serialization_format} | QoS: {qos_text}')
    if not topics:
        lines.append('Topic information:')
    return '\n'.join(lines)
