"""The simulator's model: URDF from the description, configs, sensors, torque input checks."""
from __future__ import annotations

import copy
import math
from pathlib import Path
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yaml

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.vehicle import vehicle_from_dict
from chugo_vehicle.sim.config import (load_scenario, load_scenarios, load_sim_config,
                                      profile_names, SensorChannel, SensorConfig,
                                      sim_config_from_dict)
from chugo_vehicle.sim.perturbation import draw_perturbation, Perturbation
from chugo_vehicle.sim.sensors import SensorModel
from chugo_vehicle.sim.simulator import RunState, VehicleSimulator
from chugo_vehicle.sim.urdf import PITCH_LINK_MASS_KG, vehicle_urdf

CONFIG = Path(__file__).resolve().parent.parent / 'config'


def _urdf_tree(vehicle, model='sphere'):
    return ET.fromstring(vehicle_urdf(vehicle, model))


def _mass_and_com(root, vehicle):
    """Return the URDF's total mass and the flat-configuration CoM of each link group."""
    joint_xyz = np.array(vehicle.pitch_joint.position_m)
    parents = {j.find('child').get('link'): (j.find('parent').get('link'),
                                             np.array([float(v) for v in
                                                       j.find('origin').get('xyz').split()]))
               for j in root.iter('joint')}

    def origin(link):
        if link not in parents:
            return np.zeros(3)
        parent, xyz = parents[link]
        return origin(parent) + xyz

    total, moments = 0.0, {'rear': np.zeros(3), 'front': np.zeros(3)}
    masses = {'rear': 0.0, 'front': 0.0}
    for link in root.iter('link'):
        inertial = link.find('inertial')
        mass = float(inertial.find('mass').get('value'))
        com = origin(link.get('name')) + np.array(
            [float(v) for v in inertial.find('origin').get('xyz').split()])
        total += mass
        name = link.get('name')
        part = 'front' if name in ('front_link', 'pitch_link') or (
            name.endswith('_link') and name[:-5] in vehicle.wheel_names and
            next(w for w in vehicle.wheels if w.name == name[:-5]).link == 'front') \
            else 'rear'
        masses[part] += mass
        moments[part] += mass * com
    del joint_xyz
    return total, {k: moments[k] / masses[k] for k in masses}, masses


def test_urdf_masses_and_coms_match_the_description(prototype):
    """Table I masses and the description's CoMs come out of the generated URDF."""
    root = _urdf_tree(prototype)
    total, coms, masses = _mass_and_com(root, prototype)
    assert total == pytest.approx(13.8 + 7.8, abs=1e-6)
    assert masses['rear'] == pytest.approx(13.8, abs=1e-6)
    assert masses['front'] == pytest.approx(7.8, abs=1e-6)
    for part in ('rear', 'front'):
        np.testing.assert_allclose(coms[part], prototype.links[part].com_m, atol=1e-6)
    assert PITCH_LINK_MASS_KG < 0.1


def test_urdf_joints_wheels_and_axes(prototype):
    """Joint 1 pitches about −y at the described point; wheels roll along sign·drive."""
    root = _urdf_tree(prototype)
    joints = {j.get('name'): j for j in root.iter('joint')}
    j1 = joints['joint_1']
    assert j1.find('axis').get('xyz') == '0 -1 0'
    assert [float(v) for v in j1.find('origin').get('xyz').split()] == \
        pytest.approx(prototype.pitch_joint.position_m)
    assert joints['joint_2'].find('axis').get('xyz') == '1 0 0'
    assert float(j1.find('limit').get('upper')) == pytest.approx(prototype.pitch_joint.upper_rad)
    for wheel in prototype.wheels:
        joint = joints[wheel.name]
        assert joint.get('type') == 'continuous'
        yaw = float(joint.find('origin').get('rpy').split()[2])
        axle = np.array([-math.sin(yaw), math.cos(yaw), 0.0])   # local y in the parent
        # Rolling without slip: v = ω·r·(axle × ẑ) must be sign·drive for ω > 0.
        push = np.cross(axle, [0.0, 0.0, 1.0])
        np.testing.assert_allclose(push[:2], wheel.sign * np.array(wheel.drive), atol=1e-6)
        link = next(lk for lk in root.iter('link') if lk.get('name') == f'{wheel.name}_link')
        inertia = link.find('inertial/inertia')
        assert float(inertia.get('iyy')) == pytest.approx(
            0.5 * prototype.wheel_mass_kg * prototype.wheel_radius_m ** 2
            + prototype.reflected_inertia_kgm2)
        assert link.find('inertial/origin').get('rpy') == '0 0 0'
        geometry = link.find('collision/geometry')[0]
        assert float(geometry.get('radius')) == pytest.approx(prototype.wheel_radius_m)
        expected = 'sphere' if wheel.drives_x else 'cylinder'
        assert geometry.tag == expected


