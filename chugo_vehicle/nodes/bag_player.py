"""bag_player: publish a bag's messages (serialized, as recorded) with their original timing.

Plays a bag directory or a bare ``.mcap`` with the recorded QoS (reliability and durability
of the recorded publishers), a rate factor, looping, a start offset, topic selection
(``topics``) and remapping (``--ros-args -r from:=to``); with ``publish_clock`` it publishes
``clock`` from bag time. Damaged or unfinished files are played up to the damage, with a
warning.
"""
from __future__ import annotations

import heapq
import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from chugo_vehicle.bag.cdr import header_stamp_ns
from chugo_vehicle.bag.config import player_settings, player_specs
from chugo_vehicle.bag.definitions import import_message_class
from chugo_vehicle.bag.playback import Playback
from chugo_vehicle.bag.qos import playback_profile
from chugo_vehicle.bag.reader import open_bag
from chugo_vehicle.bag.ros_adapter import to_rclpy
from chugo_vehicle.bag.topics import resolve_topic
from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.nodes._common import declare_all, ns_to_stamp
from chugo_vehicle.nodes._main import run_node

LINGER_S = 0.5  # [s] kept alive after the last message so reliable deliveries complete
MATCH_GRACE_S = 0.3  # [s] after min_subscribers matched, before the first message


