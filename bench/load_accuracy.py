"""Accuracy of the quasi-static load estimate (core/loads.py) against the simulator.

Runs the ROS-free closed loop (``chugo_vehicle.sim.harness``, fixed references) on flat,
slope and step and compares each group's N̂ with the simulator's measured normal force
(``truth.normal_force_n`` summed over the group). N̂ is computed from the true configuration
of the same sample and of the sample before (what the controller has, one period late). The
per-wheel split rule (``LoadModel.split``) is checked on the measured group loads.

    .venv/bin/python bench/load_accuracy.py            # writes bench/results/load_accuracy.json
"""
from __future__ import annotations

import json
from pathlib import Path
import sys

import numpy as np

from chugo_vehicle.core.kinematics import BodyConfiguration, ReferenceModel
from chugo_vehicle.core.loads import LoadModel
from chugo_vehicle.core.vehicle import GROUPS, load_vehicle
from chugo_vehicle.paths import config_path
from chugo_vehicle.sim.config import load_scenario, load_sim_config
from chugo_vehicle.sim.harness import run_closed_loop
from chugo_vehicle.sim.simulator import VehicleSimulator

#: scenario -> sim profile (slope and step at the friction that climbs the step).
CASES = {'flat': 'paper_mu04', 'slope': 'climbing', 'step': 'climbing'}


def measure(scenario: str, profile: str, seed: int = 0) -> dict:
    """Return the RMS and mean errors per group for one closed-loop run."""
    vehicle = load_vehicle(config_path('vehicle.yaml'))
    model = LoadModel(vehicle)
    groups = np.array([GROUPS.index(w.group) for w in vehicle.wheels])
    with VehicleSimulator(vehicle, load_sim_config(profile=profile), load_scenario(scenario),
                          seed=seed) as sim:
        trace = run_closed_loop(sim, ReferenceModel.FIXED)
    a = trace.arrays()
    keep = a['t_s'] >= 1.0                       # after the start transient
    measured = np.stack([a['normal_force_n'][:, groups == g].sum(axis=1) for g in range(3)],
                        axis=1)
    same = np.array([model.estimate(BodyConfiguration.from_sequence(q)).group_n
                     for q in a['configuration']])
    late = np.vstack([same[:1], same[:-1]])
    out = {'status': trace.status.text, 'samples': int(keep.sum()),
           'weight_n': model.weight_n}
    # Per wheel: the split of each group's *measured* load by the model's rule (equal over
    # the axle line, a lateral wheel unloading with its link's pitch) against the measured
    # per-wheel force — the split rule alone, without the group estimate's error.
    split = np.array([model.split(m, BodyConfiguration.from_sequence(q))
                      for m, q in zip(measured, a['configuration'])])
    equal = measured[:, groups] / np.bincount(groups, minlength=3)[groups]
    wheel = a['normal_force_n']
    out['wheel_split'] = {
        w.name: {'rms_n': float(np.sqrt(np.mean((split - wheel)[keep, i] ** 2))),
                 'rms_equal_thirds_n': float(np.sqrt(np.mean((equal - wheel)[keep, i] ** 2))),
                 'measured_mean_n': float(np.mean(wheel[keep, i]))}
        for i, w in enumerate(vehicle.wheels)}
    for name, est in (('same_sample', same), ('previous_sample', late)):
        err = (est - measured)[keep]
        out[name] = {g: {'rms_n': float(np.sqrt(np.mean(err[:, k] ** 2))),
                         'mean_n': float(np.mean(err[:, k])),
                         'measured_mean_n': float(np.mean(measured[keep, k]))}
                     for k, g in enumerate(GROUPS)}
    return out


def main() -> int:
    """Measure every case and write the JSON result."""
    results = {name: measure(name, profile) for name, profile in CASES.items()}
    path = Path(__file__).resolve().parent / 'results' / 'load_accuracy.json'
    path.write_text(json.dumps(results, indent=2) + '\n', encoding='utf-8')
    for name, r in results.items():
        rms = ', '.join(f'{g} {v["rms_n"]:.1f} N (bias {v["mean_n"]:+.1f}, of '
                        f'{v["measured_mean_n"]:.1f})' for g, v in r['same_sample'].items())
        print(f'{name:5s} {r["status"]:10s} RMS {rms}')
        split = ', '.join(f'{w} {v["rms_n"]:.1f} (thirds {v["rms_equal_thirds_n"]:.1f})'
                          for w, v in r['wheel_split'].items())
        print(f'      split RMS per wheel [N]: {split}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
