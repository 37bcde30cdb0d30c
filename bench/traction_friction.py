"""Lowest friction at which each mode climbs the 0.09 m step, against the static bound.

Success rate over perturbed seeds on a grid of wheel friction μs (μk = 0.75·μs, the
calibrated profile's ratio 0.8375/1.1167), core engine
(:func:`chugo_vehicle.eval.episode.run_many`, ``jobs=1``), profile ``calibrated`` with its
friction overridden (``EpisodeSpec.mu_static`` / ``mu_kinetic``, as ``chugo experiment
--calibrate`` does). The ``traction`` mode's μ̂ is the floor's μs (``chugo run``'s rule).
The static bound of docs/traction.md §4 comes from the load model: the middle group's share
of the weight on flat floor w gives μ ≥ √(w/(1−w)); the chain's own equal-share demand with
the middle wheel at the face gives the second figure.

    nice -n 10 .venv/bin/python bench/traction_friction.py --controllers fixed,proposed
    nice -n 10 .venv/bin/python bench/traction_friction.py --controllers traction

Each call merges its cells into bench/results/traction_friction.json (a cell = controller ×
μs); ``--mu-grid`` and ``--seeds`` choose the grid (default 0.8…1.4 step 0.1, 8 seeds).
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
import sys
import time

import numpy as np

from chugo_vehicle.core.kinematics import BodyConfiguration
from chugo_vehicle.core.loads import LoadModel
from chugo_vehicle.core.vehicle import load_vehicle
from chugo_vehicle.eval.episode import EpisodeSpec, run_many
from chugo_vehicle.eval.stats import wilson_interval
from chugo_vehicle.paths import config_path

OUT = Path(__file__).resolve().parent / 'results' / 'traction_friction.json'
KINETIC_RATIO = 0.75          # μk / μs of the calibrated profile (0.837525 / 1.1167)


def static_bound() -> dict:
    """Return the middle group's flat share w, μ* = √(w/(1−w)) and the face demand."""
    model = LoadModel(load_vehicle(config_path('vehicle.yaml')))
    flat = model.estimate(BodyConfiguration())
    share = float(flat.group_n[1] / model.weight_n)
    face = model.estimate(BodyConfiguration(0.0, 0.0, 0.0, math.pi / 2, 0.0))
    return {'middle_share_flat': share,
            'mu_bound_flat_share': math.sqrt(share / (1.0 - share)),
            'face_friction_demand': face.friction_demand,
            'face_group_n': [float(v) for v in face.group_n]}


def lowest_climbing(cells: list, controller: str, rate: float = 0.5):
    """Return the smallest μs from which every grid point up has success ≥ ``rate``."""
    rows = sorted((c['mu_static'], c['success_rate']) for c in cells
                  if c['controller'] == controller)
    lowest = None
    for mu, r in reversed(rows):
        if r < rate:
            break
        lowest = mu
    return lowest


def main(argv=None) -> int:
    """Run the grid for the given controllers and merge the result."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--controllers', default='fixed,proposed,traction')
    p.add_argument('--mu-grid', default='0.8,0.9,1.0,1.1,1.2,1.3,1.4')
    p.add_argument('--seeds', type=int, default=8)
    p.add_argument('--height', type=float, default=0.09)
    p.add_argument('--profile', default='calibrated')
    p.add_argument('--out', default=str(OUT))
    a = p.parse_args(argv)
    mus = [float(v) for v in a.mu_grid.split(',')]
    controllers = a.controllers.split(',')
    specs = [EpisodeSpec('step', ctl, a.profile, seed, height_m=a.height, mu_static=mu,
                         mu_kinetic=round(KINETIC_RATIO * mu, 6))
             for ctl in controllers for mu in mus for seed in range(a.seeds)]
    start = time.monotonic()
    results = run_many(specs, engine='core', jobs=1)
    out_path = Path(a.out)
    doc = json.loads(out_path.read_text(encoding='utf-8')) if out_path.exists() else {}
    cells = [c for c in doc.get('cells', []) if c['controller'] not in controllers or
             c['mu_static'] not in mus or c.get('height_m') != a.height]
    for ctl in controllers:
        for mu in mus:
            runs = [r for r in results if r.spec.controller == ctl and r.spec.mu_static == mu]
            wins = sum(r.success for r in runs)
            lo, hi = wilson_interval(wins, len(runs))
            reasons = {}
            for r in runs:
                key = r.outcome if r.success else f'{r.outcome}: {r.reason.split("(")[0].strip()}'
                reasons[key] = reasons.get(key, 0) + 1
            cells.append({'controller': ctl, 'mu_static': mu,
                          'mu_kinetic': round(KINETIC_RATIO * mu, 6), 'height_m': a.height,
                          'runs': len(runs), 'successes': wins,
                          'success_rate': wins / len(runs) if runs else float('nan'),
                          'success_ci95': [lo, hi], 'outcomes': reasons,
                          'counters': {k: int(np.sum([r.extra.get('counters', {}).get(k, 0)
                                                      for r in runs]))
                                       for k in ('allocation_infeasible',
                                                 'allocation_no_configuration')}})
            print(f'{ctl:9s} mu_s {mu:.2f}: {wins}/{len(runs)}  {reasons}', flush=True)
    cells.sort(key=lambda c: (c['controller'], c['height_m'], c['mu_static']))
    present = sorted({c['controller'] for c in cells})
    doc = {'command': 'nice -n 10 .venv/bin/python bench/traction_friction.py '
                      '--controllers <list>',
           'profile': a.profile, 'kinetic_ratio': KINETIC_RATIO, 'engine': 'core',
           'static_bound': static_bound(), 'cells': cells,
           'lowest_mu_static_50pct': {c: lowest_climbing(cells, c) for c in present},
           'wall_s_last_call': time.monotonic() - start}
    out_path.write_text(json.dumps(doc, indent=1) + '\n', encoding='utf-8')
    return 0


if __name__ == '__main__':
    sys.exit(main())
