"""run_many: results in the order of the specs, failures reported and never lost, progress."""
from __future__ import annotations

import os

import pytest

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.eval.episode import EpisodeResult, EpisodeSpec, run_many

pytestmark = pytest.mark.slow


def fake_runner(spec, engine, kwargs):
    """Stand in for a run: seed 13 kills its worker, seed 7 raises, others succeed."""
    if spec.seed == 13:
        os._exit(3)
    if spec.seed == 7:
        raise RuntimeError('boom')
    return EpisodeResult(spec, 'success', t_end_s=float(spec.seed), wall_s=0.0)


def domain_runner(spec, engine, kwargs):
    """Stand in for a run that starts a graph: report the domain it would inherit."""
    return EpisodeResult(spec, 'success', reason=os.environ.get('CHUGO_DOMAIN_ID', ''),
                         wall_s=0.0)


def test_parallel_core_workers_do_not_share_one_domain(monkeypatch):
    """A recorded run starts a graph inside a core worker: with 2 jobs none gets the one id."""
    monkeypatch.setenv('CHUGO_DOMAIN_ID', '7')
    specs = [EpisodeSpec('flat', 'fixed', 'climbing', seed) for seed in (0, 1, 2)]
    assert {r.reason for r in run_many(specs, 'core', jobs=2, runner=domain_runner)} == {''}
    assert {r.reason for r in run_many(specs, 'core', jobs=1, runner=domain_runner)} == {'7'}


def test_results_keep_the_order_of_the_specs_and_no_failure_is_lost():
    specs = [EpisodeSpec('step', 'fixed', 'climbing', seed) for seed in (1, 13, 2, 7, 3, 4)]
    seen = []
    results = run_many(specs, 'core', jobs=2, runner=fake_runner,
                       progress=lambda done, total, failures, r: seen.append(
                           (done, total, failures, r.spec.seed)))
    assert [r.spec for r in results] == specs
    outcome = {r.spec.seed: r for r in results}
    assert outcome[13].outcome == 'error' and 'died' in outcome[13].reason
    assert outcome[7].outcome == 'error'
    assert all(outcome[s].outcome == 'success' and outcome[s].t_end_s == s for s in (1, 2, 3, 4))
    assert len(seen) == len(specs) and seen[-1][:3] == (6, 6, 2)
    assert [d for d, *_ in seen] == list(range(1, 7))


def test_core_runs_in_parallel_equal_the_serial_ones():
    specs = [EpisodeSpec('flat', 'fixed', 'climbing', seed) for seed in (0, 1)]
    specs.append(EpisodeSpec('nowhere', 'fixed', 'climbing', 0))
    serial = run_many(specs, 'core', jobs=1)
    parallel = run_many(specs, 'core', jobs=2)
    assert serial[2].outcome == parallel[2].outcome == 'error'
    assert 'nowhere' in serial[2].reason
    for a, b in zip(serial, parallel):
        assert (a.spec, a.outcome, a.t_end_s, a.slip) == (b.spec, b.outcome, b.t_end_s, b.slip)
    assert serial[0].outcome == 'success'
    with pytest.raises(ChugoError):
        run_many(specs, 'warp')


@pytest.mark.ros
def test_parallel_graph_runs_take_domains_of_their_own_and_equal_the_core(monkeypatch):
    """Two concurrent `chugo run`s: their own ROS domains, the core engine's results."""
    monkeypatch.setenv('CHUGO_DOMAIN_ID', '7')       # must not be shared by parallel graphs
    specs = [EpisodeSpec('flat', c, 'climbing', 2) for c in ('proposed', 'fixed')]
    graph = run_many(specs, 'graph', jobs=2)
    core = run_many(specs, 'core', jobs=1)
    domains = [r.extra.get('domain_id') for r in graph]
    assert None not in domains and len(set(domains)) == 2 and 7 not in domains
    for g, c in zip(graph, core):
        late = {k: g.extra.get(k) for k in ('missed_cycles', 'missed_cmd_vel')}
        assert g.outcome == c.outcome == 'success', (g.reason, c.reason, late)
        assert (g.t_end_s, g.slip, g.disturbance) == (c.t_end_s, c.slip, c.disturbance), late


def test_live_engine_plans_one_graph_per_mode_and_job(monkeypatch, tmp_path):
    """``run_many(..., 'live')`` as chugo experiment calls it: modes, recording and jobs.

    A graph holds one controller mode; runs whose bags are kept, runs only measured and
    unrecorded runs go to separate graphs; each group is split into at most ``jobs``
    batches, the kept ones into one; the kept bags and measure flags are the experiment's
    plan (the cell runs measured, the first seed's bag kept).
    """
    import chugo_vehicle.eval.episode as episode
    graphs, dies = [], {'at': 3}

    def fake_live(specs, *, measure, bags, on_result, **kwargs):
        graphs.append((specs, measure, bags))
        for index, s in enumerate(specs):    # each as it ends; one graph dies early
            if len(graphs) == dies['at'] and index == 1:
                raise RuntimeError('graph died')
            on_result(index, EpisodeResult(s, 'success', t_end_s=float(s.seed)))

    monkeypatch.setattr(episode, 'run_live', fake_live)
    from chugo_vehicle.cli.experiment import plan
    specs = plan(['flat', 'step'], ['fixed', 'proposed'], ['proposed'], [0.08, 0.09],
                 profile='p', runs=2, seed=0)
    record = {s.label() for s in specs if s.height_m is None and s.seed == 0}
    seen = []
    results = run_many(specs, 'live', jobs=1, bags_dir=str(tmp_path), record=record,
                       measure_all=False, progress=lambda done, *_: seen.append(done))
    assert [r.spec for r in results] == specs and seen == list(range(1, len(specs) + 1))
    # the episode the dead graph did not finish is an error with the reason, none is lost
    errors = [r for r in results if not r.success]
    assert len(errors) == 1 and 'graph died' in errors[0].reason
    graphs.clear()
    dies['at'] = None
    results = run_many(specs, 'live', jobs=2, bags_dir=str(tmp_path), record=record,
                       measure_all=False)
    assert [r.spec for r in results] == specs and all(r.success for r in results)
    # per mode: its two kept bags in one graph, the two measured runs and (proposed) the two
    # sweep runs in a graph per job each
    assert sorted(len(g[0]) for g in graphs) == [1, 1, 1, 1, 1, 1, 2, 2]
    for batch, measure, bags in graphs:
        assert len({s.controller for s in batch}) == 1
        assert measure == [s.height_m is None for s in batch]
        assert len(set(measure)) == 1                     # recorded apart from unrecorded
        assert bags == [tmp_path / s.label() if s.label() in record else None for s in batch]
        assert len({b is None for b in bags}) == 1        # kept apart from measured only
    assert sum(len(g[0]) for g in graphs) == len(specs) == 10
