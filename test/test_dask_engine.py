"""The Dask engine of ``chugo experiment --scheduler``: a real scheduler and two workers.

The cluster is started as ``dask scheduler`` / ``dask worker`` subprocesses on 127.0.0.1 (the
workers import this worktree's package through PYTHONPATH). Checked: an experiment sent to
it gives the results of the same runs made here, its bags land under ``--runs-dir``; a
worker that dies mid-run has its run retried on the other; a run that kills every worker
it reaches is reported as an error, not lost; an unreachable scheduler is one line and a
non-zero exit; without ``--scheduler`` nothing imports Dask.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
import socket
import subprocess
import sys
import time

import pytest

from chugo_vehicle.cli.experiment import DEFAULT_PROFILE, plan
from chugo_vehicle.eval.episode import EpisodeResult, EpisodeSpec, run_episode, run_many

REPO = Path(__file__).resolve().parent.parent
BIN = Path(sys.prefix) / 'bin'

pytestmark = [pytest.mark.slow]


def _env() -> dict:
    env = dict(os.environ)
    paths = [str(REPO), str(REPO / 'test'), env.get('PYTHONPATH', '')]
    env['PYTHONPATH'] = os.pathsep.join(p for p in paths if p)
    # one loss is enough to give up on a run in the "kills every worker" check
    env['DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES'] = '1'
    env.pop('CHUGO_DOMAIN_ID', None)
    return env


@pytest.fixture(scope='module')
def cluster(tmp_path_factory):
    """Start a scheduler and two one-thread workers; yield the scheduler's address."""
    tmp = tmp_path_factory.mktemp('dask')
    file = tmp / 'scheduler.json'
    env = _env()
    procs = [subprocess.Popen(
        [str(BIN / 'dask'), 'scheduler', '--host', '127.0.0.1', '--port', '0',
         '--no-dashboard', '--scheduler-file', str(file)], cwd=tmp, env=env,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 30.0
        while not file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        assert file.exists(), 'the scheduler wrote no scheduler file'
        for _ in range(2):
            procs.append(subprocess.Popen(
                [str(BIN / 'dask'), 'worker', '--scheduler-file', str(file), '--nworkers', '1',
                 '--nthreads', '1', '--host', '127.0.0.1', '--no-dashboard'], cwd=tmp,
                env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        address = json.loads(file.read_text())['address']
        from distributed import Client
        with Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=60)
        yield address
    finally:
        for proc in procs:
            proc.terminate()
        for proc in procs:
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()


def _key(result: dict) -> tuple:
    return (result['outcome'], result['reason'], result['t_end_s'], result['slip'],
            result['disturbance'])


def test_experiment_on_the_cluster_equals_the_local_runs(cluster, tmp_path):
    argv = ['experiment', '--scheduler', cluster, '--engine', 'core', '--scenarios', 'flat',
            '--modes', 'fixed,proposed', '--runs', '2', '--no-sweep',
            '--runs-dir', str(tmp_path), '--name', 'dask']
    proc = subprocess.run([str(BIN / 'chugo'), *argv], capture_output=True, text=True,
                          timeout=300, env=_env())
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert f'the Dask cluster {cluster}' in proc.stdout
    out = tmp_path / 'dask'
    runs = {EpisodeSpec(**r['spec']): r
            for r in map(json.loads, (out / 'runs.jsonl').read_text().splitlines())}
    specs = plan(['flat'], ['fixed', 'proposed'], [], [], profile=DEFAULT_PROFILE, runs=2, seed=0)
    assert sorted(runs, key=str) == sorted(specs, key=str)
    for spec in specs:
        remote = runs[spec]
        if spec.seed == 0:      # the first seed of a cell is recorded: a graph run, its bag
            assert remote['outcome'] == 'success', remote['reason']
            assert remote['bag'] == str(out.resolve() / 'bags' / spec.label())
            assert (Path(remote['bag']) / 'metadata.yaml').exists()
            continue
        local = json.loads(json.dumps(run_episode(spec, 'core').as_dict(), default=str))
        assert _key(remote) == _key(local), spec
    doc = json.loads((out / 'results.json').read_text())
    assert doc['scheduler'] == cluster and doc['errors'] == 0


def dying_runner(spec: EpisodeSpec, engine: str, kwargs: dict) -> EpisodeResult:
    """Kill this worker on a run's first attempt (seed 0: on every attempt)."""
    marker = Path(kwargs['marker_dir']) / spec.label()
    if spec.seed == 0 or not marker.exists():
        marker.touch()
        os._exit(1)
    return EpisodeResult(spec, 'success', 'second attempt', 1.0,
                         extra={'pid': os.getpid()})


def test_a_run_whose_worker_dies_is_retried_or_reported(cluster, tmp_path):
    # one at a time, so that a dying run takes no other run's attempt with it
    seen = []
    retried, = run_many([EpisodeSpec('flat', 'fixed', 'climbing', 1)], 'core',
                        runner=dying_runner, scheduler=cluster,
                        progress=lambda *a: seen.append(a[:3]), marker_dir=str(tmp_path))
    assert retried.outcome == 'success' and retried.reason == 'second attempt', retried.reason
    lost, = run_many([EpisodeSpec('flat', 'fixed', 'climbing', 0)], 'core',
                     runner=dying_runner, scheduler=cluster,
                     progress=lambda *a: seen.append(a[:3]), marker_dir=str(tmp_path))
    assert lost.outcome == 'error' and 'KilledWorker' in lost.reason, lost.reason
    assert seen == [(1, 1, 0), (1, 1, 1)]       # (done, total, failures): none left out


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def test_an_unreachable_scheduler_is_one_line_and_nonzero(tmp_path):
    start = time.monotonic()
    proc = subprocess.run(
        [str(BIN / 'chugo'), 'experiment', '--scheduler', f'tcp://127.0.0.1:{_free_port()}',
         '--engine', 'core', '--scenarios', 'flat', '--modes', 'fixed', '--runs', '1',
         '--no-sweep', '--runs-dir', str(tmp_path)], capture_output=True, text=True,
        timeout=60)
    assert time.monotonic() - start < 30.0
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and 'cannot reach the Dask scheduler' in lines[0], proc.stderr


def test_without_a_scheduler_nothing_imports_dask():
    code = (
        'import sys\n'
        'from chugo_vehicle.cli.main import build_parser\n'
        'from chugo_vehicle.cli.experiment import run_planned\n'
        'from chugo_vehicle.eval.episode import EpisodeSpec, run_many\n'
        'build_parser()\n'
        "r = run_many([EpisodeSpec('flat', 'fixed', 'climbing', 1)], 'core', 1,\n"
        '             runner=run_planned)\n'
        "assert r[0].outcome == 'success', r[0].reason\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed'))\n"
        'print(bad)\n')
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=120, env=_env())
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip().splitlines()[-1] == '[]'
