"""One evaluation run: (scenario, controller, profile, seed, ...) → outcome and measures.

This is the unit every table cell, ratio and step-limit point is built from
(docs/evaluation.md). An *engine* executes it:

- ``graph``: the full node graph through ``chugo run`` (separate processes, real DDS, lockstep),
  recorded as a bag and evaluated from the bag — what a user's run does.
- ``core``: the same closed loop in this process (:mod:`chugo_vehicle.eval.pipeline`): the
  nodes' ROS-free classes in the graph's lockstep order, no processes, no DDS, no bag; the
  streams it keeps are turned into the same series by the bag reader's own alignment.
  ``test/test_episode_engines.py`` checks that both engines record the same control streams.
- ``live``: the node graph as ``graph``, but one graph runs many episodes
  (``chugo run --episodes``; :func:`run_live`): the specs of one controller mode share it.

:func:`run_many` runs a list of episodes on ``jobs`` workers, results in the list's order.

Engines return the same :class:`EpisodeResult`, so the statistics never know which ran.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
import json
import math
import os
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from typing import Callable, Sequence

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.metrics import evaluate

#: The engines :func:`run_episode` knows.
ENGINES = ('graph', 'core', 'live')
#: Samples before this time are the start-up transient and not measured [s].
T_START_S = 0.5


@dataclass(frozen=True)
class EpisodeSpec:
    """What one run is.

    ``height_m`` overrides the scenario's obstacle height; ``mu_static`` / ``mu_kinetic``
    override the profile's wheel friction (``None``: the profile's values).
    """

    scenario: str
    controller: str
    profile: str
    seed: int
    height_m: float | None = None
    mu_static: float | None = None
    mu_kinetic: float | None = None

    def label(self) -> str:
        """Return a short file-name-safe label of this run."""
        parts = [self.scenario, self.controller, f's{self.seed}']
        if self.height_m is not None:
            parts.append(f'h{self.height_m * 1000:.0f}mm')
        if self.mu_static is not None:
            parts.append(f'mu{self.mu_static:.3f}')
        return '_'.join(parts)


@dataclass
class EpisodeResult:
    """What one run gave. Measures in percent (the paper's tables), ``None`` when unmeasured."""

    spec: EpisodeSpec
    outcome: str                       # success | failure | timeout | error
    reason: str = ''
    t_end_s: float | None = None       # simulated time at the end
    wall_s: float = 0.0
    slip: dict | None = None           # {'front', 'middle', 'rear', 'average'} [%]
    disturbance: dict | None = None    # same keys [%]
    extra: dict = field(default_factory=dict)
    bag: str | None = None

    @property
    def success(self) -> bool:
        """Return True when the scenario was passed."""
        return self.outcome == 'success'

    def as_dict(self) -> dict:
        """Return a JSON-ready dict."""
        out = asdict(self)
        out['spec'] = asdict(self.spec)
        return out


def measures(series) -> tuple[dict, dict, dict]:
    """Return (slip, disturbance, extra) in percent from a :class:`RunSeries`."""
    ev = evaluate(series, t_start=T_START_S)

    def table(t):
        return {k: (float(v) if math.isfinite(v) else None)
                for k, v in t.groups.items()} if t is not None else None

    extra = {'peak_torque_nm': ev.peak_torque_nm, 'saturated_fraction': ev.saturated_fraction,
             'kept_contact': ev.kept_contact}
    return table(ev.slip), table(ev.disturbance), extra


def _chugo() -> str:
    return str(Path(sys.prefix) / 'bin' / 'chugo')


def run_argv(spec: EpisodeSpec) -> list[str]:
    """Return the ``chugo run`` arguments (after ``run``) of ``spec``; both engines use them."""
    argv = [spec.scenario, '--controller', spec.controller, '--seed', str(spec.seed),
            '--profile', spec.profile]
    if spec.height_m is not None:
        argv += ['--height', f'{spec.height_m:.4f}']
    if spec.mu_static is not None:
        argv += ['--mu-static', f'{spec.mu_static:.4f}']
    if spec.mu_kinetic is not None:
        argv += ['--mu-kinetic', f'{spec.mu_kinetic:.4f}']
    return argv


def _t_s(value) -> float | None:
    try:
        return float(value) if value is not None else None
    except (TypeError, ValueError):
        return None


def run_graph(spec: EpisodeSpec, *, record: Path | None = None, measure: bool = True,
              timeout_s: float = 600.0, env: dict | None = None) -> EpisodeResult:
    """Run ``spec`` through the node graph (``chugo run``); measure from its bag.

    ``env``: the child's environment (default: this process's).
    """
    with tempfile.TemporaryDirectory(prefix='chugo_episode_') as tmp:
        summary_path = Path(tmp) / 'summary.json'
        bag = record if record is not None else (Path(tmp) / 'bag' if measure else None)
        argv = [_chugo(), 'run', *run_argv(spec), '--summary-json', str(summary_path)]
        if bag is not None:
            argv += ['--record', str(bag)]
            if record is None:       # a bag only the measurement reads
                argv += measured_topics_argv()
        start = time.monotonic()
        try:
            proc = subprocess.run(argv, capture_output=True, text=True, timeout=timeout_s,
                                  env=dict(os.environ) if env is None else env)
        except subprocess.TimeoutExpired:
            return EpisodeResult(spec, 'error', f'no end after {timeout_s:.0f} s wall',
                                 wall_s=time.monotonic() - start)
        wall = time.monotonic() - start
        summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
        if proc.returncode != 0 and not summary:
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ['no output']
            return EpisodeResult(spec, 'error', tail[0], wall_s=wall)
        return _graph_result(spec, summary, wall, bag if measure else None,
                             str(record) if record is not None else None)


def measured_topics_argv() -> list[str]:
    """Return the ``chugo run`` arguments that record only what a measurement reads.

    The bag of a measured run that nobody keeps is read once, by
    :func:`chugo_vehicle.eval.series.load_run`, and deleted: recording the rest of the graph
    (raw bridge outputs, odometry, diagnostics, clock, synthesised /tf) into it cost the
    recorder, and the control stack that writes its internal topics to DDS only while they
    are read, CPU the lockstep loop shares (docs/performance.md, "Issue 12: what a measured
    bag records").
    """
    from chugo_vehicle.eval.series import TOPICS
    return ['--record-topics', ','.join(TOPICS)]


def _graph_result(spec: EpisodeSpec, summary: dict, wall: float, bag: Path | None,
                  kept: str | None) -> EpisodeResult:
    """Return the result of one ``chugo run`` episode from its summary (and its bag)."""
    from chugo_vehicle.core.vehicle import load_vehicle
    from chugo_vehicle.eval.series import configuration_error, load_run
    from chugo_vehicle.paths import config_path
    result = EpisodeResult(spec, summary.get('outcome') or 'error',
                           summary.get('reason', ''), _t_s(summary.get('t_s')), wall,
                           bag=kept)
    for key in ('domain_id', 'missed_cycles', 'missed_cmd_vel'):
        if summary.get(key) is not None:
            result.extra[key] = summary[key]
    if summary.get('alpha_error'):
        result.extra['alpha_error'] = summary['alpha_error']
    if bag is not None and result.outcome != 'error':
        try:
            run = load_run(bag, load_vehicle(config_path('vehicle.yaml')))
            result.slip, result.disturbance, extra = measures(run.series)
            result.extra.update(extra)
            result.extra['configuration_error'] = configuration_error(run)
        except ChugoError as exc:
            result.extra['measure_error'] = str(exc)
    return result


def planned_recording(spec: EpisodeSpec, bags_dir=None, record=(),
                      measure_all: bool = False) -> tuple[bool, Path | None]:
    """Return (measure, bag to keep) of one run of an experiment.

    A run is measured when ``measure_all`` or it is at its cell's own obstacle; it is kept
    as a bag under ``bags_dir`` when its label is in ``record``.
    """
    measure = measure_all or spec.height_m is None
    keep = Path(bags_dir) / spec.label() if bags_dir is not None and spec.label() in record \
        else None
    return measure, keep


def _number(value: float | None) -> float | None:
    """Return ``value`` as the graph engine's command line passes it (4 decimals)."""
    return None if value is None else float(f'{value:.4f}')


def episode_entry(spec: EpisodeSpec) -> dict:
    """Return the ``chugo run --episodes`` entry of ``spec`` (what :func:`run_argv` sets)."""
    return {'scenario': spec.scenario, 'seed': spec.seed, 'profile': spec.profile,
            'height': _number(spec.height_m), 'mu_static': _number(spec.mu_static),
            'mu_kinetic': _number(spec.mu_kinetic)}


def run_live(specs: Sequence[EpisodeSpec], *, measure=True, timeout_s: float = 600.0,
             env: dict | None = None, bags: Sequence | None = None,
             on_result: Callable | None = None) -> list[EpisodeResult]:
    """Run specs of one controller mode as the episodes of one live graph.

    One ``chugo run --episodes`` (docs/nodes.md, "Episodes on a live graph"): the episodes
    may differ in scenario, heights, friction, profile and seed. ``measure`` (one bool, or
    one per spec): measure that episode from its bag as :func:`run_graph` does. ``bags``
    (``None`` or a path or ``None`` per spec): keep that episode's bag there. ``wall_s`` of
    the first episode includes the graph's start-up. ``on_result(index, result)`` is called
    for each episode as soon as its bag is closed (the next episode's line, or the end),
    while the graph runs on.
    """
    specs = list(specs)
    if len({_graph_key(s) for s in specs}) > 1:
        raise ChugoError('run_live: the specs of one graph must share the controller mode '
                         "(and, in the traction mode, the floor's friction)")
    flags = [measure] * len(specs) if isinstance(measure, bool) else list(measure)
    keep = list(bags) if bags is not None else [None] * len(specs)
    if len(flags) != len(specs) or len(keep) != len(specs):
        raise ChugoError('run_live: one measure flag and one bag (or None) per spec')
    recorded = any(flags) or any(k is not None for k in keep)
    results: list[EpisodeResult | None] = [None] * len(specs)
    with tempfile.TemporaryDirectory(prefix='chugo_live_') as tmp:
        summary_path, bag_root = Path(tmp) / 'summary.json', Path(tmp) / 'bags'
        episodes = Path(tmp) / 'episodes.json'
        episodes.write_text(json.dumps([episode_entry(s) for s in specs]))
        argv = [_chugo(), 'run', *run_argv(specs[0]), '--summary-json', str(summary_path),
                '--episodes', str(episodes)]
        if recorded:
            argv += ['--record', str(bag_root)]
            if all(k is None for k in keep):     # bags only the measurement reads
                argv += measured_topics_argv()

        def settle(upto: int, reason: str | None, wall: float) -> None:
            """Give the result of every episode before ``upto`` not given yet."""
            summaries = json.loads(summary_path.read_text()) if summary_path.exists() else []
            for index in range(upto):
                if results[index] is not None:
                    continue
                spec = specs[index]
                summary = summaries[index] if index < len(summaries) else {}
                if not summary:
                    results[index] = EpisodeResult(spec, 'error', reason or 'no summary',
                                                   wall_s=wall)
                else:
                    bag = bag_root / f'episode_{index}' if recorded else None
                    kept = None
                    if keep[index] is not None and bag is not None and bag.is_dir():
                        shutil.move(str(bag), str(keep[index]))
                        bag, kept = Path(keep[index]), str(keep[index])
                    results[index] = _graph_result(
                        spec, summary, float(summary.get('wall_s') or wall),
                        bag if flags[index] else None, kept)
                if on_result is not None:
                    on_result(index, results[index])

        start = time.monotonic()
        limit = timeout_s * len(specs)
        with tempfile.TemporaryFile(mode='w+') as err:
            proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=err, text=True,
                                    stdin=subprocess.DEVNULL,
                                    env=dict(os.environ) if env is None else env)
            timer = threading.Timer(limit, proc.kill)
            timer.start()
            try:
                lines, ended = [], 0
                for line in proc.stdout:    # one 'chugo run ...' line per episode ended
                    lines.append(line)
                    if line.startswith('chugo run '):
                        ended += 1          # and the bag of the one before it is closed
                        settle(ended - 1, None, time.monotonic() - start)
                proc.wait()
            finally:
                timer.cancel()
                if proc.poll() is None:
                    proc.kill()
                    proc.wait()
            err.seek(0)
            text = err.read() or ''.join(lines)
        if time.monotonic() - start >= limit:
            reason = f'no end after {limit:.0f} s wall'
        else:
            tail = text.strip().splitlines()[-1:] or ['no output']
            reason = tail[0] if proc.returncode != 0 else 'no summary'
        settle(len(specs), reason, time.monotonic() - start)
        return results


