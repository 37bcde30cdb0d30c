"""Node-test helpers: a probe node, joint names, message builders, the nodes' command line.

The probe publishes inputs, collects outputs, waits for stamps and sets parameters over DDS;
its waits use conftest.wait_for, the suite's one waiting loop.
"""
from __future__ import annotations

import math
from pathlib import Path
import time

from builtin_interfaces.msg import Time
from conftest import wait_for
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                 reliability=ReliabilityPolicy.RELIABLE)

CONTROLLER_YAML = Path(__file__).resolve().parent.parent / 'config' / 'controller.yaml'
#: The package's wheel joint names (docs/interfaces.md) and body configuration names.
WHEELS = [f'wheel_{i}' for i in range(1, 8)]
CONFIG_NAMES = ['theta_a', 'theta_b', 'alpha_rear', 'alpha_middle', 'alpha_front']


def controller_args(*overrides: str) -> list[str]:
    """Return a control node's arguments: config/controller.yaml, then ``-p`` overrides."""
    args = ['--ros-args', '--params-file', str(CONTROLLER_YAML)]
    for item in overrides:
        args += ['-p', item]
    return args


def stamp(t_s: float) -> Time:
    """Return a builtin_interfaces/Time for float seconds."""
    sec = int(t_s)
    return Time(sec=sec, nanosec=int(round((t_s - sec) * 1e9)))


def stamp_s(msg) -> float:
    """Return a message's header stamp in seconds."""
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def joint_state(t: float, velocity=None, position=None, names=WHEELS) -> JointState:
    """Return a JointState stamped ``t`` [s] with the given names and values."""
    msg = JointState()
    msg.header.stamp = stamp(t)
    msg.name = list(names)
    if velocity is not None:
        msg.velocity = [float(v) for v in velocity]
    if position is not None:
        msg.position = [float(v) for v in position]
    return msg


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
        return wait_for(predicate, timeout, lambda: self.executor.spin_once(timeout_sec=0.01))

    def message_at(self, topic: str, t: float, timeout: float = 5.0):
        """Spin until a message stamped ``t`` [s] is collected on ``topic``; return it or None."""
        box = self.received[topic]

        def find():
            return next((m for m in box if math.isclose(stamp_s(m), t, rel_tol=1e-6)), None)

        self.spin_until(lambda: find() is not None, timeout)
        return find()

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


def wired_probe(context, inputs: dict, outputs: dict, extra_outputs: dict | None = None,
                name: str = 'probe') -> Probe:
    """Return a probe wired to the node under test, once the node has matched it.

    :param inputs: topic → message type the probe publishes (waits for their subscribers).
    :param outputs: topic → message type the probe collects (waits for their publishers).
    :param extra_outputs: topics collected without waiting (``diagnostics``, say).
    """
    probe = Probe(context, name)
    for topic, msg_type in inputs.items():
        probe.publisher(msg_type, topic)
    for topic, msg_type in {**outputs, **(extra_outputs or {})}.items():
        probe.collect(msg_type, topic)
    assert probe.wait_for_subscribers(list(inputs)), f'no subscriber of {list(inputs)}'
    assert probe.wait_for_publishers(list(outputs)), f'no publisher of {list(outputs)}'
    return probe


def diagnostic_values(array_msgs, node_name: str) -> dict:
    """Return the key → value dict of the newest status of ``node_name``."""
    for msg in reversed(array_msgs):
        for status in msg.status:
            if status.name == node_name:
                return {kv.key: kv.value for kv in status.values} | {
                    '_level': status.level, '_message': status.message}
    return {}


def recorded_streams(bag, streams) -> dict:
    """Return {(topic, field): {stamp [ns]: values}} of a bag's answers to samples.

    Only stamps on the 1 ms control grid: a node's safety message between samples (the
    controller's watchdog, stamped with its clock) is not an answer to a sample.
    """
    import numpy as np
    from chugo_vehicle.eval.series import read_topics
    recorded = read_topics(bag, sorted({t for t, _ in streams}))
    return {(topic, field): {s: np.array(list(getattr(m, field)), dtype=float)
                             for s, m in recorded[topic] if s % 1_000_000 == 0}
            for topic, field in streams}


def first_difference(ours: dict, theirs: dict):
    """Return (stamp [s], key, why) of the earliest difference of two recorded_streams, or None.

    Every stream is compared: the first stream to differ in stamp order names the stage
    where two runs parted (a missing stamp or a value that is not equal to the last bit).
    """
    import numpy as np
    found = None
    for key in theirs:
        a, b = ours.get(key, {}), theirs[key]
        for s in sorted(set(a) | set(b)):
            if s not in a or s not in b:
                why = 'missing in ' + ('ours' if s not in a else 'theirs')
            elif not np.array_equal(a[s], b[s]):
                why = 'values differ'
            else:
                continue
            if found is None or s < found[0] * 1e9:
                found = (s / 1e9, key, why)
            break
    return found
