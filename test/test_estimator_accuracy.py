"""The rear-link anchor of the front axle's record (docs/estimator.md, item 10), pinned.

Exact two-link scenes (as test_estimator.py's, deterministic) and closed-loop ``proposed``
runs of the in-process core engine on a slope that is not the evaluation's (0.06 m, seeds
10–12: where the setting was chosen), each with a margin against what was measured.
"""
from __future__ import annotations

import numpy as np
import pytest
from test_estimator import _run

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.estimator import ConfigurationEstimator, EstimatorSettings
from chugo_vehicle.eval.episode import EpisodeSpec, run_episode

GROUP_KEYS = ('alpha_rear', 'alpha_middle', 'alpha_front')


def _rms(prototype, kind, anchor, seeds=range(4)):
    runs = [_run(prototype, kind, slip=1.15, noise=0.003, tau=0.02, seed=s,
                 rear_anchor=anchor)[0] for s in seeds]
    return np.mean([np.sqrt((e ** 2).mean(axis=0)) for e in runs], axis=0)


@pytest.mark.parametrize('kind', ['step', 'slope'])
def test_rear_anchor_lowers_the_error_in_the_exact_scene(prototype, kind):
    # No slip, no noise: the squared error of every group falls (measured, step / slope:
    # rear −16 % / −5 %, middle −9 % / −4 %, front −32 % / −3 %).
    with_anchor = (_run(prototype, kind)[0] ** 2).sum(axis=0)
    without = (_run(prototype, kind, rear_anchor=0.0)[0] ** 2).sum(axis=0)
    limit = 0.95 if kind == 'step' else 1.0
    assert np.all(with_anchor < limit * without), (with_anchor, without)


@pytest.mark.parametrize('kind', ['step', 'slope'])
def test_rear_anchor_lowers_middle_and_front_error_under_slip_and_noise(prototype, kind):
    # 15 % slip on every group, 3 mrad angle noise through the bridge's 20 ms filter, four
    # noise draws. Measured mean RMS [deg] without → with (r / m / f): step 6.3 / 10.4 / 6.1
    # → 5.7 / 8.8 / 4.7, slope 5.5 / 6.1 / 5.5 → 5.5 / 5.6 / 5.3.
    with_anchor, without = _rms(prototype, kind, 0.25), _rms(prototype, kind, 0.0)
    assert with_anchor[1] < 0.97 * without[1], (with_anchor, without)
    assert with_anchor[2] < 0.99 * without[2], (with_anchor, without)
    assert with_anchor[0] < 1.05 * without[0], (with_anchor, without)


def test_closed_loop_slope_error_stays_low_on_a_tuning_slope():
    # proposed, calibrated profile, slope 0.06 m (not the evaluation's 0.09 m), seeds 10–12.
    # Measured mean RMS [deg] (r / m / f) at the profile with resisting rollers (μs 1.19):
    # 2.44 / 3.28 / 4.29 (seeds 13–15: 2.52 / 3.61 / 4.33; single runs up to
    # 3.07 / 3.86 / 4.61); the bounds leave ≈ 25 % margin over the 3-seed mean.
    rows = []
    for seed in (10, 11, 12):
        result = run_episode(EpisodeSpec('slope', 'proposed', 'calibrated', seed,
                                         height_m=0.06), engine='core')
        assert result.outcome == 'success', result.reason
        error = result.extra['configuration_error']
        rows.append([error[k]['rms_deg'] for k in GROUP_KEYS])
    mean = np.mean(rows, axis=0)
    assert np.all(mean < [3.1, 4.2, 5.4]), mean


@pytest.mark.parametrize('value', [-0.1, 1.5, float('nan')])
def test_bad_rear_anchor_raises_the_package_error(prototype, value):
    with pytest.raises(ChugoError, match='rear_anchor'):
        ConfigurationEstimator(prototype, EstimatorSettings(rear_anchor=value))
