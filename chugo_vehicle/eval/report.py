"""Write the experiment's ``report.md``, ``figures.json`` and PNG plots (ROS-free).

Every number in the report is computed from the runs; the only typed numbers are the
paper's, set beside ours and labelled as the paper's.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

from chugo_vehicle.eval import plots
from chugo_vehicle.eval.tables import extras_table, fmt, paper_table

TITLES = {'slope': 'Simulation (1): 45° slope, 0.09 m high (paper Table II)',
          'step': 'Simulation (2): 0.09 m step (paper Table III)'}


def _ratio(num, den):
    if num is None or den is None or not (math.isfinite(num) and math.isfinite(den)) \
            or den == 0:
        return None
    return num / den


def _ratio_table(evaluations: dict, scenario: str, paper: dict) -> str:
    lines = ['| measure | ours: proposed / fixed | paper: proposed / fixed | '
             'ours: oracle / fixed |', '|---|---|---|---|']
    for measure in ('slip', 'disturbance'):
        avg = {mode: getattr(ev, measure).groups['average']
               for (scen, mode), ev in evaluations.items() if scen == scenario}
        ours = _ratio(avg.get('proposed'), avg.get('fixed'))
        oracle = _ratio(avg.get('oracle'), avg.get('fixed'))
        p = paper[scenario][measure]
        lines.append(f'| {measure} | {fmt(avg.get("proposed"))} / {fmt(avg.get("fixed"))} '
                     f'= {fmt(ours, 2)} | {p["proposed"]} / {p["fixed"]} = '
                     f'{p["proposed"] / p["fixed"]:.2f} | {fmt(oracle, 2)} |')
    return '\n'.join(lines)


def _sweep_table(sweep: dict, paper: dict) -> str:
    lines = ['| reference | highest step climbed [mm] | bracket [mm] | trials | paper [mm] |',
             '|---|---:|---|---:|---:|']
    for mode, result in sweep.items():
        lo, hi = result['bracket_m']
        bracket = f'{fmt(lo and lo * 1000)} … {fmt(hi and hi * 1000)}'
        best = result['highest_m']
        paper_mm = paper['highest_step_m'].get(mode)
        lines.append(f'| {mode} | {fmt(best and best * 1000)} | {bracket} | '
                     f'{len(result["trials"])} | {fmt(paper_mm and paper_mm * 1000)} |')
    return '\n'.join(lines)


def _error_table(errors: dict) -> str:
    lines = ['| scenario | estimate | RMS error [deg] | max error [deg] |',
             '|---|---|---:|---:|']
    for scenario, per_value in errors.items():
        for name, err in per_value.items():
            lines.append(f'| {scenario} | {name} | {err["rms_deg"]:.2f} | '
                         f'{err["max_deg"]:.2f} |')
    return '\n'.join(lines)


def write_report(out: Path, meta: dict, evaluations: dict, recorded: dict, outcomes: dict,
                 sweep: dict, errors: dict, paper: dict) -> Path:
    """Write report.md, figures.json and the plots into ``out``; return the report's path."""
    figures_dir = out
    pngs = []
    if ('step', 'proposed') in recorded:
        pngs.append(plots.plot_references(
            recorded[('step', 'proposed')].series, figures_dir / 'fig13_references_step.png',
            'Wheel references while climbing the 0.09 m step (proposed), cf. Fig. 13'))
    for scenario in ('step', 'slope'):
        runs = {mode: recorded[(scen, mode)].series for (scen, mode) in recorded
                if scen == scenario and mode in ('fixed', 'proposed')}
        if runs:
            pngs.append(plots.plot_ratios(
                runs, figures_dir / f'fig14_ratios_{scenario}.png',
                f'Slip and disturbance ratio over time, {scenario}: fixed vs proposed '
                '(cf. Fig. 14)'))
    if sweep:
        pngs.append(plots.plot_sweep(sweep, figures_dir / 'step_height_sweep.png',
                                     paper['highest_step_m']))
    lines = [f'# chugo_vehicle evaluation — {meta["name"]}', '',
             f'Run {meta["date"]} on {meta["cpus"]} CPUs ({meta["machine"]}); simulator '
             f'profile **{meta["profile"]}**, seed {meta["seed"]}; total wall time '
             f'{meta["wall_s"] / 60:.1f} min. Every figure below is computed from the '
             'recorded bags in `bags/` (replayable with `chugo bag play`, re-analysable with '
             '`chugo analyze`); the figures of the paper are quoted beside ours.', '',
             'Averaging (docs/evaluation.md): mean |ratio| over the samples where the wheel '
             'and its reference turn faster than 0.5 rad/s, after the first 0.5 s; lateral '
             'wheels 2 and 6 excluded (ω_ref ≈ 0 driving straight); group = mean of its '
             'wheels, average = mean of the groups. Slip per eq. (20) uses the middle axle '
             'world speed as v_w, as the paper does; "slip (own axle)" uses each wheel\'s own '
             'axle speed along its ground tangent.', '']
    for scenario in ('slope', 'step'):
        results = {mode: ev for (scen, mode), ev in evaluations.items() if scen == scenario}
        if not results:
            continue
        lines += [f'## {TITLES[scenario]}', '', paper_table(results), '',
                  extras_table(results), '', 'Outcome of each run: ' + ', '.join(
                      f'{mode} **{outcomes[(scenario, mode)].outcome}**'
                      + (f' ({outcomes[(scenario, mode)].summary.get("reason")})'
                         if outcomes[(scenario, mode)].summary.get('reason') else '')
                      for mode in results), '',
                  'Proposed relative to fixed (averages):', '',
                  _ratio_table(evaluations, scenario, paper), '']
    if sweep:
        lines += ['## Step-height limit (paper section 4.3)', '', _sweep_table(sweep, paper),
                  '', '![sweep](step_height_sweep.png)', '']
    if errors:
        lines += ['## Body-configuration estimate against ground truth (proposed runs)', '',
                  _error_table(errors), '']
    lines += ['## Plots', ''] + [f'![{p.stem}]({p.name})' for p in pngs] + ['']
    path = out / 'report.md'
    path.write_text('\n'.join(lines))
    figures = {
        'meta': meta,
        'runs': {f'{scen}_{mode}': {**ev.as_dict(),
                                    'outcome': outcomes[(scen, mode)].outcome,
                                    'summary': outcomes[(scen, mode)].summary}
                 for (scen, mode), ev in evaluations.items()},
        'sweep': sweep, 'configuration_error': errors, 'paper': paper,
    }
    (out / 'figures.json').write_text(json.dumps(figures, indent=2, default=str) + '\n')
    return path
