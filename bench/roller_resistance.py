"""Free-roller resistance: the lateral force balance of a failed step climb, and its effect.

Part 1 (``trace``): one step run per roller resistance in the core engine
(:func:`chugo_vehicle.eval.pipeline.run_pipeline`, the lockstep graph's loop in-process) with
the simulator instrumented every physics step: the world-y force of every robot contact
(tread friction of the x-driving wheels, the lateral wheels, guards, chassis), the robot's
momentum change as a check of that sum, and each lateral wheel's clearance above the terrain
against the geometric lift of a tilted roller ring, ``(r − ρ)(1 − cos θ)``.

Part 2 (``cells``): success over seeds (perturbed repeats) on the 0.09 m step at the profile
``calibrated`` for every controller mode and roller resistance, with Wilson intervals
(:func:`chugo_vehicle.eval.stats.wilson_interval`) and per run the sideways motion: the largest
offset from the start line, the largest sideways speed, how long each lateral wheel carried no
load, and the outcome. ``--scenario slope`` (or ``flat``) runs the same cells there.

The roller resistance reaches the simulator as a physics override of the profile
(``load_sim_config(..., roller_resistance=c)``); nothing else changes between cells. This is
an analysis of the plant: the value under test is chosen in docs/vehicle_model.md §2b from the
literature, not from this table.

    nice -n 10 .venv/bin/python bench/roller_resistance.py --seeds 16 --jobs 2 --base-mu 1.1167
    nice -n 10 .venv/bin/python bench/roller_resistance.py --seeds 8 --values 0,0.03 \
        --no-trace --scenario slope --split-mode '' --fixed-mu '' \
        --out bench/results/roller_resistance_slope.json

Output: bench/results/roller_resistance.json (or ``--out``).
"""
from __future__ import annotations

import argparse
from dataclasses import replace
import json
import math
import os
from pathlib import Path
import platform
import time

import numpy as np

from chugo_vehicle.eval.episode import EpisodeSpec, run_argv, run_many
from chugo_vehicle.eval.stats import wilson_interval
from chugo_vehicle.sim.config import load_sim_config

RESULTS = Path(__file__).resolve().parent / 'results'
MODES = ('fixed', 'proposed', 'oracle', 'traction')
PROFILE = 'calibrated'
HEIGHT_M = 0.09
LATERAL = ('wheel_2', 'wheel_6')        # the wheels driving along y


