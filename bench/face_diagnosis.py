"""Which part of the configuration estimate costs ``proposed`` the step climb (diagnosis).

At the evaluation's 0.09 m step ``oracle`` (K(q) from the simulator's true configuration)
climbs every run and ``proposed`` (K(q) from the estimate) few. This bench runs the core
engine (the node pipeline in one process, ``chugo_vehicle.eval.pipeline``) with *hybrid*
reference sources: the reference generator's stage is replaced by one that builds its
configuration from the estimate and the simulator's truth of the same sample, one quantity
or one group at a time, so the climbs and slips say which part carries the difference.

Nothing in the package changes: the bench swaps the pipeline's ``ReferenceStage`` for
:class:`HybridReferenceStage` and wraps the simulator's ``sample``/``step`` to keep the
latest truth (the pipeline reads the truth of sample t before the reference of sample t, so
the hybrid sees the same truth ``oracle`` would). The estimator, the controller and the
simulator are untouched; a variant only chooses the q that K(q) is built from, and whether
the 60° α limit of the proposed references applies (``clip``; ``oracle`` never clips).

This is measurement, not tuning: no variant is a setting chosen on its numbers (they were
added in rounds, each round fixed before its runs), and every variant runs on the
evaluation plant (calibrated profile, 0.09 m step, seeds 0–7) and on the tuning plants
(climbing profile step 0.07 / 0.08 m and calibrated step 0.06 m, seeds 10–12).

    .venv/bin/python bench/face_diagnosis.py --plants eval \
        --out bench/results/face_diagnosis_eval.json
    .venv/bin/python bench/face_diagnosis.py --plants tuning \
        --out bench/results/face_diagnosis_tuning.json
    # the same on the slope / flat, a few variants: --scenario slope --variants proposed ...
    .venv/bin/python bench/face_diagnosis.py --trace 0 --variants oracle truth_clip
    .venv/bin/python bench/face_diagnosis.py --check 1   # the hybrid stage = oracle
"""
from __future__ import annotations

import argparse
from collections import deque
from dataclasses import dataclass
import json
import math
from pathlib import Path
import sys
import time

import numpy as np

from chugo_vehicle.core.kinematics import Kinematics, ReferenceModel
from chugo_vehicle.eval import pipeline
from chugo_vehicle.eval.episode import EpisodeSpec, run_episode
from chugo_vehicle.eval.results import ratio
from chugo_vehicle.eval.stages import ReferenceStage

#: Index of each quantity in a configuration array (BodyConfiguration.NAMES order).
THETA_A, THETA_B, A_REAR, A_MIDDLE, A_FRONT = range(5)
ALPHAS = (A_REAR, A_MIDDLE, A_FRONT)
OUT = Path(__file__).resolve().parent / 'results' / 'face_diagnosis.json'
#: The reference generator's former α limit (alpha_max_rad 60° until 2026-12-19, now none);
#: a face reads above it.
FACE_RAD = math.radians(60.0)


@dataclass(frozen=True)
class Variant:
    """One reference source.

    ``true``: indices of q taken from the truth (the rest from the estimate);
    ``clip``: apply the proposed references' α limit (False: the unclipped K(q), as oracle);
    ``face``: ``'at'`` takes the true α of a group only while its true |α| ≥ 60° (at a face),
    ``'off'`` only while it is below, None always; ``truth_delay_s`` / ``estimate_delay_s``:
    the true / estimated q as it was that long ago; ``estimate_lead_s``: the estimate
    extrapolated that far ahead from its change over the last ``estimate_lead_s`` (only the
    indices in ``lead``).
    ``snap_deg``: an estimated |α| at least this steep is read as a vertical face (90°);
    ``alpha_max_deg``: the α limit of the clipped references (default 60°, the limit this
    diagnosis was made with; controller.yaml's default is none since, docs/kinematics.md 6b).
    ``mode``: the controller the episode runs (the hybrid stage replaces proposed's only).
    """

    name: str
    what: str
    mode: str = 'proposed'
    true: tuple = ()
    clip: bool = True
    face: str | None = None
    truth_delay_s: float = 0.0
    estimate_delay_s: float = 0.0
    estimate_lead_s: float = 0.0
    alpha_max_deg: float | None = 60.0
    snap_deg: float | None = None
    lead: tuple = (0, 1, 2, 3, 4)

    @property
    def hybrid(self) -> bool:
        """Return True if this variant needs the hybrid reference stage."""
        return self.mode == 'proposed' and (
            bool(self.true) or not self.clip or self.estimate_delay_s > 0.0
            or self.estimate_lead_s > 0.0 or self.alpha_max_deg is not None
            or self.snap_deg is not None)