def test_urdf_follows_the_description_not_a_copy(prototype):
    """Changing a number in the description changes the URDF (no second copy of numbers)."""
    document = yaml.safe_load((CONFIG / 'vehicle.yaml').read_text())
    document['vehicle']['wheel_radius_m'] = 0.08
    document['vehicle']['links']['front']['mass_kg'] = 9.0
    other = vehicle_from_dict(document)
    root = _urdf_tree(other, 'cylinder')
    total, _, _ = _mass_and_com(root, other)
    assert total == pytest.approx(13.8 + 9.0)
    radii = {float(g.get('radius')) for g in root.iter('cylinder')}
    assert radii == {0.08}
    with pytest.raises(ChugoError, match='wheel model'):
        vehicle_urdf(prototype, 'rollers!')


def test_chassis_section_is_validated_strictly():
    """Unknown keys, NaN and inverted ranges in ``chassis`` raise, naming the field."""
    document = yaml.safe_load((CONFIG / 'vehicle.yaml').read_text())
    for mutate, field in [
            (lambda c: c['rear'].update(colour='red'), 'chassis.rear'),
            (lambda c: c['front'].update(width_m=float('nan')), 'chassis.front.width_m'),
            (lambda c: c['rear'].update(width_m=-0.1), 'chassis.rear.width_m'),
            (lambda c: c['front'].update(z_m=[0.2, 0.1]), 'chassis.front.z_m')]:
        bad = copy.deepcopy(document)
        mutate(bad['vehicle']['chassis'])
        with pytest.raises(ChugoError, match=field.replace('.', r'\.')):
            vehicle_from_dict(bad)
    del document['vehicle']['chassis']
    assert vehicle_from_dict(document).chassis is None      # optional: defaults are derived


def _sim(document):
    return document['vehicle_sim']['ros__parameters']['simulator']


def test_sim_config_profiles_and_validation():
    """The named profiles load with both friction values; bad values raise naming the field."""
    assert {'paper', 'calibrated', 'climbing'} <= set(profile_names())
    paper = load_sim_config(profile='paper')
    assert (paper.wheel_mu_static, paper.wheel_mu_kinetic) == pytest.approx((0.4, 0.3))
    assert load_sim_config(profile='paper_mu04') == paper          # the former name
    calibrated = load_sim_config(profile='calibrated')
    assert calibrated.wheel_mu_kinetic == pytest.approx(0.75 * calibrated.wheel_mu_static)
    assert load_sim_config(profile='climbing').wheel_mu_static > paper.wheel_mu_static
    assert paper.substeps * paper.control_rate_hz == pytest.approx(paper.physics_rate_hz)
    # Overrides: both values, or static alone with the profile's ratio.
    both = load_sim_config(profile='paper', mu_static=0.9, mu_kinetic=0.5)
    assert (both.wheel_mu_static, both.wheel_mu_kinetic) == pytest.approx((0.9, 0.5))
    alone = load_sim_config(profile='paper', mu_static=0.8)
    assert alone.wheel_mu_kinetic == pytest.approx(0.6)
    assert paper.with_friction(1.0) == load_sim_config(profile='paper', mu_static=1.0)
    assert paper.with_friction(1.0, 0.5).friction.mu_kinetic == pytest.approx(0.5)
    document = yaml.safe_load((CONFIG / 'sim.yaml').read_text())
    with pytest.raises(ChugoError, match='unknown profile'):
        sim_config_from_dict(document, 'nope')
    with pytest.raises(ChugoError, match='physics_rate_hz'):
        sim_config_from_dict(document, 'paper', physics_rate_hz=250.0)
    with pytest.raises(ChugoError, match='wheel_mu_static'):
        sim_config_from_dict(document, 'paper', wheel_mu_static=float('nan'))
    with pytest.raises(ChugoError, match='mu_kinetic'):
        sim_config_from_dict(document, 'paper', mu_static=0.4, mu_kinetic=0.5)
    with pytest.raises(ChugoError, match='mu_static'):
        sim_config_from_dict(document, 'paper', mu_static=-1.0)
    bad = copy.deepcopy(document)
    _sim(bad)['physics']['wheel_mu_kinetic'] = -0.4
    with pytest.raises(ChugoError, match='wheel_mu_kinetic'):
        sim_config_from_dict(bad)
    bad = copy.deepcopy(document)
    _sim(bad)['profiles']['paper']['wheel_mu_kinetic'] = 0.5      # above static
    with pytest.raises(ChugoError, match='profiles.paper.*mu_kinetic'):
        sim_config_from_dict(bad, 'paper')
    bad = copy.deepcopy(document)
    _sim(bad)['profiles']['paper']['link_com_m'] = {'middle': [0.0, 0.0, 0.0]}
    with pytest.raises(ChugoError, match='link_com_m'):
        sim_config_from_dict(bad, 'paper')
    _sim(bad)['profiles']['paper']['link_com_m'] = {'rear': [0.0, 'x', 0.0]}
    with pytest.raises(ChugoError, match='link_com_m.rear'):
        sim_config_from_dict(bad, 'paper')
    bad = copy.deepcopy(document)
    _sim(bad)['sensors']['channels']['tilt_1']['gain'] = 2.0
    with pytest.raises(ChugoError, match='tilt_1'):
        sim_config_from_dict(bad)


