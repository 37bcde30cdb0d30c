"""α accuracy of the online estimator (core/estimator.py) in closed loop, before and after.

Runs ``proposed`` on slope and step with the in-process ``core`` engine (the exact node
pipeline: sensor model → bridge filter → estimator → references → PID) over several seeds and
reports the RMS error of α per group against the simulator's contact angle
(``EpisodeResult.extra['configuration_error']``), mean over the seeds, and two views of the
step's truth (docs/estimator.md, "What the truth is at a face"): ``clipped`` compares
min(|α|, alpha_max) — what the references use (reference_generator.alpha_max_rad) — and
``moving`` keeps only the samples where the group's axle moves (true axle speed above
MOVING_MPS), i.e. where "the direction of the axle's motion" exists. Where the true α jumps
(by more than JUMP_RAD between samples: the foot of the ramp, a step face) two more figures:
the RMS outside ±JUMP_WINDOW_S of every jump, and the detection lag, the time from the jump
to the estimate's crossing of the jump's midpoint (negative: early). ``before`` runs the
estimator without the position averaging and the corner rule (``BEFORE``, EstimatorSettings
replaced in the core engine's estimator stage — every other change since is bit-identical);
``previous`` without the rear-link anchor of the front axle's record (``PREVIOUS``, the
estimator of 2026-12-16); ``anchor`` with it but without the reversal hysteresis
(``reverse_m`` 0, the estimator of the morning of 2026-12-19); ``after`` runs the estimator
and config/controller.yaml as they are; ``chord`` is ``after`` with the middle group's
adaptive chord switched on (``CHORD``; a candidate, off by default); ``front_corner`` is
``after`` with the front group's chord from the corner it has just met (``FRONT_CORNER``;
a candidate, off by default).

Settings are chosen on other obstacle heights and seeds than the evaluation's (``--heights``,
``--seed-start``, e.g. ``--heights 0.06 0.12 --seed-start 10 --seeds 3 --out …``); the
default run (the evaluation's heights, seeds 0–5) only reports.

    .venv/bin/python bench/estimator_accuracy.py [--seeds N] [--profiles P ...]
    # writes bench/results/estimator_accuracy.json
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path
import sys

import numpy as np

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.estimator import ConfigurationEstimator
from chugo_vehicle.core.vehicle import GROUPS, load_vehicle
from chugo_vehicle.eval import stages
from chugo_vehicle.eval.episode import EpisodeSpec, run_episode
from chugo_vehicle.eval.pipeline import read_controller_yaml
from chugo_vehicle.paths import config_path

GROUP_KEYS = ('alpha_rear', 'alpha_middle', 'alpha_front')
#: EstimatorSettings that reproduce the estimator before this bench's change.
BEFORE = {'front_average': 1, 'corner_rad': 0.0, 'front_live': False, 'front_alpha_average': 0,
          'rear_anchor': 0.0, 'reverse_m': 0.0}
#: ... and the estimator of the session after it (2026-12-16), before the rear-link anchor.
PREVIOUS = {'rear_anchor': 0.0, 'reverse_m': 0.0}
#: ... and the one with the anchor (2026-12-19), before the reversal hysteresis.
ANCHOR = {'reverse_m': 0.0}
#: A candidate, off by default: the middle group's adaptive chord (2026-12-20,
#: docs/estimator.md "The adaptive chord"), chosen on the tuning plants.
CHORD = {'straight_middle_m': 0.1, 'straight_tol_m': 0.001}
#: A candidate, off by default: the front group's chord from the corner it has just met
#: (2026-12-25, docs/estimator.md "The front's corner").
FRONT_CORNER = {'front_corner_m': 0.004}
VARIANTS = {'before': BEFORE, 'previous': PREVIOUS, 'anchor': ANCHOR, 'after': {},
            'chord': CHORD, 'front_corner': FRONT_CORNER}
#: A jump of the true α: this much between two samples [rad] ...
JUMP_RAD = math.radians(20.0)
#: ... and the window around it left out of the "outside jumps" RMS [s].
JUMP_WINDOW_S = 0.1
#: A group's axle moves when its true speed exceeds this [m/s] (the command is 0.25 m/s).
MOVING_MPS = 0.05
OUT = Path(__file__).resolve().parent / 'results' / 'estimator_accuracy.json'


def _jumps(times, est, tru) -> tuple[list, list]:
    """Return per group the RMS [deg] outside the jumps' windows and the detection lags [s]."""
    outside, lags = [], []
    for k in range(3):
        jumps = np.flatnonzero(np.abs(np.diff(tru[:, k])) > JUMP_RAD) + 1
        keep = np.ones(len(times), bool)
        group_lags = []
        for j in jumps:
            keep &= np.abs(times - times[j]) > JUMP_WINDOW_S
            before, after = tru[j - 1, k], tru[j, k]
            middle = 0.5 * (before + after)
            sign = 1.0 if after > before else -1.0
            near = np.flatnonzero((np.abs(times - times[j]) <= 1.0)
                                  & (sign * (est[:, k] - middle) >= 0.0))
            if len(near):
                # The first sample on the new side of the midpoint within ±1 s of the jump.
                group_lags.append(float(times[near[0]] - times[j]))
            else:
                group_lags.append(float('nan'))
        err = np.degrees(est[keep, k] - tru[keep, k])
        outside.append(float(np.sqrt(np.mean(err ** 2))) if len(err) else float('nan'))
        lags.append(group_lags)
    return outside, lags


