"""Static/kinetic wheel friction: the state machine, and Coulomb's laws measured in PyBullet.

Scenes: a locked wheel (a sphere of the x-driving wheels' radius with an inertia so large that
it slides without turning) on a tilted-gravity floor (an incline without meshes: gravity at
angle θ to the floor normal is the same mechanics), with the simulator's contact-friction model
class switching its coefficient every step; and the vehicle itself, wheels locked, dragged at
constant speed along the floor — forward (tread friction) and sideways (the free rollers'
resistance).
"""
from __future__ import annotations

import math

import numpy as np
import pybullet
from pybullet_utils import bullet_client
import pytest

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.sim.config import load_scenario, load_sim_config
from chugo_vehicle.sim.friction import (contact_slip_speeds, FrictionPair,
                                        SLIDE_SPEED_MPS, StaticKineticFriction,
                                        STICK_SPEED_MPS)
from chugo_vehicle.sim.simulator import VehicleSimulator

G = 9.81
RATE_HZ = 300.0
PAPER = FrictionPair(0.4, 0.3)
RADIUS_M = 0.066              # an x-driving wheel's sphere
LOCKED_INERTIA_KGM2 = 1.0e4   # so large that the sphere slides without turning: a locked wheel


def test_state_machine_hysteresis_and_contact_reset():
    """Stick → slide above 10 mm/s, back below 5 mm/s, in between keeps; no contact sticks."""
    model = StaticKineticFriction(PAPER, 3)
    np.testing.assert_array_equal(model.mu, [0.4, 0.4, 0.4])
    mid = 0.5 * (SLIDE_SPEED_MPS + STICK_SPEED_MPS)
    on = np.ones(3, dtype=bool)
    assert list(model.update([mid, 2 * SLIDE_SPEED_MPS, 0.0], on)) == [0.4, 0.3, 0.4]
    assert list(model.update([mid, mid, 0.0], on)) == [0.4, 0.3, 0.4]       # hysteresis band
    assert list(model.update([mid, 0.5 * STICK_SPEED_MPS, 1.0], on)) == [0.4, 0.4, 0.3]
    assert list(model.update([1.0, 1.0, 1.0], [True, True, False])) == [0.3, 0.3, 0.4]
    with pytest.raises(ChugoError, match='mu_kinetic'):
        FrictionPair(0.3, 0.4)
    with pytest.raises(ChugoError):
        FrictionPair(float('nan'), 0.3)


class LockedWheelOnIncline:
    """A 1 kg locked wheel on a floor, gravity tilted by θ towards +x, μs / μk switched."""

    def __init__(self, angle_deg: float, pair: FrictionPair = PAPER):
        p = self.p = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
        config = load_sim_config(profile='paper')
        p.setPhysicsEngineParameter(fixedTimeStep=1.0 / RATE_HZ, numSolverIterations=50,
                                    numSubSteps=0, enableConeFriction=0,
                                    deterministicOverlappingPairs=1)
        theta = math.radians(angle_deg)
        p.setGravity(G * math.sin(theta), 0.0, -G * math.cos(theta))
        self.floor = p.createMultiBody(0, p.createCollisionShape(p.GEOM_PLANE))
        p.changeDynamics(self.floor, -1, lateralFriction=1.0, restitution=0.0)
        shape = p.createCollisionShape(p.GEOM_SPHERE, radius=RADIUS_M)
        self.body = p.createMultiBody(1.0, shape, basePosition=[0.0, 0.0, RADIUS_M])
        p.changeDynamics(self.body, -1, lateralFriction=pair.mu_static, restitution=0.0,
                         linearDamping=0.0, angularDamping=0.0,
                         localInertiaDiagonal=[LOCKED_INERTIA_KGM2] * 3,
                         contactStiffness=config.contact_stiffness_n_per_m,
                         contactDamping=config.contact_damping_n_s_per_m)
        self.model = StaticKineticFriction(pair, 1)
        self.mu = pair.mu_static

    def step(self):
        """Switch the body's μ from its contact slip, then advance one physics step."""
        p = self.p
        pos, orn = p.getBasePositionAndOrientation(self.body)
        lin, ang = p.getBaseVelocity(self.body)
        state = (pos, orn, None, None, None, None, lin, ang)
        contacts = p.getContactPoints(bodyA=self.body)
        slip, contact = contact_slip_speeds(contacts, {-1: 0}, [state], None)
        mu = float(self.model.update(slip, contact)[0])
        if mu != self.mu:
            p.changeDynamics(self.body, -1, lateralFriction=mu)
            self.mu = mu
        p.stepSimulation()
        return p.getBasePositionAndOrientation(self.body)[0][0], p.getBaseVelocity(self.body)[0][0]

    def run(self, seconds: float) -> np.ndarray:
        """Return rows (t, x, vx) over ``seconds``."""
        return np.array([(k / RATE_HZ, *self.step()) for k in range(1, int(seconds * RATE_HZ))])

    def close(self):
        """Disconnect."""
        self.p.disconnect()