def _graph_key(spec: EpisodeSpec) -> tuple:
    """Return what one live graph fixes: the controller mode (traction: its floor's μ)."""
    if spec.controller == 'traction':   # μ̂ follows the profile's or the given friction
        return spec.controller, spec.profile, spec.mu_static, spec.mu_kinetic
    return (spec.controller,)


def run_core(spec: EpisodeSpec, *, measure: bool = True, keep_topics: bool = False,
             controller_yaml: str | Path | None = None, timeout_s: float = 600.0,
             record: Path | None = None) -> EpisodeResult:
    """Run ``spec`` in this process (:mod:`chugo_vehicle.eval.pipeline`); measure its streams.

    ``keep_topics``: also return the recorded streams in ``extra['topics']`` (for checks).
    ``record``: the core engine writes no bag; asking for one is an error (use ``graph``).
    """
    if record is not None:
        raise ChugoError('the core engine records no bag: run this spec with the graph '
                         'engine to get one')
    from chugo_vehicle.core.vehicle import load_vehicle
    from chugo_vehicle.eval.pipeline import alpha_error_summary, run_pipeline
    from chugo_vehicle.eval.series import configuration_error, run_from_topics
    from chugo_vehicle.paths import config_path
    start, cpu = time.monotonic(), time.process_time()
    try:
        run = run_pipeline(run_argv(spec), controller_yaml=controller_yaml,
                           timeout_s=timeout_s)
    except ChugoError as exc:
        return EpisodeResult(spec, 'error', str(exc), wall_s=time.monotonic() - start)
    result = EpisodeResult(spec, run.outcome, run.reason, run.t_end_s, 0.0)
    result.extra['counters'] = run.counters
    if measure:
        try:
            recorded = run_from_topics(run.topics, load_vehicle(config_path('vehicle.yaml')),
                                       spec.label())
            result.slip, result.disturbance, extra = measures(recorded.series)
            result.extra.update(extra)
            result.extra['configuration_error'] = configuration_error(recorded)
            alpha = alpha_error_summary(recorded.configuration, recorded.configuration_true)
            if alpha:
                result.extra['alpha_error'] = alpha
        except ChugoError as exc:
            result.extra['measure_error'] = str(exc)
    if keep_topics:
        result.extra['topics'] = run.topics
    result.wall_s = time.monotonic() - start
    result.extra['cpu_s'] = time.process_time() - cpu
    return result


