"""Tests of the evaluation measures against hand-computed values."""
import numpy as np
import pytest

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.metrics import (disturbance_ratio, evaluate, ratio_over_time,
                                        RunSeries, slip_ratio)


def _run(prototype, omega_push, ref_push, speed, **extra):
    """Build a RunSeries for the prototype from forward-positive wheel speeds."""
    names = prototype.wheel_names
    signs = np.array([w.sign for w in prototype.wheels])
    n_samples = len(speed)
    omega = np.broadcast_to(omega_push, (n_samples, len(names))) * signs
    ref = np.broadcast_to(ref_push, (n_samples, len(names))) * signs
    return RunSeries(
        t=np.arange(n_samples) * 0.01, wheel_names=names,
        groups={w.name: w.group for w in prototype.wheels},
        drives_x=[w.drives_x for w in prototype.wheels], signs=signs,
        wheel_radius_m=prototype.wheel_radius_m, omega=omega, omega_ref=ref,
        effort=extra.pop('effort', np.zeros((n_samples, len(names)))),
        reference_speed=np.asarray(speed, dtype=float), **extra)


def test_equations_20_and_21():
    """ŝ = (rω − v)/(rω) and d̂ = (ω_ref − ω)/ω, NaN at ω = 0."""
    assert slip_ratio(np.array([4.0]), 0.25, 0.066)[0] == pytest.approx((0.264 - 0.25) / 0.264)
    assert disturbance_ratio(np.array([4.2]), np.array([4.0]))[0] == pytest.approx(0.05)
    assert np.isnan(slip_ratio(np.array([0.0]), 0.25, 0.066)[0])


def test_tables_by_group_exclude_lateral_wheels(prototype):
    """Front/middle/rear figures come from wheels 5,7 / 4 / 1,3; wheels 2 and 6 are left out."""
    # forward-positive speeds: rear 4.0, lateral 0, middle 3.9, front 4.4 rad/s
    omega = np.array([4.0, 0.0, 4.0, 3.9, 4.4, 0.0, 4.4])
    ref = np.array([4.2, 0.0, 4.2, 3.9, 4.4, 0.0, 4.4 * 1.1])
    run = _run(prototype, omega, ref, np.full(50, 0.25))
    result = evaluate(run)
    r = 0.066
    assert result.slip.groups['rear'] == pytest.approx(100 * (4.0 * r - 0.25) / (4.0 * r))
    assert result.slip.groups['middle'] == pytest.approx(100 * (3.9 * r - 0.25) / (3.9 * r))
    assert result.disturbance.groups['rear'] == pytest.approx(5.0)
    assert result.disturbance.groups['middle'] == pytest.approx(0.0)
    # wheel 7's reference is 10 % high, wheel 5's exact: the group mean is 5 %
    assert result.disturbance.wheels['wheel_7'] == pytest.approx(10.0)
    assert result.disturbance.groups['front'] == pytest.approx(5.0)
    assert result.disturbance.groups['average'] == pytest.approx((5.0 + 0.0 + 5.0) / 3)
    assert 'wheel_2' not in result.slip.wheels and 'wheel_6' not in result.disturbance.wheels


def test_slow_samples_are_not_counted(prototype):
    """Samples below the speed threshold (start, stall) do not enter the means."""
    speed = np.full(100, 0.25)
    omega = np.tile(np.array([4.0, 0, 4.0, 4.0, 4.0, 0, 4.0]), (100, 1))
    omega[:40] = 0.1          # standing still: a huge ratio if it were counted
    run = _run(prototype, omega, omega, speed)
    result = evaluate(run)
    assert result.slip.samples['wheel_4'] == 60
    assert result.slip.groups['middle'] == pytest.approx(100 * (0.264 - 0.25) / 0.264)


def test_saturation_contact_and_peak(prototype):
    """Time at the torque limit, the longest contact loss per group and the peak torque."""
    n = 100
    effort = np.zeros((n, 7))
    effort[10:30, 3] = 2.0               # at the limit for 20 % of the samples
    effort[50, 0] = -1.5
    force = np.full((n, 7), 20.0)
    force[20:60, 3] = 0.0                # middle wheel airborne from 0.20 s until 0.60 s (Fig. 6)
    omega = np.array([4.0, 0, 4.0, 4.0, 4.0, 0, 4.0])
    run = _run(prototype, omega, omega, np.full(n, 0.25), effort=effort,
               normal_force=force, torque_limit_nm=2.0)
    result = evaluate(run)
    assert result.saturated_fraction == pytest.approx(0.2)
    assert result.peak_torque_nm == pytest.approx(2.0)
    assert result.contact_loss_s['middle'] == pytest.approx(0.40)
    assert result.contact_loss_s['front'] == 0.0
    assert result.kept_contact is False
    json_ready = result.as_dict()
    assert json_ready['contact_loss_s']['middle'] == pytest.approx(0.40)


def test_ratio_over_time_groups(prototype):
    """The plot series holds one value per sample and group, NaN when standing still."""
    omega = np.tile(np.array([4.0, 0, 4.0, 4.0, 4.0, 0, 4.0]), (10, 1))
    omega[0] = 0.0
    run = _run(prototype, omega, omega, np.full(10, 0.25))
    t, series = ratio_over_time(run, 'slip')
    assert len(t) == 10 and np.isnan(series['front'][0])
    assert series['front'][5] == pytest.approx(100 * (0.264 - 0.25) / 0.264)
    with pytest.raises(ChugoError):
        ratio_over_time(run, 'grip')


def test_shape_errors_are_reported(prototype):
    """A wrongly shaped array names itself."""
    run = _run(prototype, np.ones(7), np.ones(7), np.full(5, 0.2))
    bad = RunSeries(**{**run.__dict__, 'omega_ref': np.ones((4, 7))})
    with pytest.raises(ChugoError, match='omega_ref'):
        evaluate(bad)
