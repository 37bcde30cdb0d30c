"""``chugo experiment``: its plan, its results.json from runs, bad input, and one tiny real run."""
import json
import math
import os
from pathlib import Path
import subprocess
import sys

import pytest

from chugo_vehicle.cli.experiment import DEFAULT_HEIGHTS, outcome_text, plan
from chugo_vehicle.eval.episode import EpisodeResult, EpisodeSpec
from chugo_vehicle.eval.report import write_report
from chugo_vehicle.eval.results import aggregate

CHUGO = str(Path(sys.prefix) / 'bin' / 'chugo')
CELL_KEYS = {'scenario', 'controller', 'n', 'success_rate', 'slip_mean', 'slip_ci95',
             'disturbance_mean', 'disturbance_ci95'}
RATIO_KEYS = {'scenario', 'measure', 'controller', 'baseline', 'mean', 'ci95'}
LIMIT_KEYS = {'controller', 'height_50_m', 'ci95', 'curve'}


def _chugo(*argv, timeout=60):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    return subprocess.run([CHUGO, 'experiment', *argv], capture_output=True, text=True,
                          timeout=timeout, env=env)


def test_plan_pairs_seeds_and_runs_the_cell_step_once():
    specs = plan(['step'], ['fixed', 'proposed'], ['fixed'], [0.08, 0.09, 0.10],
                 profile='p', runs=3, seed=5)
    assert len(specs) == len(set(specs))
    cell = [s for s in specs if s.height_m is None]
    assert sorted(s.seed for s in cell if s.controller == 'fixed') == [5, 6, 7]
    assert sorted(s.seed for s in cell if s.controller == 'proposed') == [5, 6, 7]
    # 0.09 m is the cell's own step: 2 x 3 cell runs + 2 other heights x 3 runs
    assert len(specs) == 6 + 6
    assert DEFAULT_HEIGHTS[0] == 0.06 and DEFAULT_HEIGHTS[-1] == 0.13 and len(DEFAULT_HEIGHTS) == 8


def test_outcome_text_never_shows_empty_brackets():
    spec = EpisodeSpec('flat', 'fixed', 'p', 0)
    assert outcome_text(EpisodeResult(spec, 'success')) == 'success'
    assert outcome_text(EpisodeResult(spec, 'failure', 'stalled')) == 'failure: stalled'


def _synthetic(tmp_path):
    results = []
    for k in range(4):
        for mode, slip in (('fixed', 10.0), ('proposed', 8.0)):
            value = slip + k
            results.append(EpisodeResult(
                EpisodeSpec('slope', mode, 'p', k), 'success', t_end_s=8.0, wall_s=1.0,
                slip={'front': value, 'middle': value, 'rear': value, 'average': value},
                disturbance={'front': 1.0, 'middle': 1.0, 'rear': 1.0,
                             'average': 1.0 + 0.1 * k}))
        for h in (0.08, 0.10, 0.11):
            results.append(EpisodeResult(EpisodeSpec('step', 'fixed', 'p', k, h),
                                         'success' if h < 0.1 or k == 0 else 'failure',
                                         'stalled'))
        results.append(EpisodeResult(EpisodeSpec('step', 'fixed', 'p', k), 'success'))
    results.append(EpisodeResult(EpisodeSpec('slope', 'fixed', 'p', 9), 'error', 'boom'))
    # graph runs: one in lockstep throughout, one that missed a command (sample 0 is
    # stepped at once and not counted, so a missed cycle is one too)
    results[0].extra.update(missed_cycles='0', missed_cmd_vel='0')
    results[1].extra.update(missed_cycles='0', missed_cmd_vel='1')
    results[2].extra.update(missed_cycles='1', missed_cmd_vel='0')
    return results


