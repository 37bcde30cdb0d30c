"""Fault injection, stamps and outages: real nodes over real DDS (docs/faults.md).

Each case injects one fault (a zero stamp, a stamp jump, an outage, stale references) and
asserts the property the stamp policy (core/stamps.py) and the safety behaviour promise:
the node keeps (or resumes) answering, never replays old stamps and brakes to rest.
"""
from __future__ import annotations

from node_helpers import CONFIG_NAMES, controller_args, joint_state, wired_probe
import numpy as np
import pytest

pytestmark = pytest.mark.ros


def _stamps(box):
    from node_helpers import stamp_s
    return [round(stamp_s(m), 6) for m in box]


# ---------------------------------------------------------------- traction_controller
@pytest.fixture
def controller(ros_context, node_process):
    """Start traction_controller without the lockstep wait (the probe paces samples)."""
    from sensor_msgs.msg import JointState
    node_process('traction_controller', *controller_args('reference_wait_s:=0.0'))
    probe = wired_probe(ros_context, dict.fromkeys(['wheel_references', 'wheel_states'],
                                                   JointState),
                        {'wheel_effort_commands': JointState})
    yield probe
    probe.close()


def _answer(probe, t, timeout=3.0):
    answer = probe.message_at('wheel_effort_commands', t, timeout)
    return None if answer is None else np.array(answer.effort)


def _step(probe, t, ref, omega, ref_t=None, timeout=3.0):
    """Send a reference (stamped ``ref_t``, default t − 0.01) and the sample at t."""
    if ref is not None:
        probe.publisher(None, 'wheel_references').publish(
            joint_state(t - 0.01 if ref_t is None else ref_t, ref))
        probe.spin(0.02)
    probe.publisher(None, 'wheel_states').publish(joint_state(t, omega))
    return _answer(probe, t, timeout)


def _drive(probe, t0, n, ref, omega=np.zeros(7)):
    """Run n lockstep-like steps from t0; return the answers (None where missing)."""
    return [_step(probe, t0 + 0.01 * k, ref, omega) for k in range(n)]


def _primed(probe, t0, ref):
    """Drive until an answer carries a non-zero torque (DDS matched both ways)."""
    for k in range(60):
        answer = _step(probe, t0 + 0.01 * k, ref, np.zeros(7))
        if answer is not None and np.any(answer != 0.0):
            return t0 + 0.01 * k
    pytest.fail('traction_controller never answered with a torque')


@pytest.mark.parametrize('topic', ['wheel_states', 'wheel_references'])
def test_one_zero_stamp_does_not_switch_traction_off(controller, topic):
    ref = np.ones(7)
    t = _primed(controller, 100.0, ref)
    controller.publisher(None, topic).publish(joint_state(0.0, np.ones(7)))
    controller.spin(0.05)
    answers = _drive(controller, t + 0.01, 20, ref)
    good = [a for a in answers if a is not None and np.all(a > 0.0)]
    assert len(good) >= 15, f'{len(good)} of 20 samples answered with torque'


def test_references_resume_after_a_six_second_outage(controller):
    ref = np.ones(7)
    t = _primed(controller, 100.0, ref)
    for k in range(1, 61):                        # 6 s of wheel samples, no references
        controller.publisher(None, 'wheel_states').publish(
            joint_state(t + 0.1 * k, np.zeros(7)))
        controller.spin(0.01)
    t += 6.0
    answers = _drive(controller, t + 0.01, 15, -ref)
    # A few samples to confirm the new timeline, then torques follow the new references.
    assert all(a is not None and np.all(a < 0.0) for a in answers[-8:]), answers[-8:]


def test_stale_references_brake_the_wheels_to_rest(controller):
    omega = np.full(7, 5.0)                       # rolling at ~0.33 m/s on every wheel
    t = _primed(controller, 100.0, omega + 1.0)
    _drive(controller, t + 0.01, 10, omega, omega)
    t += 0.1
    answers = [_step(controller, t + 0.01 * k, None, omega) for k in range(1, 31)]
    assert all(a is not None for a in answers)
    late = np.array(answers[15:])                 # 0.15 s after the last reference
    # Against the motion on every wheel: the PID tracks a reference ramping to 0.
    assert np.all(late < -0.1), late
    assert np.all(np.isfinite(late))


