"""Statistics over runs and the calibration's choice: known answers and seeded determinism."""
import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from chugo_vehicle.eval.calibration import choose_friction, KINETIC_RATIO, yaml_snippet
from chugo_vehicle.eval.stats import (crossing_50, height_50, isotonic_decreasing, mean_ci,
                                      paired_ratio_ci, success_curve, wilson_interval)

values = st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=2, max_size=20)


def test_mean_ci_known_values_and_missing_runs():
    mean, ci, n = mean_ci([1.0, 2.0, None, 3.0, float('nan'), 4.0])
    assert (mean, n) == (2.5, 4)
    assert 1.0 <= ci[0] < 2.5 < ci[1] <= 4.0
    assert mean_ci([]) == (None, None, 0)
    assert mean_ci([None]) == (None, None, 0)
    assert mean_ci([7.0]) == (7.0, [7.0, 7.0], 1)
    assert mean_ci([3.0] * 8) == (3.0, [3.0, 3.0], 8)


def test_mean_ci_covers_the_true_mean_at_about_95_percent():
    rng = np.random.default_rng(1)
    hits = 0
    for trial in range(200):
        sample = rng.normal(10.0, 2.0, size=30)
        _, (lo, hi), _ = mean_ci(sample, n_boot=500, seed=trial)
        hits += lo <= 10.0 <= hi
    # percentile bootstrap at n = 30 covers a little under 95 %; 200 trials: sd 1.5 %
    assert 0.88 <= hits / 200 <= 0.99


@given(values)
@settings(max_examples=50, deadline=None)
def test_mean_ci_is_seeded_and_brackets_the_mean(sample):
    mean, ci, n = mean_ci(sample)
    assert mean_ci(sample) == (mean, ci, n)
    assert n == len(sample)
    tol = 1e-9 * (1 + abs(mean))
    assert min(sample) - tol <= ci[0] <= mean + tol and mean - tol <= ci[1] <= max(sample) + tol


def test_paired_ratio_known_answer_and_pairing():
    fixed = {0: 10.0, 1: 20.0, 2: 30.0, 3: 40.0}
    proposed = {0: 5.0, 1: 10.0, 2: 15.0, 3: 20.0, 9: 1000.0}   # seed 9 has no pair
    ratio, ci, pairs = paired_ratio_ci(proposed, fixed)
    assert pairs == 4
    assert ratio == pytest.approx(0.5)
    # every seed pair has ratio exactly 0.5, so every resample does: a zero-width interval
    assert ci == pytest.approx([0.5, 0.5])
    ratio, ci, pairs = paired_ratio_ci({0: 1.0, 1: None}, {0: 2.0, 1: 3.0})
    assert (ratio, pairs) == (0.5, 1)
    assert paired_ratio_ci({0: 1.0}, {1: 1.0}) == (None, None, 0)
    assert paired_ratio_ci({0: 1.0}, {0: 0.0})[0] is None


def test_pairing_removes_a_shared_seed_effect():
    """A seed effect common to both controllers widens an unpaired ratio, not the paired one."""
    rng = np.random.default_rng(3)
    seed_effect = rng.normal(0.0, 5.0, size=12)
    fixed = {k: 20.0 + seed_effect[k] + rng.normal(0, 0.2) for k in range(12)}
    proposed = {k: 16.0 + 0.8 * seed_effect[k] + rng.normal(0, 0.2) for k in range(12)}
    ratio, (lo, hi), _ = paired_ratio_ci(proposed, fixed)
    assert lo < ratio < hi < 1.0
    shuffled = dict(zip(range(12), np.roll(list(proposed.values()), 5)))
    _, (ulo, uhi), _ = paired_ratio_ci(shuffled, fixed)
    assert hi - lo < 0.5 * (uhi - ulo)


def test_wilson_interval_known_values():
    lo, hi = wilson_interval(8, 8)
    assert lo == pytest.approx(0.6756, abs=1e-4) and hi == 1.0
    lo, hi = wilson_interval(0, 8)
    assert lo == 0.0 and hi == pytest.approx(0.3244, abs=1e-4)
    lo, hi = wilson_interval(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-4) and hi == pytest.approx(0.7634, abs=1e-4)
    assert wilson_interval(0, 0) is None


def test_success_curve_and_isotonic_fit():
    curve = success_curve([(0.06, True), (0.06, True), (0.07, False), (0.07, True),
                           (0.0600000001, False)])
    assert curve == [[0.06, 2 / 3, 3], [0.07, 0.5, 2]]
    assert list(isotonic_decreasing([1.0, 0.5, 0.75, 0.0], [4, 4, 4, 4])) == \
        [1.0, 0.625, 0.625, 0.0]


