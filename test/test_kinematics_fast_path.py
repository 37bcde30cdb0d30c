"""K(q) and the estimator's pruned trail search give their vectorised oracles' numbers."""
from pathlib import Path

from hypothesis import given, settings, strategies as st
from kinematics_oracle import inverse_arrays
import numpy as np
import pytest

from chugo_vehicle.core.kinematics import BodyConfiguration, Kinematics
from chugo_vehicle.core.trail import Trail
from chugo_vehicle.core.vehicle import load_vehicle

REPO = Path(__file__).resolve().parent.parent
DESCRIPTIONS = [REPO / 'config' / 'vehicle.yaml', *sorted((REPO / 'test' / 'data').rglob(
    '*.yaml'))]


def _kinematics():
    out = []
    for path in DESCRIPTIONS:
        try:
            out.append(Kinematics(load_vehicle(path)))
        except Exception:       # noqa: B902 - not every yaml under test/data is a vehicle
            continue
    return out


@pytest.mark.parametrize('min_cos', [0.2, 0.05])
def test_inverse_is_bit_identical_to_the_vectorised_oracle(min_cos):
    """inverse(q) and inverse_batch equal the oracle's vectorised K(q) row for row, exactly."""
    rng = np.random.default_rng(3)
    batch = np.column_stack([rng.uniform(-1.0, 1.0, (400, 2)),
                             rng.uniform(-1.6, 1.6, (400, 3))])
    batch[:10] = 0.0
    batch[10:20, 2] = np.pi / 2
    for base in _kinematics():
        kin = Kinematics(base.vehicle, min_cos=min_cos)
        matrices, ratios, min_abs = inverse_arrays(kin, batch)
        near = min_abs < min_cos
        batch_k, batch_near, batch_min = kin.inverse_batch(batch)
        assert np.array_equal(batch_k, matrices)
        assert np.array_equal(batch_near, near) and np.array_equal(batch_min, min_abs)
        for i, row in enumerate(batch):
            q = BodyConfiguration.from_sequence(row)
            # Before inverse(q): group_ratios computes them itself (no K, no memo).
            assert list(kin.group_ratios(q).values()) == list(ratios[i])
            single = kin.inverse(q)
            assert np.array_equal(single.matrix, matrices[i])
            assert list(single.group_ratios.values()) == list(ratios[i])
            assert single.near_singular == bool(near[i])
            assert single.min_abs_cos == float(min_abs[i])


def test_repeated_inverse_is_shared_and_read_only():
    """Asking twice for the same q returns the same read-only result."""
    kin = _kinematics()[0]
    q = BodyConfiguration(0.1, 0.2, 0.0, 0.3, 0.4)
    first = kin.inverse(q)
    assert kin.inverse(q) is first
    assert not first.matrix.flags.writeable


def _full_search(trail, pts, sigma_max=None):
    """Return the projection over every segment (up to sigma_max), as the (m, k, 2) formula."""
    n = len(trail.points) - 1
    if sigma_max is not None:
        n = max(1, int(np.searchsorted(trail.arc, sigma_max, side='right')))
    a, d = trail.points[:-1][:n], np.diff(trail.points, axis=0)[:n]
    length2 = np.maximum(np.einsum('ij,ij->i', d, d), 1e-18)
    rel = pts[:, None, :] - a[None, :, :]
    u = np.clip(np.einsum('mkj,kj->mk', rel, d) / length2, 0.0, 1.0)
    nearest = a[None, :, :] + u[..., None] * d[None, :, :]
    dist = np.hypot(*(pts[:, None, :] - nearest).transpose(2, 0, 1))
    best = np.argmin(dist, axis=1)
    rows = np.arange(len(pts))
    return dist[rows, best], trail.arc[best] + u[rows, best] * np.sqrt(length2[best])


def _assert_same(got, want):
    assert got[0].shape == want[0].shape and got[1].shape == want[1].shape
    assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])


def test_pruned_projection_equals_the_full_search():
    """The trail projection with far segments pruned gives the full search's answer."""
    rng = np.random.default_rng(5)
    steps = rng.normal([0.003, 0.0], [0.0005, 0.002], (400, 2))
    trail = Trail(np.cumsum(steps, axis=0))
    for _ in range(50):
        # The spread changes from call to call: the first guess of the pruning limit (the
        # last call's worst distance) is sometimes too small, and the second pass is tested.
        pts = trail.points[rng.integers(0, 400)] + rng.normal(
            0.0, rng.choice([0.0005, 0.005, 0.02, 0.1]), (31, 2))
        sigma_max = float(rng.uniform(0.2, trail.length))
        _assert_same(trail.project(pts, sigma_max=sigma_max),
                     _full_search(trail, pts, sigma_max))
        one = pts[:1]
        _assert_same(trail.project(one, sigma_max=sigma_max),
                     _full_search(trail, one, sigma_max))
        _assert_same(trail.project(one[0]), _full_search(trail, one))


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), spread=st.sampled_from([0.0, 1e-4, 0.01, 0.3]),
       points=st.sampled_from([1, 2, 8, 32]), turn=st.floats(0.0, 0.2))
def test_projection_equals_the_full_search_on_curled_trails(seed, spread, points, turn):
    """Exact on trails that turn back on themselves, with ties, repeats and far points."""
    rng = np.random.default_rng(seed)
    heading = np.cumsum(rng.normal(turn, 0.05, 120))
    steps = 0.003 * np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    steps[rng.integers(0, 120, 5)] = 0.0            # repeated points (zero-length segments)
    trail = Trail(np.cumsum(steps, axis=0))
    for _ in range(4):
        base = trail.points[rng.integers(0, len(trail.points), points)]
        pts = base + rng.normal(0.0, spread, (points, 2))
        pts[0] = trail.points[rng.integers(0, len(trail.points))]   # on a vertex: ties
        for sigma_max in (None, float(rng.uniform(0.0, trail.length))):
            _assert_same(trail.project(pts, sigma_max=sigma_max),
                         _full_search(trail, pts, sigma_max))


def test_appended_trail_and_its_float_lookups_match_the_array_forms():
    """Points appended one by one give the trail built at once; at_xz and at_shifted give at's."""
    rng = np.random.default_rng(11)
    points = np.cumsum(rng.normal([0.003, 0.001], [0.001, 0.002], (300, 2)), axis=0)
    points[40] = points[39]                     # a zero-length segment
    whole = Trail(points)
    grown = Trail(points[:2])
    for p in points[2:]:
        grown.append((float(p[0]), float(p[1])))
        grown.at_xz(0.5 * grown.length)          # lookups between appends keep their lists
    assert np.array_equal(grown.arc, whole.arc) and np.array_equal(grown.points, whole.points)
    assert np.array_equal(grown.seg_len, whole.seg_len)
    for trail in (whole, grown):
        shift = trail.prune_before(0.1)
        assert shift > 0.0
        sigma = np.concatenate([rng.uniform(-0.1, trail.length + 0.1, 200), trail.arc,
                                [0.0, trail.length]])
        want = trail.at(sigma)
        got = np.array([trail.at_xz(float(s)) for s in sigma])
        assert np.array_equal(got, want)
        assert np.array_equal(trail.at_shifted(sigma, 0.01, -0.02),
                              np.stack([want[:, 0] + 0.01, want[:, 1] - 0.02], axis=-1))
        pts = trail.points[::7] + rng.normal(0.0, 0.005, (len(trail.points[::7]), 2))
        _assert_same(trail.project(pts), _full_search(trail, pts))
