"""PNG plots of the evaluation: Fig. 13 (references), Fig. 14 (ratios), the height sweep."""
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


def plot_sweep(sweep: dict, path: Path, paper: dict) -> Path:
    """Plot step heights tried per mode (climbed / failed) and the highest climbed."""
    fig, ax = plt.subplots(figsize=(7, 3.5))
    modes = list(sweep)
    for k, mode in enumerate(modes):
        for height, ok in sweep[mode]['trials']:
            ax.plot(height * 1000, k, 'o' if ok else 'x', color='tab:green' if ok else 'tab:red')
        best = sweep[mode]['highest_m']
        if best is not None:
            ax.plot(best * 1000, k, '|', markersize=22, color='black')
        if mode in paper:
            ax.plot(paper[mode] * 1000, k, 'D', color='tab:blue', markersize=5)
    ax.set_yticks(range(len(modes)))
    ax.set_yticklabels(modes)
    ax.set_xlabel('step height [mm]  (o climbed, x failed, | highest, ◆ paper)')
    ax.set_title('Highest step climbed')
    ax.grid(True, axis='x', alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
