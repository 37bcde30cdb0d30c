"""bag_recorder: record topics as received (serialized CDR) into a rosbag2-compatible MCAP bag.

The contract's topics (docs/interfaces.md) are subscribed at start with their contract type
and QoS, so a fast lockstep run is recorded from its first sample. Other topics are
discovered from the graph, re-checked every ``discovery_period_s`` so late publishers are
caught; when publishers offer another type or an incompatible QoS the subscription is
re-created to match every offering publisher (as rosbag2 does). The offered profiles are
written to the bag. SIGINT/SIGTERM
finalize the MCAP summary and ``metadata.yaml``; chunks are flushed at least every
``flush_period_s`` so a SIGKILL loses at most that much (of what the recorder has taken).
Under sim time a bag is closed (stop or switch) only once no stamped stream stops short of
the bag's end (:mod:`chugo_vehicle.bag.stream_ends`: a reliable stream whose lost sample the
writer has yet to repeat), or after ``complete_wait_s``, with a warning naming the streams.
``/tf`` and ``/tf_static``
(tf2_msgs/msg/TFMessage) are synthesised from the recorded odometry, joint states and URDF
(:mod:`chugo_vehicle.bag.tf`) unless the graph publishes its own (or ``synthesize_tf`` is
off: a bag only a measurement reads, e.g. ``chugo run --record-topics``).

``~/switch_bag`` (std_srvs/Trigger) starts the next bag on a live recorder (the episode
boundary of a live graph, docs/bags.md "One recorder, many bags"): it takes what the
middleware holds, closes the current bag completely (summary, ``metadata.yaml``) and opens
the bag the ``output`` parameter names now, before it answers (``output`` and
``end_stamp_s`` are the parameters that may change at run time). The next bag starts as a
fresh recorder's would: sim time 0 until the next ``/clock``, the latest message of every
transient-local topic first, its own /tf_static.
A bag that cannot be created is refused with the reason; nothing is recorded until a switch
succeeds.

Taking messages: the recorder's subscriptions sit in a callback group the executor never
waits on (:class:`PolledGroup`); a steady timer takes everything every subscription holds
every :data:`TAKE_PERIOD_S`, as ``drain()`` does at a close, and writes it in the order the
middleware received it, across topics (:meth:`BagRecorder.take_all`).
One executor pass per period instead of one per message is most of the recorder's cost
saved (``bench/recorder_cpu.py``). Log times stay receive times (the middleware's reception
stamp); under sim time the sim clock at reception, read from the ``/clock`` samples the
recorder takes itself, each with its own reception stamp (:class:`SimClockAtReception`);
those samples also set the node clock (rclpy's time source, one executor pass per /clock
sample, has its subscription removed).
"""
from __future__ import annotations

from bisect import bisect_right
import math
import sys
import time

from rcl_interfaces.msg import SetParametersResult
from rclpy.callback_groups import CallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile as RclpyQoSProfile, ReliabilityPolicy
from rclpy.time import Time
from std_srvs.srv import Trigger

from chugo_vehicle.bag.cdr import header_stamp_ns
from chugo_vehicle.bag.config import recorder_settings, recorder_specs
from chugo_vehicle.bag.definitions import import_message_class, normalize_type_name
from chugo_vehicle.bag.qos import compatible, QosProfile, subscription_profile
from chugo_vehicle.bag.ros_adapter import from_rclpy, to_rclpy
from chugo_vehicle.bag.stream_ends import StreamEnds
from chugo_vehicle.bag.tf import tf_definition, TF_TYPE, TfSynthesizer
from chugo_vehicle.bag.topics import contract_qos, contract_type, select_topics
from chugo_vehicle.bag.writer import BagWriter
from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.nodes._common import declare_all
from chugo_vehicle.nodes._main import run_node

#: [s] how often the recorder takes what its subscriptions hold (a steady timer): a
#: subscription must hold this long of its topic (the contract's are keep-all).
TAKE_PERIOD_S = 0.05
#: the topic whose samples give the sim time at reception (rclpy's time source reads it too)
CLOCK_TOPIC = '/clock'
#: messages one take pass takes at most (a close's drain can never loop forever)
TAKE_LIMIT = 100000
#: [ns] a take pass writes what was received this long before it began and holds the rest
#: for the next pass: topics are taken one after another, and a message received while an
#: earlier topic was being taken must not be written before that topic's next messages
HOLD_NS = 20_000_000


