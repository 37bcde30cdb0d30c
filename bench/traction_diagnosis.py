"""Why the ``traction`` mode climbs worse than ``proposed``: per-wheel traces on the step.

Runs the core engine (:func:`chugo_vehicle.eval.pipeline.run_pipeline`, the lockstep graph's
loop in-process) for ``proposed`` and ``traction`` and records, per control period, every
wheel's PID torque, the torque sent, the load estimate N̂ the allocation used, its
feasibility, the simulator's measured normal force per wheel, the contact angle and the slip.
It then summarises by phase of the climb (which group is at the face) and where a failed run
stopped.

    nice -n 10 .venv/bin/python bench/traction_diagnosis.py --profile calibrated --seeds 0,1,2
    nice -n 10 .venv/bin/python bench/traction_diagnosis.py --profile climbing --height 0.09

Output: bench/results/traction_diagnosis.json (or ``--out``). This is an analysis tool: it
runs the evaluation's plant to *look*, nothing is chosen from it.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys

import numpy as np

from chugo_vehicle.core.vehicle import GROUPS, load_vehicle
from chugo_vehicle.eval import stages
from chugo_vehicle.eval.episode import EpisodeSpec, run_argv
from chugo_vehicle.eval.pipeline import run_pipeline
from chugo_vehicle.paths import config_path

#: Phases by which group's contact angle is face-like (> 60°) — the climb's order.
FACE_RAD = np.radians(60.0)


class _Recorder:
    """Wrap ControllerStage._allocate to keep what the allocation saw and did."""

    def __init__(self):
        self.rows = {}
        self._orig = stages.ControllerStage._allocate
        recorder = self

        def wrapped(stage, t, raw, torque, c):
            q = stages.matched_configuration(stage._configs, t,
                                             stage.settings.configuration_timeout_s)
            out_torque, out_c = recorder._orig(stage, t, raw, torque, c)
            est = stage.loads.estimate(q) if q is not None else None
            feasible = None
            if est is not None:
                feasible = stage.allocator.allocate(
                    raw, est.wheel_n, stage.settings.gains.torque_max_nm).feasible
            recorder.rows[round(t, 6)] = {
                'raw': np.asarray(raw, float).copy(), 'pid_out': np.asarray(torque).copy(),
                'sent': np.asarray(out_torque, float).copy(), 'c': float(out_c),
                'n_hat': None if est is None else est.wheel_n.copy(),
                's_hat': None if est is None else est.friction_demand,
                'feasible': feasible}
            return out_torque, out_c

        self.wrapped = wrapped

    def __enter__(self):
        stages.ControllerStage._allocate = self.wrapped
        return self

    def __exit__(self, *exc):
        stages.ControllerStage._allocate = self._orig


def _series(topic, field):
    return np.array([getattr(m, field) for _, m in topic], dtype=float)


def analyse(spec: EpisodeSpec) -> dict:
    """Run one episode and return its per-phase summary."""
    vehicle = load_vehicle(config_path('vehicle.yaml'))
    names = list(vehicle.wheel_names)
    sign = np.array([w.sign for w in vehicle.wheels], float)
    xdrive = np.array([abs(w.drive[0]) > 0.5 for w in vehicle.wheels])
    group = np.array([GROUPS.index(w.group) for w in vehicle.wheels])
    with _Recorder() as rec:
        run = run_pipeline(run_argv(spec))
    tp = run.topics
    t = np.array([ns * 1e-9 for ns, _ in tp['wheel_states']])
    omega = _series(tp['wheel_states'], 'velocity')
    normal = _series(tp['sim/wheel_ground_truth'], 'effort')
    angle = _series(tp['sim/wheel_ground_truth'], 'position')
    axle = _series(tp['sim/wheel_ground_truth'], 'velocity')
    eff_t = {round(ns * 1e-9, 6): np.array(m.effort) for ns, m in tp['wheel_effort_commands']}
    sent = np.array([eff_t.get(round(x, 6), np.full(len(names), np.nan)) for x in t])
    x = np.array([m.pose.pose.position.x for _, m in tp['sim/odom']])
    slip = sign * omega * vehicle.wheel_radius_m - axle
    n = len(t)
    raw = np.full((n, len(names)), np.nan)
    nhat = np.full((n, len(names)), np.nan)
    feas = np.full(n, np.nan)
    for k, tk in enumerate(t):
        # the torque answering sample t is computed at t
        row = rec.rows.get(round(tk, 6))
        if row is None:
            continue
        raw[k] = row['raw']
        if row['n_hat'] is not None:
            nhat[k] = row['n_hat']
            feas[k] = 1.0 if row['feasible'] else 0.0
    # Phase: which group touches a face-like ground (true contact angle of its wheels).
    group_angle = np.stack([np.nanmax(np.where(group == g, angle, np.nan), axis=1)
                            for g in range(3)], axis=1)
    phase = np.full(n, 'rolling', dtype=object)
    for g, name in enumerate(GROUPS):
        phase[group_angle[:, g] > FACE_RAD] = f'{name}_face'
    out = {'spec': spec.label(), 'outcome': run.outcome, 'reason': run.reason,
           't_end_s': run.t_end_s, 'counters': run.counters,
           'x_end_m': float(x[-1]), 'phases': {}}
    tmax = vehicle.motor.torque_limit_nm
    for ph in ('rolling', 'front_face', 'middle_face', 'rear_face'):
        m = (phase == ph) & (t > 0.5)
        if not m.any():
            continue
        d = {'samples': int(m.sum()), 'duration_s': float(m.sum() * 0.01)}
        for key, arr in (('raw_push_nm', sign * raw), ('sent_push_nm', sign * sent),
                         ('normal_true_n', normal), ('normal_hat_n', nhat),
                         ('slip_mps', slip)):
            d[key] = {nm: round(float(np.nanmean(arr[m, i])), 3)
                      for i, nm in enumerate(names)}
        d['at_tmax_share'] = {nm: round(float(np.mean(np.abs(sent[m, i]) > 0.98 * tmax)), 3)
                              for i, nm in enumerate(names)}
        d['x_push_sent_n'] = round(float(np.nanmean(
            np.sum((sign * sent)[m][:, xdrive], axis=1)) / vehicle.wheel_radius_m), 2)
        d['x_push_raw_n'] = round(float(np.nanmean(
            np.sum((sign * raw)[m][:, xdrive], axis=1)) / vehicle.wheel_radius_m), 2)
        d['feasible_share'] = None if np.all(np.isnan(feas[m])) else \
            round(float(np.nanmean(feas[m])), 3)
        out['phases'][ph] = d
    out['last_phase'] = str(phase[-1])
    y = np.array([m.pose.pose.position.y for _, m in tp['sim/odom']])
    out['y_end_m'] = float(y[-1])
    # Time each group first met a face-like ground, and the middle axle's x when the run
    # ended: where on the step it stopped.
    out['first_face_s'] = {name: (float(t[np.argmax(phase == f'{name}_face')])
                                  if np.any(phase == f'{name}_face') else None)
                           for name in GROUPS}
    return out


def main(argv=None) -> int:
    """Run the analysis and write the JSON."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--profile', default='calibrated')
    p.add_argument('--scenario', default='step')
    p.add_argument('--height', type=float, default=None)
    p.add_argument('--seeds', default='0')
    p.add_argument('--mu-static', type=float, default=None,
                   help='override the profile friction (μk = 0.75·μs)')
    p.add_argument('--controllers', default='proposed,traction')
    p.add_argument('--out', default=str(Path(__file__).resolve().parent / 'results' /
                                        'traction_diagnosis.json'))
    a = p.parse_args(argv)
    results = []
    for seed in (int(s) for s in a.seeds.split(',')):
        for ctl in a.controllers.split(','):
            spec = EpisodeSpec(a.scenario, ctl, a.profile, seed, height_m=a.height,
                               mu_static=a.mu_static,
                               mu_kinetic=None if a.mu_static is None else 0.75 * a.mu_static)
            r = analyse(spec)
            results.append(r)
            print(json.dumps({k: r[k] for k in ('spec', 'outcome', 'reason', 't_end_s',
                                                'last_phase', 'x_end_m', 'first_face_s')}),
                  flush=True)
    Path(a.out).write_text(json.dumps(results, indent=1) + '\n', encoding='utf-8')
    return 0


if __name__ == '__main__':
    sys.exit(main())