def run_episode(spec: EpisodeSpec, engine: str = 'graph', **kwargs) -> EpisodeResult:
    """Run one episode with ``engine`` (one of :data:`ENGINES`)."""
    if engine == 'graph':
        return run_graph(spec, **kwargs)
    if engine == 'core':
        return run_core(spec, **kwargs)
    if engine == 'live':
        record = kwargs.pop('record', None)
        return run_live([spec], bags=[record], **kwargs)[0]
    raise ChugoError(f'unknown engine {engine!r}; expected one of {", ".join(ENGINES)}')


def _run_one(spec: EpisodeSpec, engine: str, kwargs: dict) -> EpisodeResult:
    """Run one episode; an exception becomes an ``error`` result (never lost)."""
    start = time.monotonic()
    try:
        return run_episode(spec, engine, **kwargs)
    except Exception as exc:     # noqa: B902 - a run's failure is reported, not raised
        return EpisodeResult(spec, 'error', f'{type(exc).__name__}: {exc}',
                             wall_s=time.monotonic() - start)


def _graph_env() -> dict:
    """Return the environment of a parallel graph run: it reserves its own ROS domain."""
    env = dict(os.environ)
    env.pop('CHUGO_DOMAIN_ID', None)     # else every graph would share that one domain
    return env


def run_many(specs: Sequence[EpisodeSpec], engine: str = 'core', jobs: int = 1,
             progress: Callable | None = None, runner: Callable | None = None,
             scheduler: str | None = None, **kwargs) -> list[EpisodeResult]:
    """Run every spec on ``jobs`` workers; return the results in the order of ``specs``.

    ``core``: a pool of ``jobs`` spawned worker processes (also for 1 job, so that a run
    that crashes its interpreter takes no other result with it).
    ``graph``: ``jobs`` concurrent ``chugo run`` processes, each reserving a ROS domain of its
    own (``CHUGO_DOMAIN_ID`` is not passed on). ``live``: the specs of one controller mode
    share live graphs, at most ``jobs`` at a time (:func:`_run_many_live`; no ``runner``;
    ``bags_dir``, ``record``, ``measure_all`` as ``chugo experiment`` plans them). A run
    that raises, or whose worker process dies, is an ``error`` result with the reason; a
    died worker's other runs are retried once, each in a worker of its own.
    ``progress(done, total, failures, result)`` is called in this process after every run.
    ``runner(spec, engine, kwargs)`` replaces the runner (a module-level function, for
    tests).

    ``scheduler`` (``tcp://HOST:PORT``): the runs go to that Dask cluster instead, one task
    per run (:func:`_run_dask`); ``jobs`` is then ignored (the workers' threads decide).
    Only this path imports ``distributed``.
    """
    if engine not in ENGINES:
        raise ChugoError(f'unknown engine {engine!r}; expected one of {", ".join(ENGINES)}')
    if jobs < 1:
        raise ChugoError(f'jobs must be >= 1, got {jobs}')
    specs = list(specs)
    custom_runner = runner is not None
    runner = runner or _run_one
    results: list[EpisodeResult | None] = [None] * len(specs)
    state = {'done': 0, 'failures': 0}

    def finish(index: int, result: EpisodeResult) -> None:
        results[index] = result
        state['done'] += 1
        state['failures'] += result.outcome == 'error'
        if progress is not None:
            progress(state['done'], len(specs), state['failures'], result)

    if scheduler is not None:
        _run_dask(specs, engine, runner, kwargs, scheduler, finish)
        return results
    if engine == 'live':
        if custom_runner:
            raise ChugoError('the live engine runs its graphs itself (no runner)')
        return _run_many_live(specs, jobs, finish, results, kwargs)
    if engine == 'graph':
        kwargs = dict(kwargs)
        if jobs > 1:
            kwargs.setdefault('env', _graph_env())
        if jobs == 1:
            for index, spec in enumerate(specs):
                finish(index, runner(spec, engine, kwargs))
            return results
        from concurrent.futures import as_completed, ThreadPoolExecutor
        with ThreadPoolExecutor(max_workers=jobs) as pool:
            futures = {pool.submit(runner, spec, engine, kwargs): i
                       for i, spec in enumerate(specs)}
            for future in as_completed(futures):
                finish(futures[future], future.result())
        return results
    broken = _pool_round(specs, range(len(specs)), engine, jobs, runner, kwargs, finish)
    for index in broken:     # each alone: a run that kills its worker takes no other with it
        again = _pool_round(specs, [index], engine, 1, runner, kwargs, finish)
        if again:
            finish(index, EpisodeResult(specs[index], 'error', 'the worker process died'))
    return results


