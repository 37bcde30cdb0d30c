"""Episodes on a live graph: the reset contract (docs/nodes.md, "Episodes").

- ``vehicle_sim`` starts a new episode on ``~/reset_episode`` (std_srvs/Trigger) from its
  episode parameters; a set that does not build is refused with the reason and the node
  stays usable.
- every control node forgets the episode on ``~/reset``: a timeline the stamp policy would
  drop (a small step back) is accepted after it.
- ``chugo run --episodes`` runs episodes on one graph; an episode run after a different one
  (another height, a refused episode in between) records the same control streams, bit for
  bit, as the same episode on a fresh graph.
- ``chugo experiment --engine live`` gives the results of the core engine.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import sys

from conftest import SESSION_DOMAIN_ID
from node_helpers import first_difference, recorded_streams
import numpy as np
import pytest

pytestmark = pytest.mark.ros

STREAMS = (('wheel_states', 'velocity'), ('wheel_states', 'position'),
           ('wheel_states', 'effort'), ('wheel_references', 'velocity'),
           ('wheel_effort_commands', 'effort'), ('body_configuration', 'position'),
           ('sim/body_configuration', 'position'), ('sim/wheel_ground_truth', 'effort'))


def _trigger(probe, service: str, timeout: float = 20.0):
    from std_srvs.srv import Trigger
    client = probe.node.create_client(Trigger, service)
    assert probe.spin_until(client.service_is_ready, timeout), f'{service} missing'
    future = client.call_async(Trigger.Request())
    assert probe.spin_until(future.done, timeout), f'{service} did not answer'
    probe.node.destroy_client(client)
    return future.result()


def test_reset_episode_refuses_an_unknown_scenario(ros_context, node_process):
    """An episode that does not build is refused with the reason; the node stays usable."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from node_helpers import Probe, stamp_s
    from sensor_msgs.msg import JointState
    proc = node_process('vehicle_sim', '--ros-args', '-p', 'scenario:=flat',
                        '-p', 'exit_on_end:=false', '-p', 'graph_wait_s:=0.0',
                        '-p', 'lockstep_timeout_s:=0.001')
    probe = Probe(ros_context, 'episode_probe')
    try:
        wheels = probe.collect(JointState, 'wheel_states')
        statuses = probe.collect(DiagnosticStatus, 'sim/scenario_status')
        assert probe.spin_until(lambda: len(wheels) > 20, 60.0), proc.stop()
        # read-only parameters stay refused; an episode parameter is accepted
        assert not probe.set_parameters('vehicle_sim', {'control_rate_hz': 50.0})[0].successful
        assert probe.set_parameters('vehicle_sim', {'scenario': 'nowhere'})[0].successful
        refused = _trigger(probe, '/vehicle_sim/reset_episode')
        assert not refused.success and 'nowhere' in refused.message, refused.message
        # so is an unknown profile (the scenario named before is still the refused one)
        assert probe.set_parameters('vehicle_sim', {'scenario': 'flat',
                                                    'profile': 'moonlight'})[0].successful
        refused = _trigger(probe, '/vehicle_sim/reset_episode')
        assert not refused.success and 'moonlight' in refused.message, refused.message
        # the current episode goes on after the refusal
        count = len(wheels)
        assert probe.spin_until(lambda: len(wheels) > count + 10, 30.0)
        assert all(r.successful for r in probe.set_parameters(
            'vehicle_sim', {'scenario': 'step', 'profile': 'paper', 'seed': 4}))
        accepted = _trigger(probe, '/vehicle_sim/reset_episode')
        assert accepted.success, accepted.message
        # the new episode starts at stamp 0 again and says which episode it is
        assert probe.spin_until(
            lambda: any(s.values and {kv.key: kv.value for kv in s.values}.get('episode')
                        == '1' for s in statuses), 30.0)
        assert probe.spin_until(lambda: stamp_s(wheels[-1]) < 1.0, 10.0)
        last = {kv.key: kv.value for kv in statuses[-1].values}
        assert last['scenario'] == 'step'
    finally:
        probe.close()
    code, _, err = proc.stop()
    assert 'Traceback' not in err


def test_control_node_reset_accepts_a_new_timeline(ros_context, node_process):
    """Without ~/reset a step back by 0.5 s is dropped (stamp policy); after it, accepted."""
    from geometry_msgs.msg import Vector3Stamped
    from node_helpers import controller_args, Probe, stamp, stamp_s
    from sensor_msgs.msg import JointState
    proc = node_process('sensor_bridge', *controller_args())
    probe = Probe(ros_context, 'reset_probe')
    try:
        pub = probe.publisher(JointState, 'analog_inputs')
        tilts = probe.collect(Vector3Stamped, 'body_tilt')
        assert probe.wait_for_subscribers(['analog_inputs']), proc.stop()

        def send(t):
            msg = JointState(name=['pot_joint_1', 'pot_joint_2', 'tilt_1', 'tilt_2'],
                             position=[2.5, 2.5, 2.5, 2.5])
            msg.header.stamp = stamp(t)
            pub.publish(msg)
            probe.spin(0.1)

        for t in (5.0, 5.01, 5.02):
            send(t)
        assert probe.spin_until(lambda: len(tilts) == 3)
        send(4.5)                                    # 0.52 s back: dropped
        probe.spin(0.3)
        assert len(tilts) == 3
        assert _trigger(probe, '/sensor_bridge/reset').success
        send(4.5)                                    # after the reset: a new timeline
        assert probe.spin_until(lambda: len(tilts) == 4)
        assert stamp_s(tilts[-1]) == pytest.approx(4.5)
    finally:
        probe.close()
    proc.stop()


