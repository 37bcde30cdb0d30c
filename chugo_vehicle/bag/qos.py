"""QoS profiles as rosbag2 (metadata version 9) serializes them, without ROS.

Version 9 writes the policies as the rmw strings (``keep_last``, ``reliable``,
``transient_local``, ``automatic``, ``unknown`` …) and durations as ``{sec, nsec}``;
versions up to 8 wrote the policies as integers. Both are read.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

import yaml

from chugo_vehicle import yamlio
from chugo_vehicle.core.errors import ChugoError

# rmw's enum values (the order of rmw_qos_*_policy_t) and their rmw string names.
HISTORY = ('system_default', 'keep_last', 'keep_all', 'unknown')
RELIABILITY = ('system_default', 'reliable', 'best_effort', 'unknown', 'best_available')
DURABILITY = ('system_default', 'transient_local', 'volatile', 'unknown', 'best_available')
LIVELINESS = ('system_default', 'automatic', 'manual_by_node', 'manual_by_topic', 'unknown',
              'best_available')
# RMW_DURATION_INFINITE as rosbag2 writes it.
INFINITE = (9223372036, 854775807)
_POLICIES = {'history': HISTORY, 'reliability': RELIABILITY, 'durability': DURABILITY,
             'liveliness': LIVELINESS}
_DURATIONS = ('deadline', 'lifespan', 'liveliness_lease_duration')
# Durations that older rmw implementations reported for "infinite" (rosbag2 maps them back).
_LEGACY_INFINITE = {(0x7FFFFFFFFFFFFFFF // 10**9, 0x7FFFFFFFFFFFFFFF % 10**9),
                    (0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF)}


@dataclass(frozen=True)
class QosProfile:
    """One offered QoS profile, with policies as rmw strings and durations as (sec, nsec)."""

    history: str = 'keep_last'
    depth: int = 10
    reliability: str = 'reliable'
    durability: str = 'volatile'
    deadline: tuple = field(default=(0, 0))
    lifespan: tuple = field(default=(0, 0))
    liveliness: str = 'system_default'
    liveliness_lease_duration: tuple = field(default=(0, 0))
    avoid_ros_namespace_conventions: bool = False

    def to_dict(self) -> dict:
        """Return the mapping rosbag2 writes for this profile (key order as rosbag2)."""
        out = {}
        for key, value in asdict(self).items():
            if key in _DURATIONS:
                value = {'sec': int(value[0]), 'nsec': int(value[1])}
            out[key] = value
        return out

    @classmethod
    def from_dict(cls, node: dict) -> 'QosProfile':
        """Build a profile from a metadata mapping (string or integer policies)."""
        if not isinstance(node, dict):
            raise ChugoError(f'QoS profile is not a mapping: {node!r}')
        values = {}
        try:
            for key, names in _POLICIES.items():
                values[key] = _policy_name(node[key], names, key)
            values['depth'] = int(node['depth'])
            for key in _DURATIONS:
                values[key] = _duration(node[key])
            values['avoid_ros_namespace_conventions'] = bool(
                node.get('avoid_ros_namespace_conventions', False))
        except (KeyError, TypeError, ValueError) as exc:
            raise ChugoError(f'invalid QoS profile {node!r}: {exc}') from None
        return cls(**values)


def _policy_name(value, names: tuple, key: str) -> str:
    if isinstance(value, bool):
        raise ValueError(f'{key} must be a name or an integer')
    if isinstance(value, int):
        if 0 <= value < len(names):
            return names[value]
        raise ValueError(f'{key} {value} out of range')
    text = str(value).strip().lower()
    if text not in names:
        raise ValueError(f'unknown {key} policy {value!r}')
    return text


def _duration(node) -> tuple:
    sec, nsec = int(node['sec']), int(node['nsec'])
    if (sec, nsec) in _LEGACY_INFINITE:
        return INFINITE
    return sec, nsec


def duration_from_ns(nanoseconds: int) -> tuple:
    """Return ``(sec, nsec)`` of a duration in ns (rmw's infinite maps to INFINITE)."""
    nanoseconds = int(nanoseconds)
    if nanoseconds >= 0x7FFFFFFFFFFFFFFF:
        return INFINITE
    return nanoseconds // 10**9, nanoseconds % 10**9


def duration_to_ns(duration: tuple) -> int:
    """Return a ``(sec, nsec)`` duration in ns."""
    return int(duration[0]) * 10**9 + int(duration[1])


def profiles_to_yaml(profiles) -> str:
    """Serialize profiles as the YAML list rosbag2 puts in MCAP channel metadata."""
    return yamlio.safe_dump([p.to_dict() for p in profiles], sort_keys=False,
                            default_flow_style=False)


def profiles_from_yaml(text: str) -> list[QosProfile]:
    """Parse ``offered_qos_profiles`` from channel metadata (a YAML list, or an empty string)."""
    if not text or not text.strip():
        return []
    try:
        node = yamlio.safe_load(text)
    except yaml.YAMLError as exc:
        raise ChugoError(f'unreadable offered_qos_profiles: {exc}') from None
    return profiles_from_node(node)


def profiles_from_node(node) -> list[QosProfile]:
    """Parse a list of profile mappings (metadata.yaml version 9, or a YAML string of <= 8)."""
    if node is None or node == '':
        return []
    if isinstance(node, str):
        return profiles_from_yaml(node)
    if not isinstance(node, list):
        raise ChugoError(f'offered_qos_profiles is not a list: {node!r}')
    return [QosProfile.from_dict(item) for item in node]


def playback_profile(offered: list[QosProfile]) -> QosProfile:
    """Return the profile a player offers for a topic recorded with these offered profiles.

    Reliability and durability follow the recorded publishers when they all agree (so a
    transient-local description stays latched); history is keep-last with the recorded depth,
    or 10 when the graph reported none (as rosbag2's default).
    """
    if not offered:
        return QosProfile()
    reliabilities = {p.reliability for p in offered}
    durabilities = {p.durability for p in offered}
    reliability = 'reliable' if reliabilities == {'reliable'} else (
        'best_effort' if 'best_effort' in reliabilities else 'reliable')
    durability = 'transient_local' if durabilities == {'transient_local'} else 'volatile'
    depths = [p.depth for p in offered if p.history == 'keep_last' and p.depth > 0]
    depth = max(depths) if depths else (1 if durability == 'transient_local' else 10)
    return QosProfile(history='keep_last', depth=depth, reliability=reliability,
                      durability=durability)


def subscription_profile(offered: list[QosProfile]) -> QosProfile:
    """Return the profile a recorder requests to match every offering publisher (as rosbag2)."""
    reliable = bool(offered) and all(p.reliability == 'reliable' for p in offered)
    latched = bool(offered) and all(p.durability == 'transient_local' for p in offered)
    return QosProfile(history='keep_all', depth=1000,
                      reliability='reliable' if reliable else 'best_effort',
                      durability='transient_local' if latched else 'volatile')


def compatible(requested: QosProfile, offered: list[QosProfile]) -> bool:
    """Return whether a subscription with ``requested`` matches every offering publisher."""
    for profile in offered:
        if requested.reliability == 'reliable' and profile.reliability == 'best_effort':
            return False
        if requested.durability == 'transient_local' and profile.durability == 'volatile':
            return False
    return True
