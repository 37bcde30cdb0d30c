"""ros2_control interface mode: joint_states + imu in, a Float64MultiArray of efforts out."""
from __future__ import annotations

import json
import math
import os
from pathlib import Path
import subprocess
import sys

from conftest import SESSION_DOMAIN_ID
from node_helpers import controller_args, WHEELS
import numpy as np
import pytest

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.ros2_control import (command_order, effort_array, JointMap,
                                             parse_effort_array, tilt_from_quaternion)

ROBOT_WHEELS = [f'drive_{i}_joint' for i in range(1, 8)]     # a URDF's own names
ROBOT_PASSIVE = ['pitch_joint', 'roll_joint']


# ---------------------------------------------------------------- core (no ROS)
def test_joint_map_picks_mapped_joints_in_any_order():
    jm = JointMap(ROBOT_WHEELS, ROBOT_PASSIVE)
    names = ['caster'] + ROBOT_PASSIVE[::-1] + ROBOT_WHEELS[::-1]
    pos = [9.0, 0.2, 0.1] + [float(k) for k in range(7, 0, -1)]
    vel = [0.0, 0.0, 0.0] + [10.0 * k for k in range(7, 0, -1)]
    wpos, wvel, eff, passive = jm.split(names, pos, vel)
    assert wpos.tolist() == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]
    assert wvel.tolist() == [10.0 * k for k in range(1, 8)]
    assert eff is None and passive.tolist() == [0.1, 0.2]
    with pytest.raises(ChugoError, match='lacks the mapped joints'):
        jm.split(names[:-1], pos[:-1], vel[:-1])
    with pytest.raises(ChugoError, match='non-finite'):
        jm.split(names, pos[:-1] + [math.nan], vel)
    with pytest.raises(ChugoError, match='duplicate'):
        JointMap(ROBOT_WHEELS[:6] + ROBOT_WHEELS[:1], ROBOT_PASSIVE)


def test_effort_array_round_trip_and_bad_length():
    order = command_order(ROBOT_WHEELS[::-1], ROBOT_WHEELS)
    torque = np.arange(1.0, 8.0)
    data = effort_array(torque, order)
    assert data == [7.0, 6.0, 5.0, 4.0, 3.0, 2.0, 1.0]
    assert parse_effort_array(data, order).tolist() == torque.tolist()
    with pytest.raises(ChugoError, match='expected 7 efforts, got 6'):
        parse_effort_array(data[:6], order)
    with pytest.raises(ChugoError, match='not in wheel_joint_names'):
        command_order(ROBOT_WHEELS[:6] + ['elbow'], ROBOT_WHEELS)


def test_tilt_from_quaternion():
    pitch = 0.3             # nose down in REP-103 is +pitch about y
    roll, p = tilt_from_quaternion(0.0, math.sin(pitch / 2), 0.0, math.cos(pitch / 2))
    assert p == pytest.approx(pitch) and roll == pytest.approx(0.0, abs=1e-12)
    roll, p = tilt_from_quaternion(math.sin(0.1), 0.0, 0.0, math.cos(0.1))
    assert roll == pytest.approx(0.2) and p == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ChugoError, match='not a unit quaternion'):
        tilt_from_quaternion(0.0, 0.0, 0.0, 0.9)
    with pytest.raises(ChugoError, match='non-finite'):
        tilt_from_quaternion(math.nan, 0.0, 0.0, 1.0)


# ---------------------------------------------------------------- nodes over DDS
def _joint_states(t, wheel_vel, passive=(0.1, -0.05), names=None):
    from node_helpers import stamp
    from sensor_msgs.msg import JointState
    names = names or (ROBOT_PASSIVE + ROBOT_WHEELS[::-1] + ['caster'])
    values = dict(zip(ROBOT_WHEELS, wheel_vel))
    values.update(zip(ROBOT_PASSIVE, passive))
    msg = JointState(name=list(names))
    msg.header.stamp = stamp(t)
    msg.position = [float(values.get(n, 0.0)) for n in names]
    msg.velocity = [float(values.get(n, 0.0)) if n in ROBOT_WHEELS else 0.0 for n in names]
    return msg


def _imu(t, pitch, scale=1.0):
    from node_helpers import stamp
    from sensor_msgs.msg import Imu
    msg = Imu()
    msg.header.stamp = stamp(t)
    msg.orientation.y = scale * math.sin(pitch / 2)
    msg.orientation.w = scale * math.cos(pitch / 2)
    return msg


