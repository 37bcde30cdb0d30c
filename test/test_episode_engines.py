"""The core engine against the node graph: same episode, same recorded control streams.

This equality is what licenses the in-process ``core`` engine for the statistics: the same
EpisodeSpec goes through ``chugo run`` (five processes, DDS, lockstep, a recorded MCAP bag)
and through :mod:`chugo_vehicle.eval.pipeline`; every wheel state, wheel reference, effort
command and configuration estimate must be equal bit for bit, stamp by stamp.
"""
from __future__ import annotations

import numpy as np
import pytest

from chugo_vehicle.core.vehicle import load_vehicle
from chugo_vehicle.eval.episode import EpisodeSpec, run_episode
from chugo_vehicle.eval.pipeline import CONTROLLERS
from chugo_vehicle.eval.series import read_topics, run_from_topics
from chugo_vehicle.paths import config_path

pytestmark = [pytest.mark.ros, pytest.mark.slow]

STREAMS = (('wheel_states', 'velocity'), ('wheel_states', 'position'),
           ('wheel_states', 'effort'), ('wheel_references', 'velocity'),
           ('wheel_effort_commands', 'effort'), ('body_configuration', 'position'),
           ('sim/body_configuration', 'position'), ('sim/wheel_ground_truth', 'effort'))


def _by_stamp(entries, field):
    return {stamp: np.array(list(getattr(msg, field)), dtype=float) for stamp, msg in entries}


# oracle is left out for time (13.6 s of simulation): its control streams are equal too, but
# there the estimator is off the lockstep path and the graph's body_configuration stream
# loses samples under load (docs/evaluation.md, "Engines"). traction also checks the load
# allocation: its torques come from the configuration stamped before each wheel sample.
@pytest.mark.parametrize('controller', [c for c in CONTROLLERS if c != 'oracle'])
def test_core_engine_records_the_graphs_streams_bit_for_bit(tmp_path, controller):
    spec = EpisodeSpec('step', controller, 'climbing', seed=3, height_m=0.09)
    bag = tmp_path / 'bag'
    graph = run_episode(spec, 'graph', record=bag)
    core = run_episode(spec, 'core', keep_topics=True)
    # a missed cycle is the graph leaving lockstep (a command later than 0.5 s wall)
    late = {k: graph.extra.get(k) for k in ('missed_cycles', 'missed_cmd_vel')}
    # the property is equality, whatever the outcome (on seeds 0-7 of this step and profile
    # fixed and traction climb in 8 of 8, proposed in 7: core engine, 2026-12-20)
    assert graph.outcome == core.outcome, (graph.reason, core.reason, late)
    # the graph's end time is the simulator's status (3 decimals): one control period
    assert abs(graph.t_end_s - core.t_end_s) <= 0.0101
    recorded = read_topics(bag)
    kept = core.extra['topics']
    samples = {stamp for stamp, _ in recorded['wheel_states']}
    last = max(samples)
    for topic, field in STREAMS:
        ours, theirs = _by_stamp(kept[topic], field), _by_stamp(recorded[topic], field)
        # after the last sample the graph's controller may add its sensor-timeout command
        # (zero torque, stamped just after that sample): a node's safety, not a control step
        extra = {s: v for s, v in theirs.items() if s not in samples}
        assert all(s > last and not np.any(v) for s, v in extra.items()), (topic, extra)
        theirs = {s: v for s, v in theirs.items() if s in samples}
        assert len(theirs) > 200, topic           # > 2 s of samples
        # every stamp the graph recorded, and the same values to the last bit
        assert sorted(theirs) == sorted(ours), topic
        unequal = [s for s in theirs if not np.array_equal(theirs[s], ours[s])]
        assert not unequal, \
            f'{topic}.{field} differs first at t = {min(unequal) / 1e9} s (graph: {late})'
    # and so the measures, computed by the same code from the same alignment
    assert graph.slip == core.slip and graph.disturbance == core.disturbance
    vehicle = load_vehicle(config_path('vehicle.yaml'))
    a, b = run_from_topics(recorded, vehicle).series, run_from_topics(kept, vehicle).series
    assert np.array_equal(a.omega_ref, b.omega_ref) and np.array_equal(a.effort, b.effort)