def test_aggregate_shape_and_known_numbers(tmp_path):
    results = _synthetic(tmp_path)
    doc = aggregate(results, scenarios=['slope'], modes=['fixed', 'proposed'],
                    sweep_modes=['fixed'], heights=[0.08, 0.09, 0.10, 0.11],
                    meta={'profile': 'p', 'runs_per_cell': 4, 'seed': 0, 'machine': 'cpu'})
    assert {'profile', 'runs_per_cell', 'seed', 'machine', 'cells', 'ratios',
            'step_limit'} <= set(doc)
    fixed, proposed = doc['cells']
    assert CELL_KEYS <= set(fixed)
    # the errored run counts as a run without measures
    assert (fixed['n'], fixed['slip_n_measured'], fixed['success_rate']) == (5, 4, 0.8)
    assert fixed['slip_mean'] == pytest.approx(11.5) and proposed['slip_mean'] == 9.5
    slip_ratio = next(r for r in doc['ratios'] if r['measure'] == 'slip')
    assert RATIO_KEYS <= set(slip_ratio)
    assert slip_ratio['mean'] == pytest.approx(9.5 / 11.5) and slip_ratio['n_pairs'] == 4
    assert slip_ratio['ci95'][0] < slip_ratio['mean'] < slip_ratio['ci95'][1] < 1.0
    limit = doc['step_limit'][0]
    assert LIMIT_KEYS <= set(limit)
    assert limit['curve'] == [[0.08, 1.0, 4], [0.09, 1.0, 4], [0.1, 0.25, 4],
                              [0.11, 0.25, 4]]
    assert limit['height_50_m'] == pytest.approx(0.09 + 0.5 / 0.75 * 0.01)
    json.dumps(doc, allow_nan=False)
    path = write_report(tmp_path, doc, results, {'highest_step_m': {'fixed': 0.096}})
    text = path.read_text()
    assert '| slope | slip | proposed / fixed |' in text and '](step_limit.png)' in text
    assert doc['left_lockstep'] == 2 and '2 graph runs left lockstep' in text
    assert (tmp_path / 'step_limit.png').stat().st_size > 0


@pytest.mark.parametrize('argv, message', [
    (['--runs', '0'], '--runs must be at least 1'),
    (['--scenarios', 'flat,moon'], 'unknown scenario moon'),
    (['--modes', 'fixed,magic'], 'unknown mode magic'),
    (['--jobs', '0'], '--jobs must be at least 1'),
    (['--engine', 'warp'], 'unknown engine warp'),
    (['--heights', '0.09,abc'], '--heights must be comma-separated numbers'),
])
def test_bad_input_is_one_line_and_nonzero(tmp_path, argv, message):
    proc = _chugo('--runs-dir', str(tmp_path), '--name', 'bad', *argv)
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], proc.stderr
    assert 'Traceback' not in proc.stderr + proc.stdout


def _finite(value):
    return value is None or (isinstance(value, (int, float)) and math.isfinite(value))


