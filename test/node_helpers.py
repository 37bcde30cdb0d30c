"""A probe node for node tests: publish inputs, collect outputs, set parameters over DDS."""
from __future__ import annotations

import time

from builtin_interfaces.msg import Time
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                 reliability=ReliabilityPolicy.RELIABLE)

CONFIG_ARGS = ('--ros-args', '--params-file')


def stamp(t_s: float) -> Time:
    """Return a builtin_interfaces/Time for float seconds."""
    sec = int(t_s)
    return Time(sec=sec, nanosec=int(round((t_s - sec) * 1e9)))


def stamp_s(msg) -> float:
    """Return a message's header stamp in seconds."""
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


class Probe:
    """One test-side rclpy node with its own executor."""

    def __init__(self, context, name: str = 'probe'):
        self.node = rclpy.create_node(name, context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.received: dict[str, list] = {}
        self._pubs = {}

    def publisher(self, msg_type, topic: str):
        """Return (and remember) a reliable publisher."""
        if topic not in self._pubs:
            self._pubs[topic] = self.node.create_publisher(msg_type, topic, QOS)
        return self._pubs[topic]

    def collect(self, msg_type, topic: str) -> list:
        """Subscribe to a topic; return the list its messages are appended to."""
        box = self.received.setdefault(topic, [])
        self.node.create_subscription(msg_type, topic, box.append, QOS)
        return box

    def spin(self, seconds: float = 0.05) -> None:
        """Process callbacks for about ``seconds``."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def spin_until(self, predicate, timeout: float = 10.0) -> bool:
        """Spin until ``predicate()`` holds; return whether it did."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return bool(predicate())

    def wait_for_subscribers(self, topics, timeout: float = 15.0) -> bool:
        """Wait until every publisher of ``topics`` has a subscriber (the node is up)."""
        ok = self.spin_until(
            lambda: all(self._pubs[t].get_subscription_count() > 0 for t in topics), timeout)
        self.spin(0.3)      # the matching completes on the reader's side a little later
        return ok

    def wait_for_publishers(self, topics, timeout: float = 15.0) -> bool:
        """Wait until every topic has a publisher."""
        return self.spin_until(
            lambda: all(self.node.count_publishers(t) > 0 for t in topics), timeout)

    def set_parameters(self, node_name: str, values: dict, timeout: float = 10.0):
        """Set parameters on a remote node; return the list of SetParametersResult."""
        client = self.node.create_client(SetParameters, f'/{node_name}/set_parameters')
        assert self.spin_until(client.service_is_ready, timeout), 'parameter service missing'
        request = SetParameters.Request()
        for name, value in values.items():
            pv = ParameterValue()
            if isinstance(value, bool):
                pv.type, pv.bool_value = ParameterType.PARAMETER_BOOL, value
            elif isinstance(value, int):
                pv.type, pv.integer_value = ParameterType.PARAMETER_INTEGER, value
            elif isinstance(value, float):
                pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, value
            else:
                pv.type, pv.string_value = ParameterType.PARAMETER_STRING, str(value)
            request.parameters.append(Parameter(name=name, value=pv))
        future = client.call_async(request)
        assert self.spin_until(future.done, timeout), 'set_parameters timed out'
        self.node.destroy_client(client)
        return future.result().results

    def close(self) -> None:
        """Destroy the node and the executor."""
        self.executor.shutdown()
        self.node.destroy_node()


def diagnostic_values(array_msgs, node_name: str) -> dict:
    """Return the key → value dict of the newest status of ``node_name``."""
    for msg in reversed(array_msgs):
        for status in msg.status:
            if status.name == node_name:
                return {kv.key: kv.value for kv in status.values} | {
                    '_level': status.level, '_message': status.message}
    return {}