def test_perturbation_ranges_draws_and_streams():
    """Uniform draws within the configured half-widths; zero ranges draw nothing."""
    config = load_sim_config(profile='paper')
    ranges = config.perturbation
    assert (ranges.start_x_m, ranges.start_yaw_deg, ranges.friction_rel,
            ranges.obstacle_x_m) == pytest.approx((0.01, 0.5, 0.03, 0.005))
    draws = [draw_perturbation(ranges, seed) for seed in range(200)]
    assert draw_perturbation(ranges, 7) == draws[7]                      # per seed, fixed
    dx = np.array([d.start_dx_m for d in draws])
    yaw = np.degrees([d.start_dyaw_rad for d in draws])
    factor = np.array([d.friction_factor for d in draws])
    obstacle = np.array([d.obstacle_dx_m for d in draws])
    for values, half in ((dx, 0.01), (yaw, 0.5), (factor - 1.0, 0.03), (obstacle, 0.005)):
        assert np.all(np.abs(values) <= half) and values.max() > 0.8 * half
        assert values.min() < -0.8 * half
    assert set(draws[3].as_dict()) == {'start_dx_m', 'start_dyaw_rad', 'friction_factor',
                                       'obstacle_dx_m'}
    assert draw_perturbation(config.unperturbed().perturbation, 3) == Perturbation()
    # Applied: the same factor on both coefficients; the obstacle and the start move.
    scenario = load_scenario('step')
    moved_config, moved = draws[3].apply(config, scenario)
    assert moved_config.wheel_mu_static == pytest.approx(0.4 * draws[3].friction_factor)
    assert moved_config.wheel_mu_kinetic == pytest.approx(0.3 * draws[3].friction_factor)
    assert moved.terrain.start_x_m == pytest.approx(scenario.terrain.start_x_m +
                                                    draws[3].obstacle_dx_m)
    assert moved.start_xy_m[0] == pytest.approx(scenario.start_xy_m[0] + draws[3].start_dx_m)
    bad = yaml.safe_load((CONFIG / 'sim.yaml').read_text())
    _sim(bad)['perturbation']['start_x_m'] = -0.01
    with pytest.raises(ChugoError, match='perturbation: start_x_m'):
        sim_config_from_dict(bad)


def test_scenarios_and_overrides():
    """The paper's scenarios exist with Table I speed; obstacle size overrides apply."""
    scenarios = load_scenarios()
    assert {'flat', 'slope', 'step'} <= set(scenarios)
    slope, step = scenarios['slope'], scenarios['step']
    assert math.degrees(slope.terrain.angle_rad) == pytest.approx(45.0)
    assert slope.terrain.height_m == pytest.approx(0.09)
    assert slope.terrain.plateau_m == pytest.approx(1.0)
    assert step.terrain.height_m == pytest.approx(0.09)
    assert step.terrain.length_m == pytest.approx(1.0)
    assert all(s.command[0] == pytest.approx(0.25) for s in scenarios.values())
    assert load_scenario('step', step_height_m=0.12).terrain.height_m == pytest.approx(0.12)
    tall = load_scenario('slope', slope_angle_deg=30.0, slope_height_m=0.05).terrain
    assert math.degrees(tall.angle_rad) == pytest.approx(30.0)
    with pytest.raises(ChugoError, match='step terrain'):
        load_scenario('flat', step_height_m=0.1)
    with pytest.raises(ChugoError, match='unknown scenario'):
        load_scenario('moon')


