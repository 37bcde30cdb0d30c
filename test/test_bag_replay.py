"""Lockstep replay of a recorded run into fresh control nodes reproduces its outputs.

A flat run (4 s sim, the driver's heading hold on) is recorded through the full graph, then
its sensor topics are replayed into freshly started control nodes on a domain of their
own, the player waiting after each ``wheel_states`` sample for the live
``wheel_effort_commands`` answer (as the simulator does). The first two stages must be
reproduced bit for bit; ``wheel_references`` and ``wheel_effort_commands`` within the bounds
below. Measured on this machine since the simulator waits for the driver's stamped
commands and the player no longer runs ahead of an answer: every reference and every
torque bit-identical (403 / 403). The bounds leave room for the two waits that are still
timed — a command must reach the reference generator before the next sample does, and the
controller waits at most 0.2 s (wall) for the previous sample's reference.

If a recording still lacks the run's first samples (the simulator waits for every expected
subscriber, so this should not happen), it is retried, and if all attempts start late only
the sample-for-sample answering is checked.
"""
import subprocess

from conftest import executable
import pytest

from chugo_vehicle.bag.compare import compare_topic
from chugo_vehicle.bag.reader import open_bag
from chugo_vehicle.bag.replay_check import run_replay_check

pytestmark = [pytest.mark.ros, pytest.mark.slow]

REFERENCE_BOUND_RADPS = 1e-3  # |Δω_ref| per wheel [rad/s]
EFFORT_BOUND_NM = 0.3  # |Δτ| per wheel [N·m]


def _record_run(directory):
    """Record a flat run through the full graph; return (bag, first analog stamp [ns])."""
    from chugo_vehicle.bag.cdr import header_stamp_ns
    bag = directory / 'flat'
    run = subprocess.run([executable('chugo'), 'run', 'flat', '--controller', 'proposed',
                          '--profile', 'climbing', '--record', str(bag)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    first = next(open_bag(bag).messages(['/analog_inputs']))
    return bag, header_stamp_ns(first.data)


def test_lockstep_replay_reproduces_references_and_commands(tmp_path):
    """Record a flat run, replay it, compare stage by stage."""
    for attempt in range(3):
        bag, first_ns = _record_run(tmp_path / f'attempt_{attempt}')
        if first_ns <= 20_000_000:
            break
    # A domain of its own (reserved): nodes still stopping from earlier tests of this
    # session once fed it extra analog_inputs under load (12 extra samples).
    result = run_replay_check(bag, controller='proposed', output=tmp_path / 'live',
                              timeout_s=240)
    assert result.player_exit == 0
    references, commands = result.comparisons
    for comparison in (references, commands):  # every recorded sample was answered live
        assert comparison.matched > 300 and comparison.only_reference == 0, comparison
    if first_ns > 20_000_000:
        # The recorder joined the simulator late (DDS discovery, see the module docstring):
        # the nodes' filters and integrators started from samples the bag does not hold.
        print(f'recording starts at {first_ns / 1e9:.2f} s: bounds not checked')
        return
    recorded, live = open_bag(bag), open_bag(result.output)
    for topic in ('/passive_joint_states', '/body_configuration'):
        stage = compare_topic(recorded, live, topic, 'position')
        assert stage.matched > 300 and stage.identical == stage.matched, stage
    assert references.max_abs_diff <= REFERENCE_BOUND_RADPS, references
    assert commands.max_abs_diff <= EFFORT_BOUND_NM, commands
    assert result.within(EFFORT_BOUND_NM)
