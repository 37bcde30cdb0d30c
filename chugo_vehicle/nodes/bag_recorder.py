"""bag_recorder: record topics as received (serialized CDR) into a rosbag2-compatible MCAP bag.

Topics are discovered from the graph and re-checked every ``discovery_period_s`` so late
publishers are caught; each subscription requests the QoS that matches every offering
publisher (as rosbag2 does) and the offered profiles are written to the bag. SIGINT/SIGTERM
finalize the MCAP summary and ``metadata.yaml``; chunks are flushed at least every
``flush_period_s`` so a SIGKILL loses at most that much.
"""
from __future__ import annotations

import sys

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterException, ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

from chugo_vehicle.bag.config import validate_recorder
from chugo_vehicle.bag.definitions import import_message_class, normalize_type_name
from chugo_vehicle.bag.qos import subscription_profile
from chugo_vehicle.bag.ros_adapter import from_rclpy, to_rclpy
from chugo_vehicle.bag.topics import select_topics
from chugo_vehicle.bag.writer import BagWriter
from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.nodes._main import run_node


def _descriptor(description: str, float_range=None, int_range=None) -> ParameterDescriptor:
    descriptor = ParameterDescriptor(description=description)
    if float_range is not None:
        descriptor.floating_point_range = [FloatingPointRange(
            from_value=float(float_range[0]), to_value=float(float_range[1]), step=0.0)]
    if int_range is not None:
        descriptor.integer_range = [IntegerRange(
            from_value=int(int_range[0]), to_value=int(int_range[1]), step=0)]
    return descriptor


class BagRecorder(Node):
    """Subscribe raw to the selected topics and write every message to a bag."""

    def __init__(self):
        super().__init__('bag_recorder')
        try:
            self.config = self._declare_parameters()
        except (ParameterException, TypeError, ValueError) as exc:
            raise ChugoError(f'bad parameter: {exc}') from None
        self.wanted = select_topics(self.config.topics, self.get_namespace())
        self.writer = BagWriter(self.config.output, name=self.config.name or None,
                                options=self.config.writer)
        self.failure: ChugoError | None = None
        self._recording = {}
        self._skipped = set()
        self._use_sim_time = bool(self.get_parameter('use_sim_time').value)
        self.create_timer(self.config.discovery_period_s, self.discover)
        self.create_timer(min(0.1, self.config.writer.flush_period_s / 2), self.flush_if_due)
        what = 'every topic' if self.config.all_topics else ', '.join(self.wanted)
        self.get_logger().info(f'recording to {self.writer.mcap_path}: {what}')

    def _declare_parameters(self):
        p = self.declare_parameter
        p('output', '', _descriptor('bag directory to create (default rosbag2_<date>-<time>)'))
        p('name', '', _descriptor('base name of the MCAP file NAME_0.mcap (default: the '
                                  'directory name)'))
        p('topics', Parameter.Type.STRING_ARRAY,
          _descriptor('topics to record; empty = every topic of docs/interfaces.md'))
        p('all_topics', False, _descriptor('record every topic in the graph'))
        p('discovery_period_s', 0.5, _descriptor('graph re-check period [s]', (0.05, 10.0)))
        p('flush_period_s', 0.5, _descriptor('max age of unflushed data [s]', (0.05, 1.0)))
        p('compression', 'zstd', _descriptor('MCAP chunk compression: zstd, lz4 or none'))
        p('chunk_size_bytes', 1024 * 1024,
          _descriptor('uncompressed chunk size [bytes]', int_range=(1024, 1 << 30)))
        value = self.get_parameter
        try:
            topics = list(value('topics').value or [])
        except ParameterUninitializedException:
            topics = []
        return validate_recorder(
            output=value('output').value, name=value('name').value,
            topics=topics, all_topics=value('all_topics').value,
            discovery_period_s=value('discovery_period_s').value,
            flush_period_s=value('flush_period_s').value,
            compression=value('compression').value,
            chunk_size_bytes=value('chunk_size_bytes').value)

    def discover(self):
        """Subscribe to wanted topics that now have a publisher and a single known type."""
        if self.writer.closed:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recording or topic in self._skipped:
                continue
            if not self.config.all_topics and topic not in self.wanted:
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # wait for a publisher, so its QoS is known
            if len(types) != 1:
                self._skip(topic, f'has several types {types}')
                continue
            try:
                self._subscribe(topic, types[0], publishers)
            except ChugoError as exc:
                self._skip(topic, str(exc))

    def _skip(self, topic: str, why: str):
        self._skipped.add(topic)
        self.get_logger().warning(f'not recording {topic}: {why}')

    def _subscribe(self, topic: str, type_name: str, publishers):
        msg_class = import_message_class(type_name)
        offered = [from_rclpy(info.qos_profile) for info in publishers]
        self.writer.add_topic(topic, normalize_type_name(type_name), offered)
        qos = to_rclpy(subscription_profile(offered))

        def on_message(data, info, topic=topic):
            self.record(topic, data, info)

        self._recording[topic] = self.create_subscription(
            msg_class, topic, on_message, qos, raw=True)
        self.get_logger().info(f'subscribed to {topic} [{type_name}]')

    def record(self, topic: str, data: bytes, info: dict):
        """Write one received message (log time = receive time, publish time = send time)."""
        if self.writer.closed:
            return
        if self._use_sim_time:
            log_time = self.get_clock().now().nanoseconds
        else:
            log_time = int(info.get('received_timestamp') or self.get_clock().now().nanoseconds)
        publish_time = int(info.get('source_timestamp') or log_time)
        try:
            self.writer.write(topic, data, log_time, publish_time)
        except ChugoError as exc:
            self.failure = exc
            raise

    def flush_if_due(self):
        """Flush the open chunk when it is older than ``flush_period_s``."""
        if not self.writer.closed:
            try:
                self.writer.flush_if_due()
            except ChugoError as exc:
                self.failure = exc
                raise

    def destroy_node(self):
        """Close the bag (summary and metadata.yaml), then destroy the node."""
        try:
            if not self.writer.closed:
                self.writer.close()
                counts = ', '.join(f'{name}: {t.message_count}'
                                   for name, t in self.writer.topics.items())
                print(f'bag_recorder: wrote {self.writer.message_count} messages to '
                      f'{self.writer.directory} ({counts or "no topics"})', file=sys.stderr)
        finally:
            super().destroy_node()


def main(args=None) -> int:
    """Run the recorder until Ctrl-C or SIGTERM."""
    return run_node(BagRecorder, args=args)


if __name__ == '__main__':
    sys.exit(main())