def _instrument(roller_resistance: float | None, detail: bool = False,
                wheels: str = 'all') -> dict:
    """Make ``vehicle_sim``'s builder use ``roller_resistance`` and record what happens sideways.

    ``wheels``: which wheels' rollers resist — ``all`` (the model), or, to take the effect
    apart, only the x-driving wheels (``x``) or only the lateral wheels (``lateral``).
    Returns the dict the instrumented simulator fills (``rows`` per control period).
    """
    from chugo_vehicle.sim import node_params
    from chugo_vehicle.sim.simulator import VehicleSimulator
    record = {'rows': []}
    if not hasattr(node_params, '_unpatched_load_sim_config'):   # a worker runs many specs
        node_params._unpatched_load_sim_config = node_params.load_sim_config
    original = node_params._unpatched_load_sim_config

    def load(*args, **kwargs):
        config = original(*args, **kwargs)
        if roller_resistance is not None:
            config = replace(config, roller_resistance=float(roller_resistance))
        return config

    class Instrumented(VehicleSimulator):
        def _setup_world(self):
            super()._setup_world()
            self._apply_subset()

        def _apply_subset(self):
            if wheels == 'all':
                return
            for i, (link, wheel) in enumerate(zip(self._wheel_joints, self.vehicle.wheels)):
                if wheel.drives_x != (wheels == 'x'):
                    self._client.changeDynamics(self._body, link,
                                                anisotropicFriction=[1.0, 0.0, 1.0])

        def _update_friction(self):
            before = getattr(self, '_wheel_mu', None)
            before = None if before is None else before.copy()
            super()._update_friction()
            if before is not None and (before != self._wheel_mu).any():
                self._apply_subset()

        def step(self):
            if detail:
                return self._detailed_step()
            sample = super().step()
            self._row(sample, None)
            return sample

        def _row(self, sample, forces):
            truth = sample.truth
            lateral = [self.wheel_names.index(n) for n in LATERAL]
            row = {'t': sample.t_s, 'x': float(truth.base_position_m[0]),
                   'y': float(truth.base_position_m[1]),
                   'vy': float(truth.base_linear_velocity_mps[1]), 'yaw': truth.yaw_rad,
                   'theta_a': truth.theta_a, 'theta_b': truth.theta_b,
                   'n_lateral': [float(truth.normal_force_n[i]) for i in lateral],
                   'n_x_wheels': float(sum(truth.normal_force_n[i]
                                           for i, w in enumerate(self.vehicle.wheels)
                                           if w.drives_x))}
            if forces is not None:
                row.update(forces)
            record['rows'].append(row)

        def _momentum(self):
            p, body = self._client, self._body
            if not hasattr(self, '_masses'):
                self._masses = [p.getDynamicsInfo(body, link)[0]
                                for link in range(-1, p.getNumJoints(body))]
            momentum = self._masses[0] * np.array(p.getBaseVelocity(body)[0])
            for j in range(p.getNumJoints(body)):
                momentum += self._masses[j + 1] * np.array(p.getLinkState(
                    body, j, computeLinkVelocity=1, computeForwardKinematics=1)[6])
            return momentum

        def _detailed_step(self):
            p, body = self._client, self._body
            names = ['base'] + [p.getJointInfo(body, j)[12].decode()
                                for j in range(p.getNumJoints(body))]
            groups = {}
            start = self._momentum()
            for _ in range(self.config.substeps):
                self._physics_step()
                for c in p.getContactPoints(bodyA=body):
                    if c[2] == body:
                        continue
                    friction = c[10] * np.array(c[11]) + c[12] * np.array(c[13])
                    # Measured here: for contacts with the step box (not the floor plane)
                    # PyBullet reports the friction directions of the other body of the pair;
                    # only with this sign does the momentum balance close (flat runs close
                    # without it, where every contact is with the plane).
                    if c[2] != self._terrain[0]:
                        friction = -friction
                    fy = c[9] * c[7][1] + friction[1]
                    key = names[c[3] + 1].replace('_link', '')
                    groups[key] = groups.get(key, 0.0) + fy / self.config.substeps
            dp = (self._momentum() - start)[1] / self.control_period_s
            clearance = {}
            for name in LATERAL:
                link = self._wheel_joints[self.wheel_names.index(name)]
                gaps = [c[8] for t in self._terrain
                        for c in p.getClosestPoints(body, t, 0.05, linkIndexA=link)]
                clearance[name] = min(gaps, default=0.05)
            self._step += 1
            self._sample = self._measure()
            x_wheels = [w.name for w in self.vehicle.wheels if w.drives_x]
            self._row(self._sample, {
                'fy_x_wheels': sum(v for k, v in groups.items() if k in x_wheels),
                'fy_lateral_wheels': sum(v for k, v in groups.items() if k in LATERAL),
                'fy_other': sum(v for k, v in groups.items()
                                if k not in x_wheels and k not in LATERAL),
                'dpy_dt': float(dp), 'clearance_m': clearance})
            return self._sample

    node_params.load_sim_config = load
    node_params.VehicleSimulator = Instrumented
    return record


def sideways(rows: list, grace_s: float = 1.0) -> dict:
    """Summarise one run's sideways motion from its per-period rows."""
    if not rows:
        return {}
    t = np.array([r['t'] for r in rows])
    dt = np.diff(t, prepend=0.0)
    y = np.array([r['y'] for r in rows])
    vy = np.array([r['vy'] for r in rows])
    n_lat = np.array([r['n_lateral'] for r in rows])
    after = t > grace_s
    unloaded = n_lat <= 0.0
    both = unloaded.all(axis=1) & after
    return {'max_abs_y_m': round(float(np.abs(y).max()), 4),
            'max_abs_vy_mps': round(float(np.abs(vy).max()), 4),
            'end_y_m': round(float(y[-1]), 4),
            'end_yaw_rad': round(float(rows[-1]['yaw']), 4),
            'max_abs_yaw_rad': round(float(np.abs([r['yaw'] for r in rows]).max()), 4),
            **{f'{name}_unloaded_s': round(float(dt[unloaded[:, k] & after].sum()), 2)
               for k, name in enumerate(LATERAL)},
            'both_unloaded_s': round(float(dt[both].sum()), 2),
            'y_travel_both_unloaded_m': round(float((np.abs(vy) * dt)[both].sum()), 4),
            'y_travel_m': round(float((np.abs(vy) * dt).sum()), 4)}


def cell_runner(spec: EpisodeSpec, engine: str, kwargs: dict):
    """Run one spec in a worker with the roller resistance of ``kwargs`` (module level)."""
    from chugo_vehicle.eval.episode import _run_one
    kwargs = dict(kwargs)
    record = _instrument(kwargs.pop('roller_resistance'), wheels=kwargs.pop('wheels', 'all'))
    result = _run_one(spec, engine, kwargs)
    result.extra['sideways'] = sideways(record['rows'])
    return result


