"""The quasi-static normal-load estimate (core/loads.py): statics checks and the simulator."""
from __future__ import annotations

import math
from pathlib import Path

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.kinematics import BodyConfiguration, ReferenceModel
from chugo_vehicle.core.loads import LoadModel
from chugo_vehicle.core.vehicle import GROUPS, load_vehicle
from chugo_vehicle.sim.config import load_scenario, load_sim_config
from chugo_vehicle.sim.harness import run_closed_loop
from chugo_vehicle.sim.simulator import VehicleSimulator

PROTOTYPE = load_vehicle(Path(__file__).resolve().parent.parent / 'config' / 'vehicle.yaml')


def test_flat_loads_sum_to_weight_and_balance_moments(prototype):
    """On flat ground the loads carry the weight, need no friction and balance the moments."""
    model = LoadModel(prototype)
    est = model.estimate(BodyConfiguration())
    assert est.consistent
    assert est.group_n.sum() == pytest.approx(prototype.total_mass_kg * model.g, rel=1e-9)
    assert est.friction_demand == pytest.approx(0.0, abs=1e-9)
    assert est.wheel_n.sum() == pytest.approx(est.group_n.sum(), rel=1e-12)
    # Front link about joint 1 alone: N_front · x_front = m_front · g · x_com_front.
    front = prototype.links['front']
    x_front = prototype.group_position('front')[0]
    assert est.group_n[2] * x_front == pytest.approx(front.mass_kg * model.g * front.com_m[0])


@pytest.mark.parametrize('angle', [0.1, 0.3, 0.6])
def test_uniform_incline_needs_tan_of_the_angle(prototype, angle):
    """On a plane inclined by β: ΣN = W·cos β and the friction share s = tan β."""
    model = LoadModel(prototype)
    est = model.estimate(BodyConfiguration(0.0, angle, angle, angle, angle))
    assert est.consistent
    assert est.group_n.sum() == pytest.approx(model.weight_n * math.cos(angle), rel=1e-9)
    assert est.friction_demand == pytest.approx(math.tan(angle), rel=1e-9)


def test_middle_at_a_face_needs_friction_and_presses_horizontally(prototype):
    """Middle group against a vertical face: it carries a load and the share s is large."""
    est = LoadModel(prototype).estimate(BodyConfiguration(0.0, 0.0, 0.0, math.pi / 2, 0.0))
    assert est.consistent
    assert est.group_n[1] > 0.2 * est.group_n.sum()
    assert est.friction_demand > 0.4


def test_a_pitched_link_unloads_its_lateral_wheel(prototype):
    """Level: the rear line's load in thirds; rear link pitched 10°: wheel_2 carries 0."""
    model = LoadModel(prototype)
    level = model.estimate(BodyConfiguration())
    rear = level.group_n[0]
    np.testing.assert_allclose(level.wheel_n[:3], rear / 3.0)
    group = np.array([60.0, 100.0, 40.0])
    pitched = model.split(group, BodyConfiguration(-0.17, 0.17, 0.0, 0.0, 0.0))
    np.testing.assert_allclose(pitched[[0, 1, 2]], [30.0, 0.0, 30.0])
    np.testing.assert_allclose(pitched[[4, 5, 6]], [40.0 / 3] * 3)    # front link level
    assert pitched.sum() == pytest.approx(group.sum())


def test_non_finite_configuration_is_rejected(prototype):
    """A NaN angle is an error, never a NaN load."""
    with pytest.raises(ChugoError, match='non-finite'):
        LoadModel(prototype).estimate(BodyConfiguration(float('nan')))


angles = st.floats(-1.5, 1.5, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(st.tuples(st.floats(-0.7, 0.7), st.floats(-1.0, 1.0), angles, angles, angles))
def test_loads_are_finite_and_nonnegative(values):
    """Any configuration gives finite, non-negative loads and a bounded friction share."""
    est = LoadModel(PROTOTYPE).estimate(BodyConfiguration(*values))
    assert np.all(np.isfinite(est.wheel_n)) and np.all(est.wheel_n >= 0.0)
    assert math.isfinite(est.friction_demand) and abs(est.friction_demand) <= 10.0


def test_flat_run_matches_the_simulators_normal_forces(prototype):
    """On a flat run N̂ from the true configuration is within 6 N RMS per group.

    Measured (bench/load_accuracy.py): 1.0 / 2.9 / 1.9 N RMS (rear / middle / front).
    """
    model = LoadModel(prototype)
    groups = np.array([GROUPS.index(w.group) for w in prototype.wheels])
    config = load_sim_config(profile='paper_mu04')
    with VehicleSimulator(prototype, config, load_scenario('flat'), seed=0) as sim:
        trace = run_closed_loop(sim, ReferenceModel.FIXED,
                                max_steps=int(3.0 / sim.control_period_s))
    a = trace.arrays()
    keep = a['t_s'] >= 1.0
    measured = np.stack([a['normal_force_n'][:, groups == g].sum(axis=1) for g in range(3)],
                        axis=1)[keep]
    estimate = np.array([model.estimate(BodyConfiguration.from_sequence(q)).group_n
                         for q in a['configuration'][keep]])
    rms = np.sqrt(np.mean((estimate - measured) ** 2, axis=0))
    assert np.all(rms < 6.0), rms
    assert measured.sum(axis=1).mean() == pytest.approx(model.weight_n, rel=0.05)
