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
