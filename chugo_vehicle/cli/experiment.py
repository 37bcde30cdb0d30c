"""``chugo experiment``: reproduce the paper's evaluation over repeated runs and write a report.

A run is one :class:`~chugo_vehicle.eval.episode.EpisodeSpec` (scenario, controller, profile,
seed); run k of a cell has seed ``--seed + k``, so the runs of two controllers pair by seed.
Cells: ``flat`` (1 m cruise, the tracking floor), ``slope`` (simulation (1), 45°, 0.09 m) and
``step`` (simulation (2), 0.09 m) for each of ``--modes``, ``--runs`` runs each; then each of
``--sweep-modes`` gets a step-limit curve, ``--runs`` runs at every height of ``--heights``.
Output in ``runs/<name>/``: results.json, runs.jsonl, report.md and plots; a bag of the first
seed of every cell (all runs with ``--record-all``) under bags/.

``--calibrate`` instead runs fixed's step-limit curve at every static friction of
``--mu-grid`` (μk = 0.75 μs) and picks the friction at which fixed tops out at 96 mm
(docs/evaluation.md, "Calibration"): calibration.json, calibration.md and a YAML snippet for
the ``calibrated`` profile of config/sim.yaml.
"""
from __future__ import annotations

import datetime
import json
import os
from pathlib import Path
import time

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.eval import calibration, report
from chugo_vehicle.eval.episode import (ENGINES, EpisodeResult, EpisodeSpec,
                                        planned_recording, run_episode, run_many)
from chugo_vehicle.eval.results import aggregate, machine, STEP_HEIGHT_M, step_limit

#: Every controller mode the experiment accepts (DESIGN.md).
MODES = ('fixed', 'proposed', 'oracle', 'traction')
#: The modes run when ``--modes`` is not given.
DEFAULT_MODES = ('fixed', 'proposed', 'oracle', 'traction')
SCENARIOS = ('flat', 'slope', 'step')
#: The simulator profile of config/sim.yaml the evaluation runs at unless told otherwise.
DEFAULT_PROFILE = 'calibrated'
DEFAULT_RUNS = 8
#: The engine of the statistics (test/test_episode_engines.py: core equals graph).
DEFAULT_ENGINE = 'core'
#: Step-limit grid [m]: 0.06 … 0.13 every 0.01 m.
DEFAULT_HEIGHTS = tuple(round(0.06 + 0.01 * k, 3) for k in range(8))
#: Static frictions of the calibration (μk = 0.75 μs).
DEFAULT_MU_GRID = (0.6, 0.8, 1.0, 1.2, 1.4)

#: The paper's figures the report sets ours against (Tables II, III; section 4.3).
PAPER = {
    'slope': {'slip': {'fixed': 7.1, 'proposed': 4.0},
              'disturbance': {'fixed': 2.2, 'proposed': 0.9}},
    'step': {'slip': {'fixed': 16.6, 'proposed': 9.1},
             'disturbance': {'fixed': 2.0, 'proposed': 1.1}},
    'highest_step_m': {'proposed': 0.128, 'fixed': 0.096},
}


