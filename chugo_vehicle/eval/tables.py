"""Markdown tables in the layout of the paper's Tables II–IV (ROS-free)."""
from __future__ import annotations

import math

from chugo_vehicle.core.metrics import Evaluation, GROUP_ORDER

COLUMNS = GROUP_ORDER + ('average',)
HEADER = '| measure | reference | front wheel | middle wheel | rear wheel | average |'
RULE = '|---|---|---:|---:|---:|---:|'


def fmt(value, digits: int = 1) -> str:
    """Format a number for a table; '–' for a missing value."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return '–'
    return f'{value:.{digits}f}'


def paper_table(results: dict) -> str:
    """Return a Table II/III-style table for {mode: Evaluation} (percent)."""
    lines = [HEADER, RULE]
    for measure, attr in (('slip', 'slip'), ('slip (own axle)', 'slip_own_axle'),
                          ('disturbance', 'disturbance')):
        for mode, evaluation in results.items():
            table = getattr(evaluation, attr)
            if table is None:
                continue
            cells = ' | '.join(fmt(table.groups[c]) for c in COLUMNS)
            lines.append(f'| {measure} | {mode} | {cells} |')
    return '\n'.join(lines)


def extras_table(results: dict) -> str:
    """Return peak torque, saturation, duration and contact per mode."""
    lines = ['| reference | peak torque [N·m] | time saturated (c < 1) [%] | duration [s] | '
             'longest contact loss rear / middle / front [s] | kept contact |',
             '|---|---:|---:|---:|---|---|']
    for mode, ev in results.items():
        sat = fmt(100 * ev.saturated_fraction) if ev.saturated_fraction is not None else '–'
        loss = ' / '.join(fmt(ev.contact_loss_s.get(g), 2) for g in ('rear', 'middle', 'front')) \
            if ev.contact_loss_s else '–'
        kept = {True: 'yes', False: 'no', None: '–'}[ev.kept_contact]
        lines.append(f'| {mode} | {fmt(ev.peak_torque_nm, 2)} | {sat} | '
                     f'{fmt(ev.duration_s, 2)} | {loss} | {kept} |')
    return '\n'.join(lines)


def single_run_markdown(name: str, evaluation: Evaluation) -> str:
    """Return the analysis of one bag as Markdown."""
    return (f'## {name}\n\n{paper_table({"run": evaluation})}\n\n'
            f'{extras_table({"run": evaluation})}\n')


def fmt_ci(mean, ci, digits: int = 1, scale: float = 1.0) -> str:
    """Format 'mean [lo, hi]' (the 95 % interval); '–' for a missing mean."""
    if mean is None:
        return '–'
    text = fmt(mean * scale, digits)
    if ci is not None:
        text += f' [{fmt(ci[0] * scale, digits)}, {fmt(ci[1] * scale, digits)}]'
    return text


def cell_table(cells: list) -> str:
    """Return mean [95 % CI] of slip and disturbance, per group and averaged, per cell."""
    lines = ['| scenario | reference | runs | success [95 % CI] | measure | front | middle | '
             'rear | average (n) |', '|---|---|---:|---|---|---:|---:|---:|---:|']
    for c in cells:
        rate = fmt_ci(c['success_rate'], c.get('success_ci95'), 0, 100.0)
        for measure in ('slip', 'disturbance'):
            groups = c.get(f'{measure}_groups', {})
            per_group = ' | '.join(fmt_ci(groups.get(g, {}).get('mean'),
                                          groups.get(g, {}).get('ci95'), 2)
                                   for g in GROUP_ORDER)
            lines.append(f'| {c["scenario"]} | {c["controller"]} | {c["n"]} | {rate} % | '
                         f'{measure} [%] | {per_group} | '
                         f'{fmt_ci(c[f"{measure}_mean"], c[f"{measure}_ci95"], 2)} '
                         f'({c.get(f"{measure}_n_measured", "–")}) |')
    return '\n'.join(lines)


def ratio_table(ratios: list, paper: dict) -> str:
    """Return the paired ratios controller/fixed with CIs beside the paper's."""
    lines = ['| scenario | measure | ratio | ours [95 % CI] | seed pairs | paper |',
             '|---|---|---|---|---:|---:|']
    for r in ratios:
        p = paper.get(r['scenario'], {}).get(r['measure'], {})
        theirs = p.get(r['controller'])
        paper_text = (f'{theirs} / {p[r["baseline"]]} = {theirs / p[r["baseline"]]:.2f}'
                      if theirs is not None and p.get(r['baseline']) else '–')
        lines.append(f'| {r["scenario"]} | {r["measure"]} | {r["controller"]} / '
                     f'{r["baseline"]} | {fmt_ci(r["mean"], r["ci95"], 2)} | '
                     f'{r.get("n_pairs", "–")} | {paper_text} |')
    return '\n'.join(lines)


def step_limit_table(limits: list, paper: dict) -> str:
    """Return each controller's 50 % step height [mm] with its CI and the paper's highest."""
    lines = ['| reference | 50 % height [mm] [95 % CI] | status | censored resamples | '
             'paper highest [mm] |', '|---|---|---|---:|---:|']
    for s in limits:
        if s['height_50_m'] is not None:
            value = fmt_ci(s['height_50_m'], s['ci95'], 1, 1000.0)
        elif s['status'] == 'above_grid':
            value = f'> {fmt(s["bound_m"] * 1000)}'
        elif s['status'] == 'below_grid':
            value = f'< {fmt(s["bound_m"] * 1000)}'
        else:
            value = '–'
        censored = s.get('censored_fraction')
        theirs = paper.get(s['controller'])
        lines.append(f'| {s["controller"]} | {value} | {s["status"]} | '
                     f'{fmt(censored and 100 * censored, 0)} % | '
                     f'{fmt(theirs and theirs * 1000, 0)} |')
    return '\n'.join(lines)


def curve_table(limits: list, key: str = 'controller') -> str:
    """Return success rate (runs) per height [mm] for each curve."""
    heights = sorted({p[0] for s in limits for p in s['curve']})
    lines = [f'| {key} | ' + ' | '.join(f'{h * 1000:.0f} mm' for h in heights) + ' |',
             '|---|' + '---:|' * len(heights)]
    for s in limits:
        at = {p[0]: p for p in s['curve']}
        cells = [f'{100 * at[h][1]:.0f} % ({at[h][2]})' if h in at else '–' for h in heights]
        lines.append(f'| {s[key]} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)
