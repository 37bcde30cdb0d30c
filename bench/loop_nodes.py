"""Helper processes for bench/control_loop.py: sensor source, relay, latency sink, status.

Run as ``python bench/loop_nodes.py source|relay|sink ...``; each is a separate process on
the caller's ROS domain, with the same QoS as the control path (reliable, keep last 10).
"""
import argparse
import json
import math
import os
import signal
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

QOS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                 reliability=ReliabilityPolicy.RELIABLE)
WHEELS = [f'wheel_{i}' for i in range(1, 8)]


def _executor(kind: str):
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    return SingleThreadedExecutor()


def _stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def run_source(args) -> None:
    """Publish analog_inputs, wheel_states (and cmd_vel) at a fixed rate, stamped now."""
    from geometry_msgs.msg import Twist
    from sensor_msgs.msg import JointState
    node = rclpy.create_node('bench_source')
    analog = node.create_publisher(JointState, 'analog_inputs', QOS)
    states = node.create_publisher(JointState, 'wheel_states', QOS)
    cmd = node.create_publisher(Twist, 'cmd_vel', QOS)
    twist = Twist()
    twist.linear.x = 0.25
    a_msg = JointState(name=['pot_joint_1', 'pot_joint_2', 'tilt_1', 'tilt_2'])
    w_msg = JointState(name=list(WHEELS))
    count = [0]
    stamps = []

    def tick():
        now = node.get_clock().now().to_msg()
        k = count[0]
        count[0] += 1
        a_msg.header.stamp = now
        a_msg.position = [2.5 + 0.02 * math.sin(k * 0.01), 2.5, 2.5, 2.5]
        w_msg.header.stamp = now
        w_msg.position = [0.0] * 7
        w_msg.velocity = [3.7, 0.0, -3.7, 3.7, 3.7, 0.0, -3.7]
        w_msg.effort = [0.0] * 7
        analog.publish(a_msg)
        states.publish(w_msg)
        stamps.append(_stamp_ns(now))
        if k % 10 == 0:
            cmd.publish(twist)

    node.create_timer(1.0 / args.rate, tick)
    _spin(node, args, lambda: {'published': stamps})


def run_relay(args) -> None:
    """Republish every JointState from --input on --output, untouched."""
    from sensor_msgs.msg import JointState
    node = rclpy.create_node(f'bench_relay_{args.index}')
    pub = node.create_publisher(JointState, args.output, QOS)
    node.create_subscription(JointState, args.input, pub.publish, QOS)
    _spin(node, args, lambda: {})


def run_sink(args) -> None:
    """Record (stamp, receive time) of every message on the given topics."""
    from sensor_msgs.msg import JointState
    node = rclpy.create_node('bench_sink')
    received = {t: [] for t in args.topics}
    clock = node.get_clock()

    def make(topic):
        def callback(msg):
            received[topic].append((_stamp_ns(msg.header.stamp), clock.now().nanoseconds))
        return callback

    for topic in args.topics:
        node.create_subscription(JointState, topic, make(topic), QOS)
    _spin(node, args, lambda: {'received': received})


def run_status(args) -> None:
    """Record (monotonic receive time, sim t_s) of every sim/scenario_status message."""
    from diagnostic_msgs.msg import DiagnosticStatus
    node = rclpy.create_node('bench_status')
    status = []

    def callback(msg):
        values = {kv.key: kv.value for kv in msg.values}
        if 't_s' in values:
            status.append((time.monotonic(), float(values['t_s'])))

    node.create_subscription(DiagnosticStatus, 'sim/scenario_status', callback,
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    _spin(node, args, lambda: {'status': status})


def _spin(node, args, result) -> None:
    """Spin until SIGINT/SIGTERM or --duration; then write the result JSON."""
    executor = _executor(args.executor)
    executor.add_node(node)
    deadline = time.monotonic() + args.duration if args.duration else None
    try:
        while rclpy.ok() and (deadline is None or time.monotonic() < deadline):
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if args.out:
            with open(args.out, 'w') as stream:
                json.dump(result(), stream)
        node.destroy_node()
        rclpy.try_shutdown()


def main() -> int:
    """Parse the role and run it."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('role', choices=['source', 'relay', 'sink', 'status'])
    parser.add_argument('--rate', type=float, default=200.0)
    parser.add_argument('--input', default='in')
    parser.add_argument('--output', default='out')
    parser.add_argument('--index', type=int, default=0)
    parser.add_argument('--topics', nargs='*', default=['wheel_effort_commands'])
    parser.add_argument('--duration', type=float, default=0.0)
    parser.add_argument('--executor', choices=['single', 'events'], default='single')
    parser.add_argument('--out', default=None)
    args = parser.parse_args()
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    rclpy.init()
    {'source': run_source, 'relay': run_relay, 'sink': run_sink,
     'status': run_status}[args.role](args)
    return 0


if __name__ == '__main__':
    sys.exit(main())