def _run_many_live(specs, jobs, finish, results, kwargs) -> list[EpisodeResult]:
    """Run specs on at most ``jobs`` live graphs at a time.

    The specs of one controller mode (:func:`_graph_key`) share graphs, those whose bags are
    kept (the whole graph recorded), those only measured (:func:`measured_topics_argv`) and
    the unrecorded ones apart (a recorder costs about as much CPU as the control nodes), each
    group split into ``jobs`` batches of about equal size (the few kept ones: one batch).
    ``bags_dir``, ``record`` and ``measure_all`` in ``kwargs`` plan the runs as
    :func:`planned_recording` says.
    """
    kwargs = dict(kwargs)
    planned = {k: kwargs.pop(k) for k in ('bags_dir', 'record', 'measure_all') if k in kwargs}
    default_measure = kwargs.pop('measure', True)
    plans = [planned_recording(s, **planned) if planned else (default_measure, None)
             for s in specs]
    groups: dict[tuple, list[int]] = {}
    for index, spec in enumerate(specs):
        measure, keep = plans[index]
        # kept bags record the whole graph, measured ones only what is measured
        kind = 'kept' if keep is not None else 'measured' if measure else 'unrecorded'
        groups.setdefault((_graph_key(spec), kind), []).append(index)
    batches = []
    for (_, kind), indices in groups.items():
        # the kept bags (a cell's first seed) are few: one graph for them, not one per job
        count = 1 if kind == 'kept' else min(jobs, len(indices))
        batches += [indices[k::count] for k in range(count)]
    if jobs > 1:
        kwargs.setdefault('env', _graph_env())

    lock = threading.Lock()

    def one(batch):
        given = set()

        def given_now(position, result):     # from the graph's thread, as each ends
            with lock:
                given.add(position)
                finish(batch[position], result)

        try:
            run_live([specs[i] for i in batch], measure=[plans[i][0] for i in batch],
                     bags=[plans[i][1] for i in batch], on_result=given_now, **kwargs)
        except Exception as exc:     # noqa: B902 - a graph's failure is reported, not raised
            for position in set(range(len(batch))) - given:
                given_now(position, EpisodeResult(specs[batch[position]], 'error',
                                                  f'{type(exc).__name__}: {exc}'))

    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        for future in [pool.submit(one, batch) for batch in batches]:
            future.result()
    return results