def test_incline_holds_below_atan_mu_static_and_slides_above():
    """At 19° (tan 0.34: above μk 0.3, below μs 0.4) the wheel holds; at 24° it slides."""
    below, above = 19.0, 24.0
    assert math.tan(math.radians(below)) > PAPER.mu_kinetic       # μk alone would slide
    assert math.degrees(math.atan(PAPER.mu_static)) == pytest.approx(21.8, abs=0.05)
    scene = LockedWheelOnIncline(below)
    try:
        rows = scene.run(0.3)
        x0 = rows[-1, 1]
        rows = scene.run(2.0)
        assert abs(rows[-1, 1] - x0) < 1e-3                      # held: < 1 mm in 2 s
        assert scene.mu == PAPER.mu_static
    finally:
        scene.close()
    scene = LockedWheelOnIncline(above)
    try:
        rows = scene.run(1.0)
        assert rows[-1, 1] > 0.2 and scene.mu == PAPER.mu_kinetic
        # once sliding it accelerates at g (sin θ − μk cos θ)
        moving = rows[rows[:, 2] > 0.1]
        accel = np.polyfit(moving[:, 0], moving[:, 2], 1)[0]
        theta = math.radians(above)
        expected = G * (math.sin(theta) - PAPER.mu_kinetic * math.cos(theta))
        assert accel == pytest.approx(expected, rel=0.05)
    finally:
        scene.close()


@pytest.mark.parametrize('angle_deg', [0.0, 10.0])
def test_sliding_wheel_decelerates_at_g_mu_k_cos_minus_sin(angle_deg):
    """Launched down the incline at 1 m/s, the wheel slows at g (μk cos θ − sin θ) ± 5 %."""
    scene = LockedWheelOnIncline(angle_deg)
    try:
        scene.run(0.3)                                           # settle on the floor
        scene.p.resetBaseVelocity(scene.body, [1.0, 0.0, 0.0], [0.0, 0.0, 0.0])
        rows = scene.run(1.5)
        sliding = rows[(rows[:, 2] > 0.1) & (rows[:, 2] < 0.9)]
        decel = -np.polyfit(sliding[:, 0], sliding[:, 2], 1)[0]
        theta = math.radians(angle_deg)
        expected = G * (PAPER.mu_kinetic * math.cos(theta) - math.sin(theta))
        assert decel == pytest.approx(expected, rel=0.05)
        assert abs(rows[-1, 2]) < 1e-3 and scene.mu == PAPER.mu_static     # stopped, sticks
    finally:
        scene.close()


def _drag(sim, axis: int, target: float, links) -> list:
    """Drag the body along world ``axis`` at ``target`` m/s for 2 s (a PI force on its CoM).

    Returns (speed, force, normal load on ``links``) per physics step of the second second,
    when the dragging is steady.
    """
    p, body = sim._client, sim._body                # a test scene reaching into the world
    gain, integral_gain = 3000.0, 30000.0           # N per m/s, N per m
    rows, integral = [], 0.0
    for k in range(int(2.0 * RATE_HZ)):
        com = p.getBasePositionAndOrientation(body)[0]
        speed = p.getBaseVelocity(body)[0][axis]
        integral += (target - speed) / RATE_HZ
        force = gain * (target - speed) + integral_gain * integral
        vector = [0.0, 0.0, 0.0]
        vector[axis] = force
        p.applyExternalForce(body, -1, vector, com, p.WORLD_FRAME)
        sim._physics_step()
        if k > RATE_HZ:
            load = sum(c[9] for link in links
                       for c in p.getContactPoints(bodyA=body, linkIndexA=link))
            rows.append((speed, force, load))
    return rows


