"""Benchmark the simulator alone: real-time factor with open-loop torques, per wheel model.

Runs ``VehicleSimulator`` in-process (no ROS) on the step scenario with constant forward
torques, for each wheel model and physics rate, and writes
``bench/results/sim_bench.{json,md}``. Each configuration is timed twice, runs interleaved:
with the static/kinetic friction update of every physics step (the simulator as it is) and
without it (one Coulomb coefficient, the simulator before that model), so the table shows
the friction model's cost. Usage: ``.venv/bin/python bench/sim_bench.py``.
"""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import platform
import time

import numpy as np

from chugo_vehicle.core.vehicle import load_vehicle
from chugo_vehicle.paths import config_path
from chugo_vehicle.sim.config import load_scenario, load_sim_config
from chugo_vehicle.sim.simulator import VehicleSimulator
from chugo_vehicle.sim.urdf import WHEEL_MODELS

RESULTS = Path(__file__).resolve().parent / 'results'


class SingleMuSimulator(VehicleSimulator):
    """The simulator without the per-step static/kinetic switch (μs throughout)."""

    def _update_friction(self):
        pass


def _time_run(cls, vehicle, config, torque, sim_seconds) -> tuple[float, float]:
    with cls(vehicle, config, load_scenario('step'), seed=0) as sim:
        sim.apply_torques(torque)
        steps = int(round(sim_seconds / sim.control_period_s))
        start, cpu_start = time.perf_counter(), time.process_time()
        for _ in range(steps):
            sim.step()
        wall = time.perf_counter() - start
        cpu = time.process_time() - cpu_start
    return sim_seconds / wall, sim_seconds / cpu


def measure(vehicle, wheel_model: str, physics_rate_hz: float, sim_seconds: float,
            repeats: int) -> dict:
    """Return the real-time factor statistics of one configuration."""
    config = load_sim_config(profile='paper', wheel_model=wheel_model,
                             physics_rate_hz=physics_rate_hz)
    torque = np.array([w.sign * w.drive[0] * 0.8 for w in vehicle.wheels])
    runs = {'switched': [], 'single': []}
    for _ in range(repeats):
        runs['switched'].append(_time_run(VehicleSimulator, vehicle, config, torque,
                                          sim_seconds))
        runs['single'].append(_time_run(SingleMuSimulator, vehicle, config, torque,
                                        sim_seconds))
    row = {'wheel_model': wheel_model, 'physics_rate_hz': physics_rate_hz,
           'control_rate_hz': config.control_rate_hz, 'sim_seconds': sim_seconds,
           'repeats': repeats}
    for name, values in runs.items():
        factors, cpu_factors = np.array(values).T
        suffix = '' if name == 'switched' else '_single_mu'
        row.update({f'rtf_median{suffix}': float(np.median(factors)),
                    f'rtf_min{suffix}': float(np.min(factors)),
                    f'rtf_max{suffix}': float(np.max(factors)),
                    f'rtf_cpu_median{suffix}': float(np.median(cpu_factors))})
    row['cpu_cost_fraction'] = row['rtf_cpu_median_single_mu'] / row['rtf_cpu_median'] - 1.0
    return row


def main(argv=None) -> int:
    """Run the benchmark and write the results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=5.0, help='simulated time per run')
    parser.add_argument('--repeats', type=int, default=3)
    args = parser.parse_args(argv)
    vehicle = load_vehicle(config_path('vehicle.yaml'))
    load = os.getloadavg()[0] if hasattr(os, 'getloadavg') else float('nan')
    rows = [measure(vehicle, model, rate, args.seconds, args.repeats)
            for model in WHEEL_MODELS for rate in (300.0, 1000.0)]
    result = {'benchmark': 'vehicle_sim real-time factor, open-loop torques, step scenario',
              'machine': {'cpus': os.cpu_count(), 'python': platform.python_version(),
                          'load_average_1min': load},
              'results': rows}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / 'sim_bench.json').write_text(json.dumps(result, indent=2) + '\n')
    lines = ['# Simulator real-time factor (open-loop torques)', '',
             f'{os.cpu_count()} CPUs, 1-min load average {load:.2f} at the start; '
             f'{args.repeats} runs of {args.seconds:g} s simulated each, control 100 Hz, '
             'PyBullet DIRECT.', '',
             'RTF = simulated time / wall time; "per CPU s" = simulated time / process CPU '
             'time (less sensitive to other jobs on the machine). "static/kinetic": the '
             'simulator as it is (each wheel contact switched between mu_s and mu_k every '
             'physics step); "single mu": the same without that update; cost = extra CPU '
             'time per simulated second.', '',
             '| wheel model | physics [Hz] | RTF median | min | max | per CPU s | '
             'single mu: RTF median | per CPU s | cost |',
             '|---|---|---|---|---|---|---|---|---|']
    for row in rows:
        lines.append(f'| {row["wheel_model"]} | {row["physics_rate_hz"]:g} | '
                     f'{row["rtf_median"]:.1f} | {row["rtf_min"]:.1f} | '
                     f'{row["rtf_max"]:.1f} | {row["rtf_cpu_median"]:.1f} | '
                     f'{row["rtf_median_single_mu"]:.1f} | '
                     f'{row["rtf_cpu_median_single_mu"]:.1f} | '
                     f'{100 * row["cpu_cost_fraction"]:+.0f} % |')
    (RESULTS / 'sim_bench.md').write_text('\n'.join(lines) + '\n')
    print('\n'.join(lines))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
