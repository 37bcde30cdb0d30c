"""Tests of the body-configuration kinematics: tests that a wrong derivation would fail."""
import math
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.kinematics import (BodyConfiguration, FLAT, Kinematics,
                                           ReferenceModel)
from chugo_vehicle.core.vehicle import load_vehicle

DATA = Path(__file__).parent / 'data'
CONFIG = Path(__file__).parent.parent / 'config'
DESCRIPTIONS = {
    'prototype': CONFIG / 'vehicle.yaml',
    'six_wheel': DATA / 'six_wheel.yaml',
    'ring8': DATA / 'ring8.yaml',
}


@pytest.fixture(params=sorted(DESCRIPTIONS))
def kin(request):
    """Return Kinematics for each test description."""
    return Kinematics(load_vehicle(DESCRIPTIONS[request.param]))


PROTO = Kinematics(load_vehicle(DESCRIPTIONS['prototype']))
SIX = Kinematics(load_vehicle(DESCRIPTIONS['six_wheel']))

angle = st.floats(min_value=-0.6, max_value=0.6, allow_nan=False)
contact = st.floats(min_value=-math.pi / 2, max_value=math.pi / 2, allow_nan=False)
configurations = st.builds(BodyConfiguration, angle, angle, contact, contact, contact)
twists = st.tuples(*(st.floats(min_value=-1.0, max_value=1.0, allow_nan=False),) * 3)


# --------------------------------------------------------------------- flat closed forms
def test_flat_prototype_matches_hand_written_carlisle_rows():
    """At q = 0 every row is (sign/r)·[d_x, d_y, −y·d_x + x·d_y] (Carlisle's flat model)."""
    r = 0.066
    expected = np.array([
        [1, 0, -0.1075],      # wheel_1, rear left, drives +x
        [0, 1, -0.400],       # wheel_2 mirrored: -(1/r)·[0, 1, x=-0.4]
        [-1, 0, -0.1075],     # wheel_3 mirrored, rear right: -(1/r)·[1, 0, +0.1075]
        [1, 0, 0.0],          # wheel_4, middle, on the yaw axis
        [1, 0, -0.1275],      # wheel_5, front left
        [0, 1, 0.195],        # wheel_6, front lateral
        [-1, 0, -0.1275],     # wheel_7 mirrored, front right
    ]) / r
    expected[1] *= -1.0
    np.testing.assert_allclose(PROTO.flat.matrix, expected, atol=1e-12)


def test_flat_prototype_symmetries_of_the_paper():
    """Eqs. (2)–(4): ω1 = −ω3 and ω5 = −ω7 going forward, ω2 = −ω6 going sideways."""
    omega, _ = PROTO.wheel_references([0.25, 0.0, 0.0])
    assert omega[0] == pytest.approx(-omega[2]) and omega[4] == pytest.approx(-omega[6])
    assert omega[0] == pytest.approx(0.25 / 0.066)
    omega, _ = PROTO.wheel_references([0.0, 0.2, 0.0])
    assert omega[1] == pytest.approx(-omega[5]) and omega[1] != 0.0
    assert np.allclose(omega[[0, 2, 3, 4, 6]], 0.0)


def test_flat_ring_matches_omni_wheel_drive_closed_form():
    """Ring of tangent wheels: ω_i = (−sin β_i·ẋ + cos β_i·ẏ + R·θ̇)/r."""
    kin = Kinematics(load_vehicle(DESCRIPTIONS['ring8']))
    radius, r = 0.25, 0.05
    betas = np.radians([0, 45, 90, 135, 180, 225, 270, 315])
    rng = np.random.default_rng(1)
    for _ in range(20):
        twist = rng.uniform(-1, 1, 3)
        closed = (-np.sin(betas) * twist[0] + np.cos(betas) * twist[1]
                  + radius * twist[2]) / r
        omega, _ = kin.wheel_references(twist, FLAT, ReferenceModel.FIXED)
        np.testing.assert_allclose(omega, closed, atol=1e-6)


