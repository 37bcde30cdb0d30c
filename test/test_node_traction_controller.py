"""traction_controller over real DDS: stamp matching, eq. (17)–(19), timeouts, parameters."""
from __future__ import annotations

import math
import time

from node_helpers import CONFIG_NAMES, controller_args, joint_state, WHEELS, wired_probe
import numpy as np
import pytest

pytestmark = pytest.mark.ros


def _gains(repo_root):
    """Return (kp, ki) of config/controller.yaml."""
    import yaml
    doc = yaml.safe_load((repo_root / 'config' / 'controller.yaml').read_text())
    params = doc['traction_controller']['ros__parameters']
    return params['kp'], params['ki']


@pytest.fixture
def controller(ros_context, node_process):
    """Start traction_controller with the project's config; yield a wired probe."""
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    node_process('traction_controller', *controller_args())
    probe = wired_probe(ros_context, dict.fromkeys(['wheel_references', 'wheel_states'],
                                                   JointState),
                        {'wheel_effort_commands': JointState},
                        {'diagnostics': DiagnosticArray})
    yield probe
    probe.close()


def _step(probe, t, ref, omega):
    """Send the reference for the previous sample, then the sample at t; return the answer."""
    probe.publisher(None, 'wheel_references').publish(joint_state(t - 0.01, ref))
    probe.spin(0.05)     # separate topics: let the reference arrive first
    probe.publisher(None, 'wheel_states').publish(joint_state(t, omega))
    return probe.message_at('wheel_effort_commands', t)


def _prime(probe, t, ref, timeout=20.0):
    """Exchange samples until one is answered with a non-zero torque (DDS matched both ways).

    Under load the first messages after discovery can be lost; the primed samples lie 1 s
    before the test's, so the controller's PID restarts (dt beyond 10 periods) and the test
    compares against a fresh core.
    """
    deadline = time.monotonic() + timeout
    k = 0
    while time.monotonic() < deadline and k < 80:
        k += 1
        answer = _step(probe, t + 0.01 * k, ref, np.zeros(7))
        if answer is not None and np.any(np.array(answer.effort) != 0.0):
            return True
    return False


def test_answers_each_sample_with_its_stamp_and_eq17(controller, prototype, repo_root):
    from chugo_vehicle.core.pid import PidGains, WheelPid
    kp, ki = _gains(repo_root)
    gains = PidGains(kp=kp, ki=ki, kd=0.0, torque_max_nm=prototype.motor.torque_limit_nm)
    core = WheelPid(7, gains)
    ref = np.array([1.0, 0.0, -1.0, 1.0, 1.0, 0.0, -1.0])
    assert _prime(controller, 9.0, ref)
    for k in range(1, 6):
        t = 10.0 + 0.01 * k
        omega = 0.1 * k * ref
        answer = _step(controller, t, ref, omega)
        assert answer is not None, f'no answer for t = {t}'
        assert list(answer.name) == WHEELS
        expected = core.update(ref, omega, 0.01).torque_nm
        np.testing.assert_allclose(answer.effort, expected, atol=1e-9)


def test_common_saturation_keeps_direction(controller, prototype, repo_root):
    tau_max = prototype.motor.torque_limit_nm
    kp, ki = _gains(repo_root)
    ref = np.array([150.0, 0.0, -150.0, 100.0, 50.0, 25.0, -150.0])   # huge errors
    # eq. (17), first period; the integral term is clamped to ±τmax (WheelPid's anti-windup)
    raw = kp * ref + ki * np.clip(ref * 0.01, -tau_max / ki, tau_max / ki)
    assert np.max(np.abs(raw)) > tau_max
    assert _prime(controller, 19.0, np.ones(7))     # 1 s before: the PID starts afresh
    answer = _step(controller, 20.01, ref, np.zeros(7))
    effort = np.array(answer.effort)
    assert np.max(np.abs(effort)) == pytest.approx(tau_max)        # τmax reached, never passed
    c = tau_max / np.max(np.abs(raw))
    np.testing.assert_allclose(effort, c * raw, atol=1e-9)


