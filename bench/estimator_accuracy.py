"""α accuracy of the online estimator (core/estimator.py) in closed loop, before and after.

Runs ``proposed`` on slope and step with the in-process ``core`` engine (the exact node
pipeline: sensor model → bridge filter → estimator → references → PID) over several seeds and
reports the RMS error of α per group against the simulator's contact angle
(``EpisodeResult.extra['configuration_error']``), mean over the seeds. ``before`` runs the
estimator as it was (median odometry, no lag compensation) through a controller.yaml
override; ``after`` runs config/controller.yaml as it is.

    .venv/bin/python bench/estimator_accuracy.py [--seeds N] [--profile P]
    # writes bench/results/estimator_accuracy.json
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys
import tempfile

import numpy as np
import yaml

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.eval.episode import EpisodeSpec, run_episode
from chugo_vehicle.eval.pipeline import read_controller_yaml

GROUP_KEYS = ('alpha_rear', 'alpha_middle', 'alpha_front')
#: body_estimator values that reproduce the estimator before this bench's change.
BEFORE = {'speed_rule': 'median', 'input_lag_s': 0.0}
OUT = Path(__file__).resolve().parent / 'results' / 'estimator_accuracy.json'


def measure(variant: str, scenario: str, profile: str, seeds: int, yaml_path) -> dict:
    """Return mean / per-seed α RMS [deg] per group and the outcomes of one variant."""
    rows, outcomes = [], []
    for seed in range(seeds):
        result = run_episode(EpisodeSpec(scenario, 'proposed', profile, seed), engine='core',
                             controller_yaml=yaml_path)
        error = result.extra.get('configuration_error')
        if not error:
            raise ChugoError(f'{scenario} seed {seed}: no configuration error '
                             f'({result.outcome}: {result.reason})')
        rows.append([error[k]['rms_deg'] for k in GROUP_KEYS])
        outcomes.append(result.outcome)
    rows = np.array(rows)
    return {'variant': variant, 'scenario': scenario, 'profile': profile,
            'rms_deg_mean': dict(zip(GROUP_KEYS, np.round(rows.mean(axis=0), 2).tolist())),
            'rms_deg_per_seed': np.round(rows, 2).tolist(), 'outcomes': outcomes}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', type=int, default=6)
    parser.add_argument('--profile', default='climbing')
    parser.add_argument('--scenarios', nargs='+', default=['slope', 'step'])
    args = parser.parse_args(argv)
    document = read_controller_yaml()
    old = dict(document)
    old['body_estimator'] = {'ros__parameters': {
        **document['body_estimator']['ros__parameters'], **BEFORE}}
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        before_yaml = Path(tmp) / 'controller_before.yaml'
        before_yaml.write_text(yaml.safe_dump(old), encoding='utf-8')
        for scenario in args.scenarios:
            for variant, path in (('before', before_yaml), ('after', None)):
                try:
                    row = measure(variant, scenario, args.profile, args.seeds, path)
                except ChugoError as exc:
                    print(f'estimator_accuracy: {exc}', file=sys.stderr)
                    return 1
                results.append(row)
                means = ' / '.join(f'{v:5.2f}' for v in row['rms_deg_mean'].values())
                print(f'{scenario:6s} {variant:6s} α RMS rear/middle/front [deg]: {means}  '
                      f'({row["outcomes"].count("success")}/{args.seeds} success)',
                      flush=True)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({'seeds': args.seeds, 'controller': 'proposed',
                               'engine': 'core', 'results': results}, indent=1) + '\n',
                   encoding='utf-8')
    print(f'wrote {OUT}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