# --------------------------------------------------------------------- paper's equations
def test_reduces_to_paper_eq6_and_eq8():
    """Eq. (6): middle on the slope; eq. (8): front on the slope (joint coaxial with axle 4)."""
    a, tb, ta = math.radians(45), math.radians(12), math.radians(-7)
    ratios = PROTO.group_ratios(BodyConfiguration(ta, tb, 0.0, a, 0.0))
    assert ratios['rear'] == pytest.approx(math.cos(a - tb) / math.cos(tb))
    ratios = PROTO.group_ratios(BodyConfiguration(ta, tb, 0.0, 0.0, a))
    assert ratios['front'] == pytest.approx(
        math.cos(ta + tb) / math.cos(a - (ta + tb)))


def test_hand_worked_slope_example_from_docs():
    """docs/kinematics.md, worked example: θa = −10°, θb = 10°, α = (0°, 45°, 0°), ẋ = 0.25."""
    q = BodyConfiguration(math.radians(-10), math.radians(10), 0.0, math.radians(45), 0.0)
    omega, result = PROTO.wheel_references([0.25, 0.0, 0.0], q)
    assert result.group_ratios['rear'] == pytest.approx(0.83179, abs=1e-5)
    assert result.group_ratios['front'] == pytest.approx(0.70711, abs=1e-5)
    np.testing.assert_allclose(
        omega, [3.15071, 0.0, -3.15071, 3.78788, 2.67843, 0.0, -2.67843], atol=1e-4)
    assert not result.near_singular


# --------------------------------------------------------------------- geometry, numerically
def _chain_positions(kin, s, theta_b, theta_a, q0):
    """Axle (x, z) of rear, middle, front after the middle axle moved s along its tangent."""
    v = kin.vehicle
    mx, mz = v.group_position('middle')
    m = np.array([s * math.cos(q0.alpha_middle), s * math.sin(q0.alpha_middle)])

    def rot(vec, phi):
        c, si = math.cos(phi), math.sin(phi)
        return np.array([vec[0] * c - vec[1] * si, vec[0] * si + vec[1] * c])

    rear = np.subtract(v.group_position('rear'), (mx, mz))
    front = np.subtract(v.group_position('front'), (mx, mz))
    joint = np.array([v.pitch_joint.position_m[0] - mx, v.pitch_joint.position_m[2] - mz])
    anchor_front = v.group_link('middle') == 'front'
    if anchor_front:   # middle on the front link: front link angle theta_b + theta_a
        f = m + rot(front, theta_b + theta_a)
        j = m + rot(joint, theta_b + theta_a)
        r = j + rot(rear - joint, theta_b)
    else:
        r = m + rot(rear, theta_b)
        j = m + rot(joint, theta_b)
        f = j + rot(front - joint, theta_b + theta_a)
    return r, m, f


def _solve_angle(residual, guess):
    """Solve residual(phi) = 0 near guess by bisection on a bracket."""
    lo, hi = guess - 0.3, guess + 0.3
    flo = residual(lo)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        fmid = residual(mid)
        if (fmid < 0) == (flo < 0):
            lo, flo = mid, fmid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@pytest.mark.parametrize('kin_name', ['prototype', 'six_wheel'])
