"""/tf and /tf_static synthesised for bags (bag/tf.py), decoded with mcap-ros2-support."""
from __future__ import annotations

import math

import numpy as np
import pytest

from chugo_vehicle.bag.tf import tf_definition, TF_TYPE, TfSynthesizer

URDF = """<robot name="r">
  <link name="base_link"/><link name="pitch_link"/><link name="wheel_1_link"/>
  <link name="guard"/>
  <joint name="joint_1" type="revolute"><parent link="base_link"/><child link="pitch_link"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/><axis xyz="0 -1 0"/></joint>
  <joint name="wheel_1" type="continuous"><parent link="base_link"/>
    <child link="wheel_1_link"/><origin xyz="0 0.2 0" rpy="0 0 1.5707963"/>
    <axis xyz="1 0 0"/></joint>
  <joint name="g" type="fixed"><parent link="base_link"/><child link="guard"/></joint>
</robot>"""


def _store():
    from rosbags.typesys import get_typestore, Stores
    return get_typestore(Stores.ROS2_JAZZY)


def _cdr(type_name, **fields):
    store = _store()
    return bytes(store.serialize_cdr(store.types[type_name](**fields), type_name))


def _decode(data):
    return _store().deserialize_cdr(data, TF_TYPE)


def test_definition_is_the_full_concatenated_one():
    definition, type_hash = tf_definition()
    assert definition.startswith('geometry_msgs/TransformStamped[] transforms\n')
    assert 'MSG: geometry_msgs/Quaternion' in definition
    assert type_hash.startswith('RIHS01_') and len(type_hash) == 71


