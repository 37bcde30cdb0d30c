"""Sweep of the front-corner candidate (``front_corner_m``) on tuning plants only.

Closed-loop ``proposed`` runs of the core engine (bench/estimator_accuracy.py's
``measure``) on seven plants that are not the evaluation's, seeds 10–12, for each value of
``EstimatorSettings.front_corner_m`` (0 = off, today's default). Prints and stores, per
value and plant, the mean α RMS per group (contact angle and outside the jumps) and the
climbs; docs/estimator.md, "The front's corner", reads the means over the plants. Then the
front group's RMS in the exact two-link scenes of test/test_estimator.py with 15 % slip and
1 or 3 mrad of angle noise through the bridge's 20 ms filter (four noise draws).

    .venv/bin/python bench/estimator_front_corner.py
    # writes bench/results/estimator_front_corner_tuning.json (about a minute)
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / 'test'))   # the exact scenes

import estimator_accuracy  # noqa: E402  (the bench next to this one)

from chugo_vehicle.eval.pipeline import read_controller_yaml  # noqa: E402

PLANTS = (('calibrated', 'slope', 0.06), ('calibrated', 'slope', 0.12),
          ('calibrated', 'step', 0.06), ('calibrated', 'step', 0.12),
          ('climbing', 'step', 0.07), ('climbing', 'step', 0.08),
          ('climbing', 'slope', 0.06))
VALUES = (0.0, 0.002, 0.004, 0.006, 0.008)
SCENE_VALUES = (0.0, 0.004, 0.006, 0.008, 0.010)
OUT = Path(__file__).resolve().parent / 'results' / 'estimator_front_corner_tuning.json'


def scenes() -> dict:
    """Return the front group's mean RMS [deg] in the noisy exact scenes, per value."""
    import numpy as np
    from test_estimator import _run

    from chugo_vehicle.core.vehicle import load_vehicle
    from chugo_vehicle.paths import config_path
    prototype = load_vehicle(config_path('vehicle.yaml'))
    out = {}
    for noise in (0.001, 0.003):
        for kind in ('step', 'slope'):
            row = {}
            for value in SCENE_VALUES:
                runs = [_run(prototype, kind, slip=1.15, noise=noise, tau=0.02, seed=s,
                             front_corner_m=value)[0] for s in range(4)]
                row[value] = round(float(np.mean([np.sqrt((e[:, 2] ** 2).mean())
                                                  for e in runs])), 2)
            out[f'{kind} {noise * 1e3:g} mrad'] = row
            print(f'exact {kind}, {noise * 1e3:g} mrad: front RMS '
                  + ' / '.join(f'{v:g}: {r}' for v, r in row.items()), flush=True)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seed-start', type=int, default=10)
    parser.add_argument('--seeds', type=int, default=3)
    parser.add_argument('--out', type=Path, default=OUT)
    args = parser.parse_args(argv)
    alpha_max = float(read_controller_yaml()['reference_generator']['ros__parameters']
                      ['alpha_max_rad'])
    seeds = range(args.seed_start, args.seed_start + args.seeds)
    out = {}
    for value in VALUES:
        rows = []
        for profile, scenario, height in PLANTS:
            row = estimator_accuracy.measure(str(value), scenario, profile, seeds,
                                             {'front_corner_m': value}, alpha_max, height)
            rows.append([profile, scenario, height, list(row['rms_deg_mean'].values()),
                         list(row['outside_jumps_rms_deg_mean'].values()),
                         row['outcomes'].count('success')])
        out[value] = rows
        every = [x for r in rows for x in r[3]]
        front = [r[3][2] for r in rows]
        print(f'front_corner_m {value:.3f}: mean α RMS all groups {sum(every) / len(every):.2f}'
              f', front {sum(front) / len(front):.2f} deg, climbs '
              f'{sum(r[5] for r in rows)}/{len(rows) * args.seeds}', flush=True)
    out['scenes'] = scenes()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out) + '\n', encoding='utf-8')
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
