"""Turn a list of :class:`EpisodeResult` into the experiment's ``results.json`` (ROS-free).

The shape is fixed (physics-fidelity issue, docs/evaluation.md); keys may be added, never
changed. Slip and disturbance in percent, heights in m. A run's measure is its ``average``
(the mean of its group means); runs whose measure is ``None`` are left out of that mean and
``n_measured`` says how many remain.
"""
from __future__ import annotations

from pathlib import Path
import platform
from typing import Iterable, Sequence

from chugo_vehicle.eval.stats import height_50, mean_ci, paired_ratio_ci, wilson_interval

MEASURES = ('slip', 'disturbance')
GROUPS = ('front', 'middle', 'rear')
BASELINE = 'fixed'
#: The step height of simulation (2) [m]: a cell's step run is the curve's point there.
STEP_HEIGHT_M = 0.09


def machine() -> str:
    """Return the CPU model ('model name' of /proc/cpuinfo), else the platform's processor."""
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _value(result, measure: str, key: str = 'average'):
    table = getattr(result, measure)
    return None if table is None else table.get(key)


def is_cell_run(result) -> bool:
    """Return True for a run at its scenario's own obstacle and the profile's friction."""
    spec = result.spec
    return spec.height_m is None and spec.mu_static is None and spec.mu_kinetic is None


def cell(results: Sequence, scenario: str, controller: str) -> dict:
    """Return one ``cells`` entry from the runs of (scenario, controller)."""
    successes = sum(r.success for r in results)
    out = {'scenario': scenario, 'controller': controller, 'n': len(results),
           'success_rate': successes / len(results) if results else None,
           'success_ci95': wilson_interval(successes, len(results))}
    for measure in MEASURES:
        mean, ci, n = mean_ci(_value(r, measure) for r in results)
        out[f'{measure}_mean'] = mean
        out[f'{measure}_ci95'] = ci
        out[f'{measure}_n_measured'] = n
        out[f'{measure}_groups'] = {}
        for group in GROUPS:
            g_mean, g_ci, _ = mean_ci(_value(r, measure, group) for r in results)
            out[f'{measure}_groups'][group] = {'mean': g_mean, 'ci95': g_ci}
    out['outcomes'] = {}
    for r in results:
        out['outcomes'][r.outcome] = out['outcomes'].get(r.outcome, 0) + 1
    return out


def ratio(results: Sequence, baseline: Sequence, scenario: str, measure: str,
          controller: str) -> dict:
    """Return one ``ratios`` entry: mean(controller)/mean(fixed), paired by seed."""
    num = {r.spec.seed: _value(r, measure) for r in results}
    den = {r.spec.seed: _value(r, measure) for r in baseline}
    mean, ci, pairs = paired_ratio_ci(num, den)
    return {'scenario': scenario, 'measure': measure, 'controller': controller,
            'baseline': BASELINE, 'mean': mean, 'ci95': ci, 'n_pairs': pairs}


def step_trials(results: Iterable, controller: str, heights: Sequence[float],
                mu_static: float | None = None) -> list[tuple[float, bool]]:
    """Return (height, climbed) of ``controller``'s step runs on the ``heights`` grid."""
    grid = {round(h, 6) for h in heights}
    trials = []
    for r in results:
        spec = r.spec
        if spec.scenario != 'step' or spec.controller != controller \
                or spec.mu_static != mu_static or r.outcome == 'error':
            continue
        h = round(spec.height_m if spec.height_m is not None else STEP_HEIGHT_M, 6)
        if h in grid:
            trials.append((h, r.success))
    return trials


def step_limit(results: Iterable, controller: str, heights: Sequence[float],
               mu_static: float | None = None) -> dict:
    """Return one ``step_limit`` entry (the 50 % height is ``None`` when not crossed)."""
    fit = height_50(step_trials(results, controller, heights, mu_static))
    return {'controller': controller, 'height_50_m': fit['height_50_m'], 'ci95': fit['ci95'],
            'curve': fit['curve'], 'status': fit['status'], 'bound_m': fit['bound_m'],
            'censored_fraction': fit['censored_fraction']}


def left_lockstep(result) -> bool:
    """Return whether a graph run went on without an answer (a missed command or cycle).

    The simulator waits ``lockstep_timeout_s`` of wall time for each sample's answer and
    then goes on without it, so on a host starved of CPU a graph run can differ from the
    core engine's. Sample 0 is unanswered by design; since 2026-12-25 ``chugo run`` steps
    it at once (``first_sample_wait_s`` 0) and counts no missed cycle for it, so any missed
    cycle is one.
    """
    extra = result.extra or {}

    def count(key: str) -> int:
        try:
            return int(extra.get(key) or 0)
        except (TypeError, ValueError):
            return 0

    return count('missed_cmd_vel') > 0 or count('missed_cycles') > 0


def aggregate(results: Sequence, *, scenarios: Sequence[str], modes: Sequence[str],
              sweep_modes: Sequence[str], heights: Sequence[float], meta: dict) -> dict:
    """Return the ``results.json`` document; ``meta`` gives profile, runs_per_cell, seed, ...."""
    doc = {'profile': meta['profile'], 'runs_per_cell': meta['runs_per_cell'],
           'seed': meta['seed'], 'machine': meta.get('machine') or machine(),
           'cells': [], 'ratios': [], 'step_limit': []}
    doc.update({k: v for k, v in meta.items() if k not in doc})
    errors = [r for r in results if r.outcome == 'error']
    doc['errors'] = len(errors)
    doc['left_lockstep'] = sum(left_lockstep(r) for r in results)
    cells = [r for r in results if is_cell_run(r)]
    for scenario in scenarios:
        by_mode = {m: [r for r in cells if r.spec.scenario == scenario
                       and r.spec.controller == m] for m in modes}
        for mode in modes:
            doc['cells'].append(cell(by_mode[mode], scenario, mode))
        if BASELINE not in modes:
            continue
        for measure in MEASURES:
            for mode in modes:
                if mode != BASELINE:
                    doc['ratios'].append(ratio(by_mode[mode], by_mode[BASELINE], scenario,
                                               measure, mode))
    for mode in sweep_modes:
        doc['step_limit'].append(step_limit(results, mode, heights))
    return doc