@pytest.mark.ros
def test_bridge_and_controller_speak_ros2_control(ros_context, node_process):
    """Mapped feedback in, labelled arrays out; bad samples dropped, then zero torque."""
    from geometry_msgs.msg import Vector3Stamped
    from node_helpers import Probe, stamp
    from sensor_msgs.msg import Imu, JointState
    from std_msgs.msg import Float64MultiArray
    wheels = f'wheel_joint_names:={json.dumps(ROBOT_WHEELS)}'
    bridge = node_process('sensor_bridge', *controller_args(
        'interface:=ros2_control', wheels,
        f'passive_joint_names:={json.dumps(ROBOT_PASSIVE)}'))
    controller = node_process('traction_controller', *controller_args(
        'effort_array_topic:=effort_controller/commands', wheels,
        f'command_joints:={json.dumps(ROBOT_WHEELS[::-1])}'))
    probe = Probe(ros_context)
    js = probe.publisher(JointState, 'joint_states')
    imu = probe.publisher(Imu, 'imu')
    refs = probe.publisher(JointState, 'wheel_references')
    wheel_states = probe.collect(JointState, 'wheel_states')
    passive = probe.collect(JointState, 'passive_joint_states')
    tilts = probe.collect(Vector3Stamped, 'body_tilt')
    arrays = probe.collect(Float64MultiArray, 'effort_controller/commands')
    efforts = probe.collect(JointState, 'wheel_effort_commands')
    try:
        assert probe.wait_for_subscribers(['joint_states', 'imu', 'wheel_references'])
        assert probe.wait_for_publishers(['effort_controller/commands', 'wheel_states'])
        probe.spin(0.5)
        ref_values = [0.5 * k for k in range(1, 8)]
        for k in range(10):
            t = 50.0 + 0.01 * k
            ref = JointState(name=WHEELS, velocity=ref_values)
            ref.header.stamp = stamp(t - 0.005)
            refs.publish(ref)
            probe.spin(0.01)
            js.publish(_joint_states(t, [0.0] * 7))
            imu.publish(_imu(t, 0.2))
            assert probe.spin_until(lambda: len(arrays) >= k + 1 and len(tilts) >= k + 1)
        assert list(wheel_states[-1].name) == WHEELS
        assert passive[-1].position[0] == pytest.approx(0.1, abs=1e-6)
        assert tilts[-1].vector.y == pytest.approx(0.2, abs=1e-6)
        last = arrays[-1]
        assert last.layout.dim[0].label == ','.join(ROBOT_WHEELS[::-1])
        assert last.layout.dim[0].size == 7
        assert max(abs(v) for v in last.data) > 0.01
        # the array is the stamped JointState command in the controller's joints order
        assert list(last.data) == pytest.approx(list(efforts[-1].effort)[::-1])
        n_tilts, n_wheels = len(tilts), len(wheel_states)
        # Bad input: a mapped joint missing, a non-unit Imu quaternion.
        for k in range(10, 40):
            t = 50.0 + 0.01 * k
            js.publish(_joint_states(t, [0.0] * 7, names=ROBOT_PASSIVE + ROBOT_WHEELS[1:]))
            imu.publish(_imu(t, 0.2, scale=1.1))
            probe.spin(0.01)
        # no wheel samples get through: the controller's watchdog sends zero torque
        assert probe.spin_until(lambda: arrays and not any(arrays[-1].data), timeout=5.0)
        assert len(tilts) == n_tilts and len(wheel_states) == n_wheels
    finally:
        probe.close()
    _, _, err_b = bridge.stop()
    _, _, err_c = controller.stop()
    assert 'Traceback' not in err_b + err_c
    assert err_b.count('dropped bad_joint_states') == 1, err_b
    assert err_b.count('dropped bad_imu') == 1, err_b


