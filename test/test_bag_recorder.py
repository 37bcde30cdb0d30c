"""bag_recorder over real DDS: every type byte-identical, QoS, SIGTERM, SIGKILL, disk errors."""
import os
import resource
import signal
import subprocess
import time

from conftest import executable, wait_for
import pytest
from test_bag_format import sample_messages

from chugo_vehicle.bag.reader import open_bag

pytestmark = pytest.mark.ros


def _cli(*args):
    return subprocess.run([executable('chugo'), *args], capture_output=True, text=True,
                          timeout=60)


def _ros_array(items) -> str:
    return '[' + ', '.join(items) + ']'


@pytest.fixture
def probe_node(ros_context):
    """Yield a node of the test process and an executor spinning it on demand."""
    from rclpy.executors import SingleThreadedExecutor
    import rclpy
    node = rclpy.create_node('bag_test_publisher', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    yield node, lambda: executor.spin_once(timeout_sec=0.01)
    executor.remove_node(node)
    node.destroy_node()


def _pad4(data: bytes) -> bytes:
    return data + b'\x00' * (-len(data) % 4)


def _recorder_args(output, topics, **params):
    args = ['--ros-args', '-p', f'output:={output}', '-p', f'topics:={_ros_array(topics)}',
            '-p', 'discovery_period_s:=0.1']
    for key, value in params.items():
        args += ['-p', f'{key}:={value}']
    return args


def test_records_every_type_byte_identical_with_offered_qos(tmp_path, node_process,
                                                            probe_node):
    """Late publishers of all nine types are found; SIGTERM finalizes an exact bag."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import deserialize_message
    node, spin = probe_node
    samples = sample_messages()
    output = tmp_path / 'run'
    recorder = node_process('bag_recorder',
                            *_recorder_args(output, [t for t, _, _ in samples], name='cap'))
    publishers = {}
    for topic, _, msg in samples:
        if topic == '/robot_description':
            qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        elif topic == '/body_tilt':
            qos = QoSProfile(depth=7, reliability=ReliabilityPolicy.BEST_EFFORT)
        else:
            qos = QoSProfile(depth=10)
        publishers[topic] = node.create_publisher(type(msg), topic, qos)
    # The latched description is published before anyone listens: transient local keeps it.
    publishers['/robot_description'].publish(samples[-1][2])
    # An independent raw subscriber sees the wire bytes the recorder must store unchanged.
    wire = {topic: [] for topic, _, _ in samples}
    for topic, _, msg in samples:
        node.create_subscription(type(msg), topic, wire[topic].append,
                                 publishers[topic].qos_profile, raw=True)
    assert wait_for(lambda: all(p.get_subscription_count() == 2 for p in publishers.values()),
                    timeout=15, spin=spin), recorder.proc.stderr
    sent = {topic: 0 for topic, _, _ in samples}
    sent['/robot_description'] = 1
    for _ in range(20):
        for topic, _, msg in samples:
            if topic != '/robot_description':
                publishers[topic].publish(msg)
                sent[topic] += 1
        spin()
        time.sleep(0.01)
    wait_for(lambda: sum(map(len, wire.values())) >= sum(sent.values()), timeout=2, spin=spin)
    time.sleep(0.3)
    recorder.proc.send_signal(signal.SIGTERM)
    code, _, err = recorder.stop()
    assert code == 0, err
    reader = open_bag(output)
    assert reader.closed_cleanly and reader.files[0].name == 'cap_0.mcap'
    originals = {topic: msg for topic, _, msg in samples}
    got = {topic: [] for topic in originals}
    for message in reader.messages():
        if message.topic in ('/tf', '/tf_static'):   # synthesised by the recorder (bag/tf.py)
            continue
        # log time = receive time, publish time = send time (the latched one was sent early)
        assert 0 <= message.log_time_ns - message.publish_time_ns < 30e9
        if message.topic != '/robot_description':
            assert message.log_time_ns - message.publish_time_ns < 2e9
        got[message.topic].append(message.data)
    for topic, data in got.items():
        # The reference is the publisher's own serialization, as a raw subscriber in its
        # process receives it (rclpy's serialize_message leaves alignment gaps unzeroed); across
        # processes DDS pads the payload with zeros to a multiple of 4 bytes.
        assert {_pad4(d) for d in wire[topic]} >= set(data), topic
        assert all(len(d) % 4 == 0 for d in data)
        assert deserialize_message(data[0], type(originals[topic])) == originals[topic]
    got = {topic: len(data) for topic, data in got.items()}
    # Best effort over loopback may in principle drop; the reliable topics must not.
    assert {t: n for t, n in got.items() if t != '/body_tilt'} == \
        {t: n for t, n in sent.items() if t != '/body_tilt'}
    assert got['/body_tilt'] >= 15
    meta = {t.name: t for t in reader.metadata.topics}
    tilt_qos = meta['/body_tilt'].offered_qos_profiles[0]
    assert tilt_qos.reliability == 'best_effort'
    assert meta['/robot_description'].offered_qos_profiles[0].durability == 'transient_local'
    assert meta['/cmd_vel'].type_name == 'geometry_msgs/msg/Twist'
    _decode_with_independent_readers(output, reader.message_count)


def _decode_with_independent_readers(output, count):
    """Decode every message with rosbags (directory) and mcap_ros2 (the .mcap)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader
    with AnyReader([output]) as reader:
        decoded = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()]
    assert len(decoded) == count
    (mcap_file,) = output.glob('*.mcap')
    with open(mcap_file, 'rb') as stream:
        messages = list(make_reader(stream, decoder_factories=[DecoderFactory()])
                        .iter_decoded_messages())
    assert len(messages) == count
    odom = next(m.decoded_message for m in messages if m.channel.topic == '/odom')
    assert odom.child_frame_id == 'base_link'