ALL = (THETA_A, THETA_B, A_REAR, A_MIDDLE, A_FRONT)
VARIANTS = [
    Variant('fixed', 'flat K (the baseline)', mode='fixed'),
    Variant('proposed', 'estimate, α clipped at 60° (shipped until 2026-12-19; now est_noclip)'),
    Variant('oracle', 'truth, unclipped (as shipped)', mode='oracle'),
    Variant('traction', 'estimate, load-aware allocation (as shipped)', mode='traction'),
    Variant('truth_clip', 'truth, α clipped at 60°', true=ALL),
    Variant('est_noclip', 'estimate, unclipped', clip=False),
    Variant('true_alpha', 'true α (all groups), estimated θa/θb', true=ALPHAS),
    Variant('true_theta', 'true θa/θb, estimated α', true=(THETA_A, THETA_B)),
    Variant('true_rear', 'true α_rear, rest estimated', true=(A_REAR,)),
    Variant('true_middle', 'true α_middle, rest estimated', true=(A_MIDDLE,)),
    Variant('true_front', 'true α_front, rest estimated', true=(A_FRONT,)),
    Variant('true_rear_middle', 'true α_rear and α_middle, rest estimated',
            true=(A_REAR, A_MIDDLE)),
    Variant('true_at_face', 'true α of a group only while its true |α| ≥ 60°',
            true=ALPHAS, face='at'),
    Variant('true_off_face', 'true α of a group only while its true |α| < 60°',
            true=ALPHAS, face='off'),
    Variant('truth_late_50ms', 'truth clipped, 50 ms old', true=ALL, truth_delay_s=0.05),
    Variant('truth_late_150ms', 'truth clipped, 150 ms old', true=ALL, truth_delay_s=0.15),
    Variant('est_late_50ms', 'estimate, 50 ms old', estimate_delay_s=0.05),
    Variant('est_lead_50ms', 'estimate extrapolated 50 ms ahead', estimate_lead_s=0.05),
    Variant('est_lead_alpha_50ms', 'estimated α extrapolated 50 ms ahead, θa/θb not',
            estimate_lead_s=0.05, lead=ALPHAS),
    Variant('est_lead_theta_50ms', 'estimated θa/θb extrapolated 50 ms ahead, α not',
            estimate_lead_s=0.05, lead=(THETA_A, THETA_B)),
    # The same splits without the α limit (from oracle towards the estimate).
    Variant('nc_true_alpha', 'unclipped: true α, estimated θa/θb', true=ALPHAS, clip=False),
    Variant('nc_true_theta', 'unclipped: true θa/θb, estimated α', true=(THETA_A, THETA_B),
            clip=False),
    Variant('nc_true_rear', 'unclipped: true α_rear, rest estimated', true=(A_REAR,),
            clip=False),
    Variant('nc_true_middle', 'unclipped: true α_middle, rest estimated', true=(A_MIDDLE,),
            clip=False),
    Variant('nc_true_front', 'unclipped: true α_front, rest estimated', true=(A_FRONT,),
            clip=False),
    Variant('nc_est_rear', 'unclipped: estimated α_rear, rest true',
            true=(THETA_A, THETA_B, A_MIDDLE, A_FRONT), clip=False),
    Variant('nc_est_middle', 'unclipped: estimated α_middle, rest true',
            true=(THETA_A, THETA_B, A_REAR, A_FRONT), clip=False),
    Variant('nc_est_front', 'unclipped: estimated α_front, rest true',
            true=(THETA_A, THETA_B, A_REAR, A_MIDDLE), clip=False),
    Variant('nc_true_at_face', 'unclipped: true α only while true |α| ≥ 60°', true=ALPHAS,
            face='at', clip=False),
    Variant('nc_true_off_face', 'unclipped: true α only while true |α| < 60°', true=ALPHAS,
            face='off', clip=False),
    Variant('nc_truth_late_50ms', 'unclipped: truth 50 ms old', true=ALL,
            truth_delay_s=0.05, clip=False),
    Variant('nc_truth_late_150ms', 'unclipped: truth 150 ms old', true=ALL,
            truth_delay_s=0.15, clip=False),
    Variant('nc_est_lead_50ms', 'unclipped: estimate extrapolated 50 ms ahead',
            estimate_lead_s=0.05, clip=False),
    # Would an estimate that reads a steep trail as a vertical face do what the truth does?
    Variant('nc_face_snap50', 'unclipped: estimated |α| ≥ 50° read as 90°', clip=False,
            snap_deg=50.0),
    # How the α limit acts (diagnosis of the mechanism, not a choice of alpha_max_rad).
    Variant('truth_clip75', 'truth, α clipped at 75°', true=ALL, alpha_max_deg=75.0),
    Variant('est_clip75', 'estimate, α clipped at 75°', alpha_max_deg=75.0),
    Variant('truth_clip85', 'truth, α clipped at 85°', true=ALL, alpha_max_deg=85.0),
    Variant('est_clip85', 'estimate, α clipped at 85°', alpha_max_deg=85.0),
]
BY_NAME = {v.name: v for v in VARIANTS}

