"""Why ``traction`` slips more than ``proposed`` on the slope: a diagnosis on tuning plants.

Four parts, all with the in-process core engine (the node pipeline) on plants that are not
the evaluation's (seeds 10-17; slope heights 0.07 / 0.09 m at the ``climbing`` profile and
0.06 m at ``calibrated``; docs/traction.md, "Why traction slips more on the slope"):

1. ``--part caps``: how often the allocation moves torque on the slope, and which wheels are
   beyond their limit μ̂·N̂·r when it does;
2. ``--part pushes``: every x wheel's push (torque along +x) and speed error, averaged over
   phases of one run, for fixed / proposed / traction: the per-wheel PI loops hold an
   internal force (wheels braking against others) that the traction caps make larger;
3. ``--part variants``: outcomes, slip and disturbance of the modes and of two prototype
   changes of the traction mode, on slope and step tuning plants:
   ``mu3`` (μ̂ three times the floor's μs: no cap ever binds, i.e. proposed),
   ``hold`` (the allocation's cap counts as a saturation for the PID's conditional
   integration: a capped wheel's integrator holds while its error pushes outwards),
   ``hold_braking`` (the same, only for wheels braking against the set's push),
   ``load_split`` (slope only: every set's pushes replaced by the load-proportional split
   ``p_i = N̂_i·(λ₁ + λ₂·y_i)`` that keeps the set's push and yaw moment, the caps after).
   The stored ``variants`` were measured before the integral sharing below existed, so
   their "as shipped" traction is today's ``integral_sharing: 0``;
4. ``--part sharing``: the traction mode's ``integral_sharing`` (core/allocation.py
   ``share_integrals``) swept over :data:`SHARES` on all eight tuning plants, against
   proposed: the measurement the default 0.2 was chosen from (docs/traction.md §7).

    .venv/bin/python bench/traction_slope.py [--part caps pushes variants sharing] [--out FILE]

A run of some parts keeps the other parts already in the output file.

The prototypes patch the core classes in this process only; the package is unchanged.
"""
from __future__ import annotations

import argparse
import collections
import json
from pathlib import Path
import statistics
import sys

import numpy as np

from chugo_vehicle.core import allocation, pid
from chugo_vehicle.core.vehicle import load_vehicle
from chugo_vehicle.eval import episode, stages
from chugo_vehicle.eval.episode import EpisodeSpec
from chugo_vehicle.paths import config_path
from chugo_vehicle.sim.config import load_sim_config

OUT = Path(__file__).resolve().parent / 'results' / 'traction_slope.json'
SEEDS = range(10, 18)
PLANTS = {'slope': [('climbing', 0.07), ('climbing', 0.09), ('calibrated', 0.06)],
          'step': [('climbing', 0.07), ('climbing', 0.08), ('climbing', 0.09),
                   ('calibrated', 0.06), ('calibrated', 0.07)]}
VEHICLE = load_vehicle(config_path('vehicle.yaml'))
#: push along +x of each wheel's torque (sign · drive_x); 0 for the lateral wheels
PUSH = np.array([w.sign * np.sign(w.drive[0]) if w.drives_x else 0.0 for w in VEHICLE.wheels])
GROUP_X = {g: [i for i, w in enumerate(VEHICLE.wheels) if w.group == g and w.drives_x]
           for g in ('rear', 'middle', 'front')}


def _patch_hold(braking_only: bool):
    """Let the allocation's cap hold a capped wheel's integrator (restored by the caller)."""
    saved = pid.WheelPid.update, pid.ControlStep.step

    def update(self, reference, measured, dt_s):
        self._before = self._integral.copy()
        self._last = saved[0](self, reference, measured, dt_s)
        return self._last

    def step(self, t, reference, omega, allocate=None):
        if allocate is None:
            return saved[1](self, t, reference, omega, allocate)

        def hold(raw, torque, c):
            new, c_new = allocate(raw, torque, c)
            error = self.pid._last.error
            cut = (np.abs(new) < np.abs(torque) * (1.0 - 1e-9)) & \
                (np.sign(error) == np.sign(raw)) & (error != 0.0)
            if braking_only:
                push = PUSH * raw
                cut &= push * np.sign(np.sum(push)) < 0.0
            self.pid._integral = np.where(cut, self.pid._before, self.pid._integral)
            return new, c_new
        return saved[1](self, t, reference, omega, hold)

    pid.WheelPid.update, pid.ControlStep.step = update, step

    def restore():
        pid.WheelPid.update, pid.ControlStep.step = saved
    return restore


