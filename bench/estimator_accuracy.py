"""α accuracy of the online estimator (core/estimator.py) in closed loop, before and after.

Runs ``proposed`` on slope and step with the in-process ``core`` engine (the exact node
pipeline: sensor model → bridge filter → estimator → references → PID) over several seeds and
reports the RMS error of α per group against the simulator's contact angle
(``EpisodeResult.extra['configuration_error']``), mean over the seeds, and two views of the
step's truth (docs/estimator.md, "What the truth is at a face"): ``clipped`` compares
min(|α|, alpha_max) — what the references use (reference_generator.alpha_max_rad) — and
``moving`` keeps only the samples where the group's axle moves (true axle speed above
MOVING_MPS), i.e. where "the direction of the axle's motion" exists. ``before`` runs the
estimator as it was (median odometry, no lag compensation, 15 mm front chord) through a
controller.yaml override; ``after`` runs config/controller.yaml as it is.

    .venv/bin/python bench/estimator_accuracy.py [--seeds N] [--profiles P ...]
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
from chugo_vehicle.core.vehicle import GROUPS, load_vehicle
from chugo_vehicle.eval.episode import EpisodeSpec, run_episode
from chugo_vehicle.eval.pipeline import read_controller_yaml
from chugo_vehicle.paths import config_path

GROUP_KEYS = ('alpha_rear', 'alpha_middle', 'alpha_front')
#: body_estimator values that reproduce the estimator before this bench's change.
BEFORE = {'speed_rule': 'median', 'input_lag_s': 0.0, 'front_chord_m': 0.015}
#: A group's axle moves when its true speed exceeds this [m/s] (the command is 0.25 m/s).
MOVING_MPS = 0.05
OUT = Path(__file__).resolve().parent / 'results' / 'estimator_accuracy.json'


def _views(topics: dict, alpha_max: float) -> tuple[list, list]:
    """Return the clipped and the moving-only α RMS [deg] per group of one run."""
    vehicle = load_vehicle(config_path('vehicle.yaml'))
    truth = {ns: np.asarray(m.position) for ns, m in topics['sim/body_configuration']}
    axle = {ns: np.abs(np.asarray(m.velocity)) for ns, m in topics['sim/wheel_ground_truth']}
    index = [[i for i, w in enumerate(vehicle.wheels) if w.group == g] for g in GROUPS]
    est, tru, moving = [], [], []
    for ns, msg in topics['body_configuration']:
        if ns in truth and ns in axle:
            est.append(np.asarray(msg.position)[2:])
            tru.append(truth[ns][2:])
            moving.append([axle[ns][i].mean() > MOVING_MPS for i in index])
    est, tru, moving = np.array(est), np.array(tru), np.array(moving)
    clip = np.degrees(np.clip(est, -alpha_max, alpha_max) - np.clip(tru, -alpha_max, alpha_max))
    err = np.degrees(est - tru)
    clipped = np.sqrt(np.mean(clip ** 2, axis=0)).tolist()
    moved = [float(np.sqrt(np.mean(err[moving[:, k], k] ** 2))) if moving[:, k].any()
             else float('nan') for k in range(3)]
    return clipped, moved


def measure(variant: str, scenario: str, profile: str, seeds: int, yaml_path,
            alpha_max: float) -> dict:
    """Return mean / per-seed α RMS [deg] per group and the outcomes of one variant."""
    rows, clipped, moving, outcomes = [], [], [], []
    for seed in range(seeds):
        result = run_episode(EpisodeSpec(scenario, 'proposed', profile, seed), engine='core',
                             controller_yaml=yaml_path, keep_topics=True)
        error = result.extra.get('configuration_error')
        if not error:
            raise ChugoError(f'{scenario} seed {seed}: no configuration error '
                             f'({result.outcome}: {result.reason})')
        rows.append([error[k]['rms_deg'] for k in GROUP_KEYS])
        views = _views(result.extra['topics'], alpha_max)
        clipped.append(views[0])
        moving.append(views[1])
        outcomes.append(result.outcome)

    def mean(values):
        return dict(zip(GROUP_KEYS, np.round(np.mean(values, axis=0), 2).tolist()))
    return {'variant': variant, 'scenario': scenario, 'profile': profile,
            'rms_deg_mean': mean(rows), 'clipped_rms_deg_mean': mean(clipped),
            'moving_rms_deg_mean': mean(moving),
            'rms_deg_per_seed': np.round(rows, 2).tolist(), 'outcomes': outcomes}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', type=int, default=6)
    parser.add_argument('--profiles', nargs='+', default=['calibrated', 'climbing'])
    parser.add_argument('--scenarios', nargs='+', default=['slope', 'step'])
    args = parser.parse_args(argv)
    document = read_controller_yaml()
    old = dict(document)
    old['body_estimator'] = {'ros__parameters': {
        **document['body_estimator']['ros__parameters'], **BEFORE}}
    alpha_max = float(document['reference_generator']['ros__parameters']['alpha_max_rad'])
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        before_yaml = Path(tmp) / 'controller_before.yaml'
        before_yaml.write_text(yaml.safe_dump(old), encoding='utf-8')
        cases = [(p, sc, v) for p in args.profiles for sc in args.scenarios
                 for v in (('before', before_yaml), ('after', None))]
        for profile, scenario, (variant, path) in cases:
            try:
                row = measure(variant, scenario, profile, args.seeds, path, alpha_max)
            except ChugoError as exc:
                print(f'estimator_accuracy: {exc}', file=sys.stderr)
                return 1
            results.append(row)
            text = '   '.join(
                name + ' ' + ' / '.join(f'{v:5.2f}' for v in row[key].values())
                for name, key in (('contact', 'rms_deg_mean'),
                                  ('clipped', 'clipped_rms_deg_mean'),
                                  ('moving', 'moving_rms_deg_mean')))
            print(f'{profile:10s} {scenario:5s} {variant:6s} α RMS r/m/f [deg]: {text}  '
                  f'({row["outcomes"].count("success")}/{args.seeds} success)',
                  flush=True)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({'seeds': args.seeds, 'controller': 'proposed',
                               'engine': 'core', 'alpha_max_rad': alpha_max,
                               'moving_mps': MOVING_MPS, 'results': results},
                              indent=1) + '\n',
                   encoding='utf-8')
    print(f'wrote {OUT}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