# ---------------------------------------------------------------- reference_generator
def test_zero_stamped_body_configuration_is_dropped(ros_context, node_process):
    from geometry_msgs.msg import Twist
    from node_helpers import Probe
    from sensor_msgs.msg import JointState
    node_process('reference_generator', *controller_args())
    probe = Probe(ros_context)
    try:
        probe.publisher(Twist, 'cmd_vel')
        probe.publisher(JointState, 'body_configuration')
        box = probe.collect(JointState, 'wheel_references')
        assert probe.wait_for_subscribers(['cmd_vel', 'body_configuration'])
        cmd = Twist()
        cmd.linear.x = 0.2
        q = [0.0] * 5
        pub = probe.publisher(None, 'body_configuration')
        for k in range(10):
            probe.publisher(None, 'cmd_vel').publish(cmd)
            pub.publish(joint_state(5.0 + 0.01 * k, position=q, names=CONFIG_NAMES))
            probe.spin(0.02)
        pub.publish(joint_state(0.0, position=q, names=CONFIG_NAMES))
        for k in range(10, 30):
            probe.publisher(None, 'cmd_vel').publish(cmd)
            pub.publish(joint_state(5.0 + 0.01 * k, position=q, names=CONFIG_NAMES))
            probe.spin(0.02)
        probe.spin_until(lambda: len(box) >= 29, 5.0)
        stamps = _stamps(box)
        assert 0.0 not in stamps
        later = [m for m in box if m.header.stamp.sec == 5 and m.header.stamp.nanosec > 1e8]
        assert len(later) >= 15 and any(np.any(np.array(m.velocity) != 0.0) for m in later)
    finally:
        probe.close()


# ---------------------------------------------------------------- sensor_bridge
@pytest.mark.parametrize('jump_s', [3.0, 1000.0])
def test_sensor_bridge_single_jump_ahead_is_dropped(ros_context, node_process, jump_s):
    from node_helpers import Probe
    from sensor_msgs.msg import JointState
    node_process('sensor_bridge', *controller_args())
    probe = Probe(ros_context)
    try:
        pub = probe.publisher(JointState, 'analog_inputs')
        box = probe.collect(JointState, 'passive_joint_states')
        assert probe.wait_for_subscribers(['analog_inputs'])
        names = ['pot_joint_1', 'pot_joint_2', 'tilt_1', 'tilt_2']
        sent = []
        for k in range(40):
            t = 100.0 + 0.01 * k
            if k == 20:
                pub.publish(joint_state(t + jump_s, position=[2.5] * 4, names=names))
            pub.publish(joint_state(t, position=[2.5] * 4, names=names))
            sent.append(round(t, 6))
            probe.spin(0.005)
        probe.spin_until(lambda: len(box) >= 40, 5.0)
        stamps = _stamps(box)
        assert round(100.2 + jump_s, 6) not in stamps
        assert stamps == sent                     # every later sample forwarded, in order
    finally:
        probe.close()


# ---------------------------------------------------------------- body_estimator
def test_body_estimator_zero_and_small_jump_never_replay(ros_context, node_process):
    from geometry_msgs.msg import Vector3Stamped
    from node_helpers import Probe, stamp
    from sensor_msgs.msg import JointState
    node_process('body_estimator', *controller_args())
    probe = Probe(ros_context)
    try:
        for topic in ('passive_joint_states', 'wheel_states'):
            probe.publisher(JointState, topic)
        probe.publisher(Vector3Stamped, 'body_tilt')
        box = probe.collect(JointState, 'body_configuration')
        assert probe.wait_for_subscribers(['passive_joint_states', 'body_tilt',
                                           'wheel_states'])

        def triplet(t):
            probe.publisher(None, 'passive_joint_states').publish(
                joint_state(t, [0.0, 0.0], [0.0, 0.0], names=['joint_1', 'joint_2']))
            tilt = Vector3Stamped()
            tilt.header.stamp = stamp(t)
            probe.publisher(None, 'body_tilt').publish(tilt)
            wheels = joint_state(t, np.zeros(7), np.zeros(7))
            probe.publisher(None, 'wheel_states').publish(wheels)
            probe.spin(0.01)

        inputs = 0
        for k in range(20):
            triplet(100.0 + 0.01 * k)
            inputs += 1
        triplet(0.0)                              # stamp 0 on all three
        for k in range(20, 40):
            triplet(100.0 + 0.01 * k)
            inputs += 1
        triplet(100.39 + 0.9)                     # +0.9 s on all three
        inputs += 1
        for k in range(40, 60):
            triplet(100.0 + 0.01 * k)
            inputs += 1
        probe.spin_until(lambda: _stamps(box)[-1:] == [100.59], 5.0)
        stamps = _stamps(box)
        assert 0.0 not in stamps
        assert len(stamps) <= inputs
        assert len(set(stamps)) == len(stamps), 'a stamp was published twice'
        backward = sum(1 for a, b in zip(stamps, stamps[1:]) if b <= a)
        assert backward <= 1                      # at most the one resynchronisation
        assert stamps[-1] == 100.59
        assert sum(1 for s in stamps if s >= 100.4) >= 15     # resynchronised quickly
    finally:
        probe.close()
