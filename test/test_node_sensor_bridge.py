"""sensor_bridge over real DDS: calibration, stamps, garbage, runtime parameters."""
from __future__ import annotations

import math

from node_helpers import controller_args, joint_state
import pytest

pytestmark = pytest.mark.ros


@pytest.fixture
def bridge(ros_context, node_process):
    """Start sensor_bridge; yield a probe wired to its topics."""
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Vector3Stamped
    from node_helpers import Probe
    from sensor_msgs.msg import JointState
    proc = node_process('sensor_bridge', *controller_args())
    probe = Probe(ros_context)
    probe.publisher(JointState, 'analog_inputs')
    probe.collect(JointState, 'passive_joint_states')
    probe.collect(Vector3Stamped, 'body_tilt')
    probe.collect(DiagnosticArray, 'diagnostics')
    assert probe.wait_for_subscribers(['analog_inputs']), proc.stop()
    assert probe.wait_for_publishers(['passive_joint_states', 'body_tilt'])
    yield probe
    probe.close()


def _analog(t, volts, names=('pot_joint_1', 'pot_joint_2', 'tilt_1', 'tilt_2')):
    return joint_state(t, position=volts, names=names)


def _volts(theta_a, roll_joint, pitch, roll):
    """Apply the simulator's nominal transfer volts = 2.5 + 2.0 · angle."""
    return [2.5 + 2.0 * a for a in (theta_a, roll_joint, pitch, roll)]


def test_calibrated_angles_keep_the_stamp(bridge):
    from node_helpers import stamp_s
    pub = bridge.publisher(None, 'analog_inputs')
    joints = bridge.received['passive_joint_states']
    tilts = bridge.received['body_tilt']
    for k in range(5):
        pub.publish(_analog(100.0 + 0.01 * k, _volts(0.2, -0.1, -0.15, 0.05)))
    assert bridge.spin_until(lambda: len(joints) >= 5 and len(tilts) >= 5)
    assert [round(stamp_s(m), 6) for m in joints] == [round(100.0 + 0.01 * k, 6)
                                                      for k in range(5)]
    last = joints[-1]
    assert list(last.name) == ['joint_1', 'joint_2']
    assert last.position[0] == pytest.approx(0.2, abs=1e-9)       # θa
    assert last.position[1] == pytest.approx(-0.1, abs=1e-9)
    assert last.velocity[0] == pytest.approx(0.0, abs=1e-9)
    assert tilts[-1].vector.y == pytest.approx(-0.15, abs=1e-9)   # REP-103 pitch
    assert tilts[-1].vector.x == pytest.approx(0.05, abs=1e-9)    # roll
    assert stamp_s(tilts[-1]) == pytest.approx(100.04)


def test_filter_lags_a_ramp_by_its_time_constant(bridge):
    pub = bridge.publisher(None, 'analog_inputs')
    joints = bridge.received['passive_joint_states']
    rate = 0.5          # [rad/s]
    n = 60
    for k in range(n):  # one sample at a time: a starved node may drop from a depth-10 queue
        t = 200.0 + 0.01 * k
        pub.publish(_analog(t, _volts(rate * 0.01 * k, 0.0, 0.0, 0.0)))
        assert bridge.spin_until(lambda: len(joints) >= k + 1)
    # After 0.6 s (30 τ) the filtered ramp trails the true one by about τ·rate = 0.01 rad.
    true = rate * 0.01 * (n - 1)
    lag = (true - joints[-1].position[0]) / rate
    assert lag == pytest.approx(0.02, abs=0.004)
    assert joints[-1].velocity[0] == pytest.approx(rate, rel=0.05)


@pytest.mark.parametrize('volts,names', [
    ([math.nan, 2.5, 2.5, 2.5], None),
    ([7.0, 2.5, 2.5, 2.5], None),                       # beyond the card's 0–5 V
    ([2.5, 2.5, 2.5], ('pot_joint_1', 'pot_joint_2', 'tilt_1')),
    ([2.5, 2.5, 2.5, 2.5], ('pot_joint_1', 'pot_joint_2', 'tilt_1', 'bogus')),
])
def test_garbage_is_dropped_and_counted(bridge, volts, names):
    from node_helpers import diagnostic_values, stamp_s
    pub = bridge.publisher(None, 'analog_inputs')
    joints = bridge.received['passive_joint_states']
    kwargs = {} if names is None else {'names': names}
    pub.publish(_analog(300.0, volts, **kwargs))
    pub.publish(_analog(300.01, _volts(0.1, 0.0, 0.0, 0.0)))
    assert bridge.spin_until(lambda: any(stamp_s(m) == pytest.approx(300.01) for m in joints))
    assert not any(stamp_s(m) == pytest.approx(300.0) for m in joints)
    assert all(math.isfinite(p) for m in joints for p in m.position)
    diags = bridge.received['diagnostics']
    assert bridge.spin_until(
        lambda: int(diagnostic_values(diags, 'sensor_bridge').get('dropped', 0)) >= 1, 5.0)


def test_runtime_parameters_are_validated(bridge):
    from node_helpers import stamp_s
    results = bridge.set_parameters('sensor_bridge', {'filter_time_constant_s': -1.0})
    assert not results[0].successful
    results = bridge.set_parameters('sensor_bridge', {'pot_joint_1.sign': 0})
    assert not results[0].successful
    results = bridge.set_parameters('sensor_bridge', {'pot_joint_1.sign': -1})
    assert results[0].successful
    pub = bridge.publisher(None, 'analog_inputs')
    joints = bridge.received['passive_joint_states']
    pub.publish(_analog(400.0, _volts(0.2, 0.0, 0.0, 0.0)))
    assert bridge.spin_until(lambda: any(stamp_s(m) == pytest.approx(400.0) for m in joints))
    assert joints[-1].position[0] == pytest.approx(-0.2, abs=1e-9)   # sign flipped