#: (profile, height [m] or None = the scenario's 0.09 m, seeds).
PLANTS = {
    'eval': [('calibrated', None, range(0, 8))],
    'tuning': [('climbing', 0.07, range(10, 13)), ('climbing', 0.08, range(10, 13)),
               ('calibrated', 0.06, range(10, 13))],
    # The evaluation's plant with other seeds: does the diagnosis hold beyond seeds 0-7?
    'seeds10': [('calibrated', None, range(10, 18))],
    # Wider tuning plants (other profile or other heights, seeds outside 0-7): the
    # α-limit decision of docs/kinematics.md 6b
    'tuning_wide': [('climbing', 0.07, range(10, 18)), ('climbing', 0.08, range(10, 18)),
                    ('climbing', 0.09, range(10, 18)), ('calibrated', 0.06, range(10, 18)),
                    ('calibrated', 0.07, range(10, 18))],
}


class _Truth:
    """The simulator's true configuration of the newest sample, with a short history."""

    def __init__(self):
        self.history = deque(maxlen=200)          # (t [s], q (5,))

    def keep(self, sample):
        self.history.append((sample.t_s, sample.truth.configuration.as_array()))
        return sample


def _at(history, t: float) -> np.ndarray | None:
    """Return the newest q of ``history`` stamped at or before ``t`` (None if none)."""
    for ts, q in reversed(history):
        if ts <= t + 1e-9:
            return q
    return history[0][1] if history else None


def hybrid_stage(variant: Variant, truth: _Truth):
    """Return a ReferenceStage class that builds q as ``variant`` says."""

    class HybridReferenceStage(ReferenceStage):
        """reference_generator with q from the estimate and the truth of the same sample."""

        def __init__(self, vehicle, settings):
            super().__init__(vehicle, settings)
            if not variant.clip:
                self.model = ReferenceModel.ORACLE     # the unclipped K(q)
            if variant.alpha_max_deg is not None:
                self.kinematics = Kinematics(vehicle, min_cos=settings.min_cos,
                                             alpha_max_rad=math.radians(variant.alpha_max_deg))
            self._estimates = deque(maxlen=200)        # (t [s], q̂ (5,))

        @property
        def oracle(self) -> bool:
            return False                               # the pipeline hands it the estimate

        def update(self, t, values, now_s):
            if values is None:
                return super().update(t, values, now_s)
            est = np.asarray(values, dtype=float)
            self._estimates.append((t, est.copy()))
            if variant.estimate_delay_s > 0.0:
                est = _at(self._estimates, t - variant.estimate_delay_s)
            if variant.estimate_lead_s > 0.0:
                old = _at(self._estimates, t - variant.estimate_lead_s)
                step = np.zeros(5)
                step[list(variant.lead)] = (est - old)[list(variant.lead)]
                est = est + step
            q = est.copy()
            if variant.snap_deg is not None:
                steep = np.abs(q[2:]) >= math.radians(variant.snap_deg)
                q[2:][steep] = np.copysign(math.pi / 2, q[2:][steep])
            if variant.true:
                true_q = _at(truth.history, t - variant.truth_delay_s)
                for k in variant.true:
                    if variant.face is not None and k in ALPHAS:
                        at_face = abs(true_q[k]) >= FACE_RAD
                        if at_face != (variant.face == 'at'):
                            continue
                    q[k] = true_q[k]
            q[2:] = np.clip(q[2:], -math.pi / 2, math.pi / 2)
            return super().update(t, q, now_s)

    return HybridReferenceStage


def run_variant(variant: Variant, spec: EpisodeSpec):
    """Run one episode of ``spec`` with ``variant``'s reference source."""
    spec = EpisodeSpec(spec.scenario, variant.mode, spec.profile, spec.seed, spec.height_m)
    if not variant.hybrid:
        return run_episode(spec, engine='core')
    truth = _Truth()
    build = pipeline.build_simulator

    def build_wrapped(args):
        sim = build(args)
        sample, step = sim.sample, sim.step
        sim.sample = lambda: truth.keep(sample())
        sim.step = lambda: truth.keep(step())
        return sim

    pipeline.build_simulator = build_wrapped
    pipeline.ReferenceStage = hybrid_stage(variant, truth)
    try:
        return run_episode(spec, engine='core')
    finally:
        pipeline.build_simulator = build
        pipeline.ReferenceStage = ReferenceStage