def test_locked_wheels_dragged_at_constant_speed_need_mu_k_times_load(prototype):
    """The vehicle, wheels locked, dragged at 0.2 m/s: drag force = μk · N (x wheels) ± 5 %.

    The lateral wheels' rollers turn freely along x (anisotropic friction) and carry no drag;
    with μs the force would be a third higher.
    """
    config = load_sim_config(profile='paper').unperturbed()
    with VehicleSimulator(prototype, config, load_scenario('flat'), seed=0) as sim:
        p, body = sim._client, sim._body            # a test scene reaching into the world
        p.setJointMotorControlArray(body, sim._wheel_joints, p.VELOCITY_CONTROL,
                                    targetVelocities=[0.0] * 7, forces=[50.0] * 7)
        x_wheels = [w.drives_x for w in sim.vehicle.wheels]
        target = 0.2
        x_links = [link for link, drives in zip(sim._wheel_joints, x_wheels) if drives]
        rows = _drag(sim, 0, target, x_links)
        assert sim.wheel_sliding[np.array(x_wheels)].all()
        np.testing.assert_array_equal(sim.wheel_mu[np.array(x_wheels)], config.wheel_mu_kinetic)
    vx, force, load = np.array(rows).T
    assert np.all(np.abs(vx - target) < 0.01)
    assert force.mean() == pytest.approx(config.wheel_mu_kinetic * load.mean(), rel=0.05)


@pytest.mark.parametrize('resistance', [None, 0.0, 0.06])
def test_wheels_rolling_sideways_on_their_rollers_resist_with_the_roller_resistance(
        prototype, resistance):
    """The vehicle dragged sideways at 0.1 m/s: drag = roller_resistance · N (x wheels) ± 5 %.

    The x-driving wheels are locked (they cannot roll along x) and roll along y on their free
    rollers; the lateral wheels (2, 6) turn freely along y. ``None``: the calibrated profile's
    own value (0.03); 0: ideal rollers, no drag beyond 0.3 % of the load.
    """
    overrides = {} if resistance is None else {'roller_resistance': resistance}
    config = load_sim_config(profile='calibrated', **overrides).unperturbed()
    expected = config.roller_resistance
    assert resistance is not None or expected == pytest.approx(0.03)
    with VehicleSimulator(prototype, config, load_scenario('flat'), seed=0) as sim:
        p, body = sim._client, sim._body            # a test scene reaching into the world
        x_links = [link for link, w in zip(sim._wheel_joints, sim.vehicle.wheels)
                   if w.drives_x]
        p.setJointMotorControlArray(body, x_links, p.VELOCITY_CONTROL,
                                    targetVelocities=[0.0] * len(x_links),
                                    forces=[50.0] * len(x_links))
        target = 0.1
        rows = _drag(sim, 1, target, x_links)
        # The rollers' resistance does not depend on the tread's stick/slide state.
        assert not sim.wheel_sliding.any()
    vy, force, load = np.array(rows).T
    assert np.all(np.abs(vy - target) < 0.01)
    if expected == 0.0:
        assert abs(force.mean()) < 0.003 * load.mean()
    else:
        assert force.mean() == pytest.approx(expected * load.mean(), rel=0.05)


def test_roller_resistance_is_validated():
    """A roller resistance is >= 0 and below the kinetic tread friction (one-line errors)."""
    assert load_sim_config(profile='paper').roller_resistance == 0.0
    with pytest.raises(ChugoError, match='roller_resistance'):
        load_sim_config(profile='paper', roller_resistance=-0.01)
    with pytest.raises(ChugoError, match='roller_resistance.*below the kinetic'):
        load_sim_config(profile='paper', roller_resistance=0.3)     # = Table I's μk


def test_node_friction_parameters_reach_the_simulator():
    """``wheel_mu_static`` / ``wheel_mu_kinetic`` (< 0 = the profile's) build the simulator."""
    from chugo_vehicle.sim.node_params import build_simulator, DEFAULTS, validate
    raw = dict(DEFAULTS)
    params = validate(raw)
    assert params.wheel_mu_static is None and params.wheel_mu_kinetic is None
    raw.update(scenario='flat', profile='calibrated', wheel_mu_static=0.8)
    params = validate(raw)
    assert (params.wheel_mu_static, params.wheel_mu_kinetic) == (0.8, None)
    sim = build_simulator(params)
    try:
        nominal = (sim.config.wheel_mu_static, sim.config.wheel_mu_kinetic)
        assert nominal == pytest.approx((0.8, 0.6))        # calibrated's ratio 0.75
        factor = sim.perturbation.friction_factor
        assert sim.friction.mu_static == pytest.approx(0.8 * factor)
    finally:
        sim.close()
    raw.update(wheel_mu_kinetic=0.9)
    with pytest.raises(ChugoError, match='mu_kinetic'):
        build_simulator(validate(raw))
