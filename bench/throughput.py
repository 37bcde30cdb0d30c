"""Benchmark evaluation throughput: runs per hour with the graph and the core engine.

One episode: the 0.09 m step, ``climbing`` profile, ``proposed``, lockstep, 100 Hz control
(the simulator's default), measured as the statistics measure it (``run_episode``). Timed
side by side in one run:

1. ``graph``: a fresh ``chugo run`` per episode (five processes, DDS discovery, recorded
   bag, read back) — runs per hour and simulated s per wall s *including start-up*;
2. ``live``: the same episodes on one live graph (``run_many(..., 'live')``: one
   ``chugo run --seeds``, a bag per episode, read back) — its start-up included once; then
   again with the four control nodes in one process (``chugo run --control-stack``);
3. ``core``: the same episode in-process (:mod:`chugo_vehicle.eval.pipeline`), ``run_many``
   with 1 and 2 jobs (2 spawned workers, their start-up included);
4. ``dask_workers``: the core episode as Dask tasks (``run_many(..., scheduler=)``, what
   ``chugo experiment --scheduler`` does) on a local cluster of 1, then 2 one-thread worker
   processes on 127.0.0.1; the cluster is started and every worker has imported the
   pipeline before the clock starts (a standing cluster's throughput).

The live-graph figures are the medians of ``--repeats`` rounds (the three live timings of
each round in turn, all in this one run): this machine's speed moves by up to 1.7× within
an hour, and one round is one draw of it. ``rtf_with_startup`` is the target's figure: simulated
s per wall s of a live graph (the control nodes in one ``control_stack`` process, the
fastest graph with the same recorded streams), start-up included; the fresh graph's is
``rtf_with_startup_fresh_graph``.

Results: ``bench/results/throughput.json``. Run:
``nice -n 10 .venv/bin/python bench/throughput.py [--graph-runs 3] [--live-runs 8]
[--repeats 3] [--core-runs 6] [--dask-runs 8] [--only-dask | --only-live]``
(``--only-dask`` / ``--only-live``: re-measure the Dask figures / the live-graph figures only
and keep the other keys of the file). The machine is shared: the load average at start and
end is recorded with the figures, and the CPU seconds per run (every process of a run),
which the load does not change much.
"""
import argparse
import json
import os
from pathlib import Path
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time

from chugo_vehicle.cli.run import CONTROL_STACK_ENV
from chugo_vehicle.eval.episode import episode_entry, EpisodeSpec, run_argv, run_episode, run_many

REPO = Path(__file__).resolve().parent.parent
RESULTS = REPO / 'bench' / 'results'


def cpu_model() -> str:
    """Return the CPU model name (and core count) of this machine."""
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                return f'{line.split(":", 1)[1].strip()} ({os.cpu_count()} cores)'
    except OSError:
        pass
    return f'{platform.processor() or platform.machine()} ({os.cpu_count()} cores)'


def specs(n: int, controller: str = 'proposed'):
    """Return ``n`` episodes of the benchmark (seeds 0..n−1)."""
    return [EpisodeSpec('step', controller, 'climbing', seed, height_m=0.09) for seed in range(n)]


def time_graph(n: int) -> dict:
    """Time ``n`` fresh-graph episodes one after the other."""
    walls, sims, outcomes, cpus = [], [], [], []
    for spec in specs(n):
        start, cpu = time.monotonic(), _children_cpu_s() + time.process_time()
        result = run_episode(spec, 'graph')      # its bag is read in this process
        walls.append(time.monotonic() - start)
        cpus.append(_children_cpu_s() + time.process_time() - cpu)
        sims.append(result.t_end_s or 0.0)
        outcomes.append(result.outcome)
    return {'runs': n, 'wall_s': [round(w, 2) for w in walls], 'sim_s': sims,
            'outcomes': outcomes, 'cpu_s_per_run': round(sum(cpus) / n, 2),
            'runs_per_hour': round(3600.0 * n / sum(walls), 1),
            'rtf_with_startup': round(sum(sims) / sum(walls), 3)}