def _chugo_run(*args: str, tag: str):
    env = dict(os.environ, CHUGO_DOMAIN_ID=str(SESSION_DOMAIN_ID), CHUGO_TEST_GRAPH_TAG=tag)
    return subprocess.run([str(Path(sys.prefix) / 'bin' / 'chugo'), 'run', *args], env=env,
                          capture_output=True, text=True, timeout=400)


@pytest.mark.slow
def test_an_episode_on_a_live_graph_equals_a_fresh_graph(tmp_path):
    """Step 0.07 m seed 1, a refused episode, step (its own 0.09 m) seed 3 = a fresh seed 3."""
    common = ('step', '--controller', 'proposed', '--profile', 'climbing', '--timeout', '300')
    episodes = tmp_path / 'episodes.json'
    # the middle one passes the command line's checks, the simulator refuses it (μk > μs)
    episodes.write_text(json.dumps([{'seed': 1, 'height': 0.07},
                                    {'scenario': 'flat', 'seed': 2, 'mu_kinetic': 5.0},
                                    {'seed': 3}]))
    live = _chugo_run(*common, '--episodes', str(episodes), '--record', str(tmp_path / 'live'),
                      '--summary-json', str(tmp_path / 'live.json'), tag='live')
    assert live.returncode == 0, live.stderr
    fresh = _chugo_run(*common, '--seed', '3', '--record', str(tmp_path / 'fresh'),
                       '--summary-json', str(tmp_path / 'fresh.json'), tag='fresh')
    assert fresh.returncode == 0, fresh.stderr
    summaries = json.loads((tmp_path / 'live.json').read_text())
    assert [(s['scenario'], s['seed']) for s in summaries] == \
        [('step', 1), ('flat', 2), ('step', 3)]
    assert summaries[1]['outcome'] == 'error' and 'refused' in summaries[1]['reason']
    assert 'mu_kinetic' in summaries[1]['reason']
    assert all(s['outcome'] != 'error' for s in summaries[::2]), summaries
    assert [Path(s['bag']).name for s in summaries[::2]] == ['episode_0', 'episode_2']
    assert live.stdout.count('\n') == 3 and 'Traceback' not in live.stderr
    assert summaries[2]['t_s'] == json.loads((tmp_path / 'fresh.json').read_text())['t_s']
    # where the wall went: the loop (first sample to end) inside the episode's wall
    for s in summaries[::2]:
        assert 0.0 < s['timing_s']['loop'] < s['wall_s'], s['timing_s']
    assert 'boundary' in summaries[2]['timing_s']
    first = recorded_streams(tmp_path / 'live' / 'episode_0', STREAMS)
    second = recorded_streams(tmp_path / 'live' / 'episode_2', STREAMS)
    again = recorded_streams(tmp_path / 'fresh', STREAMS)
    assert all(len(again[key]) > 500 for key in again), {k: len(v) for k, v in again.items()}
    assert first_difference(second, again) is None, first_difference(second, again)
    # the first episode was a different one (another height and seed): the reset did something
    key = ('wheel_effort_commands', 'effort')
    shared = set(first[key]) & set(second[key])
    assert any(not np.array_equal(first[key][s], second[key][s]) for s in shared)


def test_seeds_and_episodes_name_their_episodes_and_bags(tmp_path):
    """--seeds: DIR/seed_<S>; --episodes: DIR/episode_<k>, each entry checked (no process)."""
    from chugo_vehicle.cli import run as run_cli
    from chugo_vehicle.eval.pipeline import run_args
    args = run_args(['step', '--seeds', '1,3', '--record', str(tmp_path / 'a')])
    assert [a.seed for a in args.episode_args] == [1, 3]
    bags = [p.name for p in (e.bag for e in run_cli._episodes(args, run_cli._scenarios()))]
    assert bags == ['seed_1', 'seed_3']
    episodes = tmp_path / 'episodes.json'
    episodes.write_text(json.dumps([{'scenario': 'flat'}, {'height': 0.1, 'seed': 2}]))
    args = run_args(['step', '--episodes', str(episodes), '--record', str(tmp_path / 'b')])
    built = run_cli._episodes(args, run_cli._scenarios())
    assert [(e.scenario, e.seed, e.height_m, e.bag.name) for e in built] == \
        [('flat', 0, None, 'episode_0'), ('step', 2, 0.1, 'episode_1')]
    assert built[1].sim_parameters()['step_height_m'] == 0.1
    assert built[0].sim_parameters()['step_height_m'] == -1.0   # no height of the last one


