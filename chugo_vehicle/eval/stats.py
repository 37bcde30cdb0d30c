"""Statistics over repeated runs: bootstrap CIs, paired ratios, success curves (ROS-free).

Every interval here is a 95 % interval by default and every bootstrap is seeded, so the same
runs give the same report bit for bit (docs/evaluation.md, "Statistics over runs").

- :func:`mean_ci`: percentile bootstrap of a mean over runs.
- :func:`paired_ratio_ci`: mean(a)/mean(b) over runs paired by seed; the bootstrap resamples
  seed pairs, so a perturbation shared by both members of a pair cancels.
- :func:`wilson_interval`: success rate with the Wilson score interval (exact enough at n = 8
  and never outside [0, 1], unlike the normal approximation).
- :func:`height_50`: the height at which the success probability falls through 50 %, from an
  isotonic (non-increasing) fit of the success rates over heights and linear interpolation
  between grid heights; bootstrap over runs within each height for its interval.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Iterable, Sequence

import numpy as np

#: Bootstrap resamples; 2000 puts the Monte Carlo error of a 2.5 % quantile well below the
#: spread of eight runs.
N_BOOT = 2000
#: Seed of every bootstrap unless the caller gives one.
BOOT_SEED = 20090101
LEVEL = 0.95


def _finite(values: Iterable) -> np.ndarray:
    arr = np.asarray([v for v in values if v is not None], dtype=float)
    return arr[np.isfinite(arr)]


def _percentiles(samples: np.ndarray, level: float) -> tuple[float, float]:
    tail = 50.0 * (1.0 - level)
    lo, hi = np.percentile(samples, [tail, 100.0 - tail])
    return float(lo), float(hi)


def mean_ci(values: Iterable, *, n_boot: int = N_BOOT, seed: int = BOOT_SEED,
            level: float = LEVEL) -> tuple[float | None, list | None, int]:
    """Return (mean, [lo, hi], n) of the finite values, ``None`` values skipped.

    With no value: ``(None, None, 0)``; with one: a zero-width interval.
    """
    arr = _finite(values)
    if arr.size == 0:
        return None, None, 0
    mean = float(arr.mean())
    if arr.size == 1:
        return mean, [mean, mean], 1
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, arr.size, size=(n_boot, arr.size))
    lo, hi = _percentiles(arr[idx].mean(axis=1), level)
    return mean, [lo, hi], int(arr.size)


def paired_ratio_ci(numerator: dict, denominator: dict, *, n_boot: int = N_BOOT,
                    seed: int = BOOT_SEED, level: float = LEVEL
                    ) -> tuple[float | None, list | None, int]:
    """Return (mean(num)/mean(den), [lo, hi], pairs) over the keys (seeds) both measured.

    Pairs with a missing or non-finite member are dropped; resamples whose denominator mean
    is 0 are skipped. ``(None, None, n)`` when no ratio is defined.
    """
    keys = sorted(k for k in set(numerator) & set(denominator)
                  if numerator[k] is not None and denominator[k] is not None
                  and math.isfinite(numerator[k]) and math.isfinite(denominator[k]))
    if not keys:
        return None, None, 0
    a = np.array([numerator[k] for k in keys], dtype=float)
    b = np.array([denominator[k] for k in keys], dtype=float)
    if b.mean() == 0.0:
        return None, None, len(keys)
    ratio = float(a.mean() / b.mean())
    if len(keys) == 1:
        return ratio, [ratio, ratio], 1
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(keys), size=(n_boot, len(keys)))
    den = b[idx].mean(axis=1)
    ok = den != 0.0
    samples = a[idx].mean(axis=1)[ok] / den[ok]
    lo, hi = _percentiles(samples, level)
    return ratio, [lo, hi], len(keys)


def wilson_interval(successes: int, n: int, *, level: float = LEVEL) -> list | None:
    """Return the Wilson score interval [lo, hi] of a success rate; ``None`` when n = 0."""
    if n <= 0:
        return None
    z = _z(level)
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return [max(0.0, centre - half), min(1.0, centre + half)]


def _z(level: float) -> float:
    # two-sided normal quantile by bisection on erf (no scipy)
    lo, hi = 0.0, 10.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if math.erf(mid / math.sqrt(2.0)) < level:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def success_curve(trials: Iterable[tuple[float, bool]]) -> list[list]:
    """Return [[height, success_rate, n], ...] sorted by height from (height, success) trials."""
    table: dict[float, list[int]] = {}
    for height, ok in trials:
        key = round(float(height), 6)
        table.setdefault(key, [0, 0])
        table[key][0] += int(bool(ok))
        table[key][1] += 1
    return [[h, s / n, n] for h, (s, n) in sorted(table.items())]


def isotonic_decreasing(rates: Sequence[float], weights: Sequence[float]) -> np.ndarray:
    """Return the weighted least-squares non-increasing fit of ``rates`` (pool adjacent)."""
    blocks: list[list[float]] = []          # [value, weight, count]
    for r, w in zip(rates, weights):
        blocks.append([float(r), float(w), 1])
        while len(blocks) > 1 and blocks[-2][0] < blocks[-1][0]:
            v2, w2, c2 = blocks.pop()
            v1, w1, c1 = blocks.pop()
            w = w1 + w2
            blocks.append([(v1 * w1 + v2 * w2) / w if w else 0.5 * (v1 + v2), w, c1 + c2])
    return np.concatenate([np.full(c, v) for v, _, c in blocks]) if blocks else np.array([])


@dataclass(frozen=True)
class Crossing:
    """Where a success curve falls through 50 %.

    ``status``: ``crossed`` (``height_m`` interpolated inside the grid), ``above_grid``
    (at least 50 % success at every height: the limit is above the highest, a lower bound),
    ``below_grid`` (under 50 % at every height: the limit is below the lowest, an upper
    bound) or ``empty``. ``bound_m`` is the grid end that bounds a censored limit.
    """

    status: str
    height_m: float | None
    bound_m: float | None = None


def crossing_50(curve: Sequence[Sequence[float]]) -> Crossing:
    """Return the 50 % crossing of a [[height, rate, n], ...] curve (isotonic, interpolated)."""
    pts = [p for p in sorted(curve, key=lambda p: p[0]) if p[2] > 0]
    if not pts:
        return Crossing('empty', None)
    heights = np.array([p[0] for p in pts], dtype=float)
    fit = isotonic_decreasing([p[1] for p in pts], [p[2] for p in pts])
    if fit[-1] >= 0.5:
        return Crossing('above_grid', None, float(heights[-1]))
    if fit[0] < 0.5:
        return Crossing('below_grid', None, float(heights[0]))
    i = int(np.nonzero(fit < 0.5)[0][0])            # first height under 50 %; i >= 1
    h0, h1, p0, p1 = heights[i - 1], heights[i], fit[i - 1], fit[i]
    return Crossing('crossed', float(h0 + (p0 - 0.5) / (p0 - p1) * (h1 - h0)))


def height_50(trials: Iterable[tuple[float, bool]], *, n_boot: int = N_BOOT,
              seed: int = BOOT_SEED, level: float = LEVEL) -> dict:
    """Return the 50 % height of a success curve with a bootstrap interval.

    The bootstrap resamples the runs within each height. A resample whose curve does not
    cross inside the grid contributes the grid end it is censored at, and
    ``censored_fraction`` says how often that happened (0 for a clean interval). When the
    curve itself does not cross, ``ci95`` is ``None`` and ``bound_m`` the bound.
    Keys: ``height_50_m`` (``None`` unless crossed), ``ci95``, ``status``, ``bound_m``,
    ``censored_fraction``, ``curve``.
    """
    trials = [(round(float(h), 6), bool(ok)) for h, ok in trials]
    curve = success_curve(trials)
    crossing = crossing_50(curve)
    out = {'height_50_m': crossing.height_m, 'ci95': None, 'status': crossing.status,
           'bound_m': crossing.bound_m, 'censored_fraction': None, 'curve': curve}
    if crossing.status == 'empty':
        return out
    by_height = {h: np.array([ok for hh, ok in trials if hh == h], dtype=float)
                 for h, _, _ in curve}
    rng = np.random.default_rng(seed)
    samples, censored = [], 0
    for _ in range(n_boot):
        resampled = []
        for h, outcomes in by_height.items():
            pick = outcomes[rng.integers(0, outcomes.size, size=outcomes.size)]
            resampled.append([h, float(pick.mean()), outcomes.size])
        c = crossing_50(resampled)
        if c.status != 'crossed':
            censored += 1
        samples.append(c.height_m if c.height_m is not None else c.bound_m)
    out['censored_fraction'] = censored / n_boot
    if crossing.status == 'crossed':       # a censored limit has a bound, not an interval
        lo, hi = _percentiles(np.array(samples, dtype=float), level)
        out['ci95'] = [lo, hi]
    return out
