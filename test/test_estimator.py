"""The online configuration estimator and odometry against exact two-link scenes (no ROS)."""
from __future__ import annotations

import math

from estimator_scenes import axle_path_slope, axle_path_step, Scene
import numpy as np
import pytest

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.estimator import ConfigurationEstimator, EstimatorSettings
from chugo_vehicle.core.kinematics import BodyConfiguration, ReferenceModel
from chugo_vehicle.core.odometry import ConfigurationOdometry
from chugo_vehicle.core.sensors import AngleFilter

GROUPS = ('rear', 'middle', 'front')


def _omega(prototype, speeds):
    r = prototype.wheel_radius_m
    return np.array([speeds[GROUPS.index(w.group)] / (r * w.sign * w.drive[0])
                     if w.drives_x else 0.0 for w in prototype.wheels])


def _scene(prototype, kind):
    r = prototype.wheel_radius_m
    path = axle_path_step(0.09, r) if kind == 'step' else \
        axle_path_slope(math.radians(45.0), 0.09, r)
    return Scene(path, 0.4, 0.195, r)


def _run(prototype, kind, slip=1.0, noise=0.0, tau=0.0, seed=0, **settings):
    rng = np.random.default_rng(seed)
    # The estimator undoes half the filter's lag, as config/controller.yaml sets it.
    settings.setdefault('input_lag_s', tau / 2.0)
    est = ConfigurationEstimator(prototype, EstimatorSettings(**settings))
    slip = np.broadcast_to(np.asarray(slip, dtype=float), (3,))
    filters = [AngleFilter(tau), AngleFilter(tau)]
    err, truth, got = [], [], []
    for t, ta, tb, alphas, speeds in _scene(prototype, kind).run(-0.2, 1.2, 0.25, 0.01):
        a = filters[0].update(t, ta + rng.normal(0.0, noise))[0]
        b = filters[1].update(t, tb + rng.normal(0.0, noise))[0]
        q = est.update(t, a, b, _omega(prototype, speeds * slip)).q
        got.append(q.as_array()[2:])
        truth.append(alphas)
        err.append(np.abs(q.as_array()[2:] - alphas))
    return np.degrees(np.array(err)), np.degrees(np.array(truth)), np.degrees(np.array(got))


@pytest.mark.parametrize('kind', ['step', 'slope'])
def test_contact_angles_track_the_exact_scene(prototype, kind):
    err, truth, got = _run(prototype, kind)
    # The error sits at the transitions (a 1 cm chord against a kink): median ~0, mean small.
    assert np.all(err.mean(axis=0) < 5.0), err.mean(axis=0)
    assert np.all(np.median(err, axis=0) < 1.0), np.median(err, axis=0)
    assert np.all(np.percentile(err, 90, axis=0) < 10.0), np.percentile(err, 90, axis=0)
    # Every group sees its transition: the step face (90°) or the 45° slope.
    peak = 60.0 if kind == 'step' else 35.0
    assert np.all(got.max(axis=0) > peak) and np.all(truth.max(axis=0) > peak)


def test_robust_to_slip_and_sensor_noise(prototype):
    # 15 % wheel slip, 3 mrad angle noise through the sensor_bridge's 20 ms filter.
    err, _, _ = _run(prototype, 'step', slip=1.15, noise=0.003, tau=0.02)
    assert np.all(err.mean(axis=0) < 6.0), err.mean(axis=0)
    assert np.all(np.median(err, axis=0) < 5.0), np.median(err, axis=0)


def test_slowest_rear_link_group_rejects_climb_slip_the_median_reads(prototype):
    # Rear and front groups spin 30 % faster than their axles (driving up the slope), the
    # middle group grips: the median of three reads the slip, the slower rear-link group not.
    slip = [1.3, 1.0, 1.3]
    slowest, _, _ = _run(prototype, 'slope', slip=slip, speed_rule='slowest')
    median, _, _ = _run(prototype, 'slope', slip=slip, speed_rule='median')
    exact, _, _ = _run(prototype, 'slope')
    assert slowest.mean() < 0.7 * median.mean(), (slowest.mean(), median.mean())
    assert slowest.mean() < exact.mean() + 0.5, (slowest.mean(), exact.mean())


