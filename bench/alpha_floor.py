"""What an α RMS target asks of a causal estimator: the cost of seeing a jump late.

Where the ground turns upward under a wheel (the ramp's foot, a step face) the true contact
angle jumps within one or two samples, and nothing the vehicle measures can show the jump
before the axle has moved along the new surface far enough to stand out of the angle noise.
An estimator that knew the truth exactly but ``d`` samples late would score
``RMS(α(t) − α(t − d))``; this bench measures that floor on the evaluation's closed-loop
``proposed`` runs (core engine, the given profile, seeds 0 … N−1; reporting, nothing is
chosen on it), next to the estimator's own RMS, the share of its squared error within
±0.1 s of the jumps, its RMS with those windows replaced by the truth ``d`` samples late
("as good as a d-sample lag at the jumps, as it is elsewhere"), its RMS on the
flat away from the jumps, and how many samples the
sensors need before a jump can be seen:

- the front axle's height noise relative to the middle axle: joint 1 sits on the middle
  axle, so the front axle is the front link (joint 1 to front axle) turned by θa + θb, and
  its height carries the front link times the error of the published θa + θb (RMS on the
  flat); the middle axle's own place on the trail adds to that, so this is a lower bound;
- the axle's rise per sample after the jump, v·dt·sin(Δα) at the measured axle speed;
- the samples until the rise exceeds 3 standard deviations of the difference of two
  noisy heights (3·√2·σ).

    .venv/bin/python bench/alpha_floor.py [--seeds 6] [--profile calibrated]
    # writes bench/results/alpha_floor.json
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
import sys

import numpy as np

from chugo_vehicle.core.vehicle import GROUPS, load_vehicle
from chugo_vehicle.eval.episode import EpisodeSpec, run_episode
from chugo_vehicle.paths import config_path

#: A jump of the true α: this much between two samples [deg] (as bench/estimator_accuracy.py).
JUMP_DEG = 20.0
#: Samples either side of a jump that count as "at the jump" (±0.1 s at 100 Hz).
WINDOW = 10
#: The lags of the floor [samples].
DELAYS = (1, 2, 3, 4, 5)
#: The lags assumed for the hybrid figures [samples].
HYBRID_DELAYS = (2, 3)
#: True |α| below this is "flat" for the angle-noise figure [deg].
FLAT_DEG = 2.0
OUT = Path(__file__).resolve().parent / 'results' / 'alpha_floor.json'


def _series(topics: dict):
    """Return stamps [s], estimate and truth (θa, θb, α×3) [rad] and axle speeds per group."""
    vehicle = load_vehicle(config_path('vehicle.yaml'))
    index = [[i for i, w in enumerate(vehicle.wheels) if w.group == g] for g in GROUPS]
    truth = {ns: np.asarray(m.position) for ns, m in topics['sim/body_configuration']}
    axle = {ns: np.abs(np.asarray(m.velocity)) for ns, m in topics['sim/wheel_ground_truth']}
    times, est, tru, speed = [], [], [], []
    for ns, msg in topics['body_configuration']:
        if ns in truth and ns in axle:
            times.append(ns * 1e-9)
            est.append(np.asarray(msg.position))
            tru.append(truth[ns])
            speed.append([axle[ns][i].mean() for i in index])
    return np.array(times), np.array(est), np.array(tru), np.array(speed)


def analyse(times, est, tru, speed, dt: float, front_link: float) -> dict:
    """Return the per-group figures of one run (see the module docstring)."""
    alpha_e, alpha_t = np.degrees(est[:, 2:]), np.degrees(tru[:, 2:])
    n = len(times)
    flat_all = np.all(np.abs(alpha_t) < FLAT_DEG, axis=1)
    angle_err = est[flat_all, :2] - tru[flat_all, :2]
    angle_rms = np.sqrt(np.mean(angle_err ** 2, axis=0))
    sigma_z = front_link * float(np.sqrt(np.mean(angle_err.sum(axis=1) ** 2)))
    groups = {}
    for k, group in enumerate(GROUPS):
        err2 = (alpha_e[:, k] - alpha_t[:, k]) ** 2
        jumps = np.flatnonzero(np.abs(np.diff(alpha_t[:, k])) > JUMP_DEG) + 1
        near = np.zeros(n, bool)
        for j in jumps:
            near[max(0, j - WINDOW):j + WINDOW] = True
        floor = {}
        for d in DELAYS:
            lagged = np.concatenate([np.full(d, alpha_t[0, k]), alpha_t[:-d, k]])
            floor[d] = (alpha_t[:, k] - lagged) ** 2
        samples_to_see = []
        for j in jumps if group == 'front' else ():
            # Only the front group meets a jump unannounced: the others find it on the trail.
            after = j + np.arange(1, 6)
            after = after[after < n]
            step = abs(alpha_t[min(j + 2, n - 1), k] - alpha_t[j - 1, k])
            rise = speed[after, k].mean() * dt * math.sin(math.radians(step)) if len(after) else 0
            samples_to_see.append(math.ceil(3 * math.sqrt(2) * sigma_z / rise)
                                  if rise > 1e-4 else None)
        flat = (np.abs(alpha_t[:, k]) < FLAT_DEG) & ~near
        groups[group] = {
            'rms_deg': float(np.sqrt(err2.mean())),
            'jump_share': float(err2[near].sum() / err2.sum()) if err2.sum() else 0.0,
            'floor_rms_deg': {d: float(np.sqrt(f.mean())) for d, f in floor.items()},
            'hybrid_rms_deg': {d: float(np.sqrt(np.where(near, floor[d], err2).mean()))
                               for d in HYBRID_DELAYS},
            'flat_rms_deg': float(np.sqrt(err2[flat].mean())) if flat.any() else None,
            'jumps': len(jumps), 'samples_to_see': samples_to_see}
    return {'samples': n, 'angle_noise_deg': np.degrees(angle_rms).tolist(),
            'front_height_noise_mm': 1e3 * sigma_z, 'groups': groups}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', type=int, default=6)
    parser.add_argument('--profile', default='calibrated')
    parser.add_argument('--scenarios', nargs='+', default=['slope', 'step'])
    parser.add_argument('--out', type=Path, default=OUT)
    args = parser.parse_args(argv)
    vehicle = load_vehicle(config_path('vehicle.yaml'))
    front_link = vehicle.links['front'].length_m
    report = {'profile': args.profile, 'controller': 'proposed', 'engine': 'core',
              'seeds': list(range(args.seeds)), 'jump_deg': JUMP_DEG, 'window_samples': WINDOW,
              'flat_deg': FLAT_DEG, 'scenarios': {}}
    for scenario in args.scenarios:
        runs = []
        for seed in range(args.seeds):
            result = run_episode(EpisodeSpec(scenario, 'proposed', args.profile, seed),
                                 engine='core', keep_topics=True)
            times, est, tru, speed = _series(result.extra['topics'])
            dt = float(np.median(np.diff(times)))
            row = analyse(times, est, tru, speed, dt, front_link)
            row.update(seed=seed, outcome=result.outcome)
            runs.append(row)
        mean = {}
        for group in GROUPS:
            rows = [r['groups'][group] for r in runs]
            mean[group] = {
                'rms_deg': round(float(np.mean([r['rms_deg'] for r in rows])), 2),
                'jump_share': round(float(np.mean([r['jump_share'] for r in rows])), 2),
                'floor_rms_deg': {d: round(float(np.mean([r['floor_rms_deg'][d] for r in rows])),
                                           2) for d in DELAYS},
                'hybrid_rms_deg': {d: round(float(np.mean([r['hybrid_rms_deg'][d]
                                                           for r in rows])), 2)
                                   for d in HYBRID_DELAYS},
                'flat_rms_deg': round(float(np.mean([r['flat_rms_deg'] for r in rows
                                                     if r['flat_rms_deg'] is not None])), 2),
                'samples_to_see': sorted({s for r in rows for s in r['samples_to_see']
                                          if s is not None})}
        report['scenarios'][scenario] = {'mean': mean, 'runs': runs,
                                         'front_height_noise_mm': round(float(np.mean(
                                             [r['front_height_noise_mm'] for r in runs])), 2)}
        for group in GROUPS:
            m = mean[group]
            floors = ' '.join(f'{d}:{v:.2f}' for d, v in m['floor_rms_deg'].items())
            hybrid = ' '.join(f'{d}:{v:.2f}' for d, v in m['hybrid_rms_deg'].items())
            print(f'{scenario:6s} {group:6s} RMS {m["rms_deg"]:5.2f}  at jumps '
                  f'{100 * m["jump_share"]:3.0f} %  flat {m["flat_rms_deg"]:4.2f}  floor d='
                  f'{floors}  hybrid d={hybrid}  samples to see {m["samples_to_see"]}',
                  flush=True)
        print(f'{scenario:6s} front height noise '
              f'{report["scenarios"][scenario]["front_height_noise_mm"]:.2f} mm')
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=1) + '\n', encoding='utf-8')
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