def test_frames_from_urdf_joints_and_odometry():
    t = _store().types
    stamp = t['builtin_interfaces/msg/Time'](sec=3, nanosec=5)
    header = t['std_msgs/msg/Header'](stamp=stamp, frame_id='')
    syn = TfSynthesizer()
    out = syn.on_message('/robot_description', 'std_msgs/msg/String',
                         _cdr('std_msgs/msg/String', data=URDF))
    assert [topic for topic, _ in out] == ['/tf_static']
    assert [(x.header.frame_id, x.child_frame_id) for x in _decode(out[0][1]).transforms] == \
        [('base_link', 'guard')]
    joints = _cdr('sensor_msgs/msg/JointState', header=header, name=['joint_1', 'wheel_1'],
                  position=np.array([0.3, 1.0]), velocity=np.array([]),
                  effort=np.array([]))
    (topic, data), = syn.on_message('/passive_joint_states', 'sensor_msgs/msg/JointState',
                                    joints)
    msg = _decode(data)
    assert topic == '/tf' and msg.transforms[0].header.stamp.nanosec == 5
    q = msg.transforms[0].transform.rotation    # 0.3 rad about -y
    assert q.y == pytest.approx(-math.sin(0.15)) and q.w == pytest.approx(math.cos(0.15))
    assert msg.transforms[0].transform.translation.x == pytest.approx(0.1)
    assert msg.transforms[1].child_frame_id == 'wheel_1_link'
    pose = t['geometry_msgs/msg/Pose'](
        position=t['geometry_msgs/msg/Point'](x=1.0, y=2.0, z=0.1),
        orientation=t['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0))
    odom = _cdr('nav_msgs/msg/Odometry', header=t['std_msgs/msg/Header'](
        stamp=stamp, frame_id='world'), child_frame_id='base_link',
        pose=t['geometry_msgs/msg/PoseWithCovariance'](pose=pose, covariance=np.zeros(36)),
        twist=t['geometry_msgs/msg/TwistWithCovariance'](
            twist=t['geometry_msgs/msg/Twist'](linear=t['geometry_msgs/msg/Vector3'](
                x=0.0, y=0.0, z=0.0), angular=t['geometry_msgs/msg/Vector3'](
                x=0.0, y=0.0, z=0.0)), covariance=np.zeros(36)))
    out = syn.on_message('/sim/odom', 'nav_msgs/msg/Odometry', odom)
    assert [topic for topic, _ in out] == ['/tf_static', '/tf']
    assert {x.child_frame_id for x in _decode(out[0][1]).transforms} == {'guard', 'odom'}
    assert _decode(out[1][1]).transforms[0].header.frame_id == 'world'
    (_, data), = syn.on_message('/odom', 'nav_msgs/msg/Odometry', odom)
    assert _decode(data).transforms[0].child_frame_id == 'base_link_estimate'
    assert syn.on_message('/odom', 'nav_msgs/msg/Odometry', b'\x00\x01garbage') == []
    assert syn.on_message('/cmd_vel', 'geometry_msgs/msg/Twist', b'') == []


def _odometry(store, frame_id, child, x, w):
    t = store.types
    vector = t['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0)
    pose = t['geometry_msgs/msg/Pose'](
        position=t['geometry_msgs/msg/Point'](x=x, y=-2.5, z=0.125),
        orientation=t['geometry_msgs/msg/Quaternion'](x=0.0, y=0.1, z=0.2, w=w))
    return t['nav_msgs/msg/Odometry'](
        header=t['std_msgs/msg/Header'](stamp=t['builtin_interfaces/msg/Time'](
            sec=7, nanosec=123), frame_id=frame_id), child_frame_id=child,
        pose=t['geometry_msgs/msg/PoseWithCovariance'](pose=pose, covariance=np.zeros(36)),
        twist=t['geometry_msgs/msg/TwistWithCovariance'](
            twist=t['geometry_msgs/msg/Twist'](linear=vector, angular=vector),
            covariance=np.zeros(36)))


@pytest.mark.parametrize('frame_id, child', [('', ''), ('w', 'b'), ('world_ü', 'base_link')])
def test_tf_bytes_are_what_rosbags_writes_for_either_encoding(frame_id, child):
    """The struct fast path writes rosbags' bytes; big-endian input gives the same output.

    Frame names of every length mod 4 move the alignment padding around.
    """
    store = _store()
    syn = {endian: TfSynthesizer() for endian in ('little', 'big')}
    urdf = _cdr('std_msgs/msg/String', data=URDF)
    joints = store.types['sensor_msgs/msg/JointState'](
        header=store.types['std_msgs/msg/Header'](
            stamp=store.types['builtin_interfaces/msg/Time'](sec=1, nanosec=2),
            frame_id=frame_id), name=['wheel_1', 'x', 'joint_1'],
        position=np.array([1.25, 0.5, float('nan')]), velocity=np.array([]),
        effort=np.array([]))
    odom = _odometry(store, frame_id, child, 1.5, 0.9)
    out = {}
    for endian, synthesizer in syn.items():
        little = endian == 'little'
        messages = [('/robot_description', 'std_msgs/msg/String', urdf),
                    ('/wheel_states', 'sensor_msgs/msg/JointState', bytes(store.serialize_cdr(
                        joints, 'sensor_msgs/msg/JointState', little_endian=little))),
                    ('/sim/odom', 'nav_msgs/msg/Odometry', bytes(store.serialize_cdr(
                        odom, 'nav_msgs/msg/Odometry', little_endian=little))),
                    ('/odom', 'nav_msgs/msg/Odometry', bytes(store.serialize_cdr(
                        odom, 'nav_msgs/msg/Odometry', little_endian=little)))]
        out[endian] = [pair for m in messages for pair in synthesizer.on_message(*m)]
    assert out['little'] == out['big']
    topics = [topic for topic, _ in out['little']]
    assert topics == ['/tf_static', '/tf', '/tf_static', '/tf', '/tf']
    for _, data in out['little']:
        assert bytes(store.serialize_cdr(_decode(data), TF_TYPE)) == data
    wheel, = _decode(out['little'][1][1]).transforms      # the NaN angle and 'x' give none
    assert wheel.child_frame_id == 'wheel_1_link' and wheel.header.stamp.nanosec == 2
    truth = _decode(out['little'][3][1]).transforms[0]
    assert (truth.header.frame_id, truth.child_frame_id) == (frame_id or 'world',
                                                             child or 'base_link')
    assert truth.transform.translation.x == 1.5 and truth.transform.rotation.w == 0.9


def assert_bag_has_tf(bag_dir):
    """Check a recorded bag's /tf and /tf_static decode (mcap-ros2-support) with the frames."""
    from pathlib import Path

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    mcap, = Path(bag_dir).glob('*.mcap')
    dynamic, static = set(), set()
    with open(mcap, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages(topics=['/tf', '/tf_static']):
            target = static if channel.topic == '/tf_static' else dynamic
            target.update((t.header.frame_id, t.child_frame_id) for t in msg.transforms)
    assert {('world', 'base_link'), ('odom', 'base_link_estimate'),
            ('base_link', 'pitch_link'), ('pitch_link', 'front_link'),
            ('base_link', 'wheel_1_link'), ('front_link', 'wheel_7_link')} <= dynamic, dynamic
    assert ('world', 'odom') in static, static


def test_foxglove_layout_names_recorded_topics(repo_root):
    """Every topic the layout plots is one a `chugo run --record` bag holds."""
    import json
    import re

    from chugo_vehicle.bag.topics import DEFAULT_TOPICS
    layout = json.loads((repo_root / 'docs' / 'foxglove_layout.json').read_text())
    recorded = {'/' + t for t in DEFAULT_TOPICS} | {'/tf', '/tf_static'}
    paths = [p['value'] for c in layout['configById'].values() for p in c.get('paths', [])]
    paths += [c['topicPath'] for c in layout['configById'].values() if 'topicPath' in c]
    assert len(paths) > 30
    for path in paths:
        assert re.match(r'(/[a-z_/]+?)[.{]', path).group(1) in recorded, path
    assert '3D!vehicle' in layout['configById']
