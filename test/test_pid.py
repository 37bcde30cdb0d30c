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