def time_live(n: int) -> dict:
    """Time ``n`` episodes on one live graph (start-up included)."""
    start, cpu = time.monotonic(), _children_cpu_s() + time.process_time()
    results = run_many(specs(n), 'live', jobs=1)
    wall = time.monotonic() - start
    cpu = _children_cpu_s() + time.process_time() - cpu
    sims = [r.t_end_s or 0.0 for r in results]
    return {'runs': n, 'wall_s': round(wall, 2),
            'per_run_wall_s': [round(r.wall_s, 2) for r in results], 'sim_s': sims,
            'outcomes': [r.outcome for r in results], 'cpu_s_per_run': round(cpu / n, 2),
            'runs_per_hour': round(3600.0 * n / wall, 1),
            'rtf_with_startup': round(sum(sims) / wall, 3)}


def time_boundary(n: int) -> dict:
    """Time where the wall of ``n`` recorded episodes on one graph (control stack) goes.

    One ``chugo run --episodes --record --control-stack`` (what the live engine starts);
    from each episode's summary (``timing_s``): the boundary before it (reset, bag switch,
    parameters, ``reset_episode``), from the reset to its first sample, the drain after its
    end.
    """
    with tempfile.TemporaryDirectory(prefix='throughput_boundary_') as tmp:
        episodes, summary = Path(tmp) / 'episodes.json', Path(tmp) / 'summary.json'
        episodes.write_text(json.dumps([episode_entry(s) for s in specs(n)]))
        argv = [str(Path(sys.prefix) / 'bin' / 'chugo'), 'run', *run_argv(specs(1)[0]),
                '--control-stack', '--episodes', str(episodes), '--record',
                str(Path(tmp) / 'bags'), '--summary-json', str(summary)]
        start = time.monotonic()
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, timeout=600)
        wall = time.monotonic() - start
        runs = json.loads(summary.read_text())
    timing = [r.get('timing_s', {}) for r in runs]

    def median(key):
        values = [t[key] for t in timing if key in t]
        return round(statistics.median(values), 3) if values else None

    sims = [float(r.get('t_s') or 0.0) for r in runs]
    return {'runs': n, 'wall_s': round(wall, 2), 'sim_s': sims,
            'per_run_wall_s': [r.get('wall_s') for r in runs], 'timing_s': timing,
            'median_boundary_s': median('boundary'),
            'median_first_sample_s': median('first_sample'), 'median_drain_s': median('drain'),
            'rtf_with_startup': round(sum(sims) / wall, 3)}


def live_round(n: int, boundary_runs: int | None = None) -> dict:
    """Return one round of the live-graph timings.

    ``n`` episodes on one graph, then with the control stack, then ``boundary_runs``
    (default ``n``) recorded episodes with the control stack (:func:`time_boundary`).
    """
    live = time_live(n)
    os.environ[CONTROL_STACK_ENV] = '1'      # the same, the control nodes in one process
    try:
        live_stack = time_live(n)
    finally:
        os.environ.pop(CONTROL_STACK_ENV)
    boundary = time_boundary(boundary_runs or n)
    return {'runs_per_hour_live_graph': live['runs_per_hour'],
            'rtf_with_startup_live_graph': live['rtf_with_startup'],
            'runs_per_hour_live_graph_control_stack': live_stack['runs_per_hour'],
            'rtf_with_startup_live_graph_control_stack': live_stack['rtf_with_startup'],
            'cpu_s_per_run_live_graph': live['cpu_s_per_run'],
            'live_boundary_s': boundary['median_boundary_s'],
            'rtf_with_startup_live_graph_control_stack_long': boundary['rtf_with_startup'],
            'load_average': round(os.getloadavg()[0], 2),
            'detail': {'live_graph': live, 'live_graph_control_stack': live_stack,
                       'live_boundary': boundary}}


