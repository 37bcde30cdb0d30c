"""Bag format: MCAP + metadata.yaml as rosbag2 writes them, read back by independent readers."""
from pathlib import Path
import subprocess
import sys
import textwrap

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest
import yaml

from chugo_vehicle.bag.definitions import DELIMITER, message_definition, type_hash
from chugo_vehicle.bag.metadata import read_metadata
from chugo_vehicle.bag.qos import (
    INFINITE, playback_profile, profiles_from_yaml, profiles_to_yaml, QosProfile)
from chugo_vehicle.bag.reader import open_bag
from chugo_vehicle.bag.writer import BagWriter, WriterOptions
from chugo_vehicle.core.errors import ChugoError


def sample_messages():
    """Return (topic, type, message) for every message type the project uses."""
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import Twist, TwistStamped, Vector3Stamped
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    stamp = Time(sec=12, nanosec=345678901)
    joints = JointState(name=[f'wheel_{i}' for i in range(1, 8)],
                        position=[0.1 * i for i in range(7)],
                        velocity=[-1.5 * i for i in range(7)], effort=[2.25] * 7)
    joints.header.stamp = stamp
    joints.header.frame_id = 'base_link'
    tilt = Vector3Stamped()
    tilt.header.stamp = stamp
    tilt.vector.x, tilt.vector.y = 0.01, -0.2
    twist = Twist()
    twist.linear.x, twist.angular.z = 0.3, -0.4
    stamped = TwistStamped(twist=twist)
    stamped.header.stamp = stamp
    odom = Odometry(child_frame_id='base_link')
    odom.header.frame_id = 'odom'
    odom.pose.pose.position.x = 1.25
    odom.pose.covariance = [float(i) for i in range(36)]
    odom.twist.twist.linear.x = 0.3
    status = DiagnosticStatus(level=DiagnosticStatus.WARN, name='traction_controller',
                              message='saturated', hardware_id='sim',
                              values=[KeyValue(key='missed_cycles', value='3')])
    return [
        ('/wheel_states', 'sensor_msgs/msg/JointState', joints),
        ('/body_tilt', 'geometry_msgs/msg/Vector3Stamped', tilt),
        ('/cmd_vel', 'geometry_msgs/msg/Twist', twist),
        ('/cmd_vel_stamped', 'geometry_msgs/msg/TwistStamped', stamped),
        ('/odom', 'nav_msgs/msg/Odometry', odom),
        ('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray',
         DiagnosticArray(header=joints.header, status=[status, status])),
        ('/sim/scenario_status', 'diagnostic_msgs/msg/DiagnosticStatus', status),
        ('/clock', 'rosgraph_msgs/msg/Clock', Clock(clock=stamp)),
        ('/robot_description', 'std_msgs/msg/String', String(data='<robot name="x"/>' * 50)),
    ]


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """Write a bag holding three messages of every type; return (directory, expected)."""
    from rclpy.serialization import serialize_message
    directory = tmp_path_factory.mktemp('bags') / 'all_types'
    expected = []
    latched = QosProfile(depth=1, durability='transient_local')
    with BagWriter(directory, options=WriterOptions(chunk_size=4096)) as writer:
        for topic, type_name, _ in sample_messages():
            qos = latched if topic == '/robot_description' else QosProfile()
            writer.add_topic(topic, type_name, [qos])
        for k in range(3):
            for index, (topic, type_name, msg) in enumerate(sample_messages()):
                data = serialize_message(msg)
                log_ns = 1_000_000_000 + k * 10_000_000 + index
                writer.write(topic, data, log_ns, log_ns - 500)
                expected.append((topic, type_name, data, log_ns, log_ns - 500))
    return directory, expected


def test_round_trip_is_byte_identical(recorded):
    """Every message of every type reads back with the same bytes, topic and times."""
    directory, expected = recorded
    reader = open_bag(directory)
    got = [(m.topic, m.type_name, m.data, m.log_time_ns, m.publish_time_ns)
           for m in reader.messages()]
    assert sorted(got) == sorted(expected)
    assert reader.closed_cleanly and not reader.problems
    assert reader.message_count == len(expected) == 27


def test_round_trip_deserializes_to_equal_messages(recorded):
    """CDR bytes from the bag deserialize (rclpy) to messages equal to the originals."""
    from rclpy.serialization import deserialize_message
    directory, _ = recorded
    originals = {topic: msg for topic, _, msg in sample_messages()}
    for message in open_bag(directory).messages():
        original = originals[message.topic]
        assert deserialize_message(message.data, type(original)) == original