def add_parser(subparsers) -> None:
    """Register ``chugo experiment``."""
    parser = subparsers.add_parser('experiment', help=__doc__.splitlines()[0].split(': ', 1)[1])
    parser.add_argument('--name', default=None, help='run directory name under --runs-dir')
    parser.add_argument('--runs-dir', default='runs', help='parent directory of the output')
    parser.add_argument('--runs', type=int, default=DEFAULT_RUNS, metavar='N',
                        help=f'runs per cell and per step height (default {DEFAULT_RUNS})')
    parser.add_argument('--scenarios', default=','.join(SCENARIOS),
                        help='comma-separated cells: flat, slope, step')
    parser.add_argument('--modes', default=','.join(DEFAULT_MODES),
                        help=f'comma-separated controller modes ({", ".join(MODES)})')
    parser.add_argument('--profile', default=DEFAULT_PROFILE,
                        help=f'simulator profile of config/sim.yaml (default {DEFAULT_PROFILE})')
    parser.add_argument('--seed', type=int, default=0, help='base seed: run k has seed+k')
    parser.add_argument('--jobs', type=int, default=os.cpu_count() or 1, metavar='N',
                        help='runs at once (default: the number of CPUs)')
    parser.add_argument('--control-stack', action='store_true',
                        help='graph and live engines: the four control nodes of every run in '
                        'one control_stack process (chugo run --control-stack)')
    parser.add_argument('--engine', default=DEFAULT_ENGINE,
                        help=f'how a run is executed: {", ".join(ENGINES)} (eval/episode.py; '
                        f"default {DEFAULT_ENGINE}: the nodes' classes in-process, recorded "
                        "streams equal to the graph's bit for bit; the first seed of every "
                        'cell still runs through the node graph and is recorded; live: one '
                        'node graph per controller mode and job runs many episodes)')
    parser.add_argument('--scheduler', default=None, metavar='tcp://HOST:PORT',
                        help='send the runs to this Dask scheduler (README, "Sweeps on a '
                        'Dask cluster"); --runs-dir must then be a path every worker shares')
    parser.add_argument('--no-sweep', action='store_true', help='skip the step-limit curves')
    parser.add_argument('--sweep-modes', default='fixed,proposed,traction',
                        help='modes whose step-limit curve is measured')
    parser.add_argument('--heights', default=','.join(f'{h:g}' for h in DEFAULT_HEIGHTS),
                        help='comma-separated step heights of the curve [m]')
    parser.add_argument('--record-all', action='store_true',
                        help='record a bag of every run, not only the first seed of a cell')
    parser.add_argument('--calibrate', action='store_true',
                        help="find the friction at which fixed's 50 %% step height is 96 mm")
    parser.add_argument('--mu-grid', default=','.join(f'{m:g}' for m in DEFAULT_MU_GRID),
                        help='comma-separated static frictions of --calibrate')
    parser.set_defaults(func=run)


def _names(text: str, allowed, what: str) -> list[str]:
    names = [n.strip() for n in text.split(',') if n.strip()]
    unknown = [n for n in names if n not in allowed]
    if unknown:
        raise ChugoError(f'unknown {what} {", ".join(unknown)}; expected {", ".join(allowed)}')
    if not names:
        raise ChugoError(f'no {what} given')
    return [n for n in allowed if n in names]     # the canonical order, once each


def _numbers(text: str, what: str, low: float, high: float) -> list[float]:
    try:
        values = [float(v) for v in text.split(',') if v.strip()]
    except ValueError:
        raise ChugoError(f'{what} must be comma-separated numbers, got {text!r}') from None
    if not values or any(not low < v <= high for v in values):
        raise ChugoError(f'{what} must be numbers in ({low:g}, {high:g}], got {text!r}')
    return sorted(set(values))


def outcome_text(result: EpisodeResult) -> str:
    """Return 'success' or 'failure: reason' (no empty brackets)."""
    return f'{result.outcome}: {result.reason}' if result.reason else result.outcome


def describe(spec: EpisodeSpec) -> str:
    """Return a short human label of a run."""
    text = f'{spec.scenario} {spec.controller} seed {spec.seed}'
    if spec.height_m is not None:
        text += f' h {spec.height_m * 1000:.0f} mm'
    if spec.mu_static is not None:
        text += f' μs {spec.mu_static:.3f}'
    return text


class Progress:
    """Print one line per finished run: done/total, ETA, runs ended in an error so far."""

    def __init__(self):
        self.started = time.monotonic()

    def __call__(self, done: int, total: int, failures: int, result: EpisodeResult) -> None:
        """Report ``result``, the ``done``-th of ``total`` to finish."""
        elapsed = time.monotonic() - self.started
        eta = elapsed / done * (total - done) / 60.0
        print(f'[{done}/{total}] ETA {eta:.1f} min, failures {failures} | '
              f'{describe(result.spec)}: {outcome_text(result)} ({result.wall_s:.1f} s)',
              flush=True)


