"""control_stack: the four control nodes in one process give the same episodes, bit for bit.

``bench/stack_run.py`` starts ``chugo run`` with one ``control_stack`` process in place of
the four control nodes (the per-node overrides as ``-p NODE:k:=v``); an episode on that
graph — here the second one on a live graph, so the reset contract holds for the stack
too — records the same control and truth streams, stamp by stamp, as the same episode on
a fresh graph of four processes.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import sys

from conftest import SESSION_DOMAIN_ID
from node_helpers import first_difference, recorded_streams
import pytest

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parent.parent
STREAMS = (('wheel_states', 'velocity'), ('wheel_references', 'velocity'),
           ('wheel_effort_commands', 'effort'), ('body_configuration', 'position'),
           ('passive_joint_states', 'position'), ('sim/body_configuration', 'position'),
           ('sim/wheel_ground_truth', 'effort'))


def test_stack_args_target_each_node():
    from chugo_vehicle.nodes.control_stack import stack_args
    assert stack_args({'traction_controller': ['reference_wait_s:=0.02']}) == \
        ['-p', 'traction_controller:reference_wait_s:=0.02']
    with pytest.raises(ValueError):
        stack_args({'vehicle_sim': ['seed:=1']})


def _run(command: list, *args: str, tag: str):
    env = dict(os.environ, CHUGO_DOMAIN_ID=str(SESSION_DOMAIN_ID), CHUGO_TEST_GRAPH_TAG=tag)
    return subprocess.run(command + ['run', *args], env=env, capture_output=True, text=True,
                          timeout=400)


@pytest.mark.slow
def test_an_episode_on_the_control_stack_equals_four_processes(tmp_path):
    common = ('step', '--controller', 'proposed', '--profile', 'climbing', '--height', '0.09',
              '--timeout', '300')
    stack = _run([sys.executable, str(REPO / 'bench' / 'stack_run.py')], *common,
                 '--seeds', '1,3', '--record', str(tmp_path / 'stack'),
                 '--summary-json', str(tmp_path / 'stack.json'), tag='stack')
    assert stack.returncode == 0, stack.stderr
    assert 'Traceback' not in stack.stderr
    fresh = _run([str(Path(sys.prefix) / 'bin' / 'chugo')], *common, '--seed', '3',
                 '--record', str(tmp_path / 'fresh'), '--summary-json',
                 str(tmp_path / 'fresh.json'), tag='fresh')
    assert fresh.returncode == 0, fresh.stderr
    summaries = json.loads((tmp_path / 'stack.json').read_text())
    assert [s['seed'] for s in summaries] == [1, 3]
    assert summaries[1]['t_s'] == json.loads((tmp_path / 'fresh.json').read_text())['t_s']
    ours = recorded_streams(tmp_path / 'stack' / 'seed_3', STREAMS)
    theirs = recorded_streams(tmp_path / 'fresh', STREAMS)
    assert all(len(theirs[key]) > 500 for key in theirs), {k: len(v) for k, v in theirs.items()}
    late = [{k: s.get(k) for k in ('missed_cycles', 'missed_cmd_vel')} for s in summaries]
    assert first_difference(ours, theirs) is None, (first_difference(ours, theirs), late)