class BagPlayer(Node):
    """Replay a bag onto the topics it was recorded from."""

    def __init__(self):
        super().__init__('bag_player')
        self.config = player_settings(declare_all(self, player_specs()))
        self.reader = open_bag(self.config.bag)
        for problem in self.reader.problems:
            self.get_logger().warning(problem)
        self._known_problems = len(self.reader.problems)
        selected = self._select_topics()
        self.lockstep_topics = self._lockstep_topics(selected)
        self._publishers_by_topic = {}
        for name in selected:
            topic = self.reader.topics[name]
            msg_class = import_message_class(topic.type_name)
            qos = to_rclpy(playback_profile(topic.offered_qos_profiles))
            self._publishers_by_topic[name] = self.create_publisher(msg_class, name, qos)
        self.clock_publisher = None
        if self.config.publish_clock:
            self.clock_publisher = self.create_publisher(
                Clock, 'clock', QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
            self._next_clock_ns = 0
        start = self.reader.start_ns or 0
        wanted = sorted(self._publishers_by_topic)
        self.playback = Playback(lambda: self.reader.messages(wanted), start_ns=start,
                                 rate=self.config.rate,
                                 start_offset_ns=int(self.config.start_offset_s * 1e9),
                                 loop=self.config.loop)
        self._begin_ns = time.monotonic_ns() + int(self.config.delay_s * 1e9)
        self._min_subscribers = self.config.min_subscribers
        self._volatile = [name for name in selected if playback_profile(
            self.reader.topics[name].offered_qos_profiles).durability != 'transient_local']
        self._done_ns = None
        self.published = 0
        if self.lockstep_topics:
            self._setup_lockstep(wanted)
        self.create_timer(self.config.tick_s,
                          self.tick_lockstep if self.lockstep_topics else self.tick)
        self.get_logger().info(
            f'playing {self.reader.path} ({self.reader.message_count} messages, '
            f'{len(selected)} topics) at rate {self.config.rate}'
            f'{", looping" if self.config.loop else ""}')

    def _select_topics(self) -> list[str]:
        recorded = set(self.reader.topics)
        if self.config.topics:
            selected = []
            for name in self.config.topics:
                resolved = resolve_topic(name, '/')
                if resolved not in recorded:
                    raise ChugoError(f'topic {resolved} is not in the bag (it has '
                                     f'{", ".join(sorted(recorded)) or "no topics"})')
                selected.append(resolved)
        else:
            selected = sorted(recorded)
            # topics of a message package not installed here (the recorder's /tf: tf2_msgs
            # is not on PyPI) are left out, unless nothing else is left: then the usual error
            missing = {n: why for n in selected for why in [self._unimportable(n)] if why}
            if missing and len(missing) < len(selected):
                for name, why in missing.items():
                    self.get_logger().info(f'not replaying {name}: {why}')
                selected = [n for n in selected if n not in missing]
        if self.config.publish_clock and '/clock' in selected:
            selected.remove('/clock')
            self.get_logger().info('publishing clock from bag time; the recorded /clock is '
                                   'not replayed')
        for name in selected:
            if not self.reader.topics[name].type_name:
                raise ChugoError(f'topic {name} has no message type in the bag')
        return selected

    def _unimportable(self, name: str) -> str:
        """Return why a typed topic's message class cannot be imported ('' if it can)."""
        type_name = self.reader.topics[name].type_name
        if not type_name:
            return ''                      # refused with a clear error below
        try:
            import_message_class(type_name)
        except ChugoError as exc:
            return str(exc)
        return ''

    def _lockstep_topics(self, selected: list) -> list[str]:
        topics = []
        for name in self.config.lockstep_topics:
            topic = resolve_topic(name, '/')
            if topic not in self.reader.topics:
                raise ChugoError(f'lockstep topic {topic} is not in the bag')
            if topic in selected:
                selected.remove(topic)  # it is the graph's answer, never replayed
            topics.append(topic)
        return topics

    def _setup_lockstep(self, wanted: list):
        self._answers = {}  # live answers by (topic, header stamp [ns]) -> bytes
        for name in self.lockstep_topics:
            topic = self.reader.topics[name]

            def on_answer(data, name=name):
                self._on_answer(name, data)

            self.create_subscription(import_message_class(topic.type_name), name, on_answer,
                                     to_rclpy(playback_profile(topic.offered_qos_profiles)),
                                     raw=True)
        self._cursor = iter(self.reader.messages(wanted + self.lockstep_topics))
        if self.config.lockstep_trigger:
            self._cursor = stamp_ordered(self._cursor)
        self._waiting = None  # (topic, stamp [ns], wall deadline [ns], recorded bytes)
        self._expected = []  # strict: every recorded answer (stamp [ns], topic, bytes), sorted
        if self.config.lockstep_strict:
            for message in self.reader.messages(self.lockstep_topics):
                try:
                    self._expected.append((header_stamp_ns(message.data), message.topic,
                                           message.data))
                except ChugoError:
                    continue
            self._expected.sort()
            self._expected.reverse()  # pop() from the end = the earliest
        self.lockstep = {'answered': 0, 'identical': 0, 'missed': 0}
        self._last_clock_ns = None
        self._pending_input = None
        self._trigger = None  # trigger mode: answers awaited for published trigger samples
        if self.config.lockstep_trigger:
            self._trigger = resolve_topic(self.config.lockstep_trigger, '/')
            if self._trigger not in self._publishers_by_topic:
                raise ChugoError(f'lockstep trigger {self._trigger} is not a replayed topic')
        self._awaiting = []  # (topic, stamp [ns]) answers owed for published triggers
        self._awaiting_log_ns = 0
        self._recorded = {}  # recorded answers by (topic, stamp), to count identical ones

    def _on_answer(self, topic: str, data: bytes):
        try:
            stamp = header_stamp_ns(data)
        except ChugoError as exc:
            self.get_logger().warning(f'lockstep answer on {topic} without header: {exc}',
                                      throttle_duration_sec=5.0)
            return
        self._answers[(topic, stamp)] = data
        if len(self._answers) > 10000:
            self._answers.pop(next(iter(self._answers)))

    def tick_lockstep(self):
        """Publish in bag order, pausing at each recorded answer until the live one arrives."""
        now = time.monotonic_ns()
        if not self._started(now) or self._linger(now):
            return
        for _ in range(1000):  # bounded, so the answer subscriptions get their turn
            if self._waiting is not None:
                topic, stamp, deadline, recorded = self._waiting
                live = self._answers.pop((topic, stamp), None)
                if live is not None:
                    self.lockstep['answered'] += 1
                    self.lockstep['identical'] += int(live == recorded)
                elif now > deadline:
                    self.lockstep['missed'] += 1
                    self.get_logger().warning(f'lockstep: no answer on {topic} '
                                              f'for stamp {stamp / 1e9:.6f} s',
                                              throttle_duration_sec=2.0)
                else:
                    return
                self._waiting = None
            message = self._pending_input or next(self._cursor, None)
            self._pending_input = None
            if self._trigger is not None:
                if message is not None and message.topic in self.lockstep_topics:
                    self._remember_recorded(message)
                    continue
                # wait before anything logged later, and always before the next trigger
                # (a sim-time recorder can log two samples with the same coarse log time)
                if self._awaiting and (message is None or
                                       message.log_time_ns > self._awaiting_log_ns or
                                       message.topic == self._trigger):
                    topic, stamp = self._awaiting.pop(0)
                    self._waiting = (topic, stamp,
                                     now + int(self.config.lockstep_timeout_s * 1e9),
                                     self._recorded.pop((topic, stamp), None))
                    self._pending_input = message
                    continue
                if message is not None and message.topic == self._trigger:
                    try:
                        stamp = header_stamp_ns(message.data)
                    except ChugoError:
                        stamp = None
                    if stamp is not None:
                        self._awaiting += [(topic, stamp) for topic in self.lockstep_topics]
                        self._awaiting_log_ns = message.log_time_ns
            elif message is not None and self.config.lockstep_strict:
                if message.topic in self.lockstep_topics:
                    continue  # strict mode waits on the sorted answers instead
                if self._expected and self._expected[-1][0] < message.log_time_ns:
                    stamp, topic, recorded = self._expected.pop()
                    self._waiting = (topic, stamp,
                                     now + int(self.config.lockstep_timeout_s * 1e9), recorded)
                    self._pending_input = message
                    continue
            if message is None:
                self._report_problems()
                self.get_logger().info(
                    f"lockstep: {self.lockstep['answered']} answers "
                    f"({self.lockstep['identical']} byte-identical to the recording), "
                    f"{self.lockstep['missed']} missed")
                self._done_ns = now
                return
            if message.topic in self.lockstep_topics:
                try:
                    stamp = header_stamp_ns(message.data)
                except ChugoError:
                    continue
                self._waiting = (message.topic, stamp,
                                 now + int(self.config.lockstep_timeout_s * 1e9), message.data)
                continue
            if self.clock_publisher is not None and (self._last_clock_ns is None or
                                                     message.log_time_ns > self._last_clock_ns):
                # only forwards: stamp_ordered() may hand out a slightly older log time
                self.clock_publisher.publish(Clock(clock=ns_to_stamp(message.log_time_ns)))
                self._last_clock_ns = message.log_time_ns
            self._publishers_by_topic[message.topic].publish(message.data)
            self.published += 1

    def _remember_recorded(self, message):
        try:
            self._recorded[(message.topic, header_stamp_ns(message.data))] = message.data
        except ChugoError:
            return
        if len(self._recorded) > 10000:
            self._recorded.pop(next(iter(self._recorded)))

    def _started(self, now: int) -> bool:
        if now < self._begin_ns:
            return False
        if self._min_subscribers and now < self._begin_ns + 30e9:
            if any(self._publishers_by_topic[name].get_subscription_count() <
                   self._min_subscribers for name in self._volatile):
                return False
            # Matched here; give the subscribers' side of discovery a moment to match too.
            self._min_subscribers = 0
            self._begin_ns = now + int(MATCH_GRACE_S * 1e9)
            return False
        self._min_subscribers = 0  # checked once: playback has started
        return True

    def _linger(self, now: int) -> bool:
        if self._done_ns is None:
            return False
        if now - self._done_ns >= LINGER_S * 1e9 and self.config.exit_when_done:
            self.get_logger().info(f'done: published {self.published} messages')
            rclpy.try_shutdown(context=self.context)
        return True

    def _report_problems(self):
        for problem in self.reader.problems[self._known_problems:]:
            self.get_logger().warning(f'{problem}; playback continues with what was read')
        self._known_problems = len(self.reader.problems)

    def tick(self):
        """Publish every message that is due, and the clock."""
        now = time.monotonic_ns()
        if not self._started(now) or self._linger(now):
            return
        for message in self.playback.due(now):
            self._publishers_by_topic[message.topic].publish(message.data)
            self.published += 1
        if self.clock_publisher is not None and now >= self._next_clock_ns:
            bag_ns = self.playback.bag_time(now)
            self.clock_publisher.publish(Clock(clock=ns_to_stamp(bag_ns)))
            self._next_clock_ns = now + int(1e9 / self.config.clock_rate_hz)
        self._report_problems()
        if self.playback.finished:
            self._done_ns = now


#: Messages looked ahead by :func:`stamp_ordered`.
REORDER_WINDOW = 1024


def stamp_ordered(messages, window: int = REORDER_WINDOW):
    """Yield ``messages`` (log-time order) in causal order within a look-ahead window.

    A recorder logs in its own receive order, which across topics need not be the order the
    graph produced them in: the sensor sample of t−1 can be logged after the wheel sample of
    t that a lockstep replay stops at, and would then be held back behind the answer that
    needs it. Each message is keyed by the earlier of its log time and its header stamp (log
    time when it has no header), ties kept in log order.
    """
    heap = []
    for sequence, message in enumerate(messages):
        try:
            key = min(message.log_time_ns, header_stamp_ns(message.data))
        except ChugoError:
            key = message.log_time_ns
        heapq.heappush(heap, (key, sequence, message))
        if len(heap) > window:
            yield heapq.heappop(heap)[2]
    while heap:
        yield heapq.heappop(heap)[2]


def main(args=None) -> int:
    """Run the player until the bag is played (or Ctrl-C); exit 1 if the bag was damaged."""
    players = []

    def factory() -> BagPlayer:
        players.append(BagPlayer())
        return players[-1]

    code = run_node(factory, args=args)
    if code == 0 and players and players[0].reader.problems:
        print(f'bag_player: warning: played {players[0].published} messages of a damaged or '
              'unfinished bag (up to the damage)', file=sys.stderr)
        return 1
    return code


if __name__ == '__main__':
    sys.exit(main())