def run_planned(spec: EpisodeSpec, engine: str, kwargs: dict) -> EpisodeResult:
    """Run one run of an experiment, recording and measuring it as planned.

    ``kwargs``: ``bags_dir`` and ``record`` (the labels of the runs to record),
    ``measure_all`` (else only runs at a cell's own obstacle are measured), and any further
    keyword of the engine's runner. A run to record goes through the ``graph`` engine,
    the one that writes bags (``core`` equals it stream for stream). A module-level function,
    so that a process pool can send it; an exception becomes an ``error`` result.
    """
    kwargs = dict(kwargs)
    measure, keep = planned_recording(spec, kwargs.pop('bags_dir', None),
                                      kwargs.pop('record', ()),
                                      kwargs.pop('measure_all', False))
    start = time.monotonic()
    try:
        if keep is not None and engine != 'live':
            extra = {'env': kwargs['env']} if 'env' in kwargs else {}
            return run_episode(spec, 'graph', record=keep, measure=measure, **extra)
        if keep is not None:
            kwargs['record'] = keep
        return run_episode(spec, engine, measure=measure, **kwargs)
    except Exception as exc:     # noqa: B902 - a run's failure is reported, not raised
        return EpisodeResult(spec, 'error', f'{type(exc).__name__}: {exc}'.splitlines()[0],
                             wall_s=time.monotonic() - start)


def plan(scenarios, modes, sweep_modes, heights, *, profile: str, runs: int,
         seed: int) -> list[EpisodeSpec]:
    """Return the unique runs of an experiment, cells first.

    A curve point at the cell's own step height is the cell's run, so it is not run twice.
    """
    specs = [EpisodeSpec(s, m, profile, seed + k)
             for s in scenarios for m in modes for k in range(runs)]
    for mode in sweep_modes:
        for h in heights:
            for k in range(runs):
                at_cell = abs(h - STEP_HEIGHT_M) < 1e-9
                specs.append(EpisodeSpec('step', mode, profile, seed + k,
                                         None if at_cell else h))
    return list(dict.fromkeys(specs))


def _write_runs(out: Path, results) -> None:
    """Write every run to runs.jsonl; refuse to summarise when no run gave an outcome."""
    with open(out / 'runs.jsonl', 'w') as f:
        for r in results:
            f.write(json.dumps(r.as_dict(), default=str) + '\n')
    if results and all(r.outcome == 'error' for r in results):
        raise ChugoError(f'all {len(results)} runs ended in an error, the first: '
                         f'{results[0].reason} (runs: {out / "runs.jsonl"})')


def _validate(args) -> dict:
    if args.runs < 1:
        raise ChugoError(f'--runs must be at least 1, got {args.runs}')
    if args.jobs < 1:
        raise ChugoError(f'--jobs must be at least 1, got {args.jobs}')
    if args.scheduler is not None and not args.scheduler.strip():
        raise ChugoError('--scheduler needs an address, e.g. tcp://HOST:8786')
    if args.engine not in ENGINES:
        raise ChugoError(f'unknown engine {args.engine}; expected {", ".join(ENGINES)}')
    return {'scenarios': _names(args.scenarios, SCENARIOS, 'scenario'),
            'modes': _names(args.modes, MODES, 'mode'),
            'sweep_modes': [] if args.no_sweep else _names(args.sweep_modes, MODES, 'mode'),
            'heights': _numbers(args.heights, '--heights', 0.0, 0.5),
            'mu_grid': _numbers(args.mu_grid, '--mu-grid', 0.0, 5.0)}


