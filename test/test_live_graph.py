"""Episodes on a live graph: the reset contract (docs/nodes.md, "Episodes").

- ``vehicle_sim`` starts a new episode on ``~/reset_episode`` (std_srvs/Trigger) from its
  episode parameters; a set that does not build is refused with the reason and the node
  stays usable.
- every control node forgets the episode on ``~/reset``: a timeline the stamp policy would
  drop (a small step back) is accepted after it.
- ``chugo run --seeds`` runs episodes on one graph; an episode run after a different one
  records the same control streams, bit for bit, as the same episode on a fresh graph.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import sys

from conftest import SESSION_DOMAIN_ID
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
        # the current episode goes on after the refusal
        count = len(wheels)
        assert probe.spin_until(lambda: len(wheels) > count + 10, 30.0)
        assert probe.set_parameters('vehicle_sim', {'scenario': 'step', 'seed': 4})[0] \
            .successful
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


def _streams(bag):
    from chugo_vehicle.eval.series import read_topics
    recorded = read_topics(bag)
    return {(topic, field): {s: np.array(list(getattr(m, field)), dtype=float)
                             for s, m in recorded[topic]}
            for topic, field in STREAMS}


@pytest.mark.slow
def test_an_episode_on_a_live_graph_equals_a_fresh_graph(tmp_path):
    common = ('step', '--controller', 'proposed', '--profile', 'climbing', '--height', '0.09',
              '--timeout', '300')
    live = _chugo_run(*common, '--seeds', '1,3', '--record', str(tmp_path / 'live'),
                      '--summary-json', str(tmp_path / 'live.json'), tag='live')
    assert live.returncode == 0, live.stderr
    fresh = _chugo_run(*common, '--seed', '3', '--record', str(tmp_path / 'fresh'),
                       '--summary-json', str(tmp_path / 'fresh.json'), tag='fresh')
    assert fresh.returncode == 0, fresh.stderr
    summaries = json.loads((tmp_path / 'live.json').read_text())
    assert [s['seed'] for s in summaries] == [1, 3]
    assert [Path(s['bag']).name for s in summaries] == ['seed_1', 'seed_3']
    assert live.stdout.count('\n') == 2 and 'Traceback' not in live.stderr
    assert summaries[1]['t_s'] == json.loads((tmp_path / 'fresh.json').read_text())['t_s']
    first, second = _streams(tmp_path / 'live' / 'seed_1'), _streams(tmp_path / 'live' /
                                                                     'seed_3')
    again = _streams(tmp_path / 'fresh')
    for key in second:
        ours, theirs = second[key], again[key]
        assert len(theirs) > 500, key
        assert sorted(ours) == sorted(theirs), key
        unequal = [s for s in theirs if not np.array_equal(theirs[s], ours[s])]
        assert not unequal, f'{key} differs first at t = {min(unequal) / 1e9} s'
    # the previous episode was a different one (another seed): the reset did something
    key = ('wheel_effort_commands', 'effort')
    shared = set(first[key]) & set(second[key])
    assert any(not np.array_equal(first[key][s], second[key][s]) for s in shared)


@pytest.mark.slow
def test_live_engine_measures_what_the_graph_engine_measures():
    """``run_many(..., 'live')``: two episodes on one graph measure as two fresh graphs."""
    from chugo_vehicle.eval.episode import EpisodeSpec, run_many
    specs = [EpisodeSpec('step', 'proposed', 'climbing', seed, height_m=0.09)
             for seed in (2, 5)]
    live = run_many(specs, 'live', jobs=1)
    fresh = run_many(specs, 'graph', jobs=1)
    for a, b in zip(live, fresh):
        assert a.outcome == b.outcome == 'success', (a.reason, b.reason)
        assert a.spec == b.spec and a.slip and a.slip == b.slip
        assert a.disturbance == b.disturbance