def test_input_lag_compensation_inverts_the_bridge_filter(prototype):
    # A ramp in θa and θb through the bridge's 20 ms filter: undoing τ gives the raw angles
    # back (the filter's exact inverse), undoing nothing leaves the filter's lag of τ·rate.
    tau, rate = 0.02, 0.5
    filters = [AngleFilter(tau), AngleFilter(tau)]
    full = ConfigurationEstimator(prototype, EstimatorSettings(input_lag_s=tau))
    none = ConfigurationEstimator(prototype)
    omega = _omega(prototype, [0.2, 0.2, 0.2])
    for k in range(60):
        t = 0.01 * k
        a, b = (f.update(t, rate * t)[0] for f in filters)
        q_full = full.update(t, a, b, omega).q
        q_none = none.update(t, a, b, omega).q
    assert q_full.theta_a == pytest.approx(rate * t, abs=1e-9)
    assert q_full.theta_b == pytest.approx(rate * t, abs=1e-9)
    assert rate * t - q_none.theta_a == pytest.approx(tau * rate, rel=0.05)


@pytest.mark.parametrize('settings', [{'speed_rule': 'fastest'}, {'input_lag_s': -0.01},
                                      {'input_lag_s': math.nan}])
def test_bad_settings_raise_the_package_error(prototype, settings):
    with pytest.raises(ChugoError):
        ConfigurationEstimator(prototype, EstimatorSettings(**settings))


def test_uniform_slope_from_the_first_sample(prototype):
    est = ConfigurationEstimator(prototype)
    slope = math.radians(30.0)
    for k in range(100):
        q = est.update(0.01 * k, 0.0, slope, _omega(prototype, [0.2, 0.2, 0.2])).q
    np.testing.assert_allclose([q.alpha_rear, q.alpha_middle, q.alpha_front], [slope] * 3,
                               atol=math.radians(0.5))


def test_standing_still_and_reversing_stay_finite(prototype):
    est = ConfigurationEstimator(prototype)
    for k in range(50):
        est.update(0.01 * k, 0.0, 0.0, np.zeros(7))
    for k in range(50, 150):
        q = est.update(0.01 * k, 0.0, 0.0, _omega(prototype, [-0.3, -0.3, -0.3])).q
        assert q.is_finite()
    assert abs(q.alpha_middle) < math.radians(2.0)


@pytest.mark.parametrize('args', [
    (0.0, math.nan, 0.0, np.zeros(7)),
    (0.0, 0.0, 0.0, np.zeros(6)),
    (0.0, 0.0, 0.0, [math.inf] + [0.0] * 6),
])
def test_bad_input_raises_the_package_error(prototype, args):
    with pytest.raises(ChugoError):
        ConfigurationEstimator(prototype).update(*args)


def test_configuration_aware_odometry_beats_flat_odometry_on_the_step(prototype):
    scene = _scene(prototype, 'step')
    est = ConfigurationEstimator(prototype)      # exact angles: no input lag to undo
    aware = ConfigurationOdometry(prototype)
    flat = ConfigurationOdometry(prototype, ReferenceModel.FIXED)
    start = None
    for t, ta, tb, alphas, speeds in scene.run(-0.2, 1.0, 0.25, 0.01):
        omega = _omega(prototype, speeds)
        q = est.update(t, ta, tb, omega).q
        a = aware.update(t, omega, q)
        f = flat.update(t, omega, q)
        pose = scene.at(scene.pose(np.interp(-0.2, scene.path[:, 0], scene.arc)
                                   + 0.25 * t)[3][1])
        start = pose if start is None else start
    true_dx, true_dz = pose - start
    assert true_dz == pytest.approx(0.09, abs=1e-3)          # the middle axle climbed
    assert a.z_m == pytest.approx(true_dz, abs=0.015)
    assert abs(a.x_m - true_dx) < 0.5 * abs(f.x_m - true_dx)
    assert f.z_m == 0.0
    assert np.all(np.linalg.eigvalsh(a.pose_covariance) >= -1e-12)
    assert a.pose_covariance[0, 0] > 0.0


def test_odometry_twist_matches_the_kinematics_on_flat_ground(prototype):
    from chugo_vehicle.core.kinematics import Kinematics
    kin = Kinematics(prototype)
    odo = ConfigurationOdometry(prototype)
    twist = [0.2, -0.1, 0.3]
    omega, _ = kin.wheel_references(twist)
    for k in range(101):
        state = odo.update(0.01 * k, omega, BodyConfiguration())
    np.testing.assert_allclose(state.twist, twist, atol=1e-12)
    assert state.yaw_rad == pytest.approx(0.3, abs=1e-9)     # 1 s at 0.3 rad/s
    assert state.twist_covariance[0, 0] > 0.0