def test_missing_or_stale_reference_gives_zero_torque(controller):
    from node_helpers import diagnostic_values
    pub = controller.publisher(None, 'wheel_states')
    pub.publish(joint_state(30.0, np.ones(7)))          # no reference at all
    answer = controller.message_at('wheel_effort_commands', 30.0)
    assert answer is not None and np.all(np.array(answer.effort) == 0.0)
    ref_pub = controller.publisher(None, 'wheel_references')
    ref_pub.publish(joint_state(30.5, np.ones(7)))
    controller.spin(0.05)
    pub.publish(joint_state(31.0, np.zeros(7)))         # reference 0.5 s old > 0.05 s
    answer = controller.message_at('wheel_effort_commands', 31.0)
    assert answer is not None and np.all(np.array(answer.effort) == 0.0)
    diags = controller.received['diagnostics']
    assert controller.spin_until(lambda: int(diagnostic_values(
        diags, 'traction_controller').get('reference_timeouts', 0)) >= 2, 5.0)
    assert 'c' in diagnostic_values(diags, 'traction_controller')


@pytest.mark.parametrize('bad', [
    joint_state(40.01, [math.nan] + [0.0] * 6),
    joint_state(40.01, [0.0] * 6, names=WHEELS[:6]),
    joint_state(40.01, [0.0] * 7, names=WHEELS[:6] + ['wheel_99']),
    joint_state(40.01, [1e9] * 7),
])
def test_garbage_wheel_states_are_not_answered(controller, bad):
    from node_helpers import diagnostic_values
    controller.publisher(None, 'wheel_references').publish(joint_state(40.0, np.ones(7)))
    controller.spin(0.02)
    controller.publisher(None, 'wheel_states').publish(bad)
    assert controller.message_at('wheel_effort_commands', 40.01, timeout=1.0) is None
    good = _step(controller, 40.02, np.ones(7), np.zeros(7))
    assert good is not None and np.all(np.isfinite(good.effort))
    diags = controller.received['diagnostics']
    assert controller.spin_until(lambda: int(diagnostic_values(
        diags, 'traction_controller').get('dropped', 0)) >= 1, 5.0)


def test_runtime_gains(controller, prototype):
    limit = prototype.motor.torque_limit_nm
    assert _prime(controller, 49.0, np.ones(7))     # 1 s before: the PID starts afresh
    results = controller.set_parameters('traction_controller', {'torque_max_nm': limit + 1})
    assert not results[0].successful                # above the motor limit
    results = controller.set_parameters('traction_controller', {'kp': -1.0})
    assert not results[0].successful
    results = controller.set_parameters('traction_controller', {'kp': 2.0, 'ki': 0.0,
                                                                'torque_max_nm': 1.0})
    assert all(r.successful for r in results)
    ref = np.array([0.2, 0.0, 0.0, 0.0, 0.0, 0.0, -0.1])
    answer = _step(controller, 50.01, ref, np.zeros(7))
    np.testing.assert_allclose(answer.effort, 2.0 * ref, atol=1e-9)
    answer = _step(controller, 50.02, 10 * ref, np.zeros(7))
    assert max(abs(e) for e in answer.effort) == pytest.approx(1.0)


def test_silent_wheel_states_give_one_zero_torque_command(controller):
    from node_helpers import diagnostic_values, stamp_s
    # answered with a non-zero torque (primed: under load a first reference can be lost)
    assert _prime(controller, 60.0, np.ones(7))
    box = controller.received['wheel_effort_commands']
    n = len(box)
    last = stamp_s(box[-1])
    controller.spin(0.6)                           # > sensor_timeout_s = 0.25 s of silence
    extra = box[n:]
    assert len(extra) == 1                         # one zero command, not a stream
    assert list(extra[0].effort) == [0.0] * 7
    assert stamp_s(extra[0]) != pytest.approx(last)    # stamped with the node clock
    diags = controller.received['diagnostics']
    assert controller.spin_until(lambda: int(diagnostic_values(
        diags, 'traction_controller').get('sensor_timeouts', 0)) >= 1, 5.0)