def trace(names, seed: int, profile: str = 'calibrated', every_s: float = 0.1) -> None:
    """Print, per variant, the q each reference was built from and ω_ref every ``every_s``."""
    import chugo_vehicle.eval.stages as stages
    log = []
    update = ReferenceStage.update

    def logged(self, t, values, now_s):
        out = update(self, t, values, now_s)
        if values is not None and out is not None:
            log.append((t, np.degrees(np.asarray(values, dtype=float)), np.asarray(out)))
        return out

    stages.ReferenceStage.update = logged        # the hybrid stage inherits it
    try:
        for name in names:
            log.clear()
            r = run_variant(BY_NAME[name], EpisodeSpec('step', 'proposed', profile, seed))
            print(f'{name} seed {seed}: {r.outcome} {r.reason} at {r.t_end_s} s; saturated '
                  f'fraction {r.extra.get("saturated_fraction")}, peak torque '
                  f'{r.extra.get("peak_torque_nm")} N·m')
            next_t = 0.0
            for t, q, omega in log:
                if t + 1e-9 >= next_t:
                    next_t = t + every_s
                    print(f'  t {t:5.2f}  θa {q[0]:6.1f}  θb {q[1]:5.1f}  α r/m/f '
                          f'{q[2]:5.1f} {q[3]:5.1f} {q[4]:5.1f} [deg]  ω_ref '
                          + ' '.join(f'{w:5.1f}' for w in omega) + ' [rad/s]')
    finally:
        stages.ReferenceStage.update = update


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--plants', choices=list(PLANTS), default='eval')
    parser.add_argument('--scenario', choices=('step', 'slope', 'flat'), default='step',
                        help='slope / flat: the same variants on the other evaluation '
                             "scenarios (the plants' heights apply to the slope; flat has "
                             'none)')
    parser.add_argument('--variants', nargs='+', default=[v.name for v in VARIANTS],
                        choices=list(BY_NAME))
    parser.add_argument('--out', type=Path, default=OUT)
    parser.add_argument('--check', type=int, metavar='SEED',
                        help='check that the hybrid stage with every quantity true and no '
                             'α limit reproduces oracle on one calibrated 0.09 m step run')
    parser.add_argument('--trace', type=int, metavar='SEED',
                        help='print the references of --variants on one calibrated 0.09 m '
                             'step run (q before the α limit, wheel order of vehicle.yaml)')
    args = parser.parse_args(argv)
    if args.check is not None:
        spec = EpisodeSpec('step', 'proposed', 'calibrated', args.check)
        a = run_variant(BY_NAME['oracle'], spec)
        b = run_variant(Variant('check', 'truth via the hybrid stage', true=ALL, clip=False),
                        spec)
        same = (a.outcome, a.t_end_s, a.slip) == (b.outcome, b.t_end_s, b.slip)
        print(f'oracle {a.outcome} {a.t_end_s} s slip {a.slip}\n'
              f'hybrid {b.outcome} {b.t_end_s} s slip {b.slip}\n'
              f'{"identical" if same else "DIFFERENT"}')
        return 0 if same else 1
    if args.trace is not None:
        trace(args.variants, args.trace)
        return 0
    if 'fixed' not in args.variants:
        args.variants.insert(0, 'fixed')              # the slip ratios' baseline
    rows = []
    for profile, height, seeds in PLANTS[args.plants]:
        if args.scenario == 'flat':
            height = None
        plant = f'{profile} {args.scenario} {0.09 if height is None else height:g} m'
        if args.scenario == 'flat':
            plant = f'{profile} flat'
        runs = {}
        for name in args.variants:
            start = time.monotonic()
            runs[name] = [run_variant(BY_NAME[name], EpisodeSpec(args.scenario, 'proposed',
                                                                 profile, seed, height))
                          for seed in seeds]
            ok = sum(r.success for r in runs[name])
            r = ratio(runs[name], runs['fixed'], args.scenario, 'slip', name)
            ci = r['ci95'] or [float('nan')] * 2
            mean = float('nan') if r['mean'] is None else r['mean']
            print(f'{plant:24s} {name:18s} {ok}/{len(seeds)}  slip/fixed {mean:5.2f} '
                  f'[{ci[0]:.2f}, {ci[1]:.2f}]  ({time.monotonic() - start:.0f} s)',
                  flush=True)
            rows.append({'plant': plant, 'profile': profile, 'height_m': height or 0.09,
                         'seeds': list(seeds), 'variant': name,
                         'what': BY_NAME[name].what, 'success': ok, 'runs': len(seeds),
                         'slip_ratio_to_fixed': r['mean'], 'slip_ratio_ci95': r['ci95'],
                         'slip_pct': [None if x.slip is None else round(x.slip['average'], 2)
                                      for x in runs[name]],
                         'outcomes': [x.outcome for x in runs[name]],
                         'reasons': [x.reason for x in runs[name]],
                         't_end_s': [x.t_end_s for x in runs[name]]})
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({'engine': 'core', 'scenario': args.scenario,
                                    'plants': args.plants, 'results': rows},
                                   indent=1) + '\n', encoding='utf-8')
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