@pytest.mark.parametrize('kind', ['step', 'slope'])
def test_corner_rule_removes_the_chord_error_at_upward_corners(prototype, kind):
    # Exact scene: at the foot of the ramp / the step face the axle path has a corner, and
    # a chord across it reads an angle in between; the corner rule picks the axle's side.
    # (Without the rear-link anchor, as the rule was measured: the anchor moves the rear's
    # error both ways, test_estimator_accuracy.py.)
    with_rule = _run(prototype, kind, rear_anchor=0.0)[0]
    without = _run(prototype, kind, corner_rad=0.0, rear_anchor=0.0)[0]
    sq_with, sq_without = (with_rule ** 2).sum(axis=0), (without ** 2).sum(axis=0)
    # Squared error, measured (step / slope): middle −29 % / −64 %, front −9 % / −25 %;
    # the rear does not use the rule (corner_rear) and moves by +11 % / +9 % through the
    # middle axle's odometry, whose group ratios use the other α's.
    assert sq_with[1] < 0.8 * sq_without[1], (sq_with, sq_without)
    assert sq_with[2] < 0.95 * sq_without[2], (sq_with, sq_without)
    assert sq_with[0] < 1.25 * sq_without[0], (sq_with, sq_without)


def test_front_averaging_thins_the_trail_noise(prototype):
    # Sensor noise only (no slip): averaging three front-axle positions per trail point
    # lowers the error on the slope's straight parts, over several noise draws.
    def error(average):
        runs = [_run(prototype, 'slope', noise=0.003, seed=s, front_average=average,
                     corner_rad=0.0)[0] for s in range(4)]
        return np.mean([np.sqrt((e ** 2).mean(axis=0)) for e in runs], axis=0)
    assert error(3)[:2].mean() < error(1)[:2].mean(), (error(3), error(1))


@pytest.mark.parametrize('settings', [{'front_average': 0}, {'front_average': 1.5},
                                      {'front_alpha_average': -1},
                                      {'corner_rad': -0.1}, {'corner_margin_m': math.nan}])
def test_bad_corner_and_averaging_settings_raise(prototype, settings):
    with pytest.raises(ChugoError):
        ConfigurationEstimator(prototype, EstimatorSettings(**settings))


def _stuck_at_face(prototype, **settings):
    """α_middle [deg] while the middle axle stands at a 0.09 m step's face, wheels spinning.

    The exact step scene up to the middle axle's foot of the face (the front group is up,
    the trail holds the face), then 2 s standing there: every group's encoders read
    0.25 m/s, except 3 samples in every 20 at −0.05 m/s (the wheel bouncing off the face).
    """
    r = prototype.wheel_radius_m
    scene = Scene(axle_path_step(0.09, r), 0.4, 0.195, r)
    stop = scene.arc[int(np.argmax(scene.path[:, 0] >= 0.5 - r - 1e-9))]
    est = ConfigurationEstimator(prototype, EstimatorSettings(**settings))
    t = 0.0
    for sigma in np.arange(scene.arc[0] + 0.3, stop, 0.0025):
        theta_a, theta_b, _, _ = scene.pose(sigma)
        est.update(t, theta_a, theta_b, _omega(prototype, np.full(3, 0.25)))
        t += 0.01
    theta_a, theta_b, _, _ = scene.pose(stop)
    got = []
    for k in range(200):
        speed = -0.05 if k % 20 in (5, 6, 7) else 0.25
        got.append(est.update(t, theta_a, theta_b, _omega(prototype, np.full(3, speed))).q
                   .as_array()[3])
        t += 0.01
    return np.degrees(np.array(got))


def test_a_bounce_at_the_face_does_not_turn_the_middle_chord_onto_the_floor(prototype):
    # True α_middle is 90° (pressed against the face); the references clip at 60°.
    # Measured: reverse_m 0 (the sign of each update's speed) drops to 2.4° on the bounces,
    # mean clipped error 8.5°; reverse_m 5 mm stays at 69–73°, clipped error 0.
    clip = 60.0
    old = _stuck_at_face(prototype, reverse_m=0.0)
    new = _stuck_at_face(prototype)
    assert old.min() < 20.0, old.min()                # the old rule reads the floor
    assert new.min() > 55.0, new.min()
    old_err = np.abs(np.minimum(old, clip) - clip).mean()
    new_err = np.abs(np.minimum(new, clip) - clip).mean()
    assert new_err < 0.2 * old_err and new_err < 1.0, (new_err, old_err)


def test_reversal_hysteresis_still_follows_a_real_reversal(prototype):
    # Driving backward for good flips the direction after reverse_m of travel.
    est = ConfigurationEstimator(prototype, EstimatorSettings(reverse_m=0.005))
    assert est._direction(0.001) is True
    assert est._direction(-0.003) is True
    assert est._direction(-0.003) is False            # 6 mm back > 5 mm
    assert est._direction(0.004) is False
    assert est._direction(0.002) is True


