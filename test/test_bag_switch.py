"""bag_recorder's ``~/switch_bag`` over real DDS: one live recorder, one complete bag per part.

The episode boundary of a live graph (docs/bags.md, "One recorder, many bags"): set the
``output`` parameter, call the Trigger; the old bag is complete before the answer, the new
one starts with the latched messages, and a stream published right through the switch is
split between the two bags with nothing lost and nothing twice.
"""
from conftest import wait_for
import pytest

from chugo_vehicle.bag.reader import open_bag

pytestmark = pytest.mark.ros


def _trigger(probe, service: str, timeout: float = 30.0):
    from std_srvs.srv import Trigger
    client = probe.node.create_client(Trigger, service)
    assert probe.spin_until(client.service_is_ready, timeout), f'{service} missing'
    return client, client.call_async(Trigger.Request())


def _recorder(node_process, output):
    return node_process('bag_recorder', '--ros-args', '-p', f'output:={output}',
                        '-p', 'topics:=[wheel_states, robot_description]',
                        '-p', 'discovery_period_s:=0.1')


def _positions(bag) -> list:
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    return [deserialize_message(m.data, JointState).position[0]
            for m in open_bag(bag).messages() if m.topic == '/wheel_states']


def test_two_parts_on_one_recorder_give_two_complete_bags(tmp_path, ros_context,
                                                          node_process):
    """A stream published through the switch: bag A then bag B, no gap, no duplicate."""
    from node_helpers import Probe
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    first, second = tmp_path / 'a', tmp_path / 'b'
    recorder = _recorder(node_process, first)
    probe = Probe(ros_context, 'switch_probe')
    try:
        wheels = probe.node.create_publisher(JointState, 'wheel_states', QoSProfile(depth=5000))
        latched = probe.node.create_publisher(
            String, 'robot_description',
            QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        latched.publish(String(data='<robot name="switch"/>'))
        assert probe.spin_until(lambda: wheels.get_subscription_count() > 0
                                and latched.get_subscription_count() > 0, 15.0), \
            recorder.stop()
        probe.spin(0.3)
        sent = 0

        def publish(count):
            nonlocal sent
            for _ in range(count):
                msg = JointState(name=['wheel_1'], position=[float(sent)])
                msg.header.stamp.sec = sent
                wheels.publish(msg)
                sent += 1
            probe.spin(0.005)

        for _ in range(30):
            publish(5)
        assert all(r.successful for r in probe.set_parameters('bag_recorder',
                                                              {'output': str(second)}))
        client, future = _trigger(probe, '/bag_recorder/switch_bag')
        while not future.done():            # the stream goes on during the switch
            publish(2)
        answer = future.result()
        assert answer.success, answer.message
        assert str(second) in answer.message
        # the first bag is complete when the answer comes: summary, metadata.yaml
        done = open_bag(first)
        assert done.closed_cleanly and (first / 'metadata.yaml').is_file()
        in_first = done.message_count
        for _ in range(30):
            publish(5)
        assert wheels.wait_for_all_acked(Duration(seconds=30))
        probe.node.destroy_client(client)
    finally:
        probe.close()
    code, _, err = recorder.stop()
    assert code == 0, err
    assert open_bag(first).message_count == in_first      # nothing added after the answer
    a, b = _positions(first), _positions(second)
    assert a and b
    assert a + b == [float(i) for i in range(sent)]       # in order, no gap, none twice
    later = open_bag(second)
    assert later.closed_cleanly
    # the next bag starts with the latched description, as a fresh recorder's would
    descriptions = [m for m in later.messages() if m.topic == '/robot_description']
    assert len(descriptions) == 1
    assert {t.name for t in later.metadata.topics} >= {'/wheel_states', '/robot_description'}
    assert 'taken at switch' in err and 'Traceback' not in err


def test_a_bag_that_cannot_be_created_is_refused_and_the_recorder_goes_on(
        tmp_path, ros_context, node_process):
    """An output below a file: success false with the reason; a later good switch records."""
    from node_helpers import Probe
    from rclpy.duration import Duration
    from sensor_msgs.msg import JointState
    blocker = tmp_path / 'file'
    blocker.write_text('x')
    first, last = tmp_path / 'a', tmp_path / 'c'
    recorder = _recorder(node_process, first)
    probe = Probe(ros_context, 'switch_refused_probe')
    try:
        wheels = probe.publisher(JointState, 'wheel_states')
        assert probe.wait_for_subscribers(['wheel_states']), recorder.stop()
        # only output may change at run time, and not to nothing
        assert not probe.set_parameters('bag_recorder', {'compression': 'none'})[0].successful
        assert not probe.set_parameters('bag_recorder', {'output': ' '})[0].successful

        def switch(output):
            assert probe.set_parameters('bag_recorder', {'output': str(output)})[0].successful
            client, future = _trigger(probe, '/bag_recorder/switch_bag')
            assert probe.spin_until(future.done, 30.0)
            probe.node.destroy_client(client)
            return future.result()

        def publish(value):
            wheels.publish(JointState(name=['wheel_1'], position=[value]))
            assert wheels.wait_for_all_acked(Duration(seconds=10))
            probe.spin(0.2)

        publish(1.0)
        refused = switch(blocker / 'b')
        assert not refused.success
        assert 'cannot switch to' in refused.message and 'cannot create bag' in \
            refused.message, refused.message
        assert open_bag(first).closed_cleanly      # the old bag is closed in any case
        publish(2.0)                               # recorded nowhere
        # so is an output that exists and is not empty (the first bag)
        again = switch(first)
        assert not again.success and 'not empty' in again.message, again.message
        accepted = switch(last)
        assert accepted.success, accepted.message
        publish(3.0)
    finally:
        probe.close()
    code, _, err = recorder.stop()
    assert code == 0, err
    assert 'Traceback' not in err
    assert _positions(first) == [1.0]
    assert wait_for(lambda: (last / 'metadata.yaml').is_file(), timeout=5)
    assert _positions(last) == [3.0]


def test_a_fresh_part_restarts_sim_time(tmp_path, ros_context, node_process):
    """Under use_sim_time the next bag logs from 0 until the next /clock (a fresh recorder)."""
    from builtin_interfaces.msg import Time
    from node_helpers import Probe
    from rclpy.duration import Duration
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    first, second = tmp_path / 'a', tmp_path / 'b'
    recorder = node_process('bag_recorder', '--ros-args', '-p', f'output:={first}',
                            '-p', 'topics:=[wheel_states]', '-p', 'use_sim_time:=true')
    probe = Probe(ros_context, 'switch_clock_probe')
    try:
        clock = probe.publisher(Clock, 'clock')
        wheels = probe.publisher(JointState, 'wheel_states')
        assert probe.wait_for_subscribers(['clock', 'wheel_states']), recorder.stop()

        def at(t_s):
            clock.publish(Clock(clock=Time(sec=t_s)))
            # acknowledged = received: a writer can match the reader before the reader
            # matches it, and the tick would then come only with the writer's repair, after
            # the sample below (seen once in CI: the t = 5 s sample logged at 0)
            assert clock.wait_for_all_acked(Duration(seconds=10))
            probe.spin(0.2)
            wheels.publish(JointState(name=['wheel_1'], position=[float(t_s)]))
            assert wheels.wait_for_all_acked(Duration(seconds=10))
            probe.spin(0.2)

        at(5)
        assert probe.set_parameters('bag_recorder', {'output': str(second)})[0].successful
        client, future = _trigger(probe, '/bag_recorder/switch_bag')
        assert probe.spin_until(future.done, 30.0) and future.result().success
        probe.node.destroy_client(client)
        wheels.publish(JointState(name=['wheel_1'], position=[-1.0]))   # before any /clock
        assert wheels.wait_for_all_acked(Duration(seconds=10))
        probe.spin(0.3)
        at(1)
    finally:
        probe.close()
    code, _, err = recorder.stop()
    assert code == 0, err

    def logged(bag):
        return [m.log_time_ns for m in open_bag(bag).messages() if m.topic == '/wheel_states']

    assert logged(first) == [5_000_000_000]
    assert logged(second) == [0, 1_000_000_000]


def test_the_live_graph_gets_a_refused_bag_as_a_refused_episode(tmp_path, node_process):
    """graph/episodes.switch_bag: EpisodeRefused with the recorder's reason; the next works."""
    from conftest import SESSION_DOMAIN_ID

    from chugo_vehicle.graph.driver import GraphDriver
    from chugo_vehicle.graph.episodes import EpisodeRefused, switch_bag
    blocker = tmp_path / 'file'
    blocker.write_text('x')
    recorder = _recorder(node_process, tmp_path / 'a')
    driver = GraphDriver(SESSION_DOMAIN_ID, (0.0, 0.0, 0.0), publish_cmd=False)
    try:
        with pytest.raises(EpisodeRefused, match='cannot switch to .*cannot create bag'):
            switch_bag(driver, blocker / 'b')
        with pytest.raises(EpisodeRefused, match='refused output .*non-empty path'):
            switch_bag(driver, ' ')
        switch_bag(driver, tmp_path / 'c')       # the graph goes on with the next bag
    finally:
        driver.close()
    code, _, err = recorder.stop()
    assert code == 0, err
    assert open_bag(tmp_path / 'a').closed_cleanly
    assert open_bag(tmp_path / 'c').closed_cleanly


def test_a_frozen_recorder_told_the_end_closes_with_every_sample(tmp_path, ros_context,
                                                                 node_process):
    """A recorder told the bag's end waits for the samples the middleware repeats late.

    Two streams burst out while the recorder is frozen (SIGSTOP): the middleware drops
    samples on the way, and a reliable stream's later samples wait for the writer to repeat
    them (≈ 5 s here). Told the bag's last stamp (``end_stamp_s``), the recorder's stop waits
    until each stream has reached it (bag/stream_ends.py): every sample lands, none twice.
    """
    import signal
    from node_helpers import Probe
    from rclpy.duration import Duration
    from sensor_msgs.msg import JointState

    from chugo_vehicle.nodes._common import PUBLISH_QOS
    bag, n = tmp_path / 'frozen', 280        # 2 × 280 samples, inside the writers' 300
    topics = ('wheel_states', 'wheel_references')
    recorder = node_process('bag_recorder', '--ros-args', '-p', f'output:={bag}',
                            '-p', f'topics:=[{", ".join(topics)}]', '-p', 'use_sim_time:=true')
    probe = Probe(ros_context, 'frozen_recorder_probe')
    try:
        pubs = [probe.node.create_publisher(JointState, t, PUBLISH_QOS) for t in topics]
        assert probe.spin_until(lambda: all(p.get_subscription_count() for p in pubs),
                                15.0), recorder.stop()
        probe.spin(0.3)      # the matching completes on the reader's side a little later
        assert not probe.set_parameters('bag_recorder', {'end_stamp_s': -1.0})[0].successful
        msg = JointState(name=[f'wheel_{i}' for i in range(1, 8)], position=[0.0] * 7,
                         velocity=[0.0] * 7, effort=[0.0] * 7)

        def publish(k):
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * 10_000_000,
                                                                    1_000_000_000)
            msg.position[0] = float(k)
            for pub in pubs:
                pub.publish(msg)

        for k in range(3):                  # each stream's period is known before the burst
            publish(k)
        assert all(p.wait_for_all_acked(Duration(seconds=10)) for p in pubs)
        recorder.proc.send_signal(signal.SIGSTOP)
        try:
            for k in range(3, n):
                publish(k)
        finally:
            recorder.proc.send_signal(signal.SIGCONT)
        assert probe.set_parameters('bag_recorder',
                                    {'end_stamp_s': (n - 1) * 0.01})[0].successful
        code, _, err = recorder.stop()       # the writers still run: they can repeat
    finally:
        probe.close()
    assert code == 0, err
    assert 'Traceback' not in err and 'short of the end' not in err, err
    from rclpy.serialization import deserialize_message
    recorded = {f'/{t}': [] for t in topics}
    for m in open_bag(bag).messages():
        recorded[m.topic].append(deserialize_message(m.data, JointState).position[0])
    assert all(v == [float(k) for k in range(n)] for v in recorded.values()), \
        {t: len(v) for t, v in recorded.items()}
