"""Slip by eq. (20) and slip against each wheel's own axle, per mode, at the evaluation plant.

Eq. (20) measures every wheel against the *middle* axle's speed v_w. A wheel whose group
must move faster or slower than the middle axle while the chain climbs (k_g ≠ 1) is charged
with "slip" for turning at the speed the kinematics ask for. The own-axle figure (the same
formula with the wheel's own axle speed along its ground tangent, docs/evaluation.md) counts
only the wheel's motion over its own contact. This bench reports both for the evaluation's
runs (core engine, the given profile, seeds 0 … N−1; the same runs and measures as `chugo
experiment`, nothing chosen on them), with the ratios to ``fixed`` paired by seed and 95 %
bootstrap intervals (eval/stats.py).

Where the slip is: the share of each run's eq. (20) slip (the sum of |ŝ| over the counted
samples of the x-driving wheels) within ±``FOOT_WINDOW_S`` of the moment the wheel's own
group meets an upward corner (its true α jumps by more than 20°: the ramp's foot, a step's
face), and the eq. (20) slip with those windows left out (a diagnosis, not a measure of the
evaluation), with its ratio to ``fixed``.

    .venv/bin/python bench/own_axle_slip.py [--seeds 8] [--profile calibrated]
    # writes bench/results/own_axle_slip.json
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
import sys

import numpy as np

from chugo_vehicle.core.metrics import _forward_positive, evaluate, slip_ratio
from chugo_vehicle.core.vehicle import GROUPS, load_vehicle
from chugo_vehicle.eval.episode import EpisodeSpec, run_episode, T_START_S
from chugo_vehicle.eval.series import run_from_topics
from chugo_vehicle.eval.stats import paired_ratio_ci
from chugo_vehicle.paths import config_path

MODES = ('fixed', 'proposed', 'oracle', 'traction')
#: Half width of the window round a group's upward corner [s] ...
FOOT_WINDOW_S = 0.25
#: ... and the jump of the true α that marks the corner [deg].
JUMP_DEG = 20.0
OUT = Path(__file__).resolve().parent / 'results' / 'own_axle_slip.json'
MEASURES = ('slip', 'slip_own_axle', 'slip_outside_corners')


def _average(table) -> float | None:
    value = table.groups['average'] if table is not None else float('nan')
    return float(value) if math.isfinite(value) else None


def _foot_windows(recorded, series, t_start: float) -> tuple[float | None, float | None]:
    """Return (share of |ŝ| at the groups' upward corners, slip without those windows) [%]."""
    t = np.asarray(series.t, dtype=float)
    push, push_ref = _forward_positive(series)
    ratio = np.abs(slip_ratio(push, np.asarray(series.reference_speed)[:, None],
                              series.wheel_radius_m))
    counted = (np.abs(push) > 0.5) & (np.abs(push_ref) > 0.5) & (t >= t_start)[:, None] \
        & np.isfinite(ratio)
    truth_t = np.asarray(recorded.configuration_t, dtype=float)
    truth = np.degrees(np.asarray(recorded.configuration_true, dtype=float)[:, 2:])
    near = np.zeros_like(counted)
    for i, name in enumerate(series.wheel_names):
        k = GROUPS.index(series.groups[name])
        alpha = truth[:, k]
        for j in np.flatnonzero(np.diff(alpha) > JUMP_DEG) + 1:
            near[:, i] |= np.abs(t - truth_t[j]) <= FOOT_WINDOW_S
    x = np.asarray(series.drives_x, dtype=bool)
    total = ratio[counted & x[None, :]].sum()
    share = float(ratio[counted & near & x[None, :]].sum() / total) if total > 0 else None
    groups = []
    for group in GROUPS:
        wheels = [i for i, n in enumerate(series.wheel_names)
                  if series.groups[n] == group and x[i]]
        values = [float(np.mean(ratio[counted[:, i] & ~near[:, i], i])) for i in wheels
                  if (counted[:, i] & ~near[:, i]).any()]
        if values:
            groups.append(float(np.mean(values)))
    return share, (100.0 * float(np.mean(groups)) if groups else None)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', type=int, default=8)
    parser.add_argument('--profile', default='calibrated')
    parser.add_argument('--scenarios', nargs='+', default=['slope', 'step'])
    parser.add_argument('--out', type=Path, default=OUT)
    args = parser.parse_args(argv)
    vehicle = load_vehicle(config_path('vehicle.yaml'))
    report = {'profile': args.profile, 'engine': 'core', 'seeds': list(range(args.seeds)),
              't_start_s': T_START_S, 'foot_window_s': FOOT_WINDOW_S, 'jump_deg': JUMP_DEG,
              'scenarios': {}}
    for scenario in args.scenarios:
        per_mode = {}
        for mode in MODES:
            runs = {}
            for seed in range(args.seeds):
                result = run_episode(EpisodeSpec(scenario, mode, args.profile, seed),
                                     engine='core', keep_topics=True)
                ev = evaluate(run_from_topics(result.extra['topics'], vehicle).series,
                              t_start=T_START_S)
                recorded = run_from_topics(result.extra['topics'], vehicle)
                share, outside = _foot_windows(recorded, recorded.series, T_START_S)
                runs[seed] = {'outcome': result.outcome, 'slip': _average(ev.slip),
                              'slip_own_axle': _average(ev.slip_own_axle),
                              'share_at_corners': share, 'slip_outside_corners': outside}
            per_mode[mode] = runs
        ratios = {}
        for mode in MODES[1:]:
            ratios[mode] = {}
            for measure in MEASURES:
                mean, ci, n = paired_ratio_ci(
                    {s: r[measure] for s, r in per_mode[mode].items()},
                    {s: r[measure] for s, r in per_mode['fixed'].items()})
                ratios[mode][measure] = {'mean': mean, 'ci95': ci, 'n_pairs': n}
        means = {mode: {measure: float(sum(r[measure] for r in runs.values()
                                           if r[measure] is not None) /
                                       max(1, sum(r[measure] is not None
                                                  for r in runs.values())))
                        for measure in MEASURES + ('share_at_corners',)}
                 for mode, runs in per_mode.items()}
        report['scenarios'][scenario] = {'runs': per_mode, 'mean_percent': means,
                                         'ratio_to_fixed': ratios}
        for mode in MODES:
            m = means[mode]
            line = f'{scenario:5s} {mode:9s} slip {m["slip"]:6.2f} %  own axle ' \
                   f'{m["slip_own_axle"]:6.2f} %  at corners {100 * m["share_at_corners"]:3.0f} ' \
                   f'%  outside {m["slip_outside_corners"]:6.2f} %'
            if mode in ratios:
                for measure in MEASURES:
                    r = ratios[mode][measure]
                    line += f'   {measure} ratio {r["mean"]:.2f} [{r["ci95"][0]:.2f}, ' \
                            f'{r["ci95"][1]:.2f}]'
            print(line, flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=1) + '\n', encoding='utf-8')
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
