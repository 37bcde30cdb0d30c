"""reference_generator over real DDS: K(q)·Ẋ, models, cmd_vel timeout, garbage."""
from __future__ import annotations

import math
import time

from node_helpers import CONFIG_NAMES, controller_args, joint_state, stamp_s, wired_probe
import numpy as np
import pytest

pytestmark = pytest.mark.ros


def _start(ros_context, node_process, *overrides):
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Twist, TwistStamped
    from sensor_msgs.msg import JointState
    node_process('reference_generator', *controller_args(*overrides))
    stamped = 'use_stamped_cmd_vel:=true' in overrides
    return wired_probe(ros_context, {'cmd_vel': TwistStamped if stamped else Twist,
                                     'body_configuration': JointState,
                                     'sim/body_configuration': JointState},
                       {'wheel_references': JointState}, {'diagnostics': DiagnosticArray})


@pytest.fixture
def generator(ros_context, node_process):
    """Start the reference generator with the proposed model."""
    probe = _start(ros_context, node_process)
    yield probe
    probe.close()


def _config(t, q, names=CONFIG_NAMES):
    return joint_state(t, position=q, names=names)


def _twist(vx=0.0, vy=0.0, wz=0.0):
    from geometry_msgs.msg import Twist
    msg = Twist()
    msg.linear.x, msg.linear.y, msg.angular.z = float(vx), float(vy), float(wz)
    return msg


def _reference_for(probe, t, q, topic='body_configuration', timeout=5.0):
    probe.publisher(None, topic).publish(_config(t, q))
    return probe.message_at('wheel_references', t, timeout)


def test_proposed_references_follow_k_of_q(generator, prototype):
    from chugo_vehicle.core.kinematics import BodyConfiguration, Kinematics
    kin = Kinematics(prototype)
    generator.publisher(None, 'cmd_vel').publish(_twist(0.25, 0.05, 0.1))
    generator.spin(0.1)
    q = [0.3, 0.1, 0.0, 0.0, 1.2]            # front group at a step face
    answer = _reference_for(generator, 5.0, q)
    assert answer is not None
    assert list(answer.name) == [f'wheel_{i}' for i in range(1, 8)]
    expected, _ = kin.wheel_references([0.25, 0.05, 0.1], BodyConfiguration(*q))
    np.testing.assert_allclose(answer.velocity, expected, atol=1e-9)
    flat, _ = kin.wheel_references([0.25, 0.05, 0.1])
    assert not np.allclose(expected, flat)          # the configuration mattered


def test_cmd_vel_timeout_gives_zero_references(generator):
    from node_helpers import diagnostic_values
    generator.publisher(None, 'cmd_vel').publish(_twist(0.25))
    generator.spin(0.1)
    moving = _reference_for(generator, 6.0, [0.0] * 5)
    assert max(abs(v) for v in moving.velocity) > 1.0
    time.sleep(0.7)                                   # > cmd_vel_timeout_s = 0.5
    stopped = _reference_for(generator, 6.01, [0.0] * 5)
    assert list(stopped.velocity) == [0.0] * 7
    diags = generator.received['diagnostics']
    assert generator.spin_until(lambda: int(diagnostic_values(
        diags, 'reference_generator').get('cmd_vel_timeouts', 0)) >= 1, 5.0)


@pytest.mark.parametrize('bad', [
    _config(7.01, [math.nan, 0, 0, 0, 0]),
    _config(7.01, [0, 0, 0, 0]),
    _config(7.01, [0] * 5, names=CONFIG_NAMES[:4] + ['alpha_bogus']),
    _config(7.01, [0, 0, 0, 0, 50.0]),
])
def test_garbage_configuration_is_dropped(generator, bad):
    from node_helpers import stamp_s
    generator.publisher(None, 'cmd_vel').publish(_twist(0.25))
    generator.spin(0.1)
    generator.publisher(None, 'body_configuration').publish(bad)
    generator.spin(0.3)
    assert not any(stamp_s(m) == pytest.approx(7.01)
                   for m in generator.received['wheel_references'])
    generator.publisher(None, 'cmd_vel').publish(_twist(0.25))
    generator.publisher(None, 'cmd_vel').publish(_twist(math.nan))   # dropped too
    generator.spin(0.1)
    good = _reference_for(generator, 7.02, [0.0] * 5)
    assert good is not None and max(abs(v) for v in good.velocity) > 1.0


