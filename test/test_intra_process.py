"""In-process delivery (nodes/_intra.py) between real rclpy nodes of one process, over DDS."""
from __future__ import annotations

from conftest import wait_for
import pytest

pytestmark = pytest.mark.ros

QOS = 10


@pytest.fixture
def nodes(ros_context):
    """Yield a factory of rclpy nodes in the test's context (destroyed at the end)."""
    from rclpy.node import Node
    made = []

    def make(name: str):
        made.append(Node(name, context=ros_context))
        return made[-1]
    yield make
    for node in made:
        node.destroy_node()


def _stamped(sec: int):
    from sensor_msgs.msg import JointState
    msg = JointState(name=['a'])
    msg.header.stamp.sec = sec
    msg.position = [float(sec)]
    return msg


def test_a_topic_inside_the_process_is_a_direct_call_and_goes_to_dds_only_when_read(
        ros_context, nodes):
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from chugo_vehicle.nodes._intra import connect_in_process
    writer, reader = nodes('intra_writer'), nodes('intra_reader')
    pub = writer.create_publisher(JointState, 'intra_chain', QOS)
    got = []
    reader.create_subscription(JointState, 'intra_chain', got.append, QOS)
    wiring = connect_in_process([writer, reader])
    assert '/intra_chain' in wiring.direct
    assert pub.get_subscription_count() == 0      # the reader left DDS
    sent = _stamped(1)
    pub.publish(sent)
    assert got == [sent] and got[0] is sent       # delivered before publish returned
    # a reader outside the process (not connected) gets what is published once matched
    outside = nodes('intra_outside')
    seen = []
    outside.create_subscription(JointState, 'intra_chain', seen.append, QOS)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(outside)
    assert wait_for(lambda: pub.get_subscription_count() == 1,
                    spin=lambda: executor.spin_once(timeout_sec=0.05))
    pub.publish(_stamped(2))
    assert wait_for(lambda: seen, spin=lambda: executor.spin_once(timeout_sec=0.05))
    assert [m.header.stamp.sec for m in seen] == [2]
    assert [m.header.stamp.sec for m in got] == [1, 2]
    executor.shutdown()


def test_a_topic_several_nodes_read_from_outside_is_taken_once(ros_context, nodes):
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from chugo_vehicle.nodes._intra import connect_in_process
    upstream, downstream = nodes('intra_up'), nodes('intra_down')
    order = []
    upstream.create_subscription(JointState, 'intra_shared',
                                 lambda m: order.append(('up', m.header.stamp.sec)), QOS)
    downstream.create_subscription(JointState, 'intra_shared',
                                   lambda m: order.append(('down', m.header.stamp.sec)), QOS)
    wiring = connect_in_process([upstream, downstream])
    assert wiring.shared == ['/intra_shared']
    source = nodes('intra_source')
    pub = source.create_publisher(JointState, 'intra_shared', QOS)
    executor = SingleThreadedExecutor(context=ros_context)
    for node in (upstream, downstream):
        executor.add_node(node)
    assert wait_for(lambda: pub.get_subscription_count() >= 1,
                    spin=lambda: executor.spin_once(timeout_sec=0.05))
    assert pub.get_subscription_count() == 1      # one DDS reader for both nodes
    pub.publish(_stamped(3))
    assert wait_for(lambda: len(order) == 2, spin=lambda: executor.spin_once(timeout_sec=0.05))
    assert order == [('down', 3), ('up', 3)]      # the end of the chain first
    executor.shutdown()


def test_readers_with_different_qos_stay_on_dds(nodes):
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState
    from chugo_vehicle.nodes._intra import connect_in_process
    a, b = nodes('intra_qos_a'), nodes('intra_qos_b')
    pub = a.create_publisher(JointState, 'intra_mixed', QOS)
    a.create_subscription(JointState, 'intra_mixed', lambda m: None, QOS)
    b.create_subscription(JointState, 'intra_mixed', lambda m: None, qos_profile_sensor_data)
    wiring = connect_in_process([a, b])
    assert '/intra_mixed' not in wiring.direct + wiring.shared
    assert wait_for(lambda: pub.get_subscription_count() == 2)


def test_a_kept_header_is_a_copy():
    from std_msgs.msg import Header
    from chugo_vehicle.nodes._intra import header_copy
    header = Header(frame_id='base_link')
    header.stamp.sec, header.stamp.nanosec = 4, 5
    kept = header_copy(header)
    header.stamp.sec, header.frame_id = 9, 'x'
    assert (kept.stamp.sec, kept.stamp.nanosec, kept.frame_id) == (4, 5, 'base_link')
