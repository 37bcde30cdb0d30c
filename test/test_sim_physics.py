"""The simulator's physics: holonomic flat-floor motion, determinism, climbing.

Climbing is asserted as a distribution over seeds (each seed perturbs the start, the friction
and the obstacle position slightly) at frictions clearly away from the climbing threshold,
never as one run at the knife-edge.
"""
from __future__ import annotations

import numpy as np
import pytest

from chugo_vehicle.core.kinematics import ReferenceModel
from chugo_vehicle.sim.config import load_scenario, load_sim_config
from chugo_vehicle.sim.harness import ReferenceTracker, run_closed_loop, TrackerGains
from chugo_vehicle.sim.simulator import RunState, VehicleSimulator

NO_HEADING_HOLD = TrackerGains(heading_gain_per_s=0.0)


@pytest.mark.parametrize('twist, axis', [((0.25, 0.0, 0.0), 0), ((0.0, 0.2, 0.0), 1),
                                         ((0.0, 0.0, 0.5), 2)])
def test_holonomic_on_flat_floor(prototype, twist, axis):
    """Commanded ẋ, ẏ, θ̇ (through the kinematics core) are achieved within 5 % (steady)."""
    config = load_sim_config(profile='paper')
    scenario = load_scenario('flat')
    with VehicleSimulator(prototype, config, scenario, seed=0) as sim:
        steps = int(4.0 / sim.control_period_s)
        tracker = ReferenceTracker(sim, ReferenceModel.PROPOSED, twist, NO_HEADING_HOLD)
        rows = []
        sample = sim.sample()
        for _ in range(steps):
            sim.apply_torques(tracker(sample))
            sample = sim.step()
            truth = sample.truth
            rows.append((sample.t_s, *truth.base_position_m[:2], truth.yaw_rad))
    rows = np.array(rows)
    steady = rows[rows[:, 0] >= 2.0]            # after 2 s: steady state
    t, x, y, yaw = steady.T
    yaw = np.unwrap(yaw)
    dt = t[-1] - t[0]
    heading = 0.5 * (yaw[0] + yaw[-1])
    dx, dy = x[-1] - x[0], y[-1] - y[0]
    achieved = np.array([(np.cos(heading) * dx + np.sin(heading) * dy) / dt,
                         (-np.sin(heading) * dx + np.cos(heading) * dy) / dt,
                         (yaw[-1] - yaw[0]) / dt])
    assert achieved[axis] == pytest.approx(twist[axis], rel=0.05)
    lever = np.array([1.0, 1.0, 0.3])            # θ̇ as the speed [m/s] at 0.3 m
    cross = np.abs(achieved) * lever
    cross[axis] = 0.0
    assert np.all(cross < 0.05 * abs(twist[axis]) * lever[axis] + 0.005), achieved


def _trajectory(prototype, seed, steps=150, config=None):
    config = config or load_sim_config(profile='paper')
    rng = np.random.default_rng(123)
    torques = rng.uniform(-1.5, 1.5, size=(steps, 7))
    with VehicleSimulator(prototype, config, load_scenario('step'), seed=seed) as sim:
        rows = []
        for tau in torques:
            sim.apply_torques(tau)
            s = sim.step()
            rows.append(np.concatenate([s.wheel_position_rad, s.wheel_velocity_radps,
                                        s.analog_v, s.truth.base_position_m,
                                        s.truth.base_orientation_xyzw,
                                        s.truth.normal_force_n]))
    return np.array(rows)


def test_deterministic_bit_for_bit(prototype):
    """Same seed ⇒ the identical trajectory; another seed ⇒ other noise *and* other physics."""
    a = _trajectory(prototype, seed=5)
    b = _trajectory(prototype, seed=5)
    assert a.tobytes() == b.tobytes()
    c = _trajectory(prototype, seed=6)
    assert not np.array_equal(a[:, 14:18], c[:, 14:18])         # analog noise differs
    assert not np.array_equal(a[:, :14], c[:, :14])             # so do the wheels' physics
    # Without perturbation ranges the seed drives the sensor noise only.
    still = load_sim_config(profile='paper').unperturbed()
    d, e = _trajectory(prototype, 5, config=still), _trajectory(prototype, 6, config=still)
    np.testing.assert_array_equal(d[:, :14], e[:, :14])


def _climb(prototype, profile, model, seed, scenario='step', **mu):
    config = load_sim_config(profile=profile, **mu)
    with VehicleSimulator(prototype, config, load_scenario(scenario), seed=seed) as sim:
        return run_closed_loop(sim, model)


@pytest.mark.parametrize('model', [ReferenceModel.PROPOSED, ReferenceModel.FIXED])
def test_step_climb_well_above_the_friction_threshold(prototype, model):
    """``climbing`` (μs 1.2 / μk 0.9): both reference models pass the 0.09 m step, ≥ 3 of 4 seeds.

    Measured: 8 of 8 seeds for each (climbs near μs 0.8–1.0 are seed-dependent).
    """
    traces = [_climb(prototype, 'climbing', model, seed) for seed in range(4)]
    passed = [t for t in traces if t.status.state is RunState.SUCCESS]
    assert len(passed) >= 3, [t.status.text for t in traces]
    for trace in passed:
        a = trace.arrays()
        assert a['base_xyz_m'][-1, 2] > 0.09 + 0.066 - 0.02      # up on the step
        assert a['configuration'][:, 0].max() > 0.3               # the front link lifted
        assert a['body_contact_n'].max() == 0.0                   # only wheels touched


def test_paper_friction_cannot_climb_the_step(prototype):
    """At Table I's μs 0.4 / μk 0.3 the 0.09 m step (above the axle) is never passed."""
    for seed in range(3):
        for model in (ReferenceModel.PROPOSED, ReferenceModel.FIXED):
            trace = _climb(prototype, 'paper', model, seed)
            assert trace.status.state in (RunState.FAILURE, RunState.TIMEOUT)
            # Never up on the step. (Not ``progress < 0``: wedged at the face with the heading
            # held, the vehicle may slide sideways past the step's end, which moves its x but
            # climbs nothing.)
            assert trace.arrays()['base_xyz_m'][:, 2].max() < 0.09 * 0.5 + 0.066


def test_slope_well_above_the_friction_threshold(prototype):
    """``climbing`` friction passes the 45° slope; truth and the I/O card follow the ramp."""
    trace = _climb(prototype, 'climbing', ReferenceModel.PROPOSED, 0, 'slope')
    assert trace.status.state is RunState.SUCCESS, trace.status.text
    a = trace.arrays()
    assert a['base_xyz_m'][-1, 2] > 0.09 + 0.066 - 0.02
    # Ground truth sees the 45° ramp under every group in turn.
    for group in (2, 3, 4):
        assert a['configuration'][:, group].max() == pytest.approx(np.pi / 4, abs=0.05)
    # The I/O card's volts follow the nominal transfer of the true angles (noise, 12 bits).
    theta_a = (a['analog_v'][:, 0] - 2.5) / 2.0
    pitch = (a['analog_v'][:, 2] - 2.5) / 2.0
    assert np.max(np.abs(theta_a - a['configuration'][:, 0])) < 0.01
    assert np.max(np.abs(pitch - a['pitch_rep103'])) < 0.015
    np.testing.assert_allclose(pitch, -a['configuration'][:, 1], atol=0.015)   # = −θb
    assert a['configuration'][:, 1].max() > 0.1          # the rear body did tilt nose-up