class PolledGroup(CallbackGroup):
    """A callback group the executor never waits on or runs: its owner takes the messages."""

    def can_execute(self, entity) -> bool:
        """Return False: the executor leaves these entities out of its wait set."""
        return False

    def beginning_execution(self, entity) -> bool:
        """Return False: nothing here runs through the executor."""
        return False

    def ending_execution(self, entity) -> None:
        """Do nothing (nothing began)."""


def _taken_by_the_recorder(message) -> None:
    """Stand in for a subscription callback: a polled subscription's is never called."""


class SimClockAtReception:
    """The sim time when the middleware received a sample, from the /clock samples' receptions.

    Each /clock sample holds from its own reception stamp on; a sample received before any
    /clock (of this bag) is at sim time 0, as rclpy's clock reads before its first /clock.
    """

    def __init__(self):
        self._received = [0]       # reception stamps of the /clock samples [ns], ascending
        self._sim = [0]            # the sim time each of them set [ns]

    def observe(self, received_ns: int, sim_ns: int) -> None:
        """Note a /clock sample received at ``received_ns`` that sets ``sim_ns``."""
        if received_ns >= self._received[-1]:
            self._received.append(received_ns)
            self._sim.append(sim_ns)

    def at(self, received_ns: int) -> int:
        """Return the sim time [ns] of a sample received at ``received_ns``."""
        return self._sim[max(bisect_right(self._received, received_ns) - 1, 0)]

    def forget_older(self, before_ns: int | None = None) -> None:
        """Forget the /clock samples no message still to be written can need.

        Keeps the latest sample received at or before ``before_ns`` (every message received
        before that is written) and every later one; None: the latest only.
        """
        keep = len(self._received) - 1 if before_ns is None else \
            max(bisect_right(self._received, before_ns) - 1, 0)
        del self._received[:keep], self._sim[:keep]


