"""Load-aware torque allocation (core/allocation.py)."""
from __future__ import annotations

from pathlib import Path

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from chugo_vehicle.core.allocation import TorqueAllocator
from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.kinematics import BodyConfiguration
from chugo_vehicle.core.loads import LoadModel
from chugo_vehicle.core.vehicle import load_vehicle

TAU_MAX = 10.0
X_WHEELS = [0, 2, 3, 4, 6]      # wheel_1, 3, 4, 5, 7 push along x
LATERAL = [1, 5]                # wheel_2, 6 push along y
Y = np.array([w.position_m[1] for w in load_vehicle(
    Path(__file__).resolve().parent.parent / 'config' / 'vehicle.yaml').wheels])

PROTOTYPE = load_vehicle(Path(__file__).resolve().parent.parent / 'config' / 'vehicle.yaml')


def _push(allocator, tau):
    return allocator._sign * np.asarray(tau)


def test_excess_moves_to_loaded_wheels_and_keeps_the_body_force(prototype):
    """A wheel over μ̂·N̂·r gives its excess to loaded wheels; the x force is unchanged."""
    allocator = TorqueAllocator(prototype, mu=0.4)
    loads = LoadModel(prototype).estimate(BodyConfiguration()).wheel_n
    limit = 0.4 * loads * prototype.wheel_radius_m
    tau = allocator._sign * np.array([0.8, 0.0, 0.8, 0.8, 0.8, 0.0, 0.8])
    result = allocator.allocate(tau, loads, TAU_MAX)
    assert result.feasible and result.c == 1.0
    push = _push(allocator, result.torque_nm)
    assert np.all(np.abs(push) <= limit + 1e-9)
    assert push[X_WHEELS].sum() == pytest.approx(_push(allocator, tau)[X_WHEELS].sum())
    assert push[3] > 0.8                                 # the heavy middle wheel takes more
    assert push[0] == pytest.approx(push[2])             # symmetric wheels: no yaw moment
    assert push[4] == pytest.approx(push[6])


def test_one_sided_excess_keeps_the_yaw_moment(prototype):
    """Only wheel_1 (left rear) over its limit: Σp and Σy·p of the x wheels are both kept."""
    allocator = TorqueAllocator(prototype, mu=0.8)
    loads = LoadModel(prototype).estimate(BodyConfiguration()).wheel_n
    limit = 0.8 * loads * prototype.wheel_radius_m
    push = np.array([3.0, 0.0, 0.5, 2.0, 0.3, 0.0, 0.3])
    tau = allocator._sign * push
    result = allocator.allocate(tau, loads, TAU_MAX)
    assert result.feasible
    out = _push(allocator, result.torque_nm)
    assert out[0] == pytest.approx(limit[0])
    assert np.all(np.abs(out[X_WHEELS]) <= limit[X_WHEELS] + 1e-9)
    assert out[X_WHEELS].sum() == pytest.approx(push[X_WHEELS].sum())
    assert (Y * out)[X_WHEELS].sum() == pytest.approx((Y * push)[X_WHEELS].sum(), abs=1e-9)


def test_a_group_on_another_tangent_takes_no_push(prototype):
    """Middle group on a 45° incline: the rear's excess goes to the front, not the middle."""
    allocator = TorqueAllocator(prototype, mu=1.0)
    alpha = np.array([0.0, 0.0, 0.0, np.pi / 4, 0.0, 0.0, 0.0])
    loads = np.array([30.0, 0.0, 30.0, 100.0, 40.0, 0.0, 40.0])
    limit = loads * prototype.wheel_radius_m
    push = np.array([3.0, 0.0, 3.0, 4.0, 1.0, 0.0, 1.0])
    result = allocator.allocate(allocator._sign * push, loads, TAU_MAX, alpha)
    assert result.feasible
    out = _push(allocator, result.torque_nm)
    assert out[3] == pytest.approx(4.0)                 # the incline wheel keeps its own
    assert out[[0, 2]] == pytest.approx(limit[[0, 2]])
    assert out[[0, 2, 4, 6]].sum() == pytest.approx(8.0)
    # Without the angles the old rule's middle wheel would have taken part of the excess.
    flat = _push(allocator, allocator.allocate(allocator._sign * push, loads, TAU_MAX).torque_nm)
    assert flat[3] > 4.0


