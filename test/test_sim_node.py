"""``vehicle_sim`` over real DDS: its topics, lockstep answers, dropped garbage, clean exit."""
from __future__ import annotations

import time

from conftest import wait_for
from node_helpers import WHEELS
import pytest

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.sim.node_params import DEFAULTS, validate


def _defaults(**changes):
    raw = dict(DEFAULTS)
    raw.update(changes)
    return raw


def test_validate_parameters():
    """The pure validator accepts the defaults and names the bad parameter otherwise."""
    params = validate(_defaults())
    assert params.mode == 'lockstep' and params.step_height_m is None
    assert validate(_defaults(step_height_m=0.12)).step_height_m == pytest.approx(0.12)
    for bad, field in [({'mode': 'fast'}, 'mode'), ({'physics_rate_hz': 250.0}, 'physics'),
                       ({'lockstep_timeout_s': float('nan')}, 'lockstep_timeout_s'),
                       ({'scenario': ' '}, 'scenario')]:
        with pytest.raises(ChugoError, match=field):
            validate(_defaults(**bad))


def test_vehicle_sim_node_lockstep(ros_context, node_process):
    """Publishes the contract's topics; stamped answers advance it; garbage is dropped."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from nav_msgs.msg import Odometry
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    proc = node_process('vehicle_sim', '--ros-args', '-p', 'scenario:=flat',
                        '-p', 'lockstep_timeout_s:=0.3', '-p', 'exit_on_end:=true')
    node = rclpy.create_node('sim_probe', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    got = {k: [] for k in ('clock', 'wheels', 'analog', 'desc', 'odom', 'config', 'truth',
                           'status')}
    node.create_subscription(Clock, 'clock', got['clock'].append, reliable)
    node.create_subscription(JointState, 'wheel_states', got['wheels'].append, reliable)
    node.create_subscription(JointState, 'analog_inputs', got['analog'].append, reliable)
    node.create_subscription(String, 'robot_description', got['desc'].append, latched)
    node.create_subscription(Odometry, 'sim/odom', got['odom'].append, reliable)
    node.create_subscription(JointState, 'sim/body_configuration', got['config'].append,
                             reliable)
    node.create_subscription(JointState, 'sim/wheel_ground_truth', got['truth'].append,
                             reliable)
    node.create_subscription(DiagnosticStatus, 'sim/scenario_status', got['status'].append,
                             reliable)
    commands = node.create_publisher(JointState, 'wheel_effort_commands', reliable)

    def spin():
        executor.spin_once(timeout_sec=0.02)

    try:
        # No controller yet: it publishes anyway and steps on the lockstep timeout.
        assert wait_for(lambda: len(got['wheels']) >= 2 and got['desc'], 30.0, spin), \
            proc.stop()[2]
        assert '<robot' in got['desc'][0].data and 'joint_1' in got['desc'][0].data
        assert list(got['wheels'][-1].name) == WHEELS
        channels = ['pot_joint_1', 'pot_joint_2', 'tilt_1', 'tilt_2']
        assert list(got['analog'][-1].name) == channels
        assert all(0.0 <= v <= 5.0 for v in got['analog'][-1].position)
        assert wait_for(lambda: got['status'] and got['odom'] and got['config'] and
                        got['truth'], 10.0, spin)
        assert got['odom'][-1].header.frame_id == 'world'
        assert list(got['config'][-1].name)[:2] == ['theta_a', 'theta_b']
        assert got['status'][-1].message == 'running'

        def answer(msg, effort, names=WHEELS):
            cmd = JointState(name=list(names), effort=list(effort))
            cmd.header.stamp = msg.header.stamp
            commands.publish(cmd)

        # Answer the latest sample promptly: the sim must advance by one period each time.
        answered = 0
        t0 = time.monotonic()
        last = got['wheels'][-1]
        while answered < 40 and time.monotonic() - t0 < 20.0:
            answer(last, [0.6, 0, -0.6, 0.6, 0.6, 0, -0.6])
            stamp = last.header.stamp
            assert wait_for(lambda: got['wheels'][-1].header.stamp != stamp, 5.0, spin)
            new = got['wheels'][-1]
            dt = (new.header.stamp.sec - stamp.sec) + (new.header.stamp.nanosec
                                                       - stamp.nanosec) * 1e-9
            assert dt == pytest.approx(0.01, abs=1e-9)
            last = new
            answered += 1
        assert answered == 40
        elapsed = time.monotonic() - t0
        assert elapsed < 40 * 0.3         # faster than timeouts: the answers drove it
        assert list(last.effort) == pytest.approx([0.6, 0, -0.6, 0.6, 0.6, 0, -0.6])
        assert got['clock'][-1].clock == last.header.stamp
        assert max(v for v in last.velocity) > 0.5        # wheels turning forward

        # Garbage answering the current sample is dropped: the held torque stays.
        for names, effort in [(WHEELS[:6], [9.0] * 6), (WHEELS, [float('nan')] + [0.0] * 6),
                              (['x'] * 7, [9.0] * 7)]:
            answer(last, effort, names)
        stamp = last.header.stamp
        assert wait_for(lambda: got['wheels'][-1].header.stamp != stamp, 5.0, spin)
        assert list(got['wheels'][-1].effort) == pytest.approx([0.6, 0, -0.6, 0.6, 0.6, 0,
                                                                -0.6])
        # An over-limit answer is clamped to the motor limit.
        last = got['wheels'][-1]
        answer(last, [100.0, 0, 0, 0, 0, 0, 0])
        stamp = last.header.stamp
        assert wait_for(lambda: got['wheels'][-1].header.stamp != stamp, 5.0, spin)
        assert got['wheels'][-1].effort[0] == pytest.approx(10.0)
        # An answer to an old sample does not advance it (counted as stale).
        old = got['wheels'][-2]
        before = len(got['wheels'])
        answer(old, [0.0] * 7)
        wait_for(lambda: False, 0.1, spin)
        assert len(got['wheels']) == before
        for _ in range(12):                   # the status goes out every 10th sample
            last = got['wheels'][-1]
            answer(last, [0.0] * 7)
            assert wait_for(lambda: got['wheels'][-1].header.stamp != last.header.stamp, 5.0,
                            spin)
        assert wait_for(lambda: len(got['status']) > 1, 5.0, spin)
        values = {kv.key: kv.value for kv in got['status'][-1].values}
        assert int(values['missed_cycles']) >= 1          # before we answered
        assert int(values['rejected_commands']) >= 3
        assert int(values['stale_commands']) >= 1
        assert proc.proc.poll() is None
    finally:
        executor.shutdown()
        node.destroy_node()
    code, _, err = proc.stop()
    assert 'Traceback' not in err
    assert 'dropped' in err or 'dropped' in _


def test_vehicle_sim_exits_cleanly_when_the_scenario_ends(ros_context, node_process):
    """With no controller it steps on the timeout; at the end it reports and exits 0."""
    from diagnostic_msgs.msg import DiagnosticStatus
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    proc = node_process('vehicle_sim', '--ros-args', '-p', 'scenario:=flat',
                        '-p', 'lockstep_timeout_s:=0.001', '-p', 'exit_on_end:=true')
    node = rclpy.create_node('sim_end_probe', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    statuses = []
    node.create_subscription(DiagnosticStatus, 'sim/scenario_status', statuses.append,
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    try:
        assert wait_for(lambda: proc.proc.poll() is not None, 90.0,
                        lambda: executor.spin_once(timeout_sec=0.05))
        for _ in range(20):
            executor.spin_once(timeout_sec=0.02)
    finally:
        executor.shutdown()
        node.destroy_node()
    code, out, err = proc.stop()
    assert code == 0, err
    assert 'Traceback' not in err
    final = statuses[-1]
    assert final.message.startswith('failure: stalled'), [s.message for s in statuses[-3:]]
    assert final.level == DiagnosticStatus.ERROR
    values = {kv.key: kv.value for kv in final.values}
    assert int(values['missed_cycles']) > 100


def test_lockstep_waits_for_the_promised_driver_command(ros_context, node_process):
    """With lockstep_cmd_period_s the sample after a crossing waits for cmd_vel of its stamp."""
    from geometry_msgs.msg import TwistStamped
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    proc = node_process('vehicle_sim', '--ros-args', '-p', 'scenario:=flat',
                        '-p', 'lockstep_timeout_s:=5.0', '-p', 'lockstep_cmd_period_s:=0.05',
                        '-p', 'exit_on_end:=false')
    node = rclpy.create_node('sim_cmd_probe', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    samples = []
    node.create_subscription(JointState, 'wheel_states', samples.append, reliable)
    effort = node.create_publisher(JointState, 'wheel_effort_commands', reliable)
    cmd = node.create_publisher(TwistStamped, 'cmd_vel', reliable)

    def spin():
        executor.spin_once(timeout_sec=0.02)

    def answer(sample):
        msg = JointState(name=WHEELS, effort=[0.0] * 7)
        msg.header.stamp = sample.header.stamp
        effort.publish(msg)

    def stamp_ns(sample):
        return sample.header.stamp.sec * 1_000_000_000 + sample.header.stamp.nanosec

    try:
        assert wait_for(lambda: cmd.get_subscription_count() > 0 and samples, 30.0, spin)
        for k in range(5):  # samples 0..40 ms: torques alone advance it
            assert wait_for(lambda: len(samples) > k, 5.0, spin)
            answer(samples[k])
        assert wait_for(lambda: len(samples) > 5, 5.0, spin)
        assert stamp_ns(samples[5]) == 50_000_000
        answer(samples[5])                      # 50 ms crosses the period: it must wait
        wait_for(lambda: len(samples) > 6, 1.0, spin)
        assert len(samples) == 6
        promised = TwistStamped()
        promised.header.stamp = samples[5].header.stamp
        cmd.publish(promised)
        assert wait_for(lambda: len(samples) > 6, 5.0, spin)
        assert stamp_ns(samples[6]) == 60_000_000
    finally:
        executor.shutdown()
        node.destroy_node()
    code, _, err = proc.stop()
    assert code == 0 and 'Traceback' not in err, err