@pytest.mark.parametrize('q', [
    BodyConfiguration(0.0, 0.0, 0.0, 0.0, 0.0),
    BodyConfiguration(-0.17, 0.17, 0.0, 0.785, 0.0),
    BodyConfiguration(0.30, 0.05, 0.0, 0.0, 1.20),
    BodyConfiguration(-0.25, 0.20, 1.30, 0.0, 0.0),
    BodyConfiguration(0.10, -0.10, -0.4, 0.3, 0.6),
])
def test_group_ratios_match_finite_differences_of_the_chain(kin_name, q):
    """Move the middle axle a little along its tangent, keep the others on their ground lines.

    The rear and front axles must stay on the straight ground lines through their current
    positions (directions α_rear, α_front); the link angles that achieve that are found by
    bisection, and the axles' displacements along those lines over the middle axle's
    displacement must equal the analytic k_g.
    """
    kin = {'prototype': PROTO, 'six_wheel': SIX}[kin_name]
    r0, _, f0 = _chain_positions(kin, 0.0, q.theta_b, q.theta_a, q)
    t_r = np.array([math.cos(q.alpha_rear), math.sin(q.alpha_rear)])
    t_f = np.array([math.cos(q.alpha_front), math.sin(q.alpha_front)])

    def off_line(point, origin, tangent):
        d = point - origin
        return d[0] * tangent[1] - d[1] * tangent[0]

    ratios = []
    for s in (-1e-6, 1e-6):
        anchor_front = kin.vehicle.group_link('middle') == 'front'
        if anchor_front:
            # front link angle first (front axle on its line), then the rear link.
            phi_f = _solve_angle(lambda p: off_line(
                _chain_positions(kin, s, p - q.theta_a, q.theta_a, q)[2], f0, t_f),
                q.theta_b + q.theta_a)
            tb = _solve_angle(lambda p: off_line(
                _chain_positions(kin, s, p, phi_f - p, q)[0], r0, t_r), q.theta_b)
            ta = phi_f - tb
        else:
            tb = _solve_angle(lambda p: off_line(
                _chain_positions(kin, s, p, q.theta_a, q)[0], r0, t_r), q.theta_b)
            ta = _solve_angle(lambda p: off_line(
                _chain_positions(kin, s, tb, p, q)[2], f0, t_f), q.theta_a)
        r1, _, f1 = _chain_positions(kin, s, tb, ta, q)
        ratios.append(((r1 - r0) @ t_r / s, (f1 - f0) @ t_f / s))
    numeric_rear = 0.5 * (ratios[0][0] + ratios[1][0])
    numeric_front = 0.5 * (ratios[0][1] + ratios[1][1])
    analytic = kin.group_ratios(q)
    assert analytic['rear'] == pytest.approx(numeric_rear, rel=1e-4, abs=1e-6)
    assert analytic['front'] == pytest.approx(numeric_front, rel=1e-4, abs=1e-6)


