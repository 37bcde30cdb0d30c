"""Climbing study: success over seeds, per profile and per friction, proposed and fixed refs.

Runs the ROS-free closed loop of ``chugo_vehicle.sim.harness`` (references from the true
configuration, PI + common saturation) for N seeds (each seed perturbs the start, the friction
and the obstacle position: ``config/sim.yaml`` ``perturbation``) of: every profile on the
step and the slope, and a friction sweep (μs, μk = 0.75 μs) on the 0.09 m step. Writes
``bench/results/sim_climb.{json,md}``.
Usage: ``.venv/bin/python bench/sim_climb.py [--seeds 8] [--quick] [--mu 0.6,0.8,1.0,1.2]``.
"""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import time

import numpy as np

from chugo_vehicle.core.kinematics import ReferenceModel
from chugo_vehicle.core.vehicle import load_vehicle
from chugo_vehicle.paths import config_path
from chugo_vehicle.sim.config import load_scenario, load_sim_config
from chugo_vehicle.sim.harness import run_closed_loop
from chugo_vehicle.sim.simulator import RunState, VehicleSimulator

RESULTS = Path(__file__).resolve().parent / 'results'
MODELS = (ReferenceModel.FIXED, ReferenceModel.PROPOSED)
PROFILES = ('paper', 'calibrated', 'climbing')
KINETIC_RATIO = 0.75


def run(vehicle, scenario: str, profile: str, model: ReferenceModel, seed: int,
        **mu) -> dict:
    """Run one closed-loop scenario; return its outcome."""
    config = load_sim_config(profile=profile, **mu)
    with VehicleSimulator(vehicle, config, load_scenario(scenario), seed=seed) as sim:
        trace = run_closed_loop(sim, model, trace=False)
    status = trace.status
    return {'success': status.state is RunState.SUCCESS, 'status': status.text,
            't_s': round(status.t_s, 2), 'progress_m': round(status.progress_m, 3)}


def cell(vehicle, scenario, profile, model, seeds, **mu) -> dict:
    """Run ``seeds`` seeds of one cell; return the success rate and the runs."""
    start = time.perf_counter()
    runs = [run(vehicle, scenario, profile, model, seed, **mu) for seed in range(seeds)]
    config = load_sim_config(profile=profile, **mu)
    times = [r['t_s'] for r in runs if r['success']]
    return {'scenario': scenario, 'profile': profile, 'reference': model.value,
            'mu_static': config.wheel_mu_static, 'mu_kinetic': config.wheel_mu_kinetic,
            'n': seeds, 'successes': sum(r['success'] for r in runs),
            'median_success_t_s': float(np.median(times)) if times else None,
            'failures': sorted({r['status'].split(' (')[0].split(' for ')[0] for r in runs
                                if not r['success']}),
            'wall_s': round(time.perf_counter() - start, 1), 'runs': runs}


def main(argv=None) -> int:
    """Run the study and write the results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', type=int, default=8, help='seeds per cell')
    parser.add_argument('--quick', action='store_true', help='skip the friction sweep')
    parser.add_argument('--no-profiles', action='store_true', help='only the friction sweep')
    parser.add_argument('--mu', default='0.6,0.8,1.0,1.2', help='static frictions of the sweep')
    args = parser.parse_args(argv)
    vehicle = load_vehicle(config_path('vehicle.yaml'))
    load = os.getloadavg()[0]
    profiles = [] if args.no_profiles else [
        cell(vehicle, scenario, profile, model, args.seeds)
        for scenario in ('step', 'slope') for profile in PROFILES for model in MODELS]
    sweep = [] if args.quick else [
        cell(vehicle, 'step', 'paper', model, args.seeds, mu_static=mu,
             mu_kinetic=KINETIC_RATIO * mu)
        for mu in (float(v) for v in args.mu.split(',')) for model in MODELS]
    result = {'study': 'climbing over seeds (perturbed repeats), harness closed loop with the '
              'true configuration', 'seeds': args.seeds, 'load_average_1min': load,
              'profiles': profiles, 'step_friction_sweep': sweep}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / 'sim_climb.json').write_text(json.dumps(result, indent=2) + '\n')
    lines = ['# Climbing over seeds (harness, true configuration)', '',
             f'{args.seeds} seeds per cell (start x ±10 mm, yaw ±0.5°, friction ±3 %, '
             'obstacle ±5 mm); step 0.09 m, slope 45° 0.09 m; the harness gains of the day. '
             'Rows after the profiles: the friction sweep (profile paper, μs and μk '
             'overridden).', '',
             '| scenario | profile | μs / μk | reference | success | median t [s] | '
             'failures |', '|---|---|---|---|---|---|---|']
    for row in profiles + sweep:
        t = row['median_success_t_s']
        lines.append(f'| {row["scenario"]} | {row["profile"]} | {row["mu_static"]:g} / '
                     f'{row["mu_kinetic"]:g} | {row["reference"]} | '
                     f'{row["successes"]}/{row["n"]} | {"—" if t is None else f"{t:.2f}"} | '
                     f'{"; ".join(row["failures"])} |')
    (RESULTS / 'sim_climb.md').write_text('\n'.join(lines) + '\n')
    print('\n'.join(lines))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
