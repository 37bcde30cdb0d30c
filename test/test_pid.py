"""PID of eq. (17) and the common saturation of eqs. (18)–(19), with property tests."""
from __future__ import annotations

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.pid import (PidGains, saturate_common, saturation_factor, WheelPid)

torques = st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=1, max_size=12)
tau_max = st.floats(1e-3, 100.0)


@given(torques, tau_max)
def test_saturation_never_exceeds_tau_max_and_keeps_direction(tau, limit):
    out, c = saturate_common(tau, limit)
    tau = np.array(tau)
    assert 0.0 < c <= 1.0
    assert np.all(np.abs(out) <= limit * (1 + 1e-12))
    np.testing.assert_allclose(out, c * tau, rtol=1e-9, atol=1e-12 * limit)
    if np.max(np.abs(tau)) > limit:
        # The largest wheel lands exactly on τmax; the ratios between wheels are kept.
        assert np.max(np.abs(out)) == pytest.approx(limit)
    else:
        assert c == 1.0


def test_c_is_the_minimum_over_the_wheels_eq18_19():
    tau = [2.0, -8.0, 5.0]
    c_i = [min(1.0, 4.0 / abs(t)) for t in tau]             # eq. (18) per wheel
    assert saturation_factor(tau, 4.0) == min(c_i) == 0.5     # eq. (19): one c for all
    out, c = saturate_common(tau, 4.0)
    np.testing.assert_allclose(out, [1.0, -4.0, 2.5])
    # Clipping each wheel on its own would have changed the direction of the vector.
    assert not np.allclose(np.clip(tau, -4, 4) / np.linalg.norm(np.clip(tau, -4, 4)),
                           out / np.linalg.norm(out))


def test_eq17_terms():
    pid = WheelPid(2, PidGains(kp=2.0, ki=10.0, kd=0.0, torque_max_nm=100.0))
    out = pid.update([1.0, -1.0], [0.0, 0.0], 0.01)
    np.testing.assert_allclose(out.torque_nm, [2.0 + 0.1, -2.0 - 0.1])
    out = pid.update([1.0, -1.0], [0.0, 0.0], 0.01)
    np.testing.assert_allclose(out.torque_nm, [2.0 + 0.2, -2.0 - 0.2])     # ∫e grows


def test_derivative_acts_on_the_filtered_measurement_not_the_reference():
    pid = WheelPid(1, PidGains(kp=0.0, ki=0.0, kd=1.0, torque_max_nm=100.0,
                               derivative_filter_s=0.0))
    pid.update([0.0], [0.0], 0.01)
    kick = pid.update([50.0], [0.0], 0.01)               # reference step: no kick
    assert kick.torque_nm[0] == 0.0
    brake = pid.update([50.0], [1.0], 0.01)              # measurement rising: damping
    assert brake.torque_nm[0] == pytest.approx(-100.0)


def test_anti_windup_holds_the_integrator_while_saturated():
    pid = WheelPid(2, PidGains(kp=1.0, ki=10.0, kd=0.0, torque_max_nm=1.0))
    for _ in range(500):
        out = pid.update([100.0, 0.0], [0.0, 0.0], 0.01)
        assert out.c < 1.0
    # The integral never ran away: it is bounded by τmax / ki and frozen while saturated.
    assert abs(pid.integral[0]) <= 1.0 / 10.0 + 1e-12
    # Once the error flips, the torque follows at once (no wound-up integral to unwind).
    out = pid.update([0.0, 0.0], [1.0, 0.0], 0.01)
    assert out.torque_nm[0] < 0.0


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.lists(st.floats(-1e4, 1e4), min_size=3, max_size=3),
                          st.lists(st.floats(-1e4, 1e4), min_size=3, max_size=3)),
                min_size=1, max_size=30),
       st.floats(0.0, 50.0), st.floats(0.0, 500.0), st.floats(0.0, 5.0), tau_max)
