"""bag_player over real DDS: bytes, timing, rate, offset, selection, remap, clock, QoS, damage."""
import time

from conftest import wait_for
import pytest
import test_bag_recorder

from chugo_vehicle.bag.qos import QosProfile
from chugo_vehicle.bag.writer import BagWriter, WriterOptions

pytestmark = pytest.mark.ros
probe_node = test_bag_recorder.probe_node  # the recorder tests' fixture, shared

START_NS = 1_700_000_000_000_000_000
PERIOD_NS = 20_000_000  # 50 Hz
COUNT = 50


def _pad4(data: bytes) -> bytes:
    return data + b'\x00' * (-len(data) % 4)


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    """Write a 1 s bag: 50 JointState at 50 Hz and one latched description; return its path."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    directory = tmp_path_factory.mktemp('play') / 'src'
    states = []
    with BagWriter(directory, options=WriterOptions(chunk_size=1024)) as writer:
        writer.add_topic('/robot_description', 'std_msgs/msg/String',
                         [QosProfile(depth=1, durability='transient_local')])
        writer.add_topic('/wheel_states', 'sensor_msgs/msg/JointState', [QosProfile()])
        writer.write('/robot_description', _pad4(serialize_message(String(data='<robot/>'))),
                     START_NS)
        for i in range(COUNT):
            msg = JointState(name=['wheel_1'], position=[float(i)])
            data = _pad4(serialize_message(msg))
            states.append(data)
            writer.write('/wheel_states', data, START_NS + i * PERIOD_NS)
    return directory, states


def _listen(node, topic, msg_type, qos=10):
    received = []
    node.create_subscription(msg_type, topic,
                             lambda data, info: received.append((data, time.monotonic())),
                             qos, raw=True)
    return received


def _play(node_process, spin, bag_path, *params, remap=()):
    args = ['--ros-args', '-p', f'bag:={bag_path}', '-p', 'delay_s:=1.0',
            '-p', 'min_subscribers:=1', *params]
    for rule in remap:
        args += ['-r', rule]
    player = node_process('bag_player', *args)
    assert wait_for(lambda: player.proc.poll() is not None, timeout=30, spin=spin)
    code, out, err = player.stop()
    return code, err


def test_plays_bytes_with_original_timing_and_latched_qos(bag, node_process, probe_node):
    """All messages arrive byte-identical, spread over the recorded second; latching works."""
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    directory, states = bag
    node, spin = probe_node
    received = _listen(node, 'wheel_states', JointState)
    player = node_process('bag_player', '--ros-args', '-p', f'bag:={directory}',
                          '-p', 'delay_s:=1.0', '-p', 'exit_when_done:=false',
                          '-p', 'min_subscribers:=1')
    assert wait_for(lambda: len(received) >= COUNT, timeout=20, spin=spin), player.proc.stderr
    # A subscriber that joins after the description was played still gets it (transient local).
    late = _listen(node, 'robot_description', String,
                   QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    assert wait_for(lambda: late, timeout=10, spin=spin)
    code, _, err = player.stop()
    assert code == 0, err
    assert [data for data, _ in received] == states
    span = received[-1][1] - received[0][1]
    assert span == pytest.approx((COUNT - 1) * PERIOD_NS / 1e9, abs=0.15)


def test_rate_offset_selection_remap_and_clock(bag, node_process, probe_node):
    """Rate 2 from 0.5 s, only wheel_states, remapped, with clock from bag time."""
    from rosgraph_msgs.msg import Clock
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    directory, states = bag
    node, spin = probe_node
    replayed = _listen(node, 'replayed', JointState)
    original = _listen(node, 'wheel_states', JointState)
    description = _listen(node, 'robot_description', String)
    clock = _listen(node, 'clock', Clock)
    code, err = _play(node_process, spin, directory / 'src_0.mcap',
                      '-p', 'rate:=2.0', '-p', 'start_offset_s:=0.5',
                      '-p', 'topics:=[wheel_states]', '-p', 'publish_clock:=true',
                      remap=['/wheel_states:=/replayed'])
    assert code == 0, err
    wait_for(lambda: len(replayed) >= COUNT // 2, timeout=5, spin=spin)
    assert [data for data, _ in replayed] == states[COUNT // 2:]
    assert not original and not description
    span = replayed[-1][1] - replayed[0][1]
    assert span == pytest.approx((COUNT // 2 - 1) * PERIOD_NS / 2e9, abs=0.1)
    stamps = [deserialize_message(data, Clock).clock for data, _ in clock]
    times = [s.sec * 10**9 + s.nanosec for s in stamps]
    assert len(times) >= 10
    assert times == sorted(times)
    assert START_NS + COUNT // 2 * PERIOD_NS <= times[0]
    assert times[-1] <= START_NS + COUNT * PERIOD_NS + 10 * PERIOD_NS


def test_loop_replays_again(bag, node_process, probe_node):
    """With loop the bag starts over until the player is stopped."""
    from sensor_msgs.msg import JointState
    directory, states = bag
    node, spin = probe_node
    received = _listen(node, 'wheel_states', JointState)
    player = node_process('bag_player', '--ros-args', '-p', f'bag:={directory}',
                          '-p', 'loop:=true', '-p', 'rate:=4.0', '-p', 'delay_s:=1.0',
                          '-p', 'min_subscribers:=1', '-p', 'topics:=[wheel_states]')
    assert wait_for(lambda: len(received) >= 2 * COUNT + 5, timeout=20, spin=spin)
    code, _, err = player.stop()
    assert code == 0, err
    data = [d for d, _ in received]
    assert data[:COUNT] == states and data[COUNT:2 * COUNT] == states


def test_damaged_bag_is_played_up_to_the_damage(bag, tmp_path, node_process, probe_node):
    """A truncated .mcap plays its readable messages, warns, and exits non-zero."""
    from sensor_msgs.msg import JointState
    directory, states = bag
    node, spin = probe_node
    whole = (directory / 'src_0.mcap').read_bytes()
    damaged = tmp_path / 'cut.mcap'
    damaged.write_bytes(whole[:len(whole) // 2])
    received = _listen(node, 'wheel_states', JointState)
    code, err = _play(node_process, spin, damaged, '-p', 'rate:=4.0')
    wait_for(lambda: False, timeout=0.3, spin=spin)
    assert code == 1
    assert 'Traceback' not in err
    assert 'damaged' in err or 'not closed cleanly' in err
    data = [d for d, _ in received]
    assert 0 < len(data) < COUNT
    assert data == states[:len(data)]


@pytest.mark.parametrize('trigger', ['', 'wheel_states'])
def test_lockstep_waits_for_each_answer(trigger, tmp_path, node_process, probe_node):
    """Lockstep on recorded answers, or on triggers: the next sample waits for the answer."""
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState
    directory = tmp_path / 'lockstep'
    with BagWriter(directory) as writer:
        writer.add_topic('/wheel_states', 'sensor_msgs/msg/JointState', [QosProfile()])
        writer.add_topic('/wheel_effort_commands', 'sensor_msgs/msg/JointState',
                         [QosProfile()])
        for i in range(20):
            t = START_NS + i * PERIOD_NS
            state = JointState(name=['wheel_1'], position=[float(i)])
            state.header.stamp.sec, state.header.stamp.nanosec = divmod(t, 10**9)
            answer = JointState(name=['wheel_1'], effort=[2.0 * i], header=state.header)
            writer.write('/wheel_states', _pad4(serialize_message(state)), t)
            writer.write('/wheel_effort_commands', _pad4(serialize_message(answer)), t + 1000)
    node, spin = probe_node
    answers = node.create_publisher(JointState, 'wheel_effort_commands', 10)
    pending, arrivals = [], []

    def on_state(data, info):
        state = deserialize_message(data, JointState)
        if list(state.name) != ['wheel_1'] or not len(state.position):
            return      # a straggler of an earlier test's process, not this bag's sample
        pending.append((state, time.monotonic() + 0.04))
        arrivals.append(time.monotonic())

    node.create_subscription(JointState, 'wheel_states', on_state, 10, raw=True)

    def answer_due():
        while pending and pending[0][1] <= time.monotonic():
            state = pending.pop(0)[0]
            answers.publish(JointState(name=state.name, effort=[2.0 * state.position[0]],
                                       header=state.header))
        spin()

    player = node_process('bag_player', '--ros-args', '-p', f'bag:={directory}',
                          '-p', 'delay_s:=1.0', '-p', 'topics:=[wheel_states]',
                          '-p', 'min_subscribers:=1',
                          '-p', 'lockstep_topics:=[wheel_effort_commands]',
                          '-p', f'lockstep_trigger:={trigger or repr("")}')
    assert wait_for(lambda: player.proc.poll() is not None, timeout=30, spin=answer_due)
    code, _, err = player.stop()
    assert code == 0, err
    assert len(arrivals) == 20
    # Timed replay would take 0.38 s; each answer comes 40 ms after its sample.
    assert min(b - a for a, b in zip(arrivals, arrivals[1:])) >= 0.035
    assert 'lockstep: 20 answers' in err and '0 missed' in err


def test_stamp_ordered_puts_a_late_logged_sample_before_the_next_one():
    """A sensor sample logged after the next wheel sample is replayed before it."""
    import struct
    from types import SimpleNamespace
    from chugo_vehicle.nodes.bag_player import stamp_ordered

    def message(topic, log_ms, stamp_ms=None):
        data = b'\x00\x01\x00\x00' if stamp_ms is None else \
            b'\x00\x01\x00\x00' + struct.pack('<iI', 0, stamp_ms * 1_000_000) + b'\0' * 4
        return SimpleNamespace(topic=topic, log_time_ns=log_ms * 1_000_000, data=data)

    logged = [message('/wheel_states', 10, 10), message('/wheel_states', 20, 20),
              message('/analog_inputs', 20, 10), message('/robot_description', 20),
              message('/analog_inputs', 30, 20)]
    order = [(m.topic, m.log_time_ns // 1_000_000) for m in stamp_ordered(iter(logged))]
    assert order == [('/wheel_states', 10), ('/analog_inputs', 20), ('/wheel_states', 20),
                     ('/robot_description', 20), ('/analog_inputs', 30)]
    assert list(stamp_ordered(iter(logged), window=0)) == logged  # no look-ahead: log order