def test_at_a_face_nothing_is_capped(prototype):
    """Middle group at a face (α 90°): the pushers behind keep their PID torques."""
    allocator = TorqueAllocator(prototype, mu=1.0)
    alpha = np.array([0.0, 0.0, 0.0, np.pi / 2, 0.0, 0.0, 0.0])
    loads = np.array([30.0, 0.0, 30.0, 100.0, 40.0, 0.0, 40.0])
    tau = allocator._sign * np.array([3.0, 0.0, 3.0, 4.0, 1.0, 0.0, 1.0])
    result = allocator.allocate(tau, loads, TAU_MAX, alpha)
    assert result.feasible and result.moved_nm == 0.0
    np.testing.assert_array_equal(result.torque_nm, tau)


def test_within_limits_is_untouched(prototype):
    """Torques already inside every limit pass through unchanged."""
    allocator = TorqueAllocator(prototype, mu=0.4)
    loads = np.full(7, 100.0)
    tau = np.array([0.3, -0.1, -0.3, 0.5, 0.2, 0.1, -0.2])
    result = allocator.allocate(tau, loads, TAU_MAX)
    assert result.feasible and result.moved_nm == 0.0
    np.testing.assert_array_equal(result.torque_nm, tau)


def test_infeasible_falls_back_to_common_saturation(prototype):
    """Demand beyond the class's total capacity: the PID torques, commonly saturated."""
    allocator = TorqueAllocator(prototype, mu=0.4)
    tau = allocator._sign * np.array([20.0, 0.0, 20.0, 20.0, 20.0, 0.0, 5.0])
    result = allocator.allocate(tau, np.full(7, 10.0), TAU_MAX)
    assert not result.feasible
    np.testing.assert_allclose(result.torque_nm, tau * 0.5)
    assert result.c == pytest.approx(0.5)


def test_bad_input_is_rejected(prototype):
    """Wrong lengths, NaN torques, a bad τmax or μ̂ raise ChugoError."""
    allocator = TorqueAllocator(prototype)
    with pytest.raises(ChugoError):
        allocator.allocate(np.zeros(6), np.zeros(7), TAU_MAX)
    with pytest.raises(ChugoError):
        allocator.allocate(np.full(7, np.nan), np.zeros(7), TAU_MAX)
    with pytest.raises(ChugoError):
        allocator.allocate(np.zeros(7), np.zeros(7), 0.0)
    with pytest.raises(ChugoError):
        TorqueAllocator(prototype, mu=-1.0)


finite = st.floats(-1e3, 1e3, allow_nan=False)
load = st.one_of(st.floats(-50.0, 500.0, allow_nan=False), st.just(float('nan')),
                 st.just(float('inf')))
angle = st.floats(-1.5, 1.5)


@settings(max_examples=300, deadline=None)
@given(st.lists(finite, min_size=7, max_size=7), st.lists(load, min_size=7, max_size=7),
       st.floats(0.01, 5.0), st.floats(0.01, 20.0))
def test_never_non_finite_never_above_tau_max(tau, loads, mu, tau_max):
    """Random torques, loads (even NaN or negative), μ̂ and τmax: finite and |τ| ≤ τmax."""
    result = TorqueAllocator(PROTOTYPE, mu).allocate(tau, loads, tau_max)
    assert np.all(np.isfinite(result.torque_nm))
    assert np.all(np.abs(result.torque_nm) <= tau_max)
    assert 0.0 < result.c <= 1.0


@settings(max_examples=150, deadline=None)
@given(st.tuples(st.floats(-0.7, 0.7), st.floats(-1.0, 1.0), angle, angle, angle),
       st.lists(st.floats(-15.0, 15.0), min_size=7, max_size=7))
def test_with_estimated_loads_over_random_configurations(q, tau):
    """Loads from random configurations: bounded torques; feasible ⇒ inside every limit."""
    loads = LoadModel(PROTOTYPE).estimate(BodyConfiguration(*q)).wheel_n
    allocator = TorqueAllocator(PROTOTYPE, 0.4)
    result = allocator.allocate(tau, loads, TAU_MAX)
    assert np.all(np.isfinite(result.torque_nm))
    assert np.all(np.abs(result.torque_nm) <= TAU_MAX)
    if result.feasible and result.c == 1.0:
        limit = 0.4 * loads * PROTOTYPE.wheel_radius_m
        assert np.all(np.abs(result.torque_nm[X_WHEELS]) <= limit[X_WHEELS] + 1e-6)
        np.testing.assert_array_equal(result.torque_nm[LATERAL], np.asarray(tau)[LATERAL])


def _set_sums(allocator, integral, alpha):
    """Return (Σ push, Σ y·push) of each tangent set of an integral-torque vector."""
    push = allocator._sign * allocator._x_dir * np.asarray(integral)
    return [(push[m].sum(), (Y[m] * push[m]).sum()) for m in allocator.tangent_sets(alpha)]


