"""PNG plots of the evaluation: Fig. 13 (references), Fig. 14 (ratios), step-limit curves."""
from __future__ import annotations

from pathlib import Path

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402  (backend first: no display here)
import numpy as np  # noqa: E402

from chugo_vehicle.core.metrics import GROUP_ORDER, ratio_over_time, RunSeries  # noqa: E402


def plot_references(run: RunSeries, path: Path, title: str) -> Path:
    """Plot each x-driving wheel's reference (forward-positive) over time, as Fig. 13."""
    fig, ax = plt.subplots(figsize=(8, 4))
    signs = np.asarray(run.signs, dtype=float)
    for i, name in enumerate(run.wheel_names):
        if run.drives_x[i]:
            ax.plot(run.t, run.omega_ref[:, i] * signs[i],
                    label=f'{name} ({run.groups[name]})', linewidth=1.0)
    ax.set_xlabel('time [s]')
    ax.set_ylabel('reference ω_ref [rad/s] (forward positive)')
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_ratios(runs: dict, path: Path, title: str) -> Path:
    """Plot slip and disturbance ratio per group over time for each mode, as Fig. 14."""
    fig, axes = plt.subplots(2, len(runs), figsize=(5 * len(runs), 6), sharey='row',
                             squeeze=False)
    for col, (mode, run) in enumerate(runs.items()):
        for row, measure in enumerate(('slip', 'disturbance')):
            t, series = ratio_over_time(run, measure)
            ax = axes[row][col]
            for group in GROUP_ORDER:
                ax.plot(t, series[group], label=group, linewidth=0.8)
            ax.set_title(f'{measure} ratio — {mode}', fontsize=9)
            ax.set_xlabel('time [s]')
            ax.set_ylabel(f'|{measure} ratio| [%]')
            ax.set_ylim(0, 60 if measure == 'slip' else 40)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_step_limit(limits: list, path: Path, paper: dict, key: str = 'controller',
                    title: str = 'Step-limit curves: success rate over step height') -> Path:
    """Plot success rate against step height per curve, its 50 % height and CI marked."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for k, s in enumerate(limits):
        color = f'C{k}'
        curve = np.array(s['curve'], dtype=float).reshape(-1, 3)
        label = f'{key} {s[key]}' if key != 'controller' else str(s[key])
        ax.plot(curve[:, 0] * 1000, curve[:, 1] * 100, 'o-', color=color, label=label)
        if s.get('height_50_m') is not None:
            ax.axvline(s['height_50_m'] * 1000, color=color, linestyle='--', linewidth=0.8)
            if s.get('ci95'):
                lo, hi = s['ci95']
                ax.axvspan(lo * 1000, hi * 1000, color=color, alpha=0.12)
        if key == 'controller' and s[key] in paper:
            ax.plot(paper[s[key]] * 1000, 50, 'D', color=color, markersize=6)
    ax.axhline(50, color='grey', linewidth=0.6)
    ax.set_xlabel('step height [mm]  (dashed: 50 % height, band: 95 % CI, ◆ paper)')
    ax.set_ylabel('runs climbed [%]')
    ax.set_ylim(-5, 105)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_limit_over_friction(points: list, path: Path, target_m: float) -> Path:
    """Plot fixed's 50 % step height against static friction (censored limits as bounds)."""
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for p in points:
        mu = p['mu_static']
        if p['height_50_m'] is not None:
            lo, hi = p['ci95'] or (p['height_50_m'], p['height_50_m'])
            ax.errorbar(mu, p['height_50_m'] * 1000, yerr=[[(p['height_50_m'] - lo) * 1000],
                                                           [(hi - p['height_50_m']) * 1000]],
                        fmt='o', color='C0', capsize=3)
        elif p.get('bound_m') is not None:
            marker = '^' if p['status'] == 'above_grid' else 'v'
            ax.plot(mu, p['bound_m'] * 1000, marker, color='C3')
    ax.axhline(target_m * 1000, color='grey', linestyle='--', linewidth=0.8)
    ax.set_xlabel('static friction μs (μk = 0.75 μs)')
    ax.set_ylabel('fixed: 50 % step height [mm]')
    ax.set_title('Step limit of the fixed references against friction (▲ above / ▼ below grid)')
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
