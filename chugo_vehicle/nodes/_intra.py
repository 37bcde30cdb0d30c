"""In-process delivery between the nodes of one process (``control_stack``).

rclpy has no intra-process communication (rclcpp's ``use_intra_process_comms``): a message
one node of a process publishes to another goes through DDS and back — serialized, written,
taken, deserialized, and handed over by the executor — and a topic read by several nodes of
the process is taken once per subscription. :func:`connect_in_process` rewires the nodes of
one process, before they are added to the executor, so that

- a topic published *and* read inside the process is delivered by a direct call: the
  publisher's ``publish`` calls the readers' callbacks, in the order the nodes were built
  (the chain's order), with the message itself; it still writes the message to DDS, but only
  while a reader outside the process is matched (a recorder, the driver, a test);
- every other volatile topic the nodes publish is written to DDS only while a reader is
  matched (``odom`` of a graph that nobody records, for instance): an unread volatile
  sample is lost to every later reader anyway, and its serialization and write cost the
  chain a tenth of a millisecond or more;
- a topic read by several nodes of the process and published outside it (``/clock``, the
  simulator's ``wheel_states``) is taken once, by one subscription of the first reader's
  QoS, and handed to every reader's callback, the last-built node first: the end of the
  chain (the controller, which answers the sample) before the nodes upstream of it.

What a reader sees is unchanged: the same messages, in the order its topic delivers them. What
changes is *when* relative to other topics — the chain runs to its end inside one callback —
which the lockstep contract already tolerates (every node matches its inputs by stamp).

The one rule a reader must keep: a callback does not hold the message (or its header) past
its return, since the publisher refills the same object with the next sample; what it keeps,
it copies (:func:`header_copy`). Over DDS every take is a fresh object, so the rule costs the
separate-process nodes nothing.

Topics whose readers differ in message type or QoS are left on DDS. A node whose
``use_sim_time`` is switched at run time subscribes to ``/clock`` again by itself (rclpy's
time source); the clock is then set twice, to the same time.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from builtin_interfaces.msg import Time
from rclpy.qos import DurabilityPolicy
from std_msgs.msg import Header


@dataclass
class Wiring:
    """What :func:`connect_in_process` rewired (topic names, resolved)."""

    direct: list = field(default_factory=list)      #: published and read in the process
    when_read: list = field(default_factory=list)   #: published, written only while read
    shared: list = field(default_factory=list)      #: read by several nodes, taken once


def header_copy(header) -> Header:
    """Return a copy of a message header (what a reader keeps beyond its callback)."""
    stamp = header.stamp
    return Header(stamp=Time(sec=stamp.sec, nanosec=stamp.nanosec), frame_id=header.frame_id)


def connect_in_process(nodes) -> Wiring:
    """Rewire ``nodes`` (not yet spun) for in-process delivery; return what was rewired."""
    publishers, readers = {}, {}
    for node in nodes:
        for pub in node.publishers:
            publishers.setdefault(pub.topic_name, []).append(pub)
        for sub in node.subscriptions:
            readers.setdefault(sub.topic_name, []).append((node, sub))
    wiring = Wiring()
    for topic, subs in readers.items():
        if not _uniform(subs, publishers.get(topic, [])):
            continue
        local = publishers.get(topic)
        if not local and len(subs) < 2:
            continue
        for node, sub in subs:
            node.destroy_subscription(sub)
        callbacks = [sub.callback for _, sub in subs]
        if local:
            for pub in local:
                pub.publish = _direct_publish(pub, callbacks)
            wiring.direct.append(topic)
        else:
            node, first = subs[0]
            node.create_subscription(first.msg_type, topic, _fan_out(callbacks[::-1]),
                                     first.qos_profile)
            wiring.shared.append(topic)
    for topic, pubs in publishers.items():
        if topic in wiring.direct:
            continue
        for pub in pubs:
            if pub.qos_profile.durability == DurabilityPolicy.VOLATILE:
                pub.publish = _direct_publish(pub, [])
                if topic not in wiring.when_read:
                    wiring.when_read.append(topic)
    return wiring


def _uniform(subs, pubs) -> bool:
    """Return True if every reader and writer has one message type and the readers one QoS."""
    types = {sub.msg_type for _, sub in subs} | {pub.msg_type for pub in pubs}
    qos = {_qos_key(sub.qos_profile) for _, sub in subs}
    return len(types) == 1 and len(qos) == 1 and not any(sub.raw for _, sub in subs)


def _qos_key(qos) -> tuple:
    return (qos.history, qos.depth, qos.reliability, qos.durability)


def _direct_publish(pub, callbacks):
    """Return ``pub.publish`` that also calls ``callbacks`` (DDS only for outside readers)."""
    write = pub.publish                    # the bound method of rclpy's Publisher

    def publish(msg) -> None:
        if pub.get_subscription_count() > 0:
            write(msg)
        for callback in callbacks:
            callback(msg)
    return publish


def _fan_out(callbacks):
    """Return one callback that hands a message to every reader of a shared subscription."""
    def deliver(msg) -> None:
        for callback in callbacks:
            callback(msg)
    return deliver