def test_fixed_model_ignores_the_configuration(ros_context, node_process, prototype):
    from chugo_vehicle.core.kinematics import BodyConfiguration, Kinematics, ReferenceModel
    probe = _start(ros_context, node_process, 'model:=fixed')
    try:
        probe.publisher(None, 'cmd_vel').publish(_twist(0.25))
        probe.spin(0.1)
        answer = _reference_for(probe, 8.0, [0.3, 0.1, 0.0, 0.0, 1.2])
        flat, _ = Kinematics(prototype).wheel_references([0.25, 0.0, 0.0])
        np.testing.assert_allclose(answer.velocity, flat, atol=1e-9)
        # Runtime switch to oracle: now only sim/body_configuration triggers.
        assert probe.set_parameters('reference_generator', {'model': 'oracle'})[0].successful
        assert not probe.set_parameters('reference_generator', {'model': 'psychic'})[0] \
            .successful
        assert _reference_for(probe, 8.01, [0.0] * 5, timeout=0.5) is None
        assert _reference_for(probe, 8.02, [0.0] * 5, topic='sim/body_configuration') \
            is not None
        # traction: the proposed references (α limited to alpha_max) from body_configuration.
        assert probe.set_parameters('reference_generator', {'model': 'traction'})[0] \
            .successful
        face = [0.0, 0.0, 0.0, math.pi / 2, 0.0]
        probe.publisher(None, 'cmd_vel').publish(_twist(0.25))
        probe.spin(0.1)
        answer = _reference_for(probe, 8.03, face)
        expected, _ = Kinematics(prototype).wheel_references(
            [0.25, 0.0, 0.0], BodyConfiguration(*face), ReferenceModel.PROPOSED)
        np.testing.assert_allclose(answer.velocity, expected, atol=1e-9)
    finally:
        probe.close()


def test_twist_stamped_and_limits(ros_context, node_process, prototype):
    from geometry_msgs.msg import TwistStamped
    from chugo_vehicle.core.kinematics import Kinematics
    probe = _start(ros_context, node_process, 'use_stamped_cmd_vel:=true',
                   'max_linear_velocity_mps:=0.1')
    try:
        pub = probe.publisher(TwistStamped, 'cmd_vel')
        msg = TwistStamped()
        msg.twist.linear.x = 0.25
        pub.publish(msg)
        probe.spin(0.1)
        answer = _reference_for(probe, 9.0, [0.0] * 5)
        limited, _ = Kinematics(prototype).wheel_references([0.1, 0.0, 0.0])
        np.testing.assert_allclose(answer.velocity, limited, atol=1e-9)    # clamped to 0.1
    finally:
        probe.close()


def test_stamped_command_takes_effect_from_the_sample_after_its_stamp(
        ros_context, node_process, prototype):
    """A TwistStamped stamped s is used from the first sample after s, whenever it came."""
    from geometry_msgs.msg import TwistStamped
    from node_helpers import stamp
    from chugo_vehicle.core.kinematics import Kinematics
    probe = _start(ros_context, node_process, 'use_stamped_cmd_vel:=true')
    try:
        flat = [0.0] * 5
        first = _reference_for(probe, 20.0, flat)          # no command yet: zero
        assert first is not None and not any(first.velocity)
        msg = TwistStamped()
        msg.header.stamp = stamp(20.05)
        msg.twist.linear.x = 0.2
        probe.publisher(None, 'cmd_vel').publish(msg)
        probe.spin(0.2)                                     # it has arrived ...
        same = _reference_for(probe, 20.05, flat)           # ... but is not in effect yet
        assert same is not None and not any(same.velocity)
        after = _reference_for(probe, 20.06, flat)
        expected, _ = Kinematics(prototype).wheel_references([0.2, 0.0, 0.0])
        np.testing.assert_allclose(after.velocity, expected, atol=1e-9)
        late = _reference_for(probe, 20.6, flat)            # 0.55 s old > cmd_vel_timeout_s
        assert late is not None and not any(late.velocity)
    finally:
        probe.close()


def _stamped_lockstep(ros_context, node_process):
    """Start the node in lockstep with stamped commands; return (probe, command(t, vx))."""
    from geometry_msgs.msg import TwistStamped
    from node_helpers import stamp
    probe = _start(ros_context, node_process, 'use_stamped_cmd_vel:=true',
                   'lockstep_cmd_period_s:=0.05', 'cmd_wait_s:=5.0')
    pub = probe.publisher(None, 'cmd_vel')

    def command(t, vx):
        msg = TwistStamped()
        msg.header.stamp = stamp(t)
        msg.twist.linear.x = float(vx)
        pub.publish(msg)
    return probe, command