def run(args) -> int:
    """Run the evaluation (or the calibration) and write ``runs/<name>/``."""
    sel = _validate(args)
    if args.control_stack:          # the chugo run processes of the runs inherit it
        from chugo_vehicle.cli.run import CONTROL_STACK_ENV
        os.environ[CONTROL_STACK_ENV] = '1'
    name = args.name or datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
    out = Path(args.runs_dir) / name
    (out / 'bags').mkdir(parents=True, exist_ok=True)
    if args.calibrate:
        return _calibrate(args, sel, out)
    specs = plan(sel['scenarios'], sel['modes'], sel['sweep_modes'], sel['heights'],
                 profile=args.profile, runs=args.runs, seed=args.seed)
    record = {s.label() for s in specs
              if args.record_all or (s.height_m is None and s.seed == args.seed)}
    started = time.monotonic()
    where = f'the Dask cluster {args.scheduler}' if args.scheduler else f'{args.jobs} at a time'
    print(f'chugo experiment: {len(specs)} runs, {where}, engine {args.engine}, '
          f'profile {args.profile} -> {out}', flush=True)
    # the live engine plans its graphs itself (run_planned runs one spec per graph)
    runner = None if args.engine == 'live' and not args.scheduler else run_planned
    results = run_many(specs, args.engine, args.jobs, Progress(), runner,
                       scheduler=args.scheduler, bags_dir=str(out.resolve() / 'bags'),
                       record=record, measure_all=args.record_all)
    _write_runs(out, results)
    meta = {'profile': args.profile, 'runs_per_cell': args.runs, 'seed': args.seed,
            'machine': machine(), 'name': name, 'engine': args.engine, 'jobs': args.jobs,
            'scheduler': args.scheduler, 'cpus': os.cpu_count(), 'heights_m': sel['heights'],
            'date': datetime.datetime.now().isoformat(timespec='seconds'),
            'wall_s': round(time.monotonic() - started, 1), 'paper': PAPER}
    doc = aggregate(results, scenarios=sel['scenarios'], modes=sel['modes'],
                    sweep_modes=sel['sweep_modes'], heights=sel['heights'], meta=meta)
    (out / 'results.json').write_text(json.dumps(doc, indent=2) + '\n')
    path = report.write_report(out, doc, results, PAPER)
    print(f'results: {out / "results.json"}\nreport: {path}  ({meta["wall_s"] / 60:.1f} min, '
          f'{doc["errors"]} errors)')
    return 0


def _calibrate(args, sel, out: Path) -> int:
    specs = [EpisodeSpec('step', 'fixed', args.profile, args.seed + k, h, mu,
                         round(calibration.KINETIC_RATIO * mu, 6))
             for mu in sel['mu_grid'] for h in sel['heights'] for k in range(args.runs)]
    started = time.monotonic()
    print(f'chugo experiment --calibrate: {len(specs)} runs of fixed, {args.jobs} at a time',
          flush=True)
    runner = None if args.engine == 'live' and not args.scheduler else run_planned
    results = run_many(specs, args.engine, args.jobs, Progress(), runner,
                       scheduler=args.scheduler, measure_all=False)
    _write_runs(out, results)
    points = []
    for mu in sel['mu_grid']:
        entry = step_limit(results, 'fixed', sel['heights'], mu_static=mu)
        entry['mu_static'] = mu
        entry['mu_kinetic'] = round(calibration.KINETIC_RATIO * mu, 6)
        points.append(entry)
    choice = calibration.choose_friction(points)
    snippet = calibration.yaml_snippet(choice, args.runs, sel['heights'])
    doc = {'profile': args.profile, 'runs_per_height': args.runs, 'seed': args.seed,
           'machine': machine(), 'engine': args.engine, 'heights_m': sel['heights'],
           'target_m': calibration.TARGET_M, 'tolerance_m': calibration.TOLERANCE_M,
           'kinetic_ratio': calibration.KINETIC_RATIO, 'choice': choice, 'points': points,
           'errors': sum(r.outcome == 'error' for r in results),
           'wall_s': round(time.monotonic() - started, 1), 'yaml': snippet}
    (out / 'calibration.json').write_text(json.dumps(doc, indent=2) + '\n')
    path = report.write_calibration(out, doc)
    print(f'calibration: {out / "calibration.json"}\nreport: {path}\n'
          f'{choice["reason"]}\n# config/sim.yaml, simulator.profiles:\n{snippet}')
    return 0