def test_crossing_known_answers_and_censoring():
    assert crossing_50([[0.09, 1.0, 8], [0.10, 0.0, 8]]).height_m == pytest.approx(0.095)
    assert crossing_50([[0.06, 1.0, 4], [0.07, 0.75, 4], [0.08, 0.25, 4]]).height_m == \
        pytest.approx(0.075)
    above = crossing_50([[0.06, 1.0, 4], [0.07, 0.5, 4]])
    assert (above.status, above.height_m, above.bound_m) == ('above_grid', None, 0.07)
    below = crossing_50([[0.06, 0.25, 4], [0.07, 0.0, 4]])
    assert (below.status, below.bound_m) == ('below_grid', 0.06)
    assert crossing_50([]).status == 'empty'


def _trials(rates, n=8, start=0.06):
    out = []
    for i, rate in enumerate(rates):
        k = round(rate * n)
        out += [(round(start + 0.01 * i, 3), j < k) for j in range(n)]
    return out


def test_height_50_interval_and_determinism():
    trials = _trials([1.0, 1.0, 0.75, 0.25, 0.0, 0.0])
    fit = height_50(trials)
    assert fit['status'] == 'crossed'
    assert fit['height_50_m'] == pytest.approx(0.085)
    lo, hi = fit['ci95']
    assert 0.07 <= lo < 0.085 < hi <= 0.10
    assert fit == height_50(trials)
    assert height_50(trials, seed=1)['ci95'] != fit['ci95'] or fit['censored_fraction'] == 0


def test_height_50_all_success_and_all_fail_are_flagged():
    up = height_50(_trials([1.0, 1.0, 1.0]))
    assert up['height_50_m'] is None and up['status'] == 'above_grid'
    assert up['bound_m'] == 0.08 and up['censored_fraction'] == 1.0 and up['ci95'] is None
    down = height_50(_trials([0.0, 0.0]))
    assert down['status'] == 'below_grid' and down['bound_m'] == 0.06
    assert height_50([])['status'] == 'empty'


@given(st.lists(st.integers(0, 4), min_size=2, max_size=6))
@settings(max_examples=40, deadline=None)
def test_height_50_inside_its_bracket(successes):
    trials = []
    for i, k in enumerate(sorted(successes, reverse=True)):
        trials += [(0.06 + 0.01 * i, j < k) for j in range(4)]
    fit = height_50(trials, n_boot=200)
    heights = [p[0] for p in fit['curve']]
    if fit['status'] == 'crossed':
        assert heights[0] <= fit['height_50_m'] <= heights[-1]
        assert heights[0] <= fit['ci95'][0] <= fit['ci95'][1] <= heights[-1]
        assert all(math.isfinite(v) for v in fit['ci95'])


def _point(mu, h50=None, status='crossed', bound=None, rate_090=None):
    curve = [[0.09, rate_090, 8]] if rate_090 is not None else []
    return {'mu_static': mu, 'height_50_m': h50, 'status': status, 'bound_m': bound,
            'curve': curve}


def test_calibration_interpolates_a_continuous_limit():
    points = [_point(0.6, 0.080), _point(0.8, 0.090), _point(1.0, 0.100), _point(1.2, 0.110)]
    choice = choose_friction(points)
    assert choice['method'] == 'height_50'
    assert choice['mu_static'] == pytest.approx(0.92)
    assert choice['mu_kinetic'] == pytest.approx(KINETIC_RATIO * 0.92)
    assert 'mu_static: 0.92' in yaml_snippet(choice, 8, [0.06, 0.13])


def test_calibration_falls_back_when_the_limit_jumps():
    # the limit jumps from about r (~ 60 mm) to about 2r (> 130 mm) between 0.8 and 1.0
    points = [_point(0.6, None, 'below_grid', 0.06, rate_090=0.0),
              _point(0.8, 0.062, rate_090=0.25), _point(1.0, None, 'above_grid', 0.13, 1.0),
              _point(1.2, None, 'above_grid', 0.13, 1.0)]
    choice = choose_friction(points)
    assert choice['method'] == 'climbs_fallback'
    # rate at 0.09 m goes 0.25 -> 1.0 between 0.8 and 1.0: half the runs at 0.8 + 0.2/3
    assert choice['mu_static'] == pytest.approx(0.8 + 0.2 / 3, abs=1e-4)


def test_calibration_takes_a_measured_point_beside_a_jump():
    points = [_point(0.8, 0.095), _point(1.0, None, 'above_grid', 0.13)]
    assert choose_friction(points)['mu_static'] == 0.8


def test_calibration_reports_nothing_found():
    points = [_point(0.6, None, 'below_grid', 0.06, 0.0),
              _point(0.8, None, 'below_grid', 0.06, 0.125)]
    choice = choose_friction(points)
    assert choice['method'] == 'none' and choice['mu_static'] is None
    assert yaml_snippet(choice, 8, [0.06]).startswith('#')
