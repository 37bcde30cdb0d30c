"""Benchmark the kinematics core: reference computations per second (run on demand).

Writes ``bench/results/kinematics.json`` and ``.md``. Run: ``make bench`` or
``.venv/bin/python bench/kinematics_bench.py [--seconds S]``.
"""
import argparse
import json
import os
from pathlib import Path
import platform
import time

import numpy as np

from chugo_vehicle.core.kinematics import BodyConfiguration, Kinematics
from chugo_vehicle.core.vehicle import load_vehicle

REPO = Path(__file__).resolve().parent.parent
RESULTS = REPO / 'bench' / 'results'


def _rate(func, seconds: float) -> float:
    """Call ``func`` repeatedly for about ``seconds``; return calls per second."""
    count, start = 0, time.perf_counter()
    deadline = start + seconds
    while time.perf_counter() < deadline:
        for _ in range(100):
            func()
        count += 100
    return count / (time.perf_counter() - start)


def main() -> int:
    """Measure single and batched reference computations."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=2.0)
    parser.add_argument('--batch', type=int, default=10000)
    args = parser.parse_args()
    kin = Kinematics(load_vehicle(REPO / 'config' / 'vehicle.yaml'))
    q = BodyConfiguration(0.2, 0.1, 0.0, 0.5, 0.3)
    twist = np.array([0.25, 0.0, 0.1])
    single = _rate(lambda: kin.wheel_references(twist, q), args.seconds)
    rng = np.random.default_rng(0)
    batch_q = np.column_stack([rng.uniform(-0.5, 0.5, (args.batch, 2)),
                               rng.uniform(-1.2, 1.2, (args.batch, 3))])
    calls = 0.0
    if args.batch:                 # inverse_batch runs the single-q path row by row
        start = time.perf_counter()
        kin.inverse_batch(batch_q)
        calls = 1.0 / (time.perf_counter() - start)
    results = {
        'single_references_per_s': round(single, 1),
        'batch_size': args.batch,
        'batch_configurations_per_s': round(calls * args.batch, 1),
        'machine': {'python': platform.python_version(), 'numpy': np.__version__,
                    'cpus': os.cpu_count(), 'processor': platform.processor() or 'unknown'},
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / 'kinematics.json').write_text(json.dumps(results, indent=2) + '\n')
    (RESULTS / 'kinematics.md').write_text(
        '# Kinematics benchmark\n\n| measure | value |\n|---|---|\n'
        f'| single K(q)·twist per s | {single:,.0f} |\n'
        f'| batched configurations per s (N={args.batch}) | {calls * args.batch:,.0f} |\n')
    print(json.dumps(results, indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