def _patch_load_split():
    """Replace every set's pushes by the load-proportional split (restored by the caller)."""
    saved = allocation.TorqueAllocator._redistribute

    def split(push, limit, loads, y):
        w = np.maximum(loads, 1e-9)
        a = np.vstack([np.ones_like(y), y])
        try:
            lam = np.linalg.solve((a * w) @ a.T, a @ push)
        except np.linalg.LinAlgError:
            return saved(push, limit, loads, y)
        p = w * (a.T @ lam)
        return p if np.all(np.abs(p) <= limit) else saved(push, limit, loads, y)

    allocation.TorqueAllocator._redistribute = staticmethod(split)

    def restore():
        allocation.TorqueAllocator._redistribute = staticmethod(saved)
    return restore


def _patch_sharing(share: float):
    """Run the traction mode with ``integral_sharing`` = ``share`` (restored by the caller)."""
    saved = stages.allocate_traction

    def allocate(allocator, wheel_pid, raw, loads, angles, torque_max_nm, _share):
        return saved(allocator, wheel_pid, raw, loads, angles, torque_max_nm, share)

    stages.allocate_traction = allocate

    def restore():
        stages.allocate_traction = saved
    return restore


def _run(scenario, controller, profile, seed, height, variant='as shipped'):
    extra = []
    restore = None
    if variant == 'load_split':
        restore = _patch_load_split()
    elif variant == 'mu3':      # the floor's μs as chugo run would assume it, times 3
        floor = load_sim_config(profile=profile).wheel_mu_static
        extra = ['--traction-mu', repr(3.0 * floor)]
    elif variant in ('hold', 'hold_braking'):
        restore = _patch_hold(variant == 'hold_braking')
    elif variant.startswith('share_'):       # share_<integral_sharing>
        restore = _patch_sharing(float(variant[len('share_'):]))
    argv = episode.run_argv
    episode.run_argv = lambda spec: argv(spec) + extra
    try:
        return episode.run_core(EpisodeSpec(scenario, controller, profile, seed, height))
    finally:
        episode.run_argv = argv
        if restore is not None:
            restore()


def part_caps() -> dict:
    """Share of slope cycles whose torques the allocation moves; the wheels beyond limit."""
    counts, over, ratios = collections.Counter(), collections.Counter(), {}
    original = allocation.TorqueAllocator.allocate

    def allocate(self, torques, loads, torque_max, angles=None):
        result = original(self, torques, loads, torque_max, angles)
        counts['cycles'] += 1
        if result.moved_nm > 1e-12:
            counts['moved'] += 1
            push = self._sign * self._x_dir * np.asarray(torques, dtype=float)
            limit = self.mu * np.maximum(np.asarray(loads, dtype=float), 0.0) * self.r
            for i in self._x_wheels:
                if abs(push[i]) > limit[i]:
                    name = VEHICLE.wheels[i].name
                    over[name] += 1
                    ratios.setdefault(name, []).append(float(push[i] / max(limit[i], 1e-9)))
        return result

    allocation.TorqueAllocator.allocate = allocate
    try:
        for seed in range(10, 14):
            _run('slope', 'traction', 'climbing', seed, 0.07)
    finally:
        allocation.TorqueAllocator.allocate = original
    return {'plant': 'climbing slope 0.07 m, seeds 10-13', 'cycles': counts['cycles'],
            'moved_share': round(counts['moved'] / max(counts['cycles'], 1), 3),
            'beyond_limit_cycles': dict(over),
            'push_over_limit_median': {k: round(statistics.median(v), 2)
                                       for k, v in ratios.items()}}


def part_pushes() -> dict:
    """Mean push [N·m] and speed error [rad/s] per group over phases of one tuning run."""
    rows, record = {}, []
    original = stages.ControllerStage.answer

    def answer(self, t, omega):
        out = original(self, t, omega)
        if out is not None and self._refs:
            record.append((t, PUSH * out, PUSH * (omega - self._refs[-1][1])))
        return out

    stages.ControllerStage.answer = answer
    try:
        for mode in ('fixed', 'proposed', 'traction'):
            record.clear()
            result = _run('slope', mode, 'climbing', 10, 0.07)
            rows[mode] = {'slip_pct': round(result.slip['average'], 3), 'phases': {}}
            for low, high in ((0.3, 1.5), (1.5, 2.5), (3.0, 4.5)):
                inside = [(p, e) for t, p, e in record if low <= t < high]
                pushes = np.array([p for p, _ in inside])
                errors = np.array([e for _, e in inside])
                rows[mode]['phases'][f'{low}-{high} s'] = {
                    g: {'push_nm': round(float(pushes[:, idx].mean()), 3),
                        'speed_error_radps': round(float(errors[:, idx].mean()), 4)}
                    for g, idx in GROUP_X.items()}
    finally:
        stages.ControllerStage.answer = original
    return {'plant': 'climbing slope 0.07 m, seed 10 (0.3-1.5 s: floor before the ramp)',
            'modes': rows}