def test_sigkill_leaves_a_readable_bag_up_to_one_second_before(tmp_path, node_process,
                                                               probe_node):
    """After kill -9 the bag is read by scanning up to <= 1 s before the kill."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    node, spin = probe_node
    output = tmp_path / 'killed'
    recorder = node_process('bag_recorder', *_recorder_args(output, ['wheel_states']))
    publisher = node.create_publisher(JointState, 'wheel_states', 10)
    assert wait_for(lambda: publisher.get_subscription_count() > 0, timeout=15, spin=spin)
    index = 0
    start = time.monotonic()
    while time.monotonic() - start < 2.5:
        msg = JointState(name=['wheel_1'], position=[float(index)])
        msg.header.stamp.sec = index
        publisher.publish(msg)
        index += 1
        spin()
        time.sleep(0.005)
    killed_at = time.time_ns()
    os.killpg(recorder.proc.pid, signal.SIGKILL)
    recorder.proc.wait(timeout=10)
    assert not (output / 'metadata.yaml').exists()
    reader = open_bag(output)
    assert not reader.closed_cleanly
    assert any('not closed cleanly' in p for p in reader.problems)
    messages = list(reader.messages())
    assert messages, 'nothing recovered'
    assert killed_at - messages[-1].log_time_ns <= 1_000_000_000
    positions = [deserialize_message(m.data, JointState).position[0] for m in messages]
    # No gaps, in order (the first few may precede the match on the recorder's side).
    first = int(positions[0])
    assert first < 20
    assert positions == [float(i) for i in range(first, first + len(positions))]
    info = _cli('bag', 'info', str(output))
    assert info.returncode != 0
    assert 'not closed cleanly' in info.stdout + info.stderr
    assert 'Traceback' not in info.stderr
    assert f'Messages:          {len(messages)}' in info.stdout


def test_unwritable_output_fails_with_one_line(tmp_path):
    """An output below a regular file: exit 1, one line naming the problem, no traceback."""
    blocker = tmp_path / 'file'
    blocker.write_text('x')
    out = subprocess.run([executable('bag_recorder'), '--ros-args', '-p',
                          f'output:={blocker}/bag'], capture_output=True, text=True, timeout=30)
    assert out.returncode == 1
    assert 'Traceback' not in out.stderr
    lines = [line for line in out.stderr.splitlines() if line.startswith('error:')]
    assert len(lines) == 1 and 'cannot create bag' in lines[0]


def _limit_file_size():
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # get EFBIG instead of being killed
    resource.setrlimit(resource.RLIMIT_FSIZE, (20000, 20000))
    os.setsid()


def test_disk_full_stops_with_a_clear_error(tmp_path, probe_node):
    """When the file cannot grow (RLIMIT_FSIZE, as a full disk) the recorder exits 1."""
    from std_msgs.msg import String
    node, spin = probe_node
    output = tmp_path / 'full'
    proc = subprocess.Popen([executable('bag_recorder'),
                             *_recorder_args(output, ['chatter'], flush_period_s=0.05)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_limit_file_size)
    try:
        publisher = node.create_publisher(String, 'chatter', 10)
        assert wait_for(lambda: publisher.get_subscription_count() > 0, timeout=15, spin=spin)
        payload = String(data=os.urandom(3000).hex())  # incompressible
        deadline = time.monotonic() + 15
        while proc.poll() is None and time.monotonic() < deadline:
            publisher.publish(payload)
            spin()
            time.sleep(0.005)
        _, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 1, err
    assert 'Traceback' not in err
    errors = [line for line in err.splitlines() if line.startswith('error:')]
    assert len(errors) == 1 and 'cannot write' in errors[0] and 'large' in errors[0], err


def test_sigint_right_after_a_burst_keeps_what_was_delivered(tmp_path, node_process,
                                                             probe_node):
    """3000 messages as fast as possible, then SIGINT once acknowledged: nothing is lost.

    "Delivered" means acknowledged by the recorder's reliable keep-all reader (the
    publisher's wait_for_all_acked); those samples sit in the middleware until the recorder
    takes them, so the stop has to drain them all, not just what its callbacks reached.
    """
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import JointState
    node, spin = probe_node
    output = tmp_path / 'burst'
    recorder = node_process('bag_recorder', *_recorder_args(output, ['wheel_states']))
    publisher = node.create_publisher(JointState, 'wheel_states', QoSProfile(depth=5000))
    assert wait_for(lambda: publisher.get_subscription_count() > 0, timeout=15, spin=spin)
    wait_for(lambda: False, timeout=0.5, spin=spin)
    msg = JointState(name=[f'wheel_{i}' for i in range(1, 8)], position=[1.0] * 7)
    for _ in range(3000):
        publisher.publish(msg)
    assert publisher.wait_for_all_acked(Duration(seconds=30))
    code, _, err = recorder.stop()
    assert code == 0, err
    assert 'taken at stop' in err
    assert open_bag(output).message_count == 3000


def test_a_topic_of_two_types_is_recorded_in_the_type_the_graph_reads(
        tmp_path, node_process, probe_node):
    """cmd_vel as a teleop's Twist beside the driver's TwistStamped, read as TwistStamped.

    The contract subscribes cmd_vel as Twist; before 2026-12-25 a Twist publisher on the
    topic kept it so and the commands that drove the graph went unrecorded.
    """
    from conftest import SESSION_DOMAIN_ID
    from geometry_msgs.msg import Twist, TwistStamped
    import rclpy
    from rclpy.context import Context
    node, spin = probe_node
    output = tmp_path / 'run'
    recorder = node_process('bag_recorder', *_recorder_args(output, ['cmd_vel']))
    # a participant may hold one type per topic: the teleop is a participant of its own
    teleop_context = Context()
    rclpy.init(context=teleop_context, domain_id=SESSION_DOMAIN_ID)
    teleop_node = rclpy.create_node('teleop', context=teleop_context)
    teleop = teleop_node.create_publisher(Twist, 'cmd_vel', 10)
    driver = node.create_publisher(TwistStamped, 'cmd_vel', 10)
    taken = []
    node.create_subscription(TwistStamped, 'cmd_vel', taken.append, 10)
    # the graph's reader and the recorder, once it has switched to the type that reader takes
    assert wait_for(lambda: driver.get_subscription_count() == 2, timeout=15, spin=spin), \
        recorder.proc.stderr
    for k in range(10):
        msg = TwistStamped()
        msg.header.stamp.sec = k + 1
        msg.twist.linear.x = 0.1 * k
        driver.publish(msg)
        teleop.publish(Twist())
        spin()
    assert wait_for(lambda: len(taken) == 10, timeout=5, spin=spin)
    time.sleep(0.3)
    teleop_node.destroy_node()
    rclpy.try_shutdown(context=teleop_context)
    recorder.proc.send_signal(signal.SIGTERM)
    code, _, err = recorder.stop()
    assert code == 0, err
    reader = open_bag(output)
    (topic,) = reader.metadata.topics
    assert (topic.name, topic.type_name) == ('/cmd_vel', 'geometry_msgs/msg/TwistStamped')
    assert sum(1 for _ in reader.messages()) == 10


def test_sim_time_log_times_are_the_clock_at_reception(tmp_path, ros_context, node_process):
    """Under use_sim_time a message logs the /clock received before it, batches or not.

    The recorder takes its messages every 50 ms; ticks 6 ms apart, each followed after 3 ms
    by a JointState, put several ticks in one batch, so logging the clock at the take would
    log most messages at a later tick. Margin: a message the middleware delivers later
    than the next tick (a loaded machine) logs one tick late; at most 10 % may.
    """
    from builtin_interfaces.msg import Time
    from node_helpers import Probe
    from rclpy.duration import Duration
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    output = tmp_path / 'run'
    recorder = node_process('bag_recorder', *_recorder_args(output, ['wheel_states'],
                                                            use_sim_time='true'))
    probe = Probe(ros_context, 'sim_log_time_probe')
    ticks = 100
    try:
        clock = probe.publisher(Clock, 'clock')
        wheels = probe.publisher(JointState, 'wheel_states')
        assert probe.wait_for_subscribers(['clock', 'wheel_states']), recorder.stop()
        # one acknowledged sample each first: a writer can match the reader before the
        # reader matches it, and a first sample then comes only with the writer's repair
        clock.publish(Clock(clock=Time(sec=0)))
        wheels.publish(JointState(name=['wheel_1'], position=[0.0]))
        assert clock.wait_for_all_acked(Duration(seconds=10))
        assert wheels.wait_for_all_acked(Duration(seconds=10))
        for k in range(1, ticks + 1):
            clock.publish(Clock(clock=Time(sec=k)))
            time.sleep(0.003)
            wheels.publish(JointState(name=['wheel_1'], position=[float(k)]))
            time.sleep(0.003)
        assert wheels.wait_for_all_acked(Duration(seconds=10))
        probe.spin(0.3)
    finally:
        probe.close()
    code, _, err = recorder.stop()
    assert code == 0, err
    from rclpy.serialization import deserialize_message
    second = 1_000_000_000
    logged = [(round(deserialize_message(m.data, JointState).position[0]), m.log_time_ns)
              for m in open_bag(output).messages() if m.topic == '/wheel_states']
    logged = [(k, log) for k, log in logged if k >= 1]       # without the warm-up sample
    assert [k for k, _ in logged] == list(range(1, ticks + 1))
    late = [(k, log) for k, log in logged if log != k * second]
    assert all(log == (k - 1) * second for k, log in late), late
    assert len(late) <= 0.1 * ticks, late


def test_messages_of_one_log_time_keep_the_order_they_were_received_in(
        tmp_path, ros_context, node_process):
    """Two topics published in turn, all at one log time (sim time 0): read in turn.

    Under sim time the messages of one sample share a log time, and a player (and the
    replay check) keeps the file order among equal log times, so the recorder must write
    in the order it received, across topics, although it takes topic by topic in batches.
    """
    from node_helpers import Probe
    from rclpy.duration import Duration
    from sensor_msgs.msg import JointState
    output = tmp_path / 'run'
    topics = ['wheel_states', 'wheel_references']
    recorder = node_process('bag_recorder', *_recorder_args(output, topics,
                                                            use_sim_time='true'))
    probe = Probe(ros_context, 'order_probe')
    count = 60
    try:
        pubs = [probe.publisher(JointState, t) for t in topics]
        assert probe.wait_for_subscribers(topics), recorder.stop()
        for k in range(count):
            for pub in pubs:
                pub.publish(JointState(name=['wheel_1'], position=[float(k)]))
                time.sleep(0.002)       # one reception after the other
        assert all(p.wait_for_all_acked(Duration(seconds=10)) for p in pubs)
        probe.spin(0.3)
    finally:
        probe.close()
    code, _, err = recorder.stop()
    assert code == 0, err
    from rclpy.serialization import deserialize_message
    read = [(m.topic, round(deserialize_message(m.data, JointState).position[0]))
            for m in open_bag(output).messages()]
    assert read == [(f'/{t}', k) for k in range(count) for t in topics], read[:12]