# --------------------------------------------------------------------- properties
@settings(max_examples=200, deadline=None)
@given(q=configurations)
def test_forward_is_a_left_inverse(q):
    """J(q)·K(q) = I₃ wherever K is defined."""
    for kin in (PROTO, SIX):
        product = kin.forward(q) @ kin.inverse(q).matrix
        np.testing.assert_allclose(product, np.eye(3), atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(q=configurations, twist=twists)
def test_references_finite_and_bounded(q, twist):
    """References are finite and no group ratio exceeds 1/min_cos·(1 + lever) anywhere."""
    for kin in (PROTO, SIX):
        omega, result = kin.wheel_references(twist, q)
        assert np.all(np.isfinite(omega))
        bound = (np.abs(twist).sum() * 40.0) / kin.vehicle.wheel_radius_m
        assert np.all(np.abs(omega) <= bound)
        assert result.near_singular == (result.min_abs_cos < kin.min_cos)


@settings(max_examples=100, deadline=None)
@given(q=configurations, twist=twists)
def test_fixed_model_ignores_configuration(q, twist):
    """The fixed model is the flat model whatever q is."""
    fixed, _ = PROTO.wheel_references(twist, q, ReferenceModel.FIXED)
    flat, _ = PROTO.wheel_references(twist, FLAT, ReferenceModel.PROPOSED)
    np.testing.assert_array_equal(fixed, flat)


@settings(max_examples=100, deadline=None)
@given(q=configurations)
def test_lateral_motion_does_not_depend_on_body_shape(q):
    """Pitching the links changes neither the ẏ column nor the x-driving wheels' yaw term."""
    for kin in (PROTO, SIX):
        k_q, k_0 = kin.inverse(q).matrix, kin.flat.matrix
        np.testing.assert_allclose(k_q[:, 1], k_0[:, 1])
        x_drive = np.array([w.drives_x for w in kin.vehicle.wheels])
        np.testing.assert_allclose(k_q[x_drive, 2], k_0[x_drive, 2])


def test_batch_equals_single():
    """The vectorised batch gives the same matrices as single calls."""
    rng = np.random.default_rng(7)
    batch = np.column_stack([rng.uniform(-0.5, 0.5, (50, 2)), rng.uniform(-1.2, 1.2, (50, 3))])
    matrices, near, _ = PROTO.inverse_batch(batch)
    for i, row in enumerate(batch):
        single = PROTO.inverse(BodyConfiguration.from_sequence(row))
        np.testing.assert_allclose(matrices[i], single.matrix)
        assert near[i] == single.near_singular


# --------------------------------------------------------------------- singularities, errors
def test_near_singular_is_bounded_and_flagged():
    """Rear axle at a vertical face with a level link: cos(α − θ) = 0 → clamp, flag.

    The unclipped K(q) (oracle): proposed clips α to alpha_max first and stays regular.
    """
    q = BodyConfiguration(0.0, 0.0, math.pi / 2, 0.0, 0.0)
    omega, result = PROTO.wheel_references([0.25, 0.0, 0.0], q, ReferenceModel.ORACLE)
    assert result.near_singular
    assert np.all(np.isfinite(omega))
    assert result.group_ratios['rear'] == pytest.approx(1.0 / PROTO.min_cos)
    assert omega[0] > 0.0 and omega[2] < 0.0     # still pushing forward, never backwards


def test_continuous_through_the_clamp_threshold():
    """Approaching the singularity the ratio rises smoothly up to the bound."""
    ratios = [PROTO.group_ratios(BodyConfiguration(0.0, 0.0, a, 0.0, 0.0))['rear']
              for a in np.linspace(0.0, math.pi / 2, 200)]
    assert np.all(np.diff(ratios) >= -1e-12)
    assert ratios[-1] == pytest.approx(5.0)


@pytest.mark.parametrize('bad', [
    BodyConfiguration(float('nan'), 0, 0, 0, 0),
    BodyConfiguration(0, float('inf'), 0, 0, 0),
])
def test_non_finite_configuration_raises(bad):
    """A non-finite configuration is an error, never a NaN reference."""
    with pytest.raises(ChugoError, match='non-finite'):
        PROTO.inverse(bad)


def test_bad_twist_raises():
    """A twist of the wrong shape or with NaN is rejected."""
    with pytest.raises(ChugoError):
        PROTO.wheel_references([0.1, 0.2])
    with pytest.raises(ChugoError):
        PROTO.wheel_references([0.1, float('nan'), 0.0])


def test_reference_model_parse():
    """Model names parse case-insensitively; unknown names raise with the valid list."""
    assert ReferenceModel.parse('Proposed') is ReferenceModel.PROPOSED
    with pytest.raises(ChugoError, match='proposed, fixed, oracle'):
        ReferenceModel.parse('magic')


def test_all_descriptions_left_inverse_at_flat(kin):
    """Every description gives a full-rank flat K (J·K = I)."""
    np.testing.assert_allclose(kin.forward(FLAT) @ kin.flat.matrix, np.eye(3), atol=1e-9)


def test_face_limit_keeps_the_rear_pushing():
    """Middle axle at a face (α 90°): the paper's K(q) stops the rear group, an α limit not.

    By default (alpha_max = π/2) the proposed and traction references are the paper's K(q)
    unchanged, as oracle's; with a limit (60° here) they clip α to ±alpha_max first
    (docs/kinematics.md 6b); the odometry K is never clipped.
    """
    face = BodyConfiguration(0.0, 0.0, 0.0, math.pi / 2, 0.0)
    twist = [0.25, 0.0, 0.0]
    limited = Kinematics(PROTO.vehicle, alpha_max_rad=math.pi / 3)
    oracle, _ = PROTO.wheel_references(twist, face, ReferenceModel.ORACLE)
    proposed, _ = limited.wheel_references(twist, face, ReferenceModel.PROPOSED)
    traction, _ = limited.wheel_references(twist, face, ReferenceModel.TRACTION)
    flat, _ = PROTO.wheel_references(twist, FLAT, ReferenceModel.FIXED)
    assert abs(oracle[0]) < 0.05 * abs(flat[0])
    assert abs(proposed[0]) > 0.4 * abs(flat[0])
    np.testing.assert_array_equal(proposed, traction)
    assert PROTO.alpha_max_rad == math.pi / 2
    for model in (ReferenceModel.PROPOSED, ReferenceModel.TRACTION):
        np.testing.assert_array_equal(PROTO.wheel_references(twist, face, model)[0], oracle)
    np.testing.assert_array_equal(limited.inverse_for(face, ReferenceModel.PROPOSED).matrix,
                                  limited.inverse(face).matrix)
    with pytest.raises(ChugoError, match='alpha_max_rad'):
        Kinematics(PROTO.vehicle, alpha_max_rad=2.0)