def _forget_domain() -> None:
    """Drop ``CHUGO_DOMAIN_ID`` in a pool worker (its graphs reserve their own domains)."""
    os.environ.pop('CHUGO_DOMAIN_ID', None)


def _pool_round(specs, indices, engine, jobs, runner, kwargs, finish) -> list[int]:
    """Run ``indices`` in a spawned process pool; return those lost to a dead worker."""
    from concurrent.futures import as_completed, ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool
    import multiprocessing
    lost = []
    context = multiprocessing.get_context('spawn')
    # Parallel workers may each start a graph (a recorded run of the core engine): each must
    # reserve a domain of its own, so none inherits the one CHUGO_DOMAIN_ID.
    initializer = _forget_domain if jobs > 1 else None
    with ProcessPoolExecutor(max_workers=jobs, mp_context=context,
                             initializer=initializer) as pool:
        futures = {pool.submit(runner, specs[i], engine, kwargs): i for i in indices}
        for future in as_completed(futures):
            index = futures[future]
            try:
                result = future.result()
            except BrokenProcessPool:
                lost.append(index)
                continue
            except Exception as exc:     # noqa: B902 - e.g. an unpicklable result
                result = EpisodeResult(specs[index], 'error', f'{type(exc).__name__}: {exc}')
            finish(index, result)
    return sorted(lost)