def test_lockstep_holds_every_sample_until_its_command_is_here(
        ros_context, node_process, prototype):
    """A boundary sample waiting for its command keeps waiting when the next sample comes.

    The controller answers a sample with the reference of the one before, so the simulator
    can send the sample after a boundary sample before the driver's command for that
    boundary has reached this node; both are computed, in order, once it is here.
    """
    from chugo_vehicle.core.kinematics import Kinematics
    probe, command = _stamped_lockstep(ros_context, node_process)
    flat = [0.0] * 5

    try:
        command(0.0, 0.1)
        for t in (0.01, 0.02, 0.03, 0.04, 0.05):
            assert _reference_for(probe, t, flat) is not None
        for t in (0.06, 0.07):                         # both wait for the command of 0.05
            probe.publisher(None, 'body_configuration').publish(_config(t, flat))
        probe.spin(0.5)
        assert [m for m in probe.received['wheel_references']
                if stamp_s(m) > 0.055] == []
        command(0.05, 0.15)
        expected, _ = Kinematics(prototype).wheel_references([0.15, 0.0, 0.0])
        for t in (0.06, 0.07):
            answer = probe.message_at('wheel_references', t)
            np.testing.assert_allclose(answer.velocity, expected, atol=1e-9)
        assert [stamp_s(m) for m in probe.received['wheel_references']][-2:] == \
            pytest.approx([0.06, 0.07])
    finally:
        probe.close()


def test_lockstep_drops_a_stamped_command_of_the_last_episode(
        ros_context, node_process, prototype):
    """After ``~/reset`` a late command stamped on the old timeline is dropped.

    It counts neither as the episode's first command nor as the command a boundary sample
    waits for. At the end of an episode on a live graph the driver may repeat its last stamped
    command; that copy can reach the generator after the reset (another topic than the
    reset service, no order between them).
    """
    from node_helpers import diagnostic_values
    from std_srvs.srv import Trigger
    from chugo_vehicle.core.kinematics import Kinematics
    probe, command = _stamped_lockstep(ros_context, node_process)
    flat = [0.0] * 5

    def send(t):
        probe.publisher(None, 'body_configuration').publish(_config(t, flat))

    try:
        command(0.0, 0.1)                              # episode 1: first command, then 0.05
        assert _reference_for(probe, 0.01, flat) is not None
        command(0.05, 0.1)
        assert _reference_for(probe, 0.06, flat) is not None
        client = probe.node.create_client(Trigger, '/reference_generator/reset')
        assert probe.spin_until(client.service_is_ready)
        future = client.call_async(Trigger.Request())
        assert probe.spin_until(future.done) and future.result().success
        probe.received['wheel_references'].clear()
        command(7.3, 0.3)                              # the old episode's late repeat
        probe.spin(0.2)
        send(0.01)                                     # episode 2 waits for its first ...
        assert probe.message_at('wheel_references', 0.01, 0.5) is None
        command(0.0, 0.2)                              # ... (unstamped) command
        assert probe.message_at('wheel_references', 0.01) is not None
        for t in (0.02, 0.03, 0.04, 0.05):
            assert _reference_for(probe, t, flat) is not None
        send(0.06)                                     # waits for the command stamped 0.05
        assert probe.message_at('wheel_references', 0.06, 0.5) is None
        command(0.05, 0.15)
        answer = probe.message_at('wheel_references', 0.06)
        expected, _ = Kinematics(prototype).wheel_references([0.15, 0.0, 0.0])
        np.testing.assert_allclose(answer.velocity, expected, atol=1e-9)
        diags = probe.received['diagnostics']
        assert probe.spin_until(lambda: diagnostic_values(
            diags, 'reference_generator').get('stale_cmd_vel') == '1', 5.0)
    finally:
        probe.close()


def test_near_singular_configuration_is_bounded_and_reported(ros_context, node_process,
                                                             prototype):
    """The paper's unclipped K(q) (alpha_max_rad = π/2) at a face: bounded and reported."""
    from node_helpers import diagnostic_values
    from chugo_vehicle.core.kinematics import BodyConfiguration, Kinematics
    q = [0.0, 0.0, 0.0, 0.0, math.pi / 2]          # front axle straight up a step face
    assert Kinematics(prototype).inverse(BodyConfiguration(*q)).near_singular
    generator = _start(ros_context, node_process,
                       f'alpha_max_rad:={math.pi / 2!r}')
    try:
        generator.publisher(None, 'cmd_vel').publish(_twist(0.25))
        generator.spin(0.1)
        answer = _reference_for(generator, 11.0, q)
        assert answer is not None and all(math.isfinite(v) for v in answer.velocity)
        assert max(abs(v) for v in answer.velocity) < \
            0.25 / prototype.wheel_radius_m / 0.2 + 1e-6
        diags = generator.received['diagnostics']
        assert generator.spin_until(lambda: int(diagnostic_values(
            diags, 'reference_generator').get('near_singular', 0)) >= 1, 5.0)
    finally:
        generator.close()