def live_section(n: int, boundary_runs: int | None = None, repeats: int = 1) -> dict:
    """Return the live-graph keys: the medians over ``repeats`` rounds (:func:`live_round`).

    ``detail`` holds the first round's timings, ``live_rounds`` every round's figures.
    """
    rounds = [live_round(n, boundary_runs) for _ in range(repeats)]
    keys = [k for k in rounds[0] if k not in ('detail', 'load_average')]
    out = {k: round(statistics.median(r[k] for r in rounds), 3) for k in keys}
    out['rtf_with_startup'] = out['rtf_with_startup_live_graph_control_stack']
    out['live_rounds'] = [{k: v for k, v in r.items() if k != 'detail'} for r in rounds]
    out['detail'] = rounds[0]['detail']
    return out


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def time_core(n: int, jobs: int) -> dict:
    """Time ``n`` core episodes through ``run_many`` with ``jobs`` workers."""
    start = time.monotonic()
    results = run_many(specs(n), 'core', jobs=jobs)
    wall = time.monotonic() - start
    sims = [r.t_end_s or 0.0 for r in results]
    return {'runs': n, 'jobs': jobs, 'wall_s': round(wall, 2),
            'per_run_wall_s': [round(r.wall_s, 2) for r in results],
            'outcomes': [r.outcome for r in results],
            'cpu_s_per_run': round(sum(r.extra.get('cpu_s', 0.0) for r in results) / n, 2),
            'runs_per_hour': round(3600.0 * n / wall, 1),
            'rtf': round(sum(sims) / wall, 3),
            # CPU the runs got per wall second: < jobs when other work holds the cores
            'cores_used': round(sum(r.extra.get('cpu_s', 0.0) for r in results) / wall, 2)}


def _warm(client) -> None:
    """Import the pipeline in every worker (what a standing cluster has done already)."""
    def imports():
        import chugo_vehicle.eval.pipeline  # noqa: F401
        import pybullet  # noqa: F401
        return True
    client.run(imports)


def time_dask(n: int, workers: int) -> dict:
    """Time ``n`` core episodes as Dask tasks on a local cluster of ``workers`` processes."""
    from distributed import Client, LocalCluster
    load = os.getloadavg()[0]
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      host='127.0.0.1', dashboard_address=None) as cluster, \
            Client(cluster) as client:
        client.wait_for_workers(workers, timeout=120)
        _warm(client)
        start = time.monotonic()
        results = run_many(specs(n), 'core', scheduler=cluster.scheduler_address)
        wall = time.monotonic() - start
    cpu = sum(r.extra.get('cpu_s', 0.0) for r in results)
    return {'runs': n, 'workers': workers, 'wall_s': round(wall, 2),
            'outcomes': [r.outcome for r in results],
            'runs_per_hour': round(3600.0 * n / wall, 1),
            'cpu_s_per_run': round(cpu / n, 2), 'cores_used': round(cpu / wall, 2),
            'load_average_start': round(load, 2),
            'load_average_end': round(os.getloadavg()[0], 2)}


def dask_section(n: int) -> dict:
    """Return the ``dask_workers`` keys: 1 worker, then 2."""
    one, two = time_dask(n, 1), time_dask(n, 2)
    return {'dask_workers': [[1, one['runs_per_hour']], [2, two['runs_per_hour']]],
            'dask_two_over_one': round(two['runs_per_hour'] / one['runs_per_hour'], 2),
            'dask_cores_used': [[1, one['cores_used']], [2, two['cores_used']]],
            'dask_detail': {'workers_1': one, 'workers_2': two}}