def test_shared_integrals_keep_each_sets_push_and_moment_and_follow_the_load(prototype):
    """Share 1 on flat floor: the x integrals become load-proportional (moment kept)."""
    allocator = TorqueAllocator(prototype, 0.4)
    integral = np.array([1.5, 0.3, -0.4, 2.0, 0.1, -0.2, -0.9])
    loads = np.array([20.0, 15.0, 30.0, 10.0, 25.0, 15.0, 18.0])
    alpha = np.zeros(7)
    out = allocator.share_integrals(integral, loads, alpha, 1.0)
    np.testing.assert_allclose(_set_sums(allocator, out, alpha),
                               _set_sums(allocator, integral, alpha), atol=1e-12)
    np.testing.assert_array_equal(out[LATERAL], integral[LATERAL])
    push = allocator._sign * allocator._x_dir * out
    a = np.vstack([np.ones(len(X_WHEELS)), Y[X_WHEELS]])
    lam, *_ = np.linalg.lstsq(a.T * loads[X_WHEELS, None], push[X_WHEELS], rcond=None)
    np.testing.assert_allclose(push[X_WHEELS], loads[X_WHEELS] * (a.T @ lam), atol=1e-12)
    # a share moves that fraction of the way; 0 and a face leave everything alone
    half = allocator.share_integrals(integral, loads, alpha, 0.5)
    np.testing.assert_allclose(half, 0.5 * (integral + out), atol=1e-12)
    np.testing.assert_array_equal(allocator.share_integrals(integral, loads, alpha, 0.0),
                                  integral)
    face = np.where(np.arange(7) >= 4, np.radians(80.0), 0.0)
    np.testing.assert_array_equal(allocator.share_integrals(integral, loads, face, 1.0),
                                  integral)
    with pytest.raises(ChugoError):
        allocator.share_integrals(integral, loads, alpha, 1.5)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-10.0, 10.0), min_size=7, max_size=7),
       st.lists(load, min_size=7, max_size=7), st.lists(angle, min_size=7, max_size=7),
       st.floats(0.0, 1.0))
def test_shared_integrals_are_finite_and_keep_every_sets_sums(integral, loads, alpha, share):
    """Random integrals, loads (NaN, negative), angles, shares: finite, sums kept."""
    allocator = TorqueAllocator(PROTOTYPE, 0.4)
    out = allocator.share_integrals(integral, loads, alpha, share)
    assert np.all(np.isfinite(out))
    np.testing.assert_array_equal(out[LATERAL], np.asarray(integral)[LATERAL])
    np.testing.assert_allclose(_set_sums(allocator, out, np.asarray(alpha)),
                               _set_sums(allocator, integral, np.asarray(alpha)), atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(st.tuples(st.floats(-0.7, 0.7), st.floats(-1.0, 1.0), angle, angle, angle),
       st.lists(st.floats(-5.0, 5.0), min_size=7, max_size=7),
       st.lists(st.floats(-5.0, 5.0), min_size=7, max_size=7), st.floats(0.0, 1.0))
def test_the_traction_step_moves_raw_torques_with_the_integrals(q, ref, omega, share):
    """allocate_traction: the PID's integrals and the raw torques change alike; |τ| ≤ τmax."""
    from chugo_vehicle.core.allocation import allocate_traction
    from chugo_vehicle.core.pid import PidGains, WheelPid
    wheel_pid = WheelPid(7, PidGains(kp=0.3, ki=3.0, kd=0.0, torque_max_nm=TAU_MAX))
    for _ in range(3):
        raw = wheel_pid.update(ref, omega, 0.01).raw_torque_nm
    estimate = LoadModel(PROTOTYPE).estimate(BodyConfiguration(*q))
    allocator = TorqueAllocator(PROTOTYPE, 0.4)
    before = wheel_pid.integral_torque_nm
    expected = allocator.share_integrals(before, estimate.wheel_n, estimate.wheel_alpha, share)
    result = allocate_traction(allocator, wheel_pid, raw, estimate.wheel_n,
                               estimate.wheel_alpha, TAU_MAX, share)
    np.testing.assert_allclose(wheel_pid.integral_torque_nm,
                               np.clip(expected, -TAU_MAX, TAU_MAX), atol=1e-12)
    reference = allocator.allocate(raw + wheel_pid.integral_torque_nm - before,
                                   estimate.wheel_n, TAU_MAX, estimate.wheel_alpha)
    np.testing.assert_allclose(result.torque_nm, reference.torque_nm, atol=1e-12)
    assert np.all(np.isfinite(result.torque_nm)) and np.all(np.abs(result.torque_nm) <= TAU_MAX)