@pytest.mark.slow
def test_tiny_experiment_end_to_end(tmp_path):
    """Two flat runs per controller on the real graph (the control stack), two at a time."""
    proc = _chugo('--runs-dir', str(tmp_path), '--name', 'tiny', '--scenarios', 'flat',
                  '--modes', 'fixed,proposed', '--runs', '2', '--no-sweep', '--jobs', '2',
                  '--engine', 'graph', '--control-stack', timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    progress = [line for line in proc.stdout.splitlines() if line.startswith('[')]
    assert len(progress) == 4 and progress[-1].startswith('[4/4] ETA ')
    assert 'failures' in progress[-1] and '()' not in proc.stdout
    out = tmp_path / 'tiny'
    doc = json.loads((out / 'results.json').read_text())
    assert doc['runs_per_cell'] == 2 and doc['seed'] == 0 and doc['machine']
    assert [(c['scenario'], c['controller']) for c in doc['cells']] == \
        [('flat', 'fixed'), ('flat', 'proposed')]
    for c in doc['cells']:
        assert CELL_KEYS <= set(c) and c['n'] == 2
        assert c['success_rate'] == 1.0      # 1 m of flat cruise is not a knife-edge
        for key in ('slip_mean', 'disturbance_mean'):
            assert c[key] is not None and math.isfinite(c[key])
            lo, hi = c[key.replace('mean', 'ci95')]
            assert lo <= c[key] <= hi
    assert {(r['measure'], r['controller']) for r in doc['ratios']} == \
        {('slip', 'proposed'), ('disturbance', 'proposed')}
    assert all(_finite(r['mean']) for r in doc['ratios'])
    assert doc['step_limit'] == []
    runs = [json.loads(line) for line in (out / 'runs.jsonl').read_text().splitlines()]
    assert len(runs) == 4 and {r['spec']['seed'] for r in runs} == {0, 1}
    # a bag of the first seed of each cell only
    assert sorted(p.name for p in (out / 'bags').iterdir()) == \
        ['flat_fixed_s0', 'flat_proposed_s0']
    assert 'Ratios to the fixed references' in (out / 'report.md').read_text()


def test_calibration_report_from_synthetic_runs(tmp_path):
    """Fixed's limit rises with friction; the report shows the curve, the choice and YAML."""
    from chugo_vehicle.eval.calibration import choose_friction, yaml_snippet
    from chugo_vehicle.eval.report import write_calibration
    from chugo_vehicle.eval.results import step_limit
    heights = [0.08, 0.09, 0.10, 0.11]
    limit_mm = {0.8: 85, 1.0: 95, 1.2: 105}         # every run climbs below this height
    results = [EpisodeResult(EpisodeSpec('step', 'fixed', 'p', k, h, mu, 0.75 * mu),
                             'success' if h * 1000 < limit_mm[mu] else 'failure', 'stalled')
               for mu in limit_mm for h in heights for k in range(3)]
    points = []
    for mu in limit_mm:
        entry = step_limit(results, 'fixed', heights, mu_static=mu)
        points.append({**entry, 'mu_static': mu, 'mu_kinetic': 0.75 * mu})
    assert [p['height_50_m'] for p in points] == pytest.approx([0.085, 0.095, 0.105])
    choice = choose_friction(points)
    assert choice['method'] == 'height_50' and choice['mu_static'] == pytest.approx(1.02)
    doc = {'profile': 'p', 'runs_per_height': 3, 'seed': 0, 'machine': 'cpu', 'wall_s': 1.0,
           'errors': 0, 'target_m': 0.096, 'tolerance_m': 0.004, 'kinetic_ratio': 0.75,
           'choice': choice, 'points': points, 'yaml': yaml_snippet(choice, 3, heights)}
    text = write_calibration(tmp_path, doc).read_text()
    assert 'μs = 1.020' in text and 'mu_static: 1.02' in text
    assert (tmp_path / 'calibration_limit.png').stat().st_size > 0


def test_run_planned_records_the_planned_runs_through_the_graph(monkeypatch, tmp_path):
    import chugo_vehicle.cli.experiment as experiment
    calls = []

    def fake(spec, engine, **kwargs):
        calls.append((spec.label(), engine, kwargs))
        if spec.seed == 2:
            raise ValueError('broken\nsecond line')
        return EpisodeResult(spec, 'success')

    monkeypatch.setattr(experiment, 'run_episode', fake)
    cell = EpisodeSpec('step', 'fixed', 'p', 0)
    curve = EpisodeSpec('step', 'fixed', 'p', 1, 0.12)
    plan_kwargs = {'bags_dir': str(tmp_path), 'record': {cell.label()}, 'measure_all': False}
    experiment.run_planned(cell, 'core', plan_kwargs)
    experiment.run_planned(curve, 'core', plan_kwargs)
    assert calls[0] == (cell.label(), 'graph', {'record': tmp_path / cell.label(),
                                                'measure': True})
    assert calls[1] == (curve.label(), 'core', {'measure': False})
    broken = experiment.run_planned(EpisodeSpec('flat', 'fixed', 'p', 2), 'core', plan_kwargs)
    assert broken.outcome == 'error' and broken.reason == 'ValueError: broken'