@pytest.mark.parametrize('entries, message', [
    ([{'scenario': 'moon'}], "entry 0: unknown scenario 'moon'"),
    ([{'seed': 1}, {'scenario': 'flat', 'height': 0.1}], 'entry 1: --height applies'),
    ([{'profile': 'nowhere'}], "entry 0: unknown --profile 'nowhere'"),
    ([{'seed': 'one'}], 'entry 0: seed must be an integer'),
    ([{'speed': 2}], 'entry 0: unknown key(s) speed'),
    ({'seed': 1}, 'expected a non-empty JSON list'),
])
def test_bad_episodes_give_one_line_before_any_process_starts(tmp_path, entries, message):
    episodes = tmp_path / 'episodes.json'
    episodes.write_text(json.dumps(entries))
    proc = _chugo_run('step', '--episodes', str(episodes), tag='bad')
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 1 and len(lines) == 1 and message in lines[0], proc.stderr


@pytest.mark.slow
def test_a_live_experiment_gives_the_core_engines_results(tmp_path):
    """Flat and step x 2 seeds on live graphs = the same plan on the core engine.

    Both with ``--control-stack`` (the in-process stack; the recorded first seeds of the core
    engine's cells run through such a graph too).

    Each graph runs a flat then a step episode (another scenario after the reset). One job:
    with two graphs sharing two cores, one run in three measured slip and disturbance a few
    hundredths of a percentage point apart from the core engine's (the same end time).
    """
    def experiment(engine):
        argv = [str(Path(sys.prefix) / 'bin' / 'chugo'), 'experiment', '--runs-dir',
                str(tmp_path), '--name', engine, '--scenarios', 'flat,step', '--modes',
                'proposed', '--runs', '2', '--no-sweep', '--profile', 'climbing', '--jobs',
                '1', '--engine', engine, '--control-stack']
        proc = subprocess.run(argv, capture_output=True, text=True, timeout=900,
                              env=dict(os.environ, CHUGO_TEST_GRAPH_TAG='experiment'))
        assert proc.returncode == 0, proc.stderr[-2000:]
        doc = json.loads((tmp_path / engine / 'results.json').read_text())
        runs = [json.loads(line) for line in
                (tmp_path / engine / 'runs.jsonl').read_text().splitlines()]
        for key in ('date', 'engine', 'name', 'wall_s'):
            doc.pop(key)
        return doc, runs

    live, live_runs = experiment('live')
    core, core_runs = experiment('core')
    # Outcomes and end times exactly; the measures (from the live runs' bags) within 1 %:
    # under load a recorder can miss a few samples (open; the streams of one live episode
    # are compared bit for bit in test_an_episode_on_a_live_graph_equals_a_fresh_graph).
    assert [c['success_rate'] for c in live['cells']] == \
        [c['success_rate'] for c in core['cells']]
    assert {k: v for k, v in live.items() if k not in ('cells', 'ratios')} == \
        {k: v for k, v in core.items() if k not in ('cells', 'ratios')}
    assert len(live_runs) == 4 and all(r['outcome'] != 'error' for r in live_runs)
    for a, b in zip(live_runs, core_runs):
        assert (a['spec'], a['outcome'], a['t_end_s']) == (b['spec'], b['outcome'], b['t_end_s'])
        for measure in ('slip', 'disturbance'):
            assert a[measure]['average'] == pytest.approx(b[measure]['average'], rel=0.01)
    # the first seed of each cell is kept as a bag by both
    assert sorted(p.name for p in (tmp_path / 'live' / 'bags').iterdir()) == \
        ['flat_proposed_s0', 'step_proposed_s0']


@pytest.mark.slow
def test_live_engine_measures_what_the_graph_engine_measures(monkeypatch):
    """``run_many(..., 'live')``: two episodes on one graph measure as two fresh graphs.

    The live graph runs the in-process control stack, the fresh ones four processes.
    """
    from chugo_vehicle.cli.run import CONTROL_STACK_ENV
    from chugo_vehicle.eval.episode import EpisodeSpec, run_many
    specs = [EpisodeSpec('step', 'proposed', 'climbing', seed, height_m=0.09)
             for seed in (2, 5)]
    monkeypatch.setenv(CONTROL_STACK_ENV, '1')
    live = run_many(specs, 'live', jobs=1)
    monkeypatch.delenv(CONTROL_STACK_ENV)
    fresh = run_many(specs, 'graph', jobs=1)
    for a, b in zip(live, fresh):
        assert a.outcome == b.outcome == 'success', (a.reason, b.reason)
        assert a.spec == b.spec and a.slip and a.slip == b.slip
        assert a.disturbance == b.disturbance