def _summary(runs) -> dict:
    slip = [r.slip['average'] for r in runs if r.slip]
    dist = [r.disturbance['average'] for r in runs if r.disturbance]
    return {'success': sum(r.outcome == 'success' for r in runs),
            'slip_pct_mean': round(statistics.mean(slip), 3) if slip else None,
            'disturbance_pct_mean': round(statistics.mean(dist), 3) if dist else None}


def part_variants() -> list:
    """Outcomes, slip and disturbance of the modes and the prototypes on tuning plants."""
    cases = [('proposed', 'as shipped'), ('traction', 'as shipped'), ('traction', 'mu3'),
             ('traction', 'hold'), ('traction', 'hold_braking'), ('traction', 'load_split')]
    rows = []
    for scenario, plants in PLANTS.items():
        for controller, variant in cases:
            if scenario == 'step' and variant in ('mu3', 'load_split'):
                continue
            for profile, height in plants:
                runs = [_run(scenario, controller, profile, s, height, variant) for s in SEEDS]
                row = {'scenario': scenario, 'controller': controller, 'variant': variant,
                       'profile': profile, 'height_m': height, 'seeds': list(SEEDS),
                       **_summary(runs)}
                rows.append(row)
                print(f'{scenario} {profile} {height} m {controller:8s} {variant:12s} '
                      f'{row["success"]}/8 slip {row["slip_pct_mean"]} dist '
                      f'{row["disturbance_pct_mean"]}', flush=True)
    return rows


#: the integral_sharing values of ``--part sharing`` (0: one integrator per wheel, as before)
SHARES = (0.0, 0.02, 0.05, 0.1, 0.2, 1.0)


def part_sharing() -> dict:
    """Traction's ``integral_sharing`` swept on every tuning plant, against proposed.

    The rule that chose the default: the lowest mean slip over the eight tuning plants, with a
    mean disturbance no worse and no fewer step climbs than one integrator per wheel (share
    0).
    """
    cases = [('proposed', None)] + [('traction', share) for share in SHARES]
    rows = []
    for controller, share in cases:
        label = controller if share is None else f'traction share {share:g}'
        plants = []
        for scenario, heights in PLANTS.items():
            for profile, height in heights:
                variant = 'as shipped' if share is None else f'share_{share!r}'
                runs = [_run(scenario, controller, profile, s, height, variant) for s in SEEDS]
                plants.append({'scenario': scenario, 'profile': profile, 'height_m': height,
                               **_summary(runs)})
                print(f'{label:22s} {scenario} {profile} {height} m {plants[-1]}', flush=True)
        row = {'controller': controller, 'integral_sharing': share, 'plants': plants}
        for scenario in PLANTS:
            mine = [p for p in plants if p['scenario'] == scenario]
            row[scenario] = {
                'success': sum(p['success'] for p in mine),
                'slip_pct_mean': round(statistics.mean(p['slip_pct_mean'] for p in mine), 3),
                'disturbance_pct_mean': round(statistics.mean(p['disturbance_pct_mean']
                                                              for p in mine), 3)}
        row['all'] = {k: round(statistics.mean(p[k] for p in plants), 3)
                      for k in ('slip_pct_mean', 'disturbance_pct_mean')}
        rows.append(row)
        print(f'{label:22s} means {row["slope"]} {row["step"]} {row["all"]}', flush=True)
    return {'seeds': list(SEEDS), 'rule': ' '.join(part_sharing.__doc__.split('\n\n')[1].split()),
            'rows': rows}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--part', nargs='+', choices=('caps', 'pushes', 'variants', 'sharing'),
                        default=['caps', 'pushes', 'variants'])
    parser.add_argument('--out', type=Path, default=OUT)
    args = parser.parse_args(argv)
    out = {'command': 'nice -n 5 .venv/bin/python bench/traction_slope.py --part '
                      + ' '.join(args.part)}
    parts = {'caps': part_caps, 'pushes': part_pushes, 'variants': part_variants,
             'sharing': part_sharing}
    if args.out.exists():           # keep the parts not measured this time
        out = {**json.loads(args.out.read_text()), **out}
    for name in args.part:
        out[name] = parts[name]()
        if name not in ('variants', 'sharing'):
            print(json.dumps(out[name], indent=1), flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1) + '\n')
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
