"""Write the experiment's ``report.md`` and plots from its ``results.json`` (ROS-free).

Every number in the report is computed from the runs; the only typed numbers are the
paper's, set beside ours and labelled as the paper's. Fig. 13/14 come from the bags recorded
of each cell's first seed; a cell without a bag (or an engine that records none) gets none.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.eval.tables import (cell_table, curve_table, fmt, ratio_table,
                                       step_limit_table)

TITLES = {'flat': 'Flat floor, 1 m cruise (the tracking floor)',
          'slope': 'Simulation (1): 45° slope, 0.09 m high (paper Table II)',
          'step': 'Simulation (2): 0.09 m step (paper Table III)'}

STATISTICS_NOTE = (
    'Each cell is `runs_per_cell` runs with seeds seed … seed+N−1; the seed draws the sensor '
    'noise (and the physical perturbations of the profile, where the simulator has them). '
    "Values are the mean over runs of each run's average, with a 95 % percentile-bootstrap "
    'interval (2000 resamples, fixed seed); success rates carry a Wilson interval; ratios are '
    'mean(controller)/mean(fixed) over runs paired by seed, bootstrapped over seed pairs; the '
    '50 % step height is interpolated on an isotonic fit of the success curve, bootstrapped '
    'over runs within each height (docs/evaluation.md).')


def _plots():
    """Return :mod:`chugo_vehicle.eval.plots`, imported when a report draws.

    matplotlib takes about 0.3 s to import; every ``chugo`` command builds the parser of
    ``chugo experiment``, so ``chugo run`` would start its graph that much later.
    """
    from chugo_vehicle.eval import plots
    return plots


def _bag_series(results, scenario: str, controller: str):
    """Return the recorded series of the first recorded cell run, or None."""
    from chugo_vehicle.core.vehicle import load_vehicle
    from chugo_vehicle.eval.series import load_run
    from chugo_vehicle.paths import config_path
    for r in sorted(results, key=lambda r: r.spec.seed):
        s = r.spec
        if s.scenario == scenario and s.controller == controller and s.height_m is None \
                and s.mu_static is None and r.bag and Path(r.bag).exists():
            try:
                return load_run(r.bag, load_vehicle(config_path('vehicle.yaml'))).series
            except ChugoError:
                return None
    return None


def _estimate_table(results) -> str:
    """Return the RMS / max configuration error of the proposed runs, per scenario."""
    lines = ['| scenario | estimate | runs | mean RMS error [deg] | max error [deg] |',
             '|---|---|---:|---:|---:|']
    rows = 0
    for scenario in TITLES:
        errors = [r.extra['configuration_error'] for r in results
                  if r.spec.scenario == scenario and r.spec.controller == 'proposed'
                  and r.extra.get('configuration_error')]
        names = sorted({n for e in errors for n in e})
        for name in names:
            rms = [e[name]['rms_deg'] for e in errors if name in e]
            peak = [e[name]['max_deg'] for e in errors if name in e]
            lines.append(f'| {scenario} | {name} | {len(rms)} | {np.mean(rms):.2f} | '
                         f'{np.max(peak):.2f} |')
            rows += 1
    return '\n'.join(lines) if rows else ''


def write_report(out: Path, doc: dict, results, paper: dict) -> Path:
    """Write report.md and its plots into ``out`` from ``doc`` (results.json); return the path."""
    pngs = []
    fig13 = _bag_series(results, 'step', 'proposed')
    if fig13 is not None:
        pngs.append(_plots().plot_references(
            fig13, out / 'fig13_references_step.png',
            'Wheel references while climbing the 0.09 m step (proposed, first seed), '
            'cf. Fig. 13'))
    for scenario in ('step', 'slope'):
        runs = {m: _bag_series(results, scenario, m) for m in ('fixed', 'proposed')}
        runs = {m: s for m, s in runs.items() if s is not None}
        if runs:
            pngs.append(_plots().plot_ratios(
                runs, out / f'fig14_ratios_{scenario}.png',
                f'Slip and disturbance ratio over time, {scenario}, first seed (cf. Fig. 14)'))
    lines = [f'# chugo_vehicle evaluation — {doc.get("name", out.name)}', '',
             f'Run {doc.get("date", "")} on {doc.get("cpus", "?")} CPUs ({doc["machine"]}), '
             f'engine {doc.get("engine", "?")}, {doc.get("jobs", "?")} runs at a time; '
             f'simulator profile **{doc["profile"]}**, {doc["runs_per_cell"]} runs per cell '
             f'from seed {doc["seed"]}; wall time {fmt(doc.get("wall_s", 0) / 60)} min; '
             f'{doc.get("errors", 0)} runs ended in an error'
             + (f'; **{doc["left_lockstep"]} graph runs left lockstep** (the simulator went on '
                'without an answer: a host short of CPU; their numbers are not the core '
                "engine's, rerun with fewer --jobs)" if doc.get('left_lockstep') else '')
             + ". Numbers: `results.json`; every run: `runs.jsonl`; bags of each cell's "
             'first seed in `bags/`.', '',
             STATISTICS_NOTE, '',
             'Averaging within a run (docs/evaluation.md): mean |ratio| over the samples where '
             'the wheel and its reference turn faster than 0.5 rad/s, after the first 0.5 s; '
             'lateral wheels 2 and 6 excluded; group = mean of its wheels, average = mean of '
             "the groups. Slip per eq. (20) with the middle axle's world speed as v_w.", '']
    for scenario in TITLES:
        cells = [c for c in doc['cells'] if c['scenario'] == scenario]
        if not cells:
            continue
        lines += [f'## {TITLES[scenario]}', '', cell_table(cells), '',
                  'Outcomes: ' + '; '.join(
                      f'{c["controller"]} ' + ', '.join(f'{k} {v}' for k, v in
                                                        sorted(c['outcomes'].items()))
                      for c in cells), '']
    if doc['ratios']:
        lines += ['## Ratios to the fixed references, paired by seed', '',
                  ratio_table(doc['ratios'], paper), '']
    if doc['step_limit']:
        png = _plots().plot_step_limit(doc['step_limit'], out / 'step_limit.png',
                                       paper['highest_step_m'])
        lines += ['## Step-height limit (paper section 4.3)', '',
                  step_limit_table(doc['step_limit'], paper['highest_step_m']), '',
                  'Success rate per height (runs):', '', curve_table(doc['step_limit']), '',
                  f'![step limit]({png.name})', '']
    estimate = _estimate_table(results)
    if estimate:
        lines += ['## Body-configuration estimate against ground truth (proposed runs)', '',
                  estimate, '']
    if pngs:
        lines += ['## Plots (first seed of each cell)', ''] + \
            [f'![{p.stem}]({p.name})' for p in pngs] + ['']
    path = out / 'report.md'
    path.write_text('\n'.join(lines))
    return path


def write_calibration(out: Path, doc: dict) -> Path:
    """Write calibration.md and the limit-against-friction plot; return the markdown's path."""
    points = doc['points']
    for p in points:
        p['mu'] = f'{p["mu_static"]:g}'
    _plots().plot_step_limit(points, out / 'calibration_curves.png', {}, key='mu',
                             title='fixed: success rate over step height at each friction μs')
    _plots().plot_limit_over_friction(points, out / 'calibration_limit.png', doc['target_m'])
    choice = doc['choice']
    rows = ['| μs | μk | 50 % height [mm] [95 % CI] | status |', '|---:|---:|---|---|']
    for p in points:
        if p['height_50_m'] is not None:
            value = f'{p["height_50_m"] * 1000:.1f}'
            if p['ci95']:
                value += f' [{p["ci95"][0] * 1000:.1f}, {p["ci95"][1] * 1000:.1f}]'
        elif p['bound_m'] is not None:
            value = ('> ' if p['status'] == 'above_grid' else '< ') + \
                f'{p["bound_m"] * 1000:.0f}'
        else:
            value = '–'
        rows.append(f'| {p["mu_static"]:g} | {p["mu_kinetic"]:g} | {value} | {p["status"]} |')
    for p in points:
        del p['mu']
    lines = ['# Calibration of the baseline friction', '',
             f'Fixed references only, profile {doc["profile"]}, {doc["runs_per_height"]} runs '
             f'per height from seed {doc["seed"]} on {doc["machine"]} '
             f'({fmt(doc["wall_s"] / 60)} min, {doc["errors"]} errors). Target: fixed\'s 50 % '
             f'step height {doc["target_m"] * 1000:.0f} ± {doc["tolerance_m"] * 1000:.0f} mm '
             f'(paper section 4.3), μk = {doc["kinetic_ratio"]:g} μs.', '',
             '\n'.join(rows), '',
             'Success rate per height (runs):', '',
             curve_table([{**p, 'mu': f'{p["mu_static"]:g}'} for p in points], key='mu'), '',
             f'**Choice ({choice["method"]}):** μs = {fmt(choice["mu_static"], 3)}, '
             f'μk = {fmt(choice["mu_kinetic"], 3)} — {choice["reason"]}.', '',
             'Profile entry for config/sim.yaml (`simulator.profiles`):', '',
             '```yaml', doc['yaml'], '```', '',
             '![limit against friction](calibration_limit.png)', '',
             '![curves](calibration_curves.png)', '']
    path = out / 'calibration.md'
    path.write_text('\n'.join(lines))
    return path