@pytest.mark.ros
def test_vehicle_sim_speaks_ros2_control(ros_context, node_process):
    """joint_states (9 joints) + imu out; a wrong-length array is dropped with one warning."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from node_helpers import Probe
    from sensor_msgs.msg import Imu, JointState
    from std_msgs.msg import Float64MultiArray
    sim = node_process('vehicle_sim', '--ros-args', '-p', 'scenario:=flat',
                       '-p', 'interface:=ros2_control', '-p', 'lockstep_timeout_s:=0.2',
                       '-p', 'graph_wait_s:=10.0', '-p', 'exit_on_end:=false')
    probe = Probe(ros_context)
    cmd = probe.publisher(Float64MultiArray, 'effort_controller/commands')
    states = probe.collect(JointState, 'joint_states')
    imus = probe.collect(Imu, 'imu')
    status = probe.collect(DiagnosticStatus, 'sim/scenario_status')
    try:
        assert probe.spin_until(lambda: states and imus, timeout=30.0)
        assert sorted(states[0].name) == sorted(WHEELS + ['joint_1', 'joint_2'])
        o = imus[0].orientation
        assert math.sqrt(o.x ** 2 + o.y ** 2 + o.z ** 2 + o.w ** 2) == pytest.approx(1.0)
        # a good answer per sample advances it (by arrival order: the array has no stamp)
        for k in range(5):
            n = len(states)
            cmd.publish(Float64MultiArray(data=[0.0] * 7))
            assert probe.spin_until(lambda: len(states) > n, timeout=5.0)
        for _ in range(20):
            cmd.publish(Float64MultiArray(data=[0.1] * 5))
            probe.spin(0.02)
        assert probe.spin_until(lambda: status and int(
            {kv.key: kv.value for kv in status[-1].values}['rejected_commands']) >= 20,
            timeout=10.0)
    finally:
        probe.close()
    _, _, err = sim.stop()
    assert 'Traceback' not in err
    assert err.count('effort_controller/commands dropped: expected 7 efforts, got 5') == 1, err


# ---------------------------------------------------------------- the whole graph
def _run(tmp_path, name, *extra):
    summary, bag = tmp_path / f'{name}.json', tmp_path / name
    env = dict(os.environ, CHUGO_DOMAIN_ID=str(SESSION_DOMAIN_ID))
    proc = subprocess.run([str(Path(sys.prefix) / 'bin' / 'chugo'), 'run', 'step',
                           '--controller', 'proposed', '--profile', 'climbing',
                           '--record', str(bag), '--summary-json', str(summary),
                           '--timeout', '250', *extra],
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return json.loads(summary.read_text()), bag


def _series(bag, topic, msg_type, get):
    from rclpy.serialization import deserialize_message

    from chugo_vehicle.bag.reader import open_bag
    out = {}
    with open_bag(bag) as reader:
        for message in reader.messages([topic]):
            msg = deserialize_message(bytes(message.data), msg_type)
            out[msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec] = get(msg)
    return out


@pytest.mark.ros
@pytest.mark.slow
def test_step_in_ros2_control_mode_behaves_like_the_default(tmp_path):
    """The 0.09 m step, profile climbing: same outcome; streams equal within sensor noise.

    Before the front wheels meet the step (t < 1.0 s; contact at 1.2–1.5 s) the two runs
    differ only by the sensor path (analog pots and tilt meters with noise vs joint encoders
    and an Imu): measured (seed 0) max |Δθa| 0.0012 rad, |Δpitch| 0.0030 rad, |Δω| 0.0065
    rad/s, |Δτ| 0.0094 N·m. Past the contact the runs drift apart (contacts amplify small
    differences), so there only the outcome is compared.
    """
    from geometry_msgs.msg import Vector3Stamped
    from sensor_msgs.msg import JointState
    from test_bag_tf import assert_bag_has_tf
    native, bag_n = _run(tmp_path, 'native')
    # the ros2_control run on the in-process control stack (its bridge hands wheel_states
    # to the estimator and the controller directly), the native one on four processes
    r2c, bag_r = _run(tmp_path, 'r2c', '--interface', 'ros2_control', '--control-stack')
    assert_bag_has_tf(bag_n)       # every recorded bag has /tf and /tf_static
    assert_bag_has_tf(bag_r)
    assert native['outcome'] == r2c['outcome'] == 'success', (native, r2c)
    assert r2c['interface'] == 'ros2_control'
    assert abs(float(native['t_s']) - float(r2c['t_s'])) < 1.0
    assert int(r2c['missed_cycles']) <= 3 and int(r2c['rejected_commands']) == 0
    for topic, msg_type, get, tol in (
            ('/passive_joint_states', JointState, lambda m: m.position[0], 0.01),
            ('/body_tilt', Vector3Stamped, lambda m: m.vector.y, 0.02),
            ('/wheel_states', JointState, lambda m: np.array(m.velocity), 0.05),
            ('/wheel_effort_commands', JointState, lambda m: np.array(m.effort), 0.1)):
        a, b = _series(bag_n, topic, msg_type, get), _series(bag_r, topic, msg_type, get)
        early = [k for k in sorted(set(a) & set(b)) if k < 1_000_000_000]
        assert len(early) > 80, topic
        worst = max(float(np.max(np.abs(a[k] - b[k]))) for k in early)
        assert worst < tol, (topic, worst)