def test_pid_output_bounded_for_any_input_sequence(steps, kp, ki, kd, limit):
    pid = WheelPid(3, PidGains(kp=kp, ki=ki, kd=kd, torque_max_nm=limit))
    for ref, meas in steps:
        out = pid.update(ref, meas, 0.01)
        assert np.all(np.isfinite(out.torque_nm))
        assert np.max(np.abs(out.torque_nm)) <= limit * (1 + 1e-12)
        assert 0.0 < out.c <= 1.0


@pytest.mark.parametrize('ref,meas,dt', [
    ([math.nan, 0.0], [0.0, 0.0], 0.01),
    ([0.0, 0.0], [math.inf, 0.0], 0.01),
    ([0.0], [0.0, 0.0], 0.01),
    ([0.0, 0.0], [0.0, 0.0], 0.0),
    ([0.0, 0.0], [0.0, 0.0], math.nan),
])
def test_bad_input_raises_the_package_error(ref, meas, dt):
    pid = WheelPid(2, PidGains(1.0, 1.0, 0.0, 1.0))
    with pytest.raises(ChugoError):
        pid.update(ref, meas, dt)


@pytest.mark.parametrize('gains', [
    PidGains(-1.0, 0.0, 0.0, 1.0), PidGains(1.0, math.nan, 0.0, 1.0),
    PidGains(1.0, 0.0, 0.0, 0.0), PidGains(1.0, 0.0, 0.0, math.inf),
])
def test_invalid_gains_rejected(gains):
    with pytest.raises(ChugoError):
        gains.validate()


def test_non_finite_torque_rejected_by_saturation():
    with pytest.raises(ChugoError):
        saturation_factor([1.0, math.nan], 1.0)


def _controller_yaml():
    from pathlib import Path
    import yaml
    path = Path(__file__).resolve().parent.parent / 'config' / 'controller.yaml'
    return yaml.safe_load(path.read_text())['traction_controller']['ros__parameters']


def test_declared_gain_defaults_agree_with_controller_yaml(prototype):
    """One set of gains: the declared defaults are config/controller.yaml's (the tuned ones)."""
    from chugo_vehicle.core.params import default_pid_gains
    gains = default_pid_gains(prototype.motor.torque_limit_nm)
    values = _controller_yaml()
    for name in ('kp', 'ki', 'kd', 'derivative_filter_s'):
        assert getattr(gains, name) == pytest.approx(values[name]), name
    assert gains.torque_max_nm == prototype.motor.torque_limit_nm


def test_harness_and_node_path_compute_the_same_torques(prototype):
    """The ROS-free harness composes the node's controller: same inputs give the same torques.

    The traction_controller node builds ``WheelPid(n, controller_settings(yaml).gains)``; the
    harness's ReferenceTracker must produce exactly its torques for one sequence of references
    and measurements — including saturation (c < 1) and the anti-windup.
    """
    from types import SimpleNamespace
    from chugo_vehicle.core.params import controller_settings
    from chugo_vehicle.sim.harness import ReferenceTracker
    limit = prototype.motor.torque_limit_nm
    values = {**_controller_yaml(), 'torque_max_nm': limit}
    node_pid = WheelPid(len(prototype.wheels), controller_settings(values, limit).gains)
    sim = SimpleNamespace(vehicle=prototype, wheel_names=prototype.wheel_names,
                          scenario=SimpleNamespace(command=(0.25, 0.0, 0.0), start_yaw_rad=0.0),
                          control_period_s=0.01, torque_limit_nm=limit)
    tracker = ReferenceTracker(sim)
    rng = np.random.default_rng(7)
    saturated = 0
    for k in range(300):
        scale = 200.0 if 100 <= k < 120 else 5.0            # a burst that saturates
        ref = rng.uniform(-scale, scale, len(prototype.wheels))
        omega = rng.uniform(-5.0, 5.0, len(prototype.wheels))
        expected = node_pid.update(ref, omega, 0.01)
        got = tracker.torques(ref, SimpleNamespace(wheel_velocity_radps=omega))
        np.testing.assert_array_equal(got, expected.torque_nm)
        assert tracker.last_c == expected.c
        saturated += expected.c < 1.0
    assert saturated > 0