@pytest.mark.parametrize('value', [-0.001, float('nan'), float('inf')])
def test_bad_reverse_m_raises_the_package_error(prototype, value):
    with pytest.raises(ChugoError, match='reverse_m'):
        ConfigurationEstimator(prototype, EstimatorSettings(reverse_m=value))


def test_trail_line_fit_reads_a_straight_stretch_and_sees_a_bend():
    from chugo_vehicle.core.trail import Trail
    s = np.arange(0.0, 0.3, 0.003)
    for phi in (0.0, math.radians(45.0), math.pi / 2, math.pi):
        trail = Trail(np.stack([s * math.cos(phi), s * math.sin(phi)], axis=-1))
        got, rms = trail.line_fit(0.05, 0.2)
        assert math.isclose(math.remainder(got - phi, 2 * math.pi), 0.0, abs_tol=1e-9)
        assert rms < 1e-12
    # Floor, then a 45° ramp from x = 0.15 m: a fit across the corner is not straight.
    x = np.arange(0.0, 0.3, 0.003)
    trail = Trail(np.stack([x, np.maximum(x - 0.15, 0.0)], axis=-1))
    assert trail.line_fit(0.0, 0.14)[1] < 1e-12
    assert trail.line_fit(0.05, 0.2)[1] > 0.003
    # The axle's position past the last point joins the fit.
    phi, _ = trail.line_fit(trail.length - 0.01, trail.length, end=(0.31, 0.16))
    assert math.isclose(phi, math.radians(45.0), abs_tol=1e-9)


@pytest.mark.parametrize('settings', [{'straight_middle_m': -0.1},
                                      {'straight_front_m': math.nan},
                                      {'straight_tol_m': -0.001}, {'straight_steps': 0},
                                      {'straight_steps': 1.5}])
def test_bad_straight_chord_settings_raise(prototype, settings):
    with pytest.raises(ChugoError):
        ConfigurationEstimator(prototype, EstimatorSettings(**settings))


#: The adaptive chord as bench/estimator_accuracy.py's "chord" variant sets it.
CHORD = {'straight_middle_m': 0.1, 'straight_tol_m': 0.001}


def test_adaptive_chord_thins_the_middle_groups_noise_where_the_trail_is_straight(prototype):
    # Sensor noise only (3 mrad, the bridge's filter): a 20 mm chord reads the trail's
    # ≈ 1 mm height noise as degrees; a line over up to 100 mm where the trail is straight
    # reads a fraction of it. Measured middle RMS over four draws: 2.3–2.9° → 1.6–1.9°.
    for seed in range(4):
        fixed = _run(prototype, 'slope', noise=0.003, tau=0.02, seed=seed,
                     straight_middle_m=0.0)[0]
        adaptive = _run(prototype, 'slope', noise=0.003, tau=0.02, seed=seed, **CHORD)[0]
        rms_fixed = np.sqrt((fixed[:, 1] ** 2).mean())
        rms_adaptive = np.sqrt((adaptive[:, 1] ** 2).mean())
        assert rms_adaptive < 0.85 * rms_fixed, (seed, rms_adaptive, rms_fixed)


@pytest.mark.parametrize('kind', ['step', 'slope'])
def test_adaptive_chord_leaves_the_corners_to_the_chord(prototype, kind):
    # Exact scenes: where the trail bends (the ramp's foot and top, the step face) no long
    # fit is straight, so the middle group's error there is the chord's (and the corner
    # rule's). Measured squared error (step / slope): middle −5 % / −7 %.
    fixed = _run(prototype, kind, straight_middle_m=0.0)[0]
    adaptive = _run(prototype, kind, **CHORD)[0]
    assert (adaptive[:, 1] ** 2).sum() <= (fixed[:, 1] ** 2).sum()


def test_front_corner_candidate_takes_the_ramp_sooner_in_the_exact_scene(prototype):
    # front_corner_m (off by default, docs/estimator.md "The front's corner"): once the
    # front corner rule fires, α is the chord from the corner to the axle, not the newer
    # half of the last chord. Measured two samples after the foot: 28.1° off, 38.9° on.
    off = _run(prototype, 'slope')
    on = _run(prototype, 'slope', front_corner_m=0.004)
    assert np.array_equal(off[1], on[1])
    foot = int(np.argmax(off[1][:, 2] > 20.0))
    assert on[2][foot + 2, 2] > off[2][foot + 2, 2] + 5.0, (off[2][foot:foot + 4, 2],
                                                            on[2][foot:foot + 4, 2])
    assert np.abs(on[2][:foot - 2, 2]).max() < 5.0       # no corner on the flat before it
    with pytest.raises(ChugoError, match='front_corner_m'):
        ConfigurationEstimator(prototype, EstimatorSettings(front_corner_m=-0.001))