def _views(topics: dict, alpha_max: float) -> tuple[list, list, list, list]:
    """Return the clipped, moving-only and outside-jumps α RMS [deg] and the jump lags [s]."""
    vehicle = load_vehicle(config_path('vehicle.yaml'))
    truth = {ns: np.asarray(m.position) for ns, m in topics['sim/body_configuration']}
    axle = {ns: np.abs(np.asarray(m.velocity)) for ns, m in topics['sim/wheel_ground_truth']}
    index = [[i for i, w in enumerate(vehicle.wheels) if w.group == g] for g in GROUPS]
    est, tru, moving, times = [], [], [], []
    for ns, msg in topics['body_configuration']:
        if ns in truth and ns in axle:
            est.append(np.asarray(msg.position)[2:])
            tru.append(truth[ns][2:])
            moving.append([axle[ns][i].mean() > MOVING_MPS for i in index])
            times.append(ns * 1e-9)
    est, tru, moving = np.array(est), np.array(tru), np.array(moving)
    outside, lags = _jumps(np.array(times), est, tru)
    clip = np.degrees(np.clip(est, -alpha_max, alpha_max) - np.clip(tru, -alpha_max, alpha_max))
    err = np.degrees(est - tru)
    clipped = np.sqrt(np.mean(clip ** 2, axis=0)).tolist()
    moved = [float(np.sqrt(np.mean(err[moving[:, k], k] ** 2))) if moving[:, k].any()
             else float('nan') for k in range(3)]
    return clipped, moved, outside, lags


def _estimator_stage_settings(changes: dict):
    """Return a ConfigurationEstimator factory that applies ``changes`` to its settings."""
    def make(vehicle, settings):
        return ConfigurationEstimator(vehicle, dataclasses.replace(settings, **changes))
    return make