#: Seconds to wait for the Dask scheduler before giving up (the CLI's one-line error).
DASK_CONNECT_TIMEOUT_S = 10


def dask_task(runner: Callable, spec: EpisodeSpec, engine: str, kwargs: dict) -> EpisodeResult:
    """Run one episode on a Dask worker: loopback-only DDS, a ROS domain of the run's own.

    The worker's environment, not the client's, is what a graph run gets (the client's
    paths may not exist there); ``CHUGO_DOMAIN_ID`` is dropped so that every ``chugo run``
    reserves its own domain, as the parallel runs on one machine do.
    """
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    kwargs = dict(kwargs)
    kwargs.pop('env', None)
    if engine in ('graph', 'live'):
        kwargs['env'] = _graph_env()
    return runner(spec, engine, kwargs)


def _run_dask(specs, engine, runner, kwargs, scheduler, finish) -> None:
    """Run every spec as a task on the Dask cluster at ``scheduler``; ``finish`` each result.

    A worker lost mid-run: the scheduler gives its tasks to other workers (up to
    ``distributed.scheduler.allowed-failures`` times, 3 by default); beyond that the run is an
    ``error`` result (KilledWorker) — a run is never left out.
    """
    try:
        from distributed import as_completed, Client
    except ImportError:
        raise ChugoError('--scheduler needs the distributed package (requirements.lock)') \
            from None
    try:
        client = Client(scheduler, timeout=DASK_CONNECT_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        first = str(exc).strip().splitlines()[:1] or [type(exc).__name__]
        raise ChugoError(f'cannot reach the Dask scheduler {scheduler}: {first[0]}') from None
    token = f'{os.getpid()}-{time.time_ns()}'
    try:
        if not client.scheduler_info().get('workers'):
            print(f'chugo: the Dask scheduler {scheduler} has no workers yet: the runs wait '
                  'for one (dask worker ...)', file=sys.stderr, flush=True)
        futures = {}
        for index, spec in enumerate(specs):
            future = client.submit(dask_task, runner, spec, engine, dict(kwargs), pure=False,
                                   key=f'chugo-run-{token}-{index}')
            futures[future] = index
        for future in as_completed(futures, loop=client.loop):
            index = futures[future]
            try:
                result = future.result()
            except Exception as exc:     # noqa: B902 - e.g. KilledWorker: reported, not lost
                text = f'{type(exc).__name__}: {exc}'.splitlines()[0]
                result = EpisodeResult(specs[index], 'error', f'dask: {text}')
            finish(index, result)
    finally:
        client.close()