def main() -> int:
    """Run the benchmark and write bench/results/throughput.json."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--graph-runs', type=int, default=3)
    parser.add_argument('--core-runs', type=int, default=6)
    parser.add_argument('--live-runs', type=int, default=8)
    parser.add_argument('--dask-runs', type=int, default=8)
    parser.add_argument('--boundary-runs', type=int,
                        help='episodes of the boundary timing (default: --live-runs)')
    parser.add_argument('--repeats', type=int, default=3,
                        help='rounds of the live-graph timings; their medians are reported')
    only = parser.add_mutually_exclusive_group()
    only.add_argument('--only-dask', action='store_true',
                      help='measure the Dask figures only; keep the rest of the file')
    only.add_argument('--only-live', action='store_true',
                      help='measure the live-graph figures only; keep the rest of the file')
    parser.add_argument('--output', type=Path, default=RESULTS / 'throughput.json',
                        help='the results file (default bench/results/throughput.json)')
    args = parser.parse_args()
    path = args.output
    if args.only_live:
        out = json.loads(path.read_text()) if path.exists() else {'machine': cpu_model()}
        load_start = os.getloadavg()[0]
        live_keys = live_section(args.live_runs, args.boundary_runs, args.repeats)
        out['detail'] = {**out.get('detail', {}), **live_keys.pop('detail')}
        out.update(live_keys)
        out['live_load_average'] = [round(load_start, 2), round(os.getloadavg()[0], 2)]
        out['live_machine'] = cpu_model()
        out['live_command'] = ('nice -n 10 .venv/bin/python bench/throughput.py --only-live '
                               f'--live-runs {args.live_runs} --boundary-runs '
                               f'{args.boundary_runs or args.live_runs} '
                               f'--repeats {args.repeats}')
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(out, indent=2) + '\n')
        print(json.dumps({k: v for k, v in out.items() if 'detail' not in k}, indent=2))
        return 0
    if args.only_dask:
        out = json.loads(path.read_text()) if path.exists() else {'machine': cpu_model()}
        out.update(dask_section(args.dask_runs))
        out['dask_command'] = ('nice -n 10 .venv/bin/python bench/throughput.py --only-dask '
                               f'--dask-runs {args.dask_runs}')
        RESULTS.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(out, indent=2) + '\n')
        print(json.dumps({k: v for k, v in out.items() if 'detail' not in k}, indent=2))
        return 0
    load_start = os.getloadavg()[0]
    graph = time_graph(args.graph_runs)
    live_keys = live_section(args.live_runs, args.boundary_runs, args.repeats)
    live = live_keys['detail']['live_graph']
    core1 = time_core(args.core_runs, 1)
    core2 = time_core(args.core_runs, 2)
    dask = dask_section(args.dask_runs)
    out = {
        'machine': cpu_model(),
        'episode': 'step 0.09 m, climbing profile, proposed, lockstep, 100 Hz control',
        'runs_per_hour_fresh_graph': graph['runs_per_hour'],
        **{k: v for k, v in live_keys.items() if k not in ('detail', 'cpu_s_per_run_live_graph')},
        'runs_per_hour_core': core1['runs_per_hour'],
        'rtf_with_startup_fresh_graph': graph['rtf_with_startup'],
        'rtf_core': core1['rtf'],
        'core_jobs': [[1, core1['runs_per_hour']], [2, core2['runs_per_hour']]],
        'core_jobs_cores_used': [[1, core1['cores_used']], [2, core2['cores_used']]],
        'core_over_graph': round(core1['runs_per_hour'] / graph['runs_per_hour'], 1),
        # CPU seconds per run (all processes): what the runs cost whatever the load
        'cpu_s_per_run_graph': graph['cpu_s_per_run'],
        'cpu_s_per_run_live_graph': live['cpu_s_per_run'],
        'cpu_s_per_run_core': core1['cpu_s_per_run'],
        **{k: v for k, v in dask.items() if k != 'dask_detail'},
        'load_average_start': round(load_start, 2),
        'load_average_end': round(os.getloadavg()[0], 2),
        'detail': {'graph': graph, **live_keys['detail'],
                   'core_jobs_1': core1,
                   'core_jobs_2': core2},
        'dask_detail': dask['dask_detail'],
        'command': 'nice -n 10 .venv/bin/python bench/throughput.py '
                   f'--graph-runs {args.graph_runs} --live-runs {args.live_runs} '
                   f'--core-runs {args.core_runs} --dask-runs {args.dask_runs} '
                   f'--boundary-runs {args.boundary_runs or args.live_runs} '
                   f'--repeats {args.repeats}',
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2) + '\n')
    print(json.dumps({k: v for k, v in out.items() if 'detail' not in k}, indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
