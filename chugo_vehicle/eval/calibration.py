"""Pick the baseline's friction from its step-limit curves over friction (ROS-free).

The prototype's fixed references top out at 96 mm (paper section 4.3). The calibration runs
fixed's step-limit curve at several static frictions μs (μk = 0.75 μs) and picks μs by linear
interpolation where fixed's 50 % height passes 96 ± 4 mm. When the limit jumps past the target
between two neighbouring frictions (it may jump from about the wheel radius to about twice
that once the face can be climbed at all) there is no friction that gives 96 mm, and the
calibration falls back to the smallest friction at which fixed climbs the 0.09 m step in half
the runs (docs/evaluation.md, "Calibration").
"""
from __future__ import annotations

from typing import Sequence

#: Target and tolerance of fixed's 50 % step height [m] (paper section 4.3: 96 mm).
TARGET_M = 0.096
TOLERANCE_M = 0.004
#: μk / μs of every calibrated profile (Table I: 0.3 / 0.4).
KINETIC_RATIO = 0.75
#: Fallback height: the paper's simulation (2) step [m].
FALLBACK_HEIGHT_M = 0.09
#: Two neighbouring frictions whose 50 % heights differ by more than this straddle a jump,
#: not a slope, and interpolating between them gives no friction that really yields the target.
JUMP_M = 0.02


def _h50_value(point: dict) -> float | None:
    """Return the 50 % height, or the grid end a censored limit is bounded by."""
    if point.get('height_50_m') is not None:
        return point['height_50_m']
    return point.get('bound_m')


def _rate_at(curve: Sequence[Sequence[float]], height: float) -> float | None:
    for h, rate, n in curve:
        if abs(h - height) < 1e-6 and n > 0:
            return rate
    return None


def choose_friction(points: Sequence[dict], *, target_m: float = TARGET_M,
                    tolerance_m: float = TOLERANCE_M, jump_m: float = JUMP_M,
                    fallback_height_m: float = FALLBACK_HEIGHT_M) -> dict:
    """Choose μs from ``points`` (each ``{'mu_static', 'height_50_m', 'bound_m', 'curve'}``).

    Returns ``{'method': 'height_50' | 'climbs_fallback' | 'none', 'mu_static',
    'mu_kinetic', 'reason'}``; ``method`` 'height_50' when fixed's 50 % height reaches
    ``target_m`` within ``tolerance_m`` without a jump, else the fallback.
    """
    pts = sorted(points, key=lambda p: p['mu_static'])
    values = [_h50_value(p) for p in pts]
    for (p0, v0), (p1, v1) in zip(zip(pts, values), zip(pts[1:], values[1:])):
        if v0 is None or v1 is None or (v0 - target_m) * (v1 - target_m) > 0 or v0 == v1:
            continue
        if abs(v1 - v0) > jump_m:
            break                     # the first passage is a jump: no friction gives it
        mu = p0['mu_static'] + (target_m - v0) / (v1 - v0) * (p1['mu_static'] - p0['mu_static'])
        return _answer('height_50', mu,
                       f'50 % height interpolated between {v0 * 1000:.1f} mm at '
                       f'μs {p0["mu_static"]:.3f} and {v1 * 1000:.1f} mm at '
                       f'μs {p1["mu_static"]:.3f}')
    near = [(abs(p['height_50_m'] - target_m), p) for p in pts
            if p.get('height_50_m') is not None
            and abs(p['height_50_m'] - target_m) <= tolerance_m]
    if near:
        best = min(near, key=lambda item: item[0])[1]
        return _answer('height_50', best['mu_static'],
                       f'50 % height {best["height_50_m"] * 1000:.1f} mm measured at this '
                       'friction')
    rates = [_rate_at(p.get('curve', []), fallback_height_m) for p in pts]
    prev = None
    for p, rate in zip(pts, rates):
        if rate is None:
            continue
        if rate >= 0.5:
            if prev is None or prev[1] >= 0.5:
                mu = p['mu_static']
            else:
                mu = prev[0] + (0.5 - prev[1]) / (rate - prev[1]) * (p['mu_static'] - prev[0])
            return _answer('climbs_fallback', mu,
                           f'no friction gives a 50 % height of {target_m * 1000:.0f} ± '
                           f'{tolerance_m * 1000:.0f} mm; smallest friction at which fixed '
                           f'climbs {fallback_height_m * 1000:.0f} mm in half the runs')
        prev = (p['mu_static'], rate)
    return {'method': 'none', 'mu_static': None, 'mu_kinetic': None,
            'reason': f'fixed climbs neither to {target_m * 1000:.0f} mm nor '
                      f'{fallback_height_m * 1000:.0f} mm in half the runs at any friction tried'}


def _answer(method: str, mu_static: float, reason: str) -> dict:
    return {'method': method, 'mu_static': round(float(mu_static), 4),
            'mu_kinetic': round(KINETIC_RATIO * float(mu_static), 4), 'reason': reason}


#: What the calibrated profile achieves, per calibration method.
GOALS = {'height_50': 'fixed references top out at 96 mm',
         'climbs_fallback': 'smallest friction at which fixed climbs 0.09 m in half the runs'}


def yaml_snippet(choice: dict, runs_per_height: int, heights: Sequence[float]) -> str:
    """Return the ``calibrated`` profile entry for config/sim.yaml's ``profiles``."""
    if choice.get('mu_static') is None:
        return '# no calibrated friction found: ' + choice.get('reason', '')
    return '\n'.join([
        'calibrated:',
        f'  description: {GOALS.get(choice["method"], choice["method"])} (chugo experiment '
        f'--calibrate, {runs_per_height} runs per height over '
        f'{heights[0] * 1000:.0f}-{heights[-1] * 1000:.0f} mm)',
        f'  wheel_mu_static: {choice["mu_static"]}',
        f'  wheel_mu_kinetic: {choice["mu_kinetic"]}',
    ])
