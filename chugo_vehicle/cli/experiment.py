"""``chugo experiment``: reproduce the paper's evaluation in simulation and write a report.

Simulation (1), the 45° slope 0.09 m high, and simulation (2), the 0.09 m step, are each run
with the ``fixed``, ``proposed`` and ``oracle`` references (same PID, gains, limits and
seed), every run through the full node graph (``chugo run``) and recorded as a bag; then a
step-height sweep finds the highest step the fixed and proposed modes climb (``--sweep-modes``),
by bisection to ±2 mm. The report,
plots and figures go to ``runs/<name>/``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import datetime
import json
import os
from pathlib import Path
import platform
import subprocess
import sys
import time

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.metrics import evaluate
from chugo_vehicle.core.vehicle import load_vehicle
from chugo_vehicle.eval import report
from chugo_vehicle.eval.series import configuration_error, load_run
from chugo_vehicle.paths import config_path, share_dir

MODES = ('fixed', 'proposed', 'oracle')
#: The paper's figures the report sets ours against (Tables II, III; section 4.3).
PAPER = {
    'slope': {'slip': {'fixed': 7.1, 'proposed': 4.0},
              'disturbance': {'fixed': 2.2, 'proposed': 0.9}},
    'step': {'slip': {'fixed': 16.6, 'proposed': 9.1},
             'disturbance': {'fixed': 2.0, 'proposed': 1.1}},
    'highest_step_m': {'proposed': 0.128, 'fixed': 0.096},
}


@dataclass
class RunResult:
    """What one ``chugo run`` gave."""

    scenario: str
    mode: str
    height_m: float | None
    outcome: str
    summary: dict
    bag: Path | None
    wall_s: float
    returncode: int


@dataclass
class Progress:
    """Print which run, how far and an ETA."""

    total: int
    done: int = 0
    started: float = field(default_factory=time.monotonic)

    def line(self, text: str) -> None:
        """Print one progress line."""
        elapsed = time.monotonic() - self.started
        eta = (elapsed / self.done) * (self.total - self.done) if self.done else float('nan')
        eta_text = f'ETA {eta / 60:4.1f} min' if self.done else 'ETA   –  '
        print(f'[{self.done:2d}/{self.total:2d}] {eta_text} | {text}', flush=True)


def add_parser(subparsers) -> None:
    """Register ``chugo experiment``."""
    parser = subparsers.add_parser('experiment', help=__doc__.splitlines()[0].split(': ', 1)[1])
    parser.add_argument('--name', default=None, help='run directory name under runs/')
    parser.add_argument('--runs-dir', default='runs', help='parent directory of the output')
    parser.add_argument('--modes', default=','.join(MODES),
                        help='comma-separated reference models')
    parser.add_argument('--profile', default='climbing',
                        help='simulator friction/geometry profile of config/sim.yaml '
                        '(default climbing: mu 0.8, the smallest at which the model climbs '
                        'the 0.09 m step; docs/vehicle_model.md)')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--no-sweep', action='store_true', help='skip the step-height sweep')
    parser.add_argument('--sweep-modes', default='fixed,proposed',
                        help='reference models whose step-height limit is bisected')
    parser.add_argument('--sweep-range', type=float, nargs=2, default=(0.07, 0.15),
                        metavar=('LOW', 'HIGH'), help='bracket of the sweep [m]')
    parser.add_argument('--sweep-tolerance', type=float, default=0.004,
                        help='final bracket width [m] (0.004 = ±2 mm)')
    parser.set_defaults(func=run)


def _chugo() -> str:
    return str(Path(sys.prefix) / 'bin' / 'chugo')


def run_scenario(scenario: str, mode: str, *, seed: int, profile: str | None,
                 height: float | None = None, record: Path | None = None,
                 timeout_s: float = 600.0) -> RunResult:
    """Run ``chugo run`` once and return its outcome."""
    summary_path = Path(os.environ.get('TMPDIR', '/tmp')) / \
        f'chugo_summary_{os.getpid()}_{time.monotonic_ns()}.json'
    argv = [_chugo(), 'run', scenario, '--controller', mode, '--seed', str(seed),
            '--summary-json', str(summary_path)]
    if height is not None:
        argv += ['--height', f'{height:.4f}']
    if profile:
        argv += ['--profile', profile]
    if record is not None:
        argv += ['--record', str(record)]
    start = time.monotonic()
    try:
        proc = subprocess.run(argv, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        raise ChugoError(f'chugo run {scenario} --controller {mode} did not finish in '
                         f'{timeout_s:.0f} s') from None
    wall = time.monotonic() - start
    summary = {}
    if summary_path.exists():
        summary = json.loads(summary_path.read_text())
        summary_path.unlink()
    outcome = summary.get('outcome') or ('error' if proc.returncode else 'unknown')
    if proc.returncode != 0 and not summary:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ['no output']
        raise ChugoError(f'chugo run {scenario} --controller {mode} failed '
                         f'(exit {proc.returncode}): {tail[0]}')
    return RunResult(scenario, mode, height, outcome, summary, record, wall, proc.returncode)


def sweep_mode(mode: str, args, progress: Progress) -> dict:
    """Bisect the highest step height ``mode`` climbs within the sweep range."""
    low, high = args.sweep_range
    trials = []

    def climbs(height: float) -> bool:
        progress.line(f'sweep {mode:8s} step {height * 1000:6.1f} mm ...')
        result = run_scenario('step', mode, seed=args.seed, profile=args.profile,
                              height=height)
        ok = result.outcome == 'success'
        trials.append((height, ok))
        progress.done += 1
        progress.line(f'sweep {mode:8s} step {height * 1000:6.1f} mm: {result.outcome} '
                      f'({result.summary.get("reason", "")}) in {result.wall_s:.1f} s')
        return ok

    if not climbs(low):
        return {'trials': trials, 'highest_m': None, 'bracket_m': [None, low]}
    if climbs(high):
        return {'trials': trials, 'highest_m': high, 'bracket_m': [high, None]}
    while high - low > args.sweep_tolerance:
        mid = 0.5 * (low + high)
        if climbs(mid):
            low = mid
        else:
            high = mid
    return {'trials': trials, 'highest_m': low, 'bracket_m': [low, high]}


def run(args) -> int:
    """Run the evaluation and write ``runs/<name>/report.md``."""
    modes = [m.strip() for m in args.modes.split(',') if m.strip()]
    unknown = set(modes) - set(MODES)
    if unknown:
        raise ChugoError(f'unknown mode(s) {sorted(unknown)}; expected {", ".join(MODES)}')
    name = args.name or datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
    out = Path(args.runs_dir) / name
    (out / 'bags').mkdir(parents=True, exist_ok=True)
    vehicle = load_vehicle(config_path('vehicle.yaml'))
    started = time.monotonic()
    sweep_modes = [] if args.no_sweep else \
        [m.strip() for m in args.sweep_modes.split(',') if m.strip()]
    if set(sweep_modes) - set(MODES):
        raise ChugoError(f'unknown sweep mode(s) {sorted(set(sweep_modes) - set(MODES))}')
    sweep_runs = len(sweep_modes) * 7
    progress = Progress(total=2 * len(modes) + sweep_runs)
    evaluations, recorded, outcomes = {}, {}, {}
    for scenario in ('slope', 'step'):
        for mode in modes:
            bag = out / 'bags' / f'{scenario}_{mode}'
            progress.line(f'{scenario} with {mode} references ...')
            result = run_scenario(scenario, mode, seed=args.seed, profile=args.profile,
                                  record=bag)
            progress.done += 1
            progress.line(f'{scenario} with {mode}: {result.outcome} '
                          f'({result.summary.get("reason", "")}) in {result.wall_s:.1f} s')
            outcomes[(scenario, mode)] = result
            run_data = load_run(bag, vehicle)
            recorded[(scenario, mode)] = run_data
            evaluations[(scenario, mode)] = evaluate(run_data.series, t_start=0.5)
    sweep = {}
    for mode in sweep_modes:
        sweep[mode] = sweep_mode(mode, args, progress)
    errors = {scenario: configuration_error(recorded[(scenario, 'proposed')])
              for scenario in ('slope', 'step') if (scenario, 'proposed') in recorded}
    meta = {
        'name': name, 'date': datetime.datetime.now().isoformat(timespec='seconds'),
        'profile': args.profile or outcomes[('step', modes[0])].summary.get('profile'),
        'seed': args.seed, 'modes': modes, 'machine': platform.platform(),
        'cpus': os.cpu_count(), 'wall_s': time.monotonic() - started,
        'share_dir': str(share_dir()),
    }
    path = report.write_report(out, meta, evaluations, recorded, outcomes, sweep, errors,
                               PAPER)
    print(f'report: {path}  ({meta["wall_s"] / 60:.1f} min)')
    return 0
