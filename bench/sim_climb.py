"""Climbing study: which profile passes the step and the slope, with proposed and fixed refs.

Runs the ROS-free closed loop of ``chugo_vehicle.sim.harness`` (references from the true
configuration, PI + common saturation) for every scenario × profile × reference model, and a
friction sweep on the step, and writes ``bench/results/sim_climb.{json,md}``.
Usage: ``.venv/bin/python bench/sim_climb.py [--quick]``.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path
import time

import numpy as np

from chugo_vehicle.core.kinematics import ReferenceModel
from chugo_vehicle.core.vehicle import load_vehicle
from chugo_vehicle.paths import config_path
from chugo_vehicle.sim.config import load_scenario, load_sim_config
from chugo_vehicle.sim.harness import run_closed_loop
from chugo_vehicle.sim.simulator import VehicleSimulator

RESULTS = Path(__file__).resolve().parent / 'results'
MODELS = (ReferenceModel.PROPOSED, ReferenceModel.FIXED)


def run(vehicle, scenario: str, profile: str, model: ReferenceModel, **overrides) -> dict:
    """Run one closed-loop scenario; return its outcome and a few measures."""
    config = load_sim_config(profile=profile, **overrides)
    start = time.perf_counter()
    with VehicleSimulator(vehicle, config, load_scenario(scenario), seed=0) as sim:
        trace = run_closed_loop(sim, model)
    wall = time.perf_counter() - start
    a = trace.arrays()
    saturated = float(np.mean(a['saturation_c'] < 1.0))
    return {'scenario': scenario, 'profile': profile, 'wheel_mu': config.wheel_mu,
            'reference': model.value, 'status': trace.status.text,
            'end_t_s': round(trace.status.t_s, 2), 'progress_m': round(trace.status.progress_m, 3),
            'max_theta_a_rad': round(float(a['configuration'][:, 0].max()), 3),
            'peak_torque_nm': round(float(np.abs(a['torque_nm']).max()), 2),
            'saturated_fraction': round(saturated, 3),
            'max_chassis_contact_n': round(float(a['body_contact_n'].max()), 1),
            'wall_s': round(wall, 1)}


def main(argv=None) -> int:
    """Run the study and write the results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='skip the friction sweep')
    args = parser.parse_args(argv)
    vehicle = load_vehicle(config_path('vehicle.yaml'))
    rows = [run(vehicle, scenario, profile, model)
            for scenario in ('step', 'slope') for profile in ('paper_mu04', 'slope_mu04',
                                                              'climbing')
            for model in MODELS]
    sweep = [] if args.quick else [
        run(vehicle, scenario, 'paper_mu04', model, wheel_mu=mu)
        for scenario, mus in (('step', (0.6, 0.7, 0.9, 1.0)), ('slope', (0.5, 0.6)))
        for mu in mus for model in MODELS]
    result = {'study': 'climbing: scenario x profile x reference model, closed loop on the '
                       'true configuration (chugo_vehicle.sim.harness)',
              'runs': rows, 'friction_sweep': sweep}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / 'sim_climb.json').write_text(json.dumps(result, indent=2) + '\n')
    header = ['| scenario | profile | μ | reference | outcome | end t [s] | progress [m] | '
              'max θa [rad] | peak τ [N·m] | c<1 share | chassis contact [N] |', '|' + '---|' * 11]
    lines = ['# Climbing study (ROS-free closed loop, true configuration)', '',
             'Success = every axle group 0.10 m beyond the top edge, on top. Progress = '
             'rearmost group past the obstacle start.', '', *header]
    for row in rows + sweep:
        lines.append(f'| {row["scenario"]} | {row["profile"]} | {row["wheel_mu"]:g} | '
                     f'{row["reference"]} | {row["status"]} | {row["end_t_s"]} | '
                     f'{row["progress_m"]} | {row["max_theta_a_rad"]} | '
                     f'{row["peak_torque_nm"]} | {row["saturated_fraction"]} | '
                     f'{row["max_chassis_contact_n"]} |')
    (RESULTS / 'sim_climb.md').write_text('\n'.join(lines) + '\n')
    print('\n'.join(lines))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