def trace(mode: str, seed: int, roller_resistance: float, every: int = 10,
          mu_static: float | None = None) -> dict:
    """Run one instrumented step run; return its outcome and a thinned force trace."""
    from chugo_vehicle.eval.pipeline import run_pipeline
    from chugo_vehicle.core.vehicle import load_vehicle
    from chugo_vehicle.paths import config_path
    record = _instrument(roller_resistance, detail=True)
    spec = EpisodeSpec('step', mode, PROFILE, seed, height_m=HEIGHT_M, mu_static=mu_static)
    run = run_pipeline(run_argv(spec))
    vehicle = load_vehicle(config_path('vehicle.yaml'))
    ring = vehicle.wheel_radius_m - 0.5 * vehicle.wheel_width_m     # roller ring radius
    rows = record['rows']
    residual = [r['dpy_dt'] - r['fy_x_wheels'] - r['fy_lateral_wheels'] - r['fy_other']
                for r in rows]
    out = []
    for r in rows[::every]:
        out.append({
            't_s': round(r['t'], 2), 'x_m': round(r['x'], 3), 'y_m': round(r['y'], 4),
            'vy_mps': round(r['vy'], 4), 'yaw_rad': round(r['yaw'], 4),
            'theta_a': round(r['theta_a'], 3), 'theta_b': round(r['theta_b'], 3),
            'n_wheel_2_n': round(r['n_lateral'][0], 1), 'n_wheel_6_n': round(r['n_lateral'][1], 1),
            'clearance_wheel_2_mm': round(1e3 * r['clearance_m']['wheel_2'], 2),
            'clearance_wheel_6_mm': round(1e3 * r['clearance_m']['wheel_6'], 2),
            'lift_wheel_2_mm': round(1e3 * ring * (1 - math.cos(r['theta_b'])), 2),
            'lift_wheel_6_mm': round(1e3 * ring * (1 - math.cos(r['theta_b'] + r['theta_a'])),
                                     2),
            'fy_x_wheels_n': round(r['fy_x_wheels'], 3),
            'fy_lateral_wheels_n': round(r['fy_lateral_wheels'], 3),
            'fy_other_n': round(r['fy_other'], 3),
            'm_ay_n': round(r['dpy_dt'], 3),
            'roller_capacity_n': round(roller_resistance * r['n_x_wheels'], 2)})
    return {'mode': mode, 'seed': seed, 'roller_resistance': roller_resistance,
            'outcome': run.outcome, 'reason': run.reason, 't_end_s': run.t_end_s,
            'balance_residual_n': {'rms': round(float(np.sqrt(np.mean(np.square(residual)))), 4),
                                   'max_abs': round(float(np.max(np.abs(residual))), 4)},
            'sideways': sideways(rows), 'every_s': round(every * 0.01, 2), 'rows': out}


def summarise(group: dict, runs: list) -> dict:
    """Return one cell: the group's keys, successes with the Wilson CI, sideways medians."""
    n = len(runs)
    wins = sum(r.outcome == 'success' for r in runs)
    reasons = {}
    for r in runs:
        if r.outcome != 'success':
            why = r.reason.split(' (')[0].split(' for ')[0] or r.outcome
            reasons[why] = reasons.get(why, 0) + 1
    side = [r.extra.get('sideways', {}) for r in runs]
    times = [r.t_end_s for r in runs if r.outcome == 'success']

    def median(key):
        values = [x[key] for x in side if key in x]
        return round(float(np.median(values)), 4) if values else None

    return {**group, 'n': n, 'successes': wins, 'success_rate': wins / n if n else None,
            'success_ci95': wilson_interval(wins, n),
            'median_success_t_s': float(np.median(times)) if times else None,
            'failures': reasons, 'left_the_line': reasons.get('left the line', 0),
            'median_max_abs_y_m': median('max_abs_y_m'),
            'median_max_abs_vy_mps': median('max_abs_vy_mps'),
            'median_max_abs_yaw_rad': median('max_abs_yaw_rad'),
            'median_both_unloaded_s': median('both_unloaded_s'),
            'runs': [{'seed': r.spec.seed, 'outcome': r.outcome, 'reason': r.reason,
                      't_end_s': r.t_end_s, **r.extra.get('sideways', {})} for r in runs]}