def test_sensor_model_transfer_noise_and_quantisation():
    """Nominal transfer, 12-bit steps, clipping, and seeded noise."""
    exact = SensorConfig(channels={n: SensorChannel() for n in SensorModel.names}, bits=12)
    model = SensorModel(exact, np.random.default_rng(0))
    volts = model.read(0.1, -0.05, 0.2, 0.0)
    lsb = 5.0 / 4095
    np.testing.assert_allclose(volts, [2.7, 2.4, 2.9, 2.5], atol=lsb / 2 + 1e-12)
    assert np.allclose(np.round(volts / lsb), volts / lsb, atol=1e-9)     # on the grid
    assert model.read(5.0, -5.0, 0.0, 0.0)[:2].tolist() == [5.0, 0.0]      # clipped
    noisy = SensorConfig(channels={n: SensorChannel(noise_std_v=0.01, bias_v=0.1)
                                   for n in SensorModel.names}, bits=0)
    a = SensorModel(noisy, np.random.default_rng(7))
    b = SensorModel(noisy, np.random.default_rng(7))
    c = SensorModel(noisy, np.random.default_rng(8))
    ra = np.array([a.read(0, 0, 0, 0) for _ in range(500)])
    rb = np.array([b.read(0, 0, 0, 0) for _ in range(500)])
    rc = np.array([c.read(0, 0, 0, 0) for _ in range(500)])
    assert np.array_equal(ra, rb)
    assert not np.array_equal(ra, rc)
    assert ra.mean() == pytest.approx(2.6, abs=0.003)                  # bias
    assert ra.std() == pytest.approx(0.01, rel=0.15)                   # noise


def test_bad_torques_are_rejected_and_over_limit_clamped(prototype):
    """Wrong length / non-finite torques raise and change nothing; big ones are clamped."""
    with VehicleSimulator(prototype, load_sim_config(), load_scenario('flat'), seed=0) as sim:
        assert sim.status.state is RunState.RUNNING
        limit = sim.torque_limit_nm
        applied = sim.apply_torques([0.5, 0, 0, 0, 0, 0, 2 * limit])
        assert applied[-1] == pytest.approx(limit)
        for bad in ([1.0] * 6, [float('nan')] + [0.0] * 6, [0.0] * 6 + [float('inf')],
                    [[0.0] * 7]):
            with pytest.raises(ChugoError):
                sim.apply_torques(bad)
        np.testing.assert_array_equal(sim.torques_nm, applied)
        sample = sim.step()
        assert sample.step == 1 and sample.stamp_ns == sim.config.control_period_ns
        np.testing.assert_array_equal(sample.wheel_effort_nm, applied)
        assert np.all(np.isfinite(sample.analog_v))
    with pytest.raises(ChugoError, match='closed'):
        sim.step()


def test_truth_at_rest_is_flat_and_readings_nominal(prototype):
    """At rest on the floor: q = 0, every wheel loaded, weight carried, volts ≈ 2.5 V."""
    with VehicleSimulator(prototype, load_sim_config(), load_scenario('flat'), seed=3) as sim:
        for _ in range(20):
            sample = sim.step()
        truth = sample.truth
        assert np.all(truth.contact)
        assert truth.normal_force_n.sum() == pytest.approx(21.6 * 9.81, rel=0.02)
        np.testing.assert_allclose(truth.configuration.as_array(), 0.0, atol=0.02)
        dx = sim.perturbation.start_dx_m           # the seed's start perturbation
        assert dx != 0.0 and sim.scenario.start_xy_m[0] == pytest.approx(dx)
        np.testing.assert_allclose(truth.base_position_m, [dx, 0, 0.066], atol=0.003)
        np.testing.assert_allclose(sample.analog_v, 2.5, atol=0.06)


def test_sim_package_imports_with_ros_unavailable():
    """``chugo_vehicle.sim`` is ROS-free: it imports with rclpy and *_msgs blocked."""
    import subprocess
    import sys
    import textwrap
    script = textwrap.dedent("""
        import importlib, sys
        class Block:
            def find_spec(self, name, path=None, target=None):
                root = name.split('.')[0]
                if root in ('rclpy', 'rosidl_runtime_py') or root.endswith('_msgs'):
                    raise ImportError('ROS blocked: ' + name)
                return None
        sys.meta_path.insert(0, Block())
        for name in ('chugo_vehicle.sim', 'chugo_vehicle.sim.harness',
                     'chugo_vehicle.sim.terrain', 'chugo_vehicle.sim.sensors'):
            importlib.import_module(name)
        assert not [m for m in sys.modules if m.split('.')[0] == 'rclpy']
        print('ok')
    """)
    result = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().endswith('ok')