class BagRecorder(Node):
    """Subscribe raw to the selected topics and write every message to a bag."""

    def __init__(self):
        super().__init__('bag_recorder')
        self.config = recorder_settings(declare_all(self, recorder_specs()))
        self.wanted = select_topics(self.config.topics, self.get_namespace())
        self.writer = BagWriter(self.config.output, name=self.config.name or None,
                                options=self.config.writer)
        self.failure: ChugoError | None = None
        self._recording = {}
        self._latched = {}                 # transient-local topic -> its latest message
        self._skipped = set()
        self._tf = TfSynthesizer()         # /tf and /tf_static from the recorded topics
        self._stamped = set()              # topics whose type begins with a std_msgs/Header
        self._ends = StreamEnds()          # their last stamps in the open bag
        self._middleware_gone = False      # a take failed: nothing more will arrive
        self._known_end_ns = None          # end_stamp_s of the open bag, if set [ns]
        self._use_sim_time = bool(self.get_parameter('use_sim_time').value)
        self._polled = PolledGroup()
        self._held = []                    # taken, received too recently to be written yet
        self._arrivals = 0                 # taken so far: the order among equal stamps
        self._sim_clock = SimClockAtReception()
        self._clock_subscription = None
        if self._use_sim_time:
            # best effort matches every /clock publisher (as rclpy's time source does)
            self._clock_subscription = self.create_subscription(
                import_message_class('rosgraph_msgs/msg/Clock'), CLOCK_TOPIC,
                _taken_by_the_recorder,
                RclpyQoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT),
                callback_group=self._polled, raw=True)
            # rclpy's time source would cost an executor pass per /clock sample: its
            # subscription goes, and the recorder sets the node clock from the samples it
            # takes (take_all).
            for subscription in list(self.subscriptions):
                if subscription.topic_name == CLOCK_TOPIC and \
                        subscription.callback_group is not self._polled:
                    self.destroy_subscription(subscription)
        self.subscribe_contract_topics()
        # Discovery and flushing run on wall-clock timers, so they run before the first
        # /clock too (a ROS-clock timer under use_sim_time would not): a lockstep run can
        # wait for a topic that only discovery subscribes with its offered type (cmd_vel
        # as TwistStamped).
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(TAKE_PERIOD_S, self.take_all, clock=steady)
        self.create_timer(self.config.discovery_period_s, self.discover, clock=steady)
        self.create_timer(min(0.1, self.config.writer.flush_period_s / 2), self.flush_if_due,
                          clock=steady)
        self.add_on_set_parameters_callback(self._check_changes)
        self.create_service(Trigger, '~/switch_bag', self._on_switch_bag)
        what = 'every topic' if self.config.all_topics else ', '.join(self.wanted)
        self.get_logger().info(f'recording to {self.writer.mcap_path}: {what}')

    def _check_changes(self, changes):
        """Accept a new ``output`` (used by the next ``~/switch_bag``) and ``end_stamp_s``.

        Refuse the rest.
        """
        for p in changes:
            if p.name == 'output':
                if not isinstance(p.value, str) or not p.value.strip():
                    return SetParametersResult(successful=False,
                                               reason='output must be a non-empty path')
            elif p.name == 'end_stamp_s':
                value = p.value
                if not isinstance(value, float) or not math.isfinite(value) or value < 0.0:
                    return SetParametersResult(successful=False,
                                               reason='end_stamp_s must be a finite stamp >= 0')
            elif p.name in self.config_names:
                return SetParametersResult(successful=False,
                                           reason=f'{p.name} is read at start only')
        for p in changes:
            if p.name == 'end_stamp_s':
                self._known_end_ns = round(p.value * 1e9)
        return SetParametersResult(successful=True)

    @property
    def config_names(self) -> set:
        """Return the names of the recorder's own parameters."""
        return {spec.name for spec in recorder_specs()}

    def _on_switch_bag(self, request, response):
        """Close the current bag completely, then record into ``output`` (``~/switch_bag``)."""
        try:
            closed = self.close_bag('switch')
        except ChugoError as exc:
            response.success, response.message = False, f'cannot close the bag: {exc}'
            self.get_logger().error(response.message)
            return response
        if self._use_sim_time:      # as a fresh recorder: sim time 0 until the next /clock
            self.get_clock().set_ros_time_override(Time(clock_type=self.get_clock().clock_type))
            self._sim_clock = SimClockAtReception()
        self._tf = TfSynthesizer()
        self._ends = StreamEnds()
        output = str(self.get_parameter('output').value).strip()
        try:
            self.writer = BagWriter(output, name=self.config.name or None,
                                    options=self.config.writer)
            for topic, latest in list(self._latched.items()):
                if latest is not None:
                    self.record(topic, *latest)
        except ChugoError as exc:
            response.success = False
            response.message = f'cannot switch to {output}: {exc}'
            self.get_logger().error(response.message)
            return response
        response.success = True
        response.message = f'recording to {self.writer.directory}; {closed}'
        self.get_logger().info(response.message)
        return response

    def subscribe_contract_topics(self):
        """Subscribe now to the wanted topics whose type the contract fixes (publishers or not)."""
        for topic in self.wanted:
            type_name = contract_type(topic, self.get_namespace())
            if type_name is not None:
                try:
                    self._subscribe(topic, type_name, contract_qos(topic, self.get_namespace()))
                except ChugoError as exc:
                    self._skip(topic, str(exc))

    def discover(self):
        """Subscribe to wanted topics with publishers; adapt type or QoS where they differ."""
        if self.writer.closed:
            return
        for topic, _ in self.get_topic_names_and_types():
            if topic in self._skipped:
                continue
            if not self.config.all_topics and topic not in self.wanted:
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # wait for a publisher, so its QoS and type are known
            # the publishers' types only: our own contract-typed subscription (e.g. Twist on
            # a cmd_vel published as TwistStamped) must not make the topic look ambiguous
            types = sorted({info.topic_type for info in publishers})
            offered = [from_rclpy(info.qos_profile) for info in publishers]
            # one type offered, or of several the one the graph's readers take
            chosen = types[0] if len(types) == 1 else self._delivered_type(topic, types)
            current = self._recording.get(topic)
            if current is not None:
                _, type_name, qos = current
                if self.writer.has_topic(topic):
                    if not compatible(qos, offered):
                        self._subscribe(topic, type_name, subscription_profile(offered))
                    continue
                if normalize_type_name(type_name) in {normalize_type_name(t) for t in types} \
                        and (chosen is None or
                             normalize_type_name(chosen) == normalize_type_name(type_name)) \
                        and compatible(qos, offered):
                    continue
            if chosen is None:
                self._skip(topic, f'has several types {types}')
                continue
            try:
                self._subscribe(topic, chosen, subscription_profile(offered))
            except ChugoError as exc:
                self._skip(topic, str(exc))

    def _delivered_type(self, topic: str, types: list) -> str | None:
        """Return the one of ``types`` (offered on ``topic``) that other nodes read, if one.

        A topic published with two types (a teleop's ``Twist`` beside the driver's
        ``TwistStamped`` on ``cmd_vel``) delivers each only to readers of the same type; the
        one the graph's other readers take is what drives it, and what a bag should hold.
        """
        offered = {normalize_type_name(t): t for t in types}
        read = {normalize_type_name(info.topic_type)
                for info in self.get_subscriptions_info_by_topic(topic)
                if (info.node_name, info.node_namespace) !=
                (self.get_name(), self.get_namespace())}
        both = sorted(set(offered) & read)
        return offered[both[0]] if len(both) == 1 else None

    def _skip(self, topic: str, why: str):
        self._skipped.add(topic)
        self.get_logger().warning(f'not recording {topic}: {why}')

    def _subscribe(self, topic: str, type_name: str, qos: QosProfile):
        msg_class = import_message_class(type_name)
        old = self._recording.get(topic)
        if old is not None:
            # a QoS change: what the old subscription holds is recorded before it goes (not
            # after a type change: those samples would open the channel with the old type)
            if normalize_type_name(old[1]) == normalize_type_name(type_name):
                self.take_all()
            del self._recording[topic]
            self.destroy_subscription(old[0])
        subscription = self.create_subscription(msg_class, topic, _taken_by_the_recorder,
                                                to_rclpy(qos),
                                                callback_group=self._polled, raw=True)
        self._recording[topic] = (subscription, type_name, qos)
        fields = list(msg_class.get_fields_and_field_types().values())
        if fields and fields[0] == 'std_msgs/Header':
            self._stamped.add(topic)
        else:
            self._stamped.discard(topic)
        if qos.durability == 'transient_local':
            self._latched.setdefault(topic, None)
        else:
            self._latched.pop(topic, None)
        self.get_logger().info(f'subscribed to {topic} [{type_name}, {qos.reliability}, '
                               f'{qos.durability}]')

    def record(self, topic: str, type_name: str, data: bytes, info: dict):
        """Write one received message (log time = receive time, publish time = send time)."""
        if topic in self._latched:
            self._latched[topic] = (type_name, data, info)
        if self.writer.closed:
            return
        received = info.get('received_timestamp')
        if not received:
            log_time = self.get_clock().now().nanoseconds
        elif self._use_sim_time:
            log_time = self._sim_clock.at(received)
        else:
            log_time = int(received)
        publish_time = int(info.get('source_timestamp') or log_time)
        try:
            if not self.writer.has_topic(topic):  # channels are created on the first message
                offered = [from_rclpy(p.qos_profile)
                           for p in self.get_publishers_info_by_topic(topic)]
                self.writer.add_topic(topic, type_name, offered)
            self.writer.write(topic, data, log_time, publish_time)
            if topic in self._stamped and len(data) >= 12:
                self._ends.observe(topic, header_stamp_ns(data))
            self._write_tf(topic, type_name, data, log_time, publish_time)
        except ChugoError as exc:
            self.failure = exc
            raise

    def _write_tf(self, topic, type_name, data, log_time, publish_time):
        """Write the /tf and /tf_static the message gives (bag/tf.py) beside it."""
        if not self.config.synthesize_tf:
            return
        for tf_topic, tf_data in self._tf.on_message(topic, type_name, data):
            if tf_topic in self._recording:    # the graph has its own: record that alone
                continue
            if not self.writer.has_topic(tf_topic):
                definition, type_hash = tf_definition()
                qos = QosProfile(depth=1, durability='transient_local') \
                    if tf_topic == '/tf_static' else QosProfile(depth=100)
                self.writer.add_topic(tf_topic, TF_TYPE, [qos], definition=definition,
                                      type_description_hash=type_hash)
            self.writer.write(tf_topic, tf_data, log_time, publish_time)

    def flush_if_due(self):
        """Flush the open chunk when it is older than ``flush_period_s``."""
        if not self.writer.closed:
            try:
                self.writer.flush_if_due()
            except ChugoError as exc:
                self.failure = exc
                raise

    def take_all(self, hold: bool = True) -> int:
        """Record what the subscriptions hold (the take timer); return how many were written.

        Written in the order the middleware received them, across topics; with ``hold``,
        what was received less than :data:`HOLD_NS` before the pass began waits for the next
        pass (a close takes with ``hold`` False and writes everything). /clock first, so
        every sample taken after it finds the sim time it was received at.
        """
        cutoff = time.time_ns() - HOLD_NS if hold else None
        if self._clock_subscription is not None:
            latest = None
            for data, info in self._take(self._clock_subscription, TAKE_LIMIT):
                if len(data) >= 12:
                    latest = header_stamp_ns(data)
                    self._sim_clock.observe(info.get('received_timestamp') or 0, latest)
            if latest is not None:       # the node clock, as rclpy's time source would set it
                clock = self.get_clock()
                clock.set_ros_time_override(Time(nanoseconds=latest,
                                                 clock_type=clock.clock_type))
        batch, self._held = self._held, []
        for topic, (subscription, type_name, _) in list(self._recording.items()):
            type_name = normalize_type_name(type_name)
            for data, info in self._take(subscription, TAKE_LIMIT - len(batch)):
                self._arrivals += 1
                batch.append((info.get('received_timestamp') or 0, self._arrivals, topic,
                              type_name, data, info))
        # in the order the middleware received them, across topics: messages of one sample
        # share a log time under sim time, and a player keeps the file order among equal
        # log times, so a replay feeds the nodes in the order the graph did
        batch.sort(key=lambda item: item[:2])
        if cutoff is not None:
            split = bisect_right([item[0] for item in batch], cutoff)
            batch, self._held = batch[:split], batch[split:]
        for _, _, topic, type_name, data, info in batch:
            self.record(topic, type_name, data, info)
        self._sim_clock.forget_older(cutoff)
        return len(batch)

    def _take(self, subscription, limit: int):
        """Yield (CDR bytes, message info) of what ``subscription`` holds, at most ``limit``."""
        handle, msg_type = subscription.handle, subscription.msg_type
        for _ in range(limit):
            try:
                with handle:
                    taken = handle.take_message(msg_type, True)
            except Exception:  # an invalid handle after shutdown: nothing more to take
                self._middleware_gone = True
                return
            if taken is None:
                return
            yield taken

    def drain(self) -> int:
        """Record what the middleware already holds for us, so a stop loses nothing taken."""
        return self.take_all(hold=False)

    def await_stream_ends(self) -> int:
        """Under sim time, take messages until no stamped stream is short of the bag's end.

        Waits at most ``complete_wait_s`` (a stream whose publisher is gone never completes)
        and warns with the streams still short; returns how many messages it took.
        """
        wait_s = self.config.complete_wait_s
        if not self._use_sim_time or wait_s <= 0.0:
            return 0
        deadline = time.monotonic() + wait_s
        taken = 0
        known, self._known_end_ns = self._known_end_ns, None    # this bag's end only
        short = self._ends.short(known)
        while short and not self._middleware_gone and time.monotonic() < deadline:
            time.sleep(0.005)
            taken += self.drain()
            short = self._ends.short(known)
        if short:
            end = self._ends.end_ns(known) * 1e-9
            streams = ', '.join(f'{t} at {s * 1e-9:.3f} s' for t, s in sorted(short.items()))
            print(f'bag_recorder: warning: closing with streams short of the end '
                  f'({end:.3f} s): {streams}', file=sys.stderr)
        elif taken:
            print(f'bag_recorder: {taken} late messages completed the streams',
                  file=sys.stderr)
        return taken

    def close_bag(self, when: str = 'stop') -> str:
        """Record what the middleware holds, then close the bag; return what it holds.

        :raises ChugoError: if the bag cannot be finished (``failure`` is set).
        """
        if self.writer.closed:
            return 'no bag open'
        try:
            drained = self.drain()
            drained += self.await_stream_ends()
            self.writer.close()
        except ChugoError as exc:
            self.failure = exc
            raise
        counts = ', '.join(f'{name}: {t.message_count}'
                           for name, t in self.writer.topics.items())
        text = (f'wrote {self.writer.message_count} messages to {self.writer.directory} '
                f'({counts or "no topics"}; {drained} taken at {when})')
        print(f'bag_recorder: {text}', file=sys.stderr)
        return text

    def destroy_node(self):
        """Close the bag (summary and metadata.yaml), then destroy the node."""
        try:
            self.close_bag()
        except ChugoError as exc:
            print(f'error: {exc}', file=sys.stderr)
        finally:
            super().destroy_node()


def main(args=None) -> int:
    """Run the recorder until Ctrl-C or SIGTERM; exit 1 if the bag could not be written."""
    recorders = []

    def factory() -> BagRecorder:
        recorders.append(BagRecorder())
        return recorders[-1]

    code = run_node(factory, args=args)
    if code == 0 and recorders and recorders[0].failure is not None:
        return 1
    return code


if __name__ == '__main__':
    sys.exit(main())