def measure(variant: str, scenario: str, profile: str, seeds, changes: dict,
            alpha_max: float, height_m: float | None = None) -> dict:
    """Return mean / per-seed α RMS [deg] per group and the outcomes of one variant."""
    rows, clipped, moving, outside, lags, outcomes = [], [], [], [], [], []
    for seed in seeds:
        stages.ConfigurationEstimator = _estimator_stage_settings(changes)
        try:
            result = run_episode(EpisodeSpec(scenario, 'proposed', profile, seed,
                                             height_m=height_m),
                                 engine='core', keep_topics=True)
        finally:
            stages.ConfigurationEstimator = ConfigurationEstimator
        error = result.extra.get('configuration_error')
        if not error:
            raise ChugoError(f'{scenario} seed {seed}: no configuration error '
                             f'({result.outcome}: {result.reason})')
        rows.append([error[k]['rms_deg'] for k in GROUP_KEYS])
        views = _views(result.extra['topics'], alpha_max)
        clipped.append(views[0])
        moving.append(views[1])
        outside.append(views[2])
        lags.append(views[3])
        outcomes.append(result.outcome)

    def mean(values):
        return dict(zip(GROUP_KEYS, np.round(np.nanmean(values, axis=0), 2).tolist()))
    lag_groups = [[x for run in lags for x in run[k]] for k in range(3)]
    return {'variant': variant, 'scenario': scenario, 'profile': profile,
            'height_m': height_m, 'seeds': list(seeds),
            'rms_deg_mean': mean(rows), 'clipped_rms_deg_mean': mean(clipped),
            'moving_rms_deg_mean': mean(moving),
            'outside_jumps_rms_deg_mean': mean(outside),
            'jump_lag_s_mean': dict(zip(GROUP_KEYS, [
                round(float(np.nanmean(g)), 3) if np.isfinite(g).any() else None
                for g in map(np.array, lag_groups)])),
            'jumps_undetected': dict(zip(GROUP_KEYS, [
                int(np.sum(~np.isfinite(np.array(g, dtype=float)))) for g in lag_groups])),
            'rms_deg_per_seed': np.round(rows, 2).tolist(), 'outcomes': outcomes}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', type=int, default=6)
    parser.add_argument('--profiles', nargs='+', default=['calibrated', 'climbing'])
    parser.add_argument('--scenarios', nargs='+', default=['slope', 'step'])
    parser.add_argument('--heights', nargs='+', type=float, default=[None],
                        help="obstacle heights [m] (default: the scenario's own)")
    parser.add_argument('--seed-start', type=int, default=0)
    parser.add_argument('--variants', nargs='+', default=list(VARIANTS), choices=list(VARIANTS))
    parser.add_argument('--out', type=Path, default=OUT)
    args = parser.parse_args(argv)
    seeds = range(args.seed_start, args.seed_start + args.seeds)
    document = read_controller_yaml()
    alpha_max = float(document['reference_generator']['ros__parameters']['alpha_max_rad'])
    results = []
    cases = [(p, sc, h, v) for p in args.profiles for sc in args.scenarios
             for h in args.heights for v in args.variants]
    for profile, scenario, height, variant in cases:
        try:
            row = measure(variant, scenario, profile, seeds, VARIANTS[variant], alpha_max,
                          height)
        except ChugoError as exc:
            print(f'estimator_accuracy: {exc}', file=sys.stderr)
            return 1
        results.append(row)
        text = '   '.join(
            name + ' ' + ' / '.join('  nan' if v is None else f'{v:5.2f}'
                                    for v in row[key].values())
            for name, key in (('contact', 'rms_deg_mean'),
                              ('clipped', 'clipped_rms_deg_mean'),
                              ('moving', 'moving_rms_deg_mean'),
                              ('outside jumps', 'outside_jumps_rms_deg_mean'),
                              ('jump lag [s]', 'jump_lag_s_mean')))
        label = scenario if height is None else f'{scenario}@{height:g}'
        print(f'{profile:10s} {label:10s} {variant:8s} α RMS r/m/f [deg]: {text}  '
              f'({row["outcomes"].count("success")}/{args.seeds} success)',
              flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({'seeds': list(seeds), 'controller': 'proposed',
                                    'engine': 'core', 'alpha_max_rad': alpha_max,
                                    'moving_mps': MOVING_MPS,
                                    'jump_deg': math.degrees(JUMP_RAD),
                                    'jump_window_s': JUMP_WINDOW_S,
                                    'variants': VARIANTS, 'results': results},
                                   indent=1) + '\n',
                        encoding='utf-8')
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