def test_sim_time_watchdog_counts_sim_time_not_a_stalled_host(ros_context, node_process):
    """Under use_sim_time the silence is sim time: a host stall alone never zeroes the PID.

    In lockstep the simulator's clock stands while it waits, so 0.6 s of wall silence must
    not trip the 0.25 s watchdog (it would reset the PID and change the run); the clock moving
    on 0.5 s without a wheel sample must.
    """
    from diagnostic_msgs.msg import DiagnosticArray
    from node_helpers import diagnostic_values, stamp
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    node_process('traction_controller', *controller_args('use_sim_time:=true'))
    probe = wired_probe(ros_context, dict.fromkeys(['wheel_references', 'wheel_states'],
                                                   JointState),
                        {'wheel_effort_commands': JointState},
                        {'diagnostics': DiagnosticArray})
    try:
        clock = probe.publisher(Clock, '/clock')
        assert probe.spin_until(lambda: clock.get_subscription_count() > 0, 15.0)

        def tick(t):
            clock.publish(Clock(clock=stamp(t)))
            probe.spin(0.02)

        box = probe.received['wheel_effort_commands']
        t, answered = 30.0, False
        while t < 31.0 and not answered:      # until DDS is matched both ways
            t = round(t + 0.01, 2)
            tick(t)
            answered = _step(probe, t, np.ones(7), np.zeros(7)) is not None
        assert answered
        n = len(box)
        probe.spin(0.6)                       # wall silence; the sim clock stands
        assert len(box) == n, 'a host stall tripped the sim-time watchdog'
        tick(t + 0.5)                         # sim time goes on, no wheel sample
        assert probe.spin_until(lambda: len(box) > n, 5.0)
        probe.spin(0.3)
        assert len(box) == n + 1 and list(box[n].effort) == [0.0] * 7
        diags = probe.received['diagnostics']
        assert probe.spin_until(lambda: int(diagnostic_values(
            diags, 'traction_controller').get('sensor_timeouts', 0)) >= 1, 5.0)
    finally:
        probe.close()


@pytest.fixture
def load_controller(ros_context, node_process):
    """Start traction_controller with ``allocation:=load`` (the traction mode)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    node_process('traction_controller', *controller_args('allocation:=load'))
    probe = wired_probe(ros_context, dict.fromkeys(
        ['wheel_references', 'wheel_states', 'body_configuration'], JointState),
        {'wheel_effort_commands': JointState}, {'diagnostics': DiagnosticArray})
    yield probe
    probe.close()


def test_load_allocation_matches_the_core(load_controller, prototype, repo_root):
    """allocation:=load: the answer is the core's traction step, from the t−1 configuration."""
    from node_helpers import diagnostic_values
    from chugo_vehicle.core.allocation import allocate_traction, DEFAULT_INTEGRAL_SHARING, \
        TorqueAllocator
    from chugo_vehicle.core.kinematics import BodyConfiguration
    from chugo_vehicle.core.loads import LoadModel
    from chugo_vehicle.core.pid import PidGains, WheelPid
    probe = load_controller
    kp, ki = _gains(repo_root)
    ref = np.array([1.0, 0.0, -1.0, 1.0, 1.0, 0.0, -1.0])   # inside the total traction
    # No configuration yet: plain eq. (19), counted.
    assert _prime(probe, 59.0, ref)
    diags = probe.received['diagnostics']
    assert probe.spin_until(lambda: int(diagnostic_values(
        diags, 'traction_controller').get('allocation_no_configuration', 0)) >= 1, 5.0)
    q = (0.0, 0.0, 0.0, 0.0, 0.0)
    core = WheelPid(7, PidGains(kp=kp, ki=ki, kd=0.0,
                                torque_max_nm=prototype.motor.torque_limit_nm))
    estimate = LoadModel(prototype).estimate(BodyConfiguration(*q))
    loads = estimate.wheel_n
    allocator = TorqueAllocator(prototype, 0.4)
    moved = 0.0
    for k in range(1, 4):
        t = 60.0 + 0.01 * k
        probe.publisher(None, 'body_configuration').publish(
            joint_state(t - 0.01, position=q, names=CONFIG_NAMES))
        answer = _step(probe, t, ref, np.zeros(7))
        assert answer is not None
        raw = core.update(ref, np.zeros(7), 0.01).raw_torque_nm
        expected = allocate_traction(allocator, core, raw, loads, estimate.wheel_alpha,
                                     prototype.motor.torque_limit_nm, DEFAULT_INTEGRAL_SHARING)
        np.testing.assert_allclose(answer.effort, expected.torque_nm, atol=1e-9)
        moved += expected.moved_nm
    assert moved > 0.0                      # the case exercises the redistribution