def test_mcap_layout_matches_rosbag2(recorded):
    """Profile ros2, ros2msg schemas, cdr channels with QoS and hash, rosbag2 record, zstd."""
    directory, _ = recorded
    path = directory / 'all_types_0.mcap'
    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert summary.statistics.message_count == 27
        assert summary.statistics.chunk_count >= 2
        assert {c.compression for c in summary.chunk_indexes} == {'zstd'}
        schemas = {s.name: s for s in summary.schemas.values()}
        assert len(schemas) == 9
        for schema in schemas.values():
            assert schema.encoding == 'ros2msg'
            assert schema.data.decode() == message_definition(schema.name)
        for channel in summary.channels.values():
            assert channel.message_encoding == 'cdr'
            schema = summary.schemas[channel.schema_id]
            assert channel.metadata['topic_type_hash'] == type_hash(schema.name)
            assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
            profiles = yaml.safe_load(channel.metadata['offered_qos_profiles'])
            assert profiles[0]['reliability'] == 'reliable'
        records = [m for m in reader.iter_metadata() if m.name == 'rosbag2']
        assert len(records) == 1
        inner = yaml.safe_load(records[0].metadata['serialized_metadata'])
        assert inner['version'] == 9 and inner['message_count'] == 27
        assert inner['ros_distro'] == 'jazzy'


def test_metadata_yaml_matches_rosbag2_v9(recorded):
    """metadata.yaml has rosbag2's keys, version 9, ns times and string QoS policies."""
    directory, expected = recorded
    node = yaml.safe_load((directory / 'metadata.yaml').read_text())
    info = node['rosbag2_bagfile_information']
    assert list(info) == ['version', 'storage_identifier', 'duration', 'starting_time',
                          'message_count', 'topics_with_message_count', 'compression_format',
                          'compression_mode', 'relative_file_paths', 'files', 'custom_data',
                          'ros_distro']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == ['all_types_0.mcap']
    start = min(e[3] for e in expected)
    assert info['starting_time']['nanoseconds_since_epoch'] == start
    assert info['duration']['nanoseconds'] == max(e[3] for e in expected) - start
    assert info['files'][0]['message_count'] == 27
    by_name = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    description = by_name['/robot_description']
    assert description['message_count'] == 3
    meta = description['topic_metadata']
    assert meta['serialization_format'] == 'cdr'
    assert meta['type_description_hash'] == type_hash('std_msgs/msg/String')
    qos = meta['offered_qos_profiles']
    assert isinstance(qos, list) and qos[0]['durability'] == 'transient_local'
    assert qos[0]['history'] == 'keep_last' and qos[0]['depth'] == 1
    assert set(qos[0]['deadline']) == {'sec', 'nsec'}
    assert read_metadata(directory).topics[0].offered_qos_profiles


def test_rosbags_anyreader_decodes_every_message(recorded):
    """The rosbags library opens the directory and deserializes all 27 messages."""
    from rosbags.highlevel import AnyReader
    directory, expected = recorded
    with AnyReader([Path(directory)]) as reader:
        assert {c.topic for c in reader.connections} == {e[0] for e in expected}
        decoded = [(c.topic, reader.deserialize(raw, c.msgtype))
                   for c, _, raw in reader.messages()]
    assert len(decoded) == 27
    joint = next(msg for topic, msg in decoded if topic == '/wheel_states')
    assert list(joint.name) == [f'wheel_{i}' for i in range(1, 8)]
    assert joint.velocity[3] == pytest.approx(-4.5)
    status = next(msg for topic, msg in decoded if topic == '/sim/scenario_status')
    assert status.values[0].value == '3'


