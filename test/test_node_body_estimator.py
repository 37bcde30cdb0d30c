"""body_estimator over real DDS: stamp-synchronised inputs → body_configuration and odom."""
from __future__ import annotations

import math

from node_helpers import controller_args, joint_state, wired_probe
import numpy as np
import pytest

pytestmark = pytest.mark.ros


@pytest.fixture
def estimator(ros_context, node_process):
    """Start body_estimator; yield a wired probe."""
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Vector3Stamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState
    node_process('body_estimator', *controller_args())
    probe = wired_probe(ros_context, {'passive_joint_states': JointState,
                                      'body_tilt': Vector3Stamped, 'wheel_states': JointState},
                        {'body_configuration': JointState, 'odom': Odometry},
                        {'diagnostics': DiagnosticArray})
    yield probe
    probe.close()


def _forward_wheels(prototype, speed_mps):
    """Return ω [rad/s] with every x-driving wheel rolling at ``speed_mps`` along +x."""
    r = prototype.wheel_radius_m
    return [speed_mps / (r * w.sign * w.drive[0]) if w.drives_x else 0.0
            for w in prototype.wheels]


def _publish_sample(probe, t, theta_a, theta_b, omega, tilt_t=None):
    from geometry_msgs.msg import Vector3Stamped
    from node_helpers import stamp
    joints = joint_state(t, [0.0, 0.0], [theta_a, 0.0], names=['joint_1', 'joint_2'])
    tilt = Vector3Stamped()
    tilt.header.stamp = stamp(t if tilt_t is None else tilt_t)
    tilt.vector.y = -float(theta_b)           # REP-103 pitch = −θb
    wheels = joint_state(t, omega, [0.0] * 7)
    probe.publisher(None, 'passive_joint_states').publish(joints)
    probe.publisher(None, 'body_tilt').publish(tilt)
    probe.publisher(None, 'wheel_states').publish(wheels)


def test_uniform_slope_configuration_and_odometry(estimator, prototype):
    from node_helpers import stamp_s
    slope = math.radians(20.0)
    speed = 0.25
    omega = _forward_wheels(prototype, speed)
    n = 50
    configs = estimator.received['body_configuration']
    odoms = estimator.received['odom']
    for k in range(n):  # one sample at a time: a starved node may drop from a depth-10 queue
        _publish_sample(estimator, 50.0 + 0.01 * k, 0.0, slope, omega)
        assert estimator.spin_until(lambda: len(configs) >= k + 1 and len(odoms) >= k + 1)
    assert [round(stamp_s(m), 6) for m in configs] == [round(50.0 + 0.01 * k, 6)
                                                       for k in range(n)]
    last = configs[-1]
    assert list(last.name) == ['theta_a', 'theta_b', 'alpha_rear', 'alpha_middle',
                               'alpha_front']
    assert last.position[1] == pytest.approx(slope, abs=1e-9)          # θb = −pitch
    # On a uniform slope every group's contact angle is the slope.
    np.testing.assert_allclose(last.position[2:], [slope] * 3, atol=math.radians(1.0))
    assert list(last.effort) == [0.0]                                   # not near-singular
    odom = odoms[-1]
    assert odom.header.frame_id == 'odom' and odom.child_frame_id == 'base_link'
    travelled = speed * 0.01 * (n - 1)
    assert odom.pose.pose.position.x == pytest.approx(travelled * math.cos(slope), rel=0.03)
    assert odom.pose.pose.position.z == pytest.approx(travelled * math.sin(slope), rel=0.03)
    # Twist in base_link, which lies along the slope: all forward, nothing across.
    assert odom.twist.twist.linear.x == pytest.approx(speed, rel=0.01)
    assert odom.twist.twist.linear.z == pytest.approx(0.0, abs=0.01)
    assert odom.pose.covariance[0] > 0.0 and odom.twist.covariance[0] > 0.0
    assert all(math.isfinite(c) for c in odom.pose.covariance)


def test_unsynchronised_and_garbage_samples_are_not_used(estimator, prototype):
    from node_helpers import diagnostic_values, stamp_s
    omega = _forward_wheels(prototype, 0.2)
    _publish_sample(estimator, 60.0, 0.0, 0.0, omega, tilt_t=59.5)    # tilt from elsewhere
    estimator.spin(0.3)
    configs = estimator.received['body_configuration']
    assert not any(stamp_s(m) == pytest.approx(60.0) for m in configs)
    bad = list(omega)
    bad[3] = math.nan
    _publish_sample(estimator, 60.01, 0.0, 0.0, bad)
    estimator.spin(0.3)
    assert not any(stamp_s(m) == pytest.approx(60.01) for m in configs)
    _publish_sample(estimator, 60.02, 0.1, 0.0, omega)
    assert estimator.spin_until(lambda: any(stamp_s(m) == pytest.approx(60.02)
                                            for m in configs))
    assert all(math.isfinite(v) for m in configs for v in m.position)
    diags = estimator.received['diagnostics']
    assert estimator.spin_until(lambda: int(diagnostic_values(
        diags, 'body_estimator').get('bad_wheel_states', 0)) >= 1, 5.0)