def run_cell(group: dict, seeds: int, jobs: int, scenario: str = 'step') -> dict:
    """Run ``seeds`` seeds of one cell (``group``: roller_resistance, controller, wheels, mu)."""
    mu = group.get('mu_static')
    height = None if scenario == 'flat' else HEIGHT_M
    specs = [EpisodeSpec(scenario, group['controller'], PROFILE, seed, height_m=height,
                         mu_static=mu) for seed in range(seeds)]
    runs = run_many(specs, engine='core', jobs=jobs, runner=cell_runner, measure=False,
                    roller_resistance=group['roller_resistance'], wheels=group['wheels'])
    cell = summarise(group, runs)
    lo, hi = cell['success_ci95']
    print(f'| {group["roller_resistance"]:g} | {group["wheels"]} | '
          f'{"profile" if mu is None else f"{mu:g}"} | {group["controller"]} | '
          f'{cell["successes"]}/{cell["n"]} | [{lo:.2f}, {hi:.2f}] | {cell["failures"]} | '
          f'{cell["median_max_abs_y_m"]} | {cell["median_max_abs_yaw_rad"]} |', flush=True)
    return cell


def main(argv=None) -> int:
    """Run the traces and the cells; write the results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', type=int, default=16, help='seeds per cell (>= 8)')
    parser.add_argument('--values', default='0,0.015,0.03,0.06',
                        help='roller resistances to compare (comma-separated)')
    parser.add_argument('--modes', default=','.join(MODES))
    parser.add_argument('--chosen', type=float, default=0.03,
                        help='the value of the split and friction cells')
    parser.add_argument('--scenario', default='step', choices=('step', 'slope', 'flat'),
                        help='scenario of the cells (the traces are always the step)')
    parser.add_argument('--split-mode', default='fixed',
                        help='mode of the cells with the resistance on one wheel kind only '
                        '("" = none)')
    parser.add_argument('--fixed-mu', default='1.2,1.3',
                        help='static frictions of fixed at the chosen value ("" = none)')
    parser.add_argument('--base-mu', type=float, default=None,
                        help='static friction of the cells and traces without their own '
                        '(μk at the profile ratio); default: the profile value')
    parser.add_argument('--jobs', type=int, default=2, help='worker processes (<= 2 here)')
    parser.add_argument('--no-trace', action='store_true', help='skip part 1')
    parser.add_argument('--trace', default='proposed:0,fixed:4',
                        help='MODE:SEED runs to trace at 0 and the chosen value')
    parser.add_argument('--out', type=Path, default=RESULTS / 'roller_resistance.json')
    args = parser.parse_args(argv)
    if args.seeds < 8:
        parser.error('--seeds must be >= 8 for a success rate worth a CI')
    values = [float(v) for v in args.values.split(',')]
    modes = [m.strip() for m in args.modes.split(',') if m.strip()]
    started = time.time()
    load = os.getloadavg()[0]
    profile = load_sim_config(profile=PROFILE)
    traces = []
    if not args.no_trace:
        for item in args.trace.split(','):
            mode, seed = item.split(':')
            traces += [trace(mode, int(seed), value, mu_static=args.base_mu)
                       for value in (0.0, args.chosen)]
    print('| roller resistance | on wheels | μs | mode | success | Wilson 95 % | failures | '
          'median max abs y [m] | median max abs yaw [rad] |')
    print('|---|---|---|---|---|---|---|---|---|')
    base = args.base_mu
    groups = [{'roller_resistance': v, 'controller': m, 'wheels': 'all', 'mu_static': base}
              for v in values for m in modes]
    groups += [{'roller_resistance': args.chosen, 'controller': args.split_mode,
                'wheels': w, 'mu_static': base} for w in ('x', 'lateral') if args.split_mode]
    groups += [{'roller_resistance': value, 'controller': 'fixed', 'wheels': 'all',
                'mu_static': float(mu)}
               for mu in args.fixed_mu.split(',') if mu.strip()
               for value in (0.0, args.chosen)]
    cells = [run_cell(group, args.seeds, args.jobs, args.scenario) for group in groups]
    out = {'study': f'free-roller resistance, {args.scenario} (core engine, perturbed '
                    'repeats)', 'scenario': args.scenario,
           'profile': PROFILE, 'height_m': None if args.scenario == 'flat' else HEIGHT_M,
           'profile_mu': [profile.wheel_mu_static, profile.wheel_mu_kinetic],
           'seeds': args.seeds, 'values': values, 'chosen': args.chosen, 'modes': modes,
           'engine': 'core', 'jobs': args.jobs, 'load_average_1min': load,
           'machine': platform.processor() or platform.machine(),
           'date': time.strftime('%Y-%m-%d', time.gmtime()),
           'wall_s': round(time.time() - started, 1),
           'errors': sum(c['failures'].get('error', 0) for c in cells),
           'cells': cells, 'traces': traces}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1) + '\n')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