def test_mcap_ros2_decoder_decodes_every_message(recorded):
    """mcap_ros2's decoder parses our concatenated definitions and decodes all messages."""
    directory, _ = recorded
    with open(directory / 'all_types_0.mcap', 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        decoded = list(reader.iter_decoded_messages())
    assert len(decoded) == 27
    odom = next(d.decoded_message for d in decoded if d.channel.topic == '/odom')
    assert odom.pose.pose.position.x == pytest.approx(1.25)
    assert list(odom.pose.covariance)[35] == pytest.approx(35.0)
    clock = next(d.decoded_message for d in decoded if d.channel.topic == '/clock')
    assert (clock.clock.sec, clock.clock.nanosec) == (12, 345678901)


def test_definition_is_concatenated_like_rosbag2():
    """Main .msg first, then each dependency once, after the 80-'=' line and 'MSG: pkg/Name'."""
    text = message_definition('nav_msgs/msg/Odometry')
    assert text.startswith(Path(sys.prefix, 'share/nav_msgs/msg/Odometry.msg').read_text())
    headers = [line for line in text.splitlines() if line.startswith('MSG: ')]
    assert headers == ['MSG: geometry_msgs/PoseWithCovariance', 'MSG: geometry_msgs/Pose',
                       'MSG: geometry_msgs/Point', 'MSG: geometry_msgs/Quaternion',
                       'MSG: geometry_msgs/TwistWithCovariance', 'MSG: geometry_msgs/Twist',
                       'MSG: geometry_msgs/Vector3', 'MSG: std_msgs/Header',
                       'MSG: builtin_interfaces/Time']
    assert text.count(DELIMITER) == len(headers)
    with pytest.raises(ChugoError, match='unknown message type'):
        message_definition('no_such_msgs/msg/Thing')


def test_type_hash_matches_published_value():
    """std_msgs/String's RIHS01 hash is the one ROS 2 Jazzy publishes for it."""
    assert type_hash('std_msgs/msg/String') == (
        'RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18')


def test_qos_yaml_reads_both_encodings():
    """Version-9 string policies and version-8 integer policies parse to the same profile."""
    v9 = profiles_to_yaml([QosProfile(history='unknown', depth=0, reliability='best_effort',
                                      durability='transient_local', deadline=INFINITE)])
    assert 'best_effort' in v9 and 'sec: 9223372036' in v9
    v8 = textwrap.dedent("""\
        - history: 3
          depth: 0
          reliability: 2
          durability: 1
          deadline: {sec: 2147483647, nsec: 4294967295}
          lifespan: {sec: 0, nsec: 0}
          liveliness: 1
          liveliness_lease_duration: {sec: 0, nsec: 0}
          avoid_ros_namespace_conventions: false
        """)
    (a,), (b,) = profiles_from_yaml(v9), profiles_from_yaml(v8)
    assert (a.history, a.reliability, a.durability, a.deadline) == \
        (b.history, b.reliability, b.durability, b.deadline)
    assert playback_profile([a]).durability == 'transient_local'
    assert playback_profile([a]).depth == 1
    with pytest.raises(ChugoError):
        profiles_from_yaml('- history: sideways\n  depth: 1\n')


def test_writer_close_is_idempotent_and_refuses_existing(tmp_path):
    """A second close is a no-op; writing after close and reusing a full directory fail."""
    writer = BagWriter(tmp_path / 'b')
    writer.add_topic('/x', 'std_msgs/msg/String')
    writer.close()
    writer.close()
    with pytest.raises(ChugoError, match='closed'):
        writer.write('/x', b'\x00\x01\x00\x00\x01\x00\x00\x00\x00', 1)
    with pytest.raises(ChugoError, match='not empty'):
        BagWriter(tmp_path / 'b')


def test_bag_package_imports_without_ros():
    """Writer, reader, info, metadata and definitions import with rclpy and *_msgs blocked."""
    script = textwrap.dedent("""
        import sys
        class Block:
            def find_spec(self, name, path=None, target=None):
                root = name.split('.')[0]
                if root == 'rclpy' or root.endswith('_msgs'):
                    raise ImportError('ROS blocked: ' + name)
        sys.meta_path.insert(0, Block())
        import chugo_vehicle.bag.writer, chugo_vehicle.bag.reader, chugo_vehicle.bag.info
        import chugo_vehicle.bag.playback, chugo_vehicle.bag.config, chugo_vehicle.bag.topics
        import chugo_vehicle.bag.compare, chugo_vehicle.bag.replay_check, chugo_vehicle.bag.cdr
        import chugo_vehicle.cli.bag
        print('ok')
        """)
    out = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == 'ok'


def test_header_stamp_and_sample_comparison(tmp_path):
    """Stamps are read from CDR bytes; two bags compare sample by sample on them."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from chugo_vehicle.bag.cdr import header_stamp_ns
    from chugo_vehicle.bag.compare import compare_topic

    def write(directory, offset):
        with BagWriter(directory) as writer:
            writer.add_topic('/wheel_effort_commands', 'sensor_msgs/msg/JointState')
            for i in range(10):
                msg = JointState(name=['wheel_1'], effort=[i + (offset if i == 7 else 0.0)])
                msg.header.stamp.sec, msg.header.stamp.nanosec = 3, i * 10_000_000
                data = serialize_message(msg)
                assert header_stamp_ns(data) == 3_000_000_000 + i * 10_000_000
                if not (offset and i == 9):  # the candidate misses one sample
                    writer.write('/wheel_effort_commands', data, i)
        return open_bag(directory)

    reference, candidate = write(tmp_path / 'a', 0.0), write(tmp_path / 'b', 0.25)
    same = compare_topic(reference, reference, '/wheel_effort_commands', 'effort')
    assert (same.matched, same.identical, same.max_abs_diff) == (10, 10, 0.0)
    diff = compare_topic(reference, candidate, '/wheel_effort_commands', 'effort')
    assert (diff.matched, diff.only_reference, diff.identical) == (9, 1, 8)
    assert diff.max_abs_diff == pytest.approx(0.25)
    with pytest.raises(ChugoError):
        header_stamp_ns(b'\x00\x01\x00')
