"""Convert between the bag's ROS-free QoS profiles and rclpy's (the bag package's only rclpy use).

Only the two bag nodes import this module; everything else in ``chugo_vehicle.bag`` works
without ROS.
"""
from __future__ import annotations

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy)

from chugo_vehicle.bag.qos import (
    DURABILITY, duration_from_ns, duration_to_ns, HISTORY, INFINITE, LIVELINESS, QosProfile,
    RELIABILITY)


def _index(names: tuple, value) -> int:
    return int(value) if 0 <= int(value) < len(names) else names.index('unknown')


def from_rclpy(profile: QoSProfile) -> QosProfile:
    """Return the bag form of an rclpy profile (as reported by the graph for a publisher)."""
    return QosProfile(
        history=HISTORY[_index(HISTORY, profile.history)],
        depth=int(profile.depth),
        reliability=RELIABILITY[_index(RELIABILITY, profile.reliability)],
        durability=DURABILITY[_index(DURABILITY, profile.durability)],
        deadline=duration_from_ns(profile.deadline.nanoseconds),
        lifespan=duration_from_ns(profile.lifespan.nanoseconds),
        liveliness=LIVELINESS[_index(LIVELINESS, profile.liveliness)],
        liveliness_lease_duration=duration_from_ns(
            profile.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


def _duration(value: tuple) -> Duration:
    if tuple(value) == INFINITE:
        return Duration(nanoseconds=0x7FFFFFFFFFFFFFFF)
    return Duration(nanoseconds=duration_to_ns(value))


def to_rclpy(profile: QosProfile) -> QoSProfile:
    """Return an rclpy profile for a publisher or subscription (unknown policies → defaults)."""
    history = HistoryPolicy.KEEP_ALL if profile.history == 'keep_all' else HistoryPolicy.KEEP_LAST
    reliability = {'best_effort': ReliabilityPolicy.BEST_EFFORT}.get(
        profile.reliability, ReliabilityPolicy.RELIABLE)
    durability = {'transient_local': DurabilityPolicy.TRANSIENT_LOCAL}.get(
        profile.durability, DurabilityPolicy.VOLATILE)
    liveliness = {'manual_by_topic': LivelinessPolicy.MANUAL_BY_TOPIC}.get(
        profile.liveliness, LivelinessPolicy.AUTOMATIC)
    return QoSProfile(
        history=history, depth=max(1, int(profile.depth)), reliability=reliability,
        durability=durability, liveliness=liveliness,
        deadline=_duration(profile.deadline), lifespan=_duration(profile.lifespan),
        liveliness_lease_duration=_duration(profile.liveliness_lease_duration))
