"""A wheel motor turns relative to its link: references with the link's pitch rate (prototype).

K(q) (docs/kinematics.md §2) gives each wheel the rolling rate s_g/r of its axle line. The
motor and its encoder turn relative to the link that carries them, so a wheel that rolls
without slip on a link pitching at θ̇_link (elevation, nose-up positive) turns its joint at
s_g/r + θ̇_link (x-driving wheels, times their mounting sign; lateral wheels, whose axle is
along x, are not affected). θ̇_link is θ̇b for the rear link (rear and middle groups) and
θ̇a + θ̇b for the front link. While the front link tilts onto a ramp at about 1 rad/s its
wheels' joints turn 25 % faster than they roll, so references without the term make them
brake against the rest (docs/kinematics.md §6c).

This bench patches the in-process reference stage (``eval/stages.ReferenceStage``, this
process only; the package is unchanged) to add the term, θ̇ from the configuration the
stage gets (estimated, or the truth for ``oracle``) by a backward difference low-passed
with τ = 20 ms (the estimator's rate filter), and runs ``proposed`` and ``oracle`` on
tuning plants (seeds 10–17; not the evaluation's), without and with the term.

    .venv/bin/python bench/link_rate.py     # writes bench/results/link_rate.json (~3 min)
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys

import numpy as np

from chugo_vehicle.core.vehicle import load_vehicle
from chugo_vehicle.eval import stages
from chugo_vehicle.eval.episode import EpisodeSpec, run_episode
from chugo_vehicle.paths import config_path

VEHICLE = load_vehicle(config_path('vehicle.yaml'))
ON_FRONT = np.array([w.link == 'front' for w in VEHICLE.wheels])
#: per wheel: mounting sign × the drive's x component (0 for the lateral wheels)
TERM = np.array([w.sign * (w.drive[0] if w.drives_x else 0.0) for w in VEHICLE.wheels])
TAU_S = 0.02
PLANTS = (('calibrated', 'slope', 0.06), ('calibrated', 'slope', 0.12),
          ('climbing', 'slope', 0.07), ('calibrated', 'step', 0.06),
          ('climbing', 'step', 0.07), ('climbing', 'step', 0.08))
SEEDS = range(10, 18)
OUT = Path(__file__).resolve().parent / 'results' / 'link_rate.json'
_STATE = {'on': False}
_INIT, _UPDATE = stages.ReferenceStage.__init__, stages.ReferenceStage.update


def _init(self, vehicle, settings):
    _INIT(self, vehicle, settings)
    self._link_rate_prev = None


def _update(self, t, values, now_s):
    omega = _UPDATE(self, t, values, now_s)
    if omega is None or values is None or self.model.value == 'fixed' or not _STATE['on']:
        return omega
    theta_a, theta_b = float(values[0]), float(values[1])
    prev = self._link_rate_prev
    if prev is None or t <= prev[0]:
        self._link_rate_prev = (t, theta_a, theta_b, 0.0, 0.0)
        return omega
    t0, a0, b0, rate_a, rate_b = prev
    dt = t - t0
    k = dt / (TAU_S + dt)
    rate_a += k * ((theta_a - a0) / dt - rate_a)
    rate_b += k * ((theta_b - b0) / dt - rate_b)
    self._link_rate_prev = (t, theta_a, theta_b, rate_a, rate_b)
    return omega + TERM * np.where(ON_FRONT, rate_a + rate_b, rate_b)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--modes', default='proposed,oracle')
    parser.add_argument('--out', type=Path, default=OUT)
    args = parser.parse_args(argv)
    stages.ReferenceStage.__init__, stages.ReferenceStage.update = _init, _update
    rows = []
    try:
        for on in (False, True):
            _STATE['on'] = on
            for profile, scenario, height in PLANTS:
                for mode in args.modes.split(','):
                    runs = [run_episode(EpisodeSpec(scenario, mode, profile, seed,
                                                    height_m=height), engine='core')
                            for seed in SEEDS]

                    def mean(attr, key, runs=runs):
                        values = [getattr(r, attr)[key] for r in runs
                                  if getattr(r, attr) and getattr(r, attr).get(key) is not None]
                        return round(float(np.mean(values)), 2) if values else None
                    row = {'link_rate': on, 'profile': profile, 'scenario': scenario,
                           'height_m': height, 'mode': mode,
                           'slip': mean('slip', 'average'), 'slip_front': mean('slip', 'front'),
                           'disturbance': mean('disturbance', 'average'),
                           'climbs': sum(r.outcome == 'success' for r in runs)}
                    rows.append(row)
                    print(f'link_rate {on!s:5s} {profile:10s} {scenario} {height} {mode:9s} '
                          f'slip {row["slip"]:6.2f} front {row["slip_front"]:6.2f} '
                          f'dist {row["disturbance"]:6.2f} climbs {row["climbs"]}/{len(SEEDS)}',
                          flush=True)
    finally:
        stages.ReferenceStage.__init__, stages.ReferenceStage.update = _INIT, _UPDATE
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({'seeds': list(SEEDS), 'tau_s': TAU_S, 'rows': rows},
                                   indent=1) + '\n', encoding='utf-8')
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
