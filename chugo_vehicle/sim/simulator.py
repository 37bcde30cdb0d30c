"""The vehicle simulator: PyBullet world, torque-driven wheels, I/O-card sensors, ground truth.

Usage (in-process, no ROS)::

    sim = VehicleSimulator(vehicle, load_sim_config(profile='paper'),
                           load_scenario('step'), seed=0)
    sample = sim.sample()                # t = 0
    while sim.status.state is RunState.RUNNING:
        sim.apply_torques(my_controller(sample))   # N·m per wheel, description order
        sample = sim.step()              # one control period later
    sim.close()

Timing: ``step()`` advances one control period (``1 / control_rate_hz``) as
``physics_rate_hz / control_rate_hz`` physics steps with the held torques (zero-order hold,
like a motor driver between two commands). Sample times are exact integers of nanoseconds
(``stamp_ns = k · control_period_ns``), so stamps can be matched exactly.

Determinism: one private Bullet client per instance, fixed step, fixed solver iterations,
deterministic overlapping pairs, one seeded ``numpy.random.Generator`` for sensor noise,
drawn once per sample, and an independent one for the start's physical perturbations
(:mod:`chugo_vehicle.sim.perturbation`): the same vehicle, config, scenario, seed and torques
give a bit-identical trajectory; another seed gives other noise and other physics.

Friction: every physics step each wheel contact gets μs while it sticks and μk while it
slides (:mod:`chugo_vehicle.sim.friction`); along the axle the free rollers resist with
``roller_resistance`` × the load, whichever μ is in force.

Conventions (``docs/interfaces.md``): wheel vectors in the description's order; positive
wheel torque/velocity pushes along ``sign · drive``; θa = joint 1 (nose-up positive), θb the
rear body's elevation (= −REP-103 pitch); α per group the elevation of the ground tangent.
"""
from __future__ import annotations

import contextlib
from dataclasses import dataclass
import enum
import math
import os
from pathlib import Path
import sys
import tempfile

import numpy as np
import pybullet
from pybullet_utils import bullet_client

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.kinematics import BodyConfiguration
from chugo_vehicle.core.vehicle import GROUPS, VehicleDescription
from chugo_vehicle.sim.config import Scenario, SimConfig
from chugo_vehicle.sim.friction import (axle_directions, contact_slip_speeds,
                                        StaticKineticFriction)
from chugo_vehicle.sim.perturbation import draw_perturbation
from chugo_vehicle.sim.sensors import SensorModel
from chugo_vehicle.sim.terrain import build_terrain, ground_height_m
from chugo_vehicle.sim.urdf import vehicle_urdf


class RunState(enum.Enum):
    """Scenario progress."""

    RUNNING = 'running'
    SUCCESS = 'success'
    FAILURE = 'failure'
    TIMEOUT = 'timeout'


@dataclass(frozen=True)
class ScenarioStatus:
    """Where the scenario stands (``running``, ``success``, ``failure: <why>``, ``timeout``)."""

    state: RunState
    reason: str = ''
    t_s: float = 0.0
    progress_m: float = 0.0      # rearmost group's distance past the obstacle start (flat: run)

    @property
    def ended(self) -> bool:
        """Return True once the scenario has an outcome."""
        return self.state is not RunState.RUNNING

    @property
    def text(self) -> str:
        """Return the status as the contract spells it, with the reason on failure."""
        if self.state is RunState.FAILURE:
            return f'failure: {self.reason}'
        return self.state.value


@dataclass(frozen=True)
class GroundTruth:
    """What the simulator knows and the vehicle does not (world frame unless stated)."""

    base_position_m: np.ndarray          # base_link origin (middle axle centre)
    base_orientation_xyzw: np.ndarray    # base_link (rear body) orientation
    base_linear_velocity_mps: np.ndarray     # of the base_link origin
    base_angular_velocity_radps: np.ndarray
    axle_position_m: np.ndarray          # (n, 3) wheel centres
    axle_velocity_mps: np.ndarray        # (n, 3) wheel centre velocities
    axle_speed_mps: np.ndarray           # (n,) along own ground tangent, in the drive direction
    contact: np.ndarray                  # (n,) bool
    normal_force_n: np.ndarray           # (n,) summed over the wheel's contacts
    contact_angle_rad: np.ndarray        # (n,) α_i of the wheel's ground (0 if no contact)
    body_contact_force_n: np.ndarray     # (2,) rear, front chassis box against the terrain
    theta_a: float                       # joint 1, nose-up positive [rad]
    theta_b: float                       # rear-body elevation, nose-up positive [rad]
    roll_joint_2: float                  # joint 2 [rad]
    pitch_rep103: float                  # rear body, nose-down positive [rad] (= −θb)
    roll_rep103: float                   # rear body [rad]
    yaw_rad: float                       # rear body heading [rad]
    alpha: np.ndarray                    # (3,) rear, middle, front group contact angle [rad]

    @property
    def configuration(self) -> BodyConfiguration:
        """Return the true body configuration q (elevation convention)."""
        return BodyConfiguration(self.theta_a, self.theta_b, *(float(a) for a in self.alpha))


@dataclass(frozen=True)
class SimSample:
    """Everything the simulator reports at one sample time."""

    step: int                            # control periods since t = 0
    stamp_ns: int                        # step · control_period_ns
    wheel_position_rad: np.ndarray       # (n,) encoders, wheel shaft
    wheel_velocity_radps: np.ndarray     # (n,)
    wheel_effort_nm: np.ndarray          # (n,) torque applied over the last period
    analog_v: np.ndarray                 # (4,) pot_joint_1, pot_joint_2, tilt_1, tilt_2 [V]
    truth: GroundTruth

    @property
    def t_s(self) -> float:
        """Return the sample time [s]."""
        return self.stamp_ns * 1e-9


@contextlib.contextmanager
def _stdout_silenced():
    """Keep Bullet's connect banner (``argv[0]=``, printed by C code) off the stdout fd."""
    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:          # no stdout to protect
        yield
        return
    try:
        with open(os.devnull, 'wb') as null:
            os.dup2(null.fileno(), 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def _cross(a, b) -> np.ndarray:
    """Return ``np.cross(a, b)`` of two 3-vectors, bit for bit, without numpy's overhead.

    numpy computes each component as one product minus another, in float64: the same
    operations on Python floats give the same bits (checked on 200 000 random pairs).
    """
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _rotation(quaternion) -> np.ndarray:
    return np.array(pybullet.getMatrixFromQuaternion(quaternion)).reshape(3, 3)


class VehicleSimulator:
    """One simulated run of the vehicle in a scenario.

    :param vehicle: the validated vehicle description (the URDF is generated from it, after
        the profile's ``link_com_m`` changes; :attr:`vehicle` is the description simulated).
    :param config: physics/friction/sensor profile (:func:`load_sim_config`).
    :param scenario: terrain, start pose and end conditions (:func:`load_scenario`).
    :param seed: seed of the sensor noise and of the physical perturbations
        (:mod:`chugo_vehicle.sim.perturbation`; two independent streams).
    :param gui: open a PyBullet window (falls back to headless when no display exists;
        :attr:`gui` tells which).
    """

    def __init__(self, vehicle: VehicleDescription, config: SimConfig, scenario: Scenario,
                 seed: int = 0, gui: bool = False):
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ChugoError(f'seed must be a non-negative integer, got {seed!r}')
        vehicle = config.apply_to(vehicle)     # a profile may move centres of mass
        self.vehicle = vehicle
        self.config = config
        self.seed = int(seed)
        #: What the seed drew (config/sim.yaml ``perturbation``); :attr:`scenario` and
        #: :attr:`friction` are the perturbed ones, :attr:`config` the nominal profile.
        self.perturbation = draw_perturbation(config.perturbation, self.seed)
        perturbed, scenario = self.perturbation.apply(config, scenario)
        self.scenario = scenario
        self.friction = perturbed.friction
        self.wheel_names = vehicle.wheel_names
        self.analog_names = SensorModel.names
        self.torque_limit_nm = vehicle.motor.torque_limit_nm
        self.urdf = vehicle_urdf(vehicle, config.wheel_model)
        self.gui = bool(gui and os.environ.get('DISPLAY'))
        with _stdout_silenced():
            self._client = bullet_client.BulletClient(
                connection_mode=pybullet.GUI if self.gui else pybullet.DIRECT)
        self._closed = False
        self._sensors = SensorModel(config.sensors, np.random.default_rng(self.seed))
        self._n = len(vehicle.wheels)
        self._torque = np.zeros(self._n)
        self._step = 0
        self._setup_world()
        self._group_members = [np.array([w.group == g for w in vehicle.wheels])
                               for g in GROUPS]
        self._alpha = np.zeros(3)
        self._airborne_s = np.zeros(3)
        self._stalled_s = 0.0
        self._chassis_s = 0.0
        self._best_progress = (-math.inf, 0.0)    # (progress [m], when [s])
        self._status = ScenarioStatus(RunState.RUNNING)
        self._start_xy = np.array(scenario.start_xy_m)
        self._sample = self._measure()

    # ------------------------------------------------------------------ setup
    def _setup_world(self):
        p, cfg = self._client, self.config
        p.resetSimulation()
        p.setPhysicsEngineParameter(fixedTimeStep=1.0 / cfg.physics_rate_hz,
                                    numSolverIterations=cfg.solver_iterations,
                                    numSubSteps=0, enableConeFriction=0,
                                    deterministicOverlappingPairs=1)
        p.setGravity(0.0, 0.0, -cfg.gravity_mps2)
        self._terrain = build_terrain(p, self.scenario.terrain, cfg.ground_mu)
        with tempfile.TemporaryDirectory(prefix='chugo_urdf_') as tmp:
            path = Path(tmp) / 'vehicle.urdf'
            path.write_text(self.urdf, encoding='utf-8')
            self._body = p.loadURDF(str(path), flags=p.URDF_USE_INERTIA_FROM_FILE |
                                    p.URDF_USE_IMPLICIT_CYLINDER)
        body = self._body
        index = {p.getJointInfo(body, j)[1].decode(): j for j in range(p.getNumJoints(body))}
        self._wheel_joints = [index[name] for name in self.wheel_names]
        self._joint_1 = index[self.vehicle.pitch_joint.name]
        self._joint_2 = index[self.vehicle.roll_joint.name]
        self._front_link = next(j for j in range(p.getNumJoints(body))
                                if p.getJointInfo(body, j)[12].decode() == 'front_link')
        self._signs = np.array([w.sign for w in self.vehicle.wheels], dtype=float)
        all_joints = list(range(p.getNumJoints(body)))
        p.setJointMotorControlArray(body, all_joints, p.VELOCITY_CONTROL,
                                    targetVelocities=[0.0] * len(all_joints),
                                    forces=[0.0] * len(all_joints))
        for link in [-1] + all_joints:
            p.changeDynamics(body, link, linearDamping=0.0, angularDamping=0.0,
                             jointDamping=0.0, lateralFriction=cfg.body_mu, restitution=0.0)
        self._wheel_friction = StaticKineticFriction(self.friction, self._n)
        self._wheel_index = {link: i for i, link in enumerate(self._wheel_joints)}
        self._wheel_mu = self._wheel_friction.mu
        for link in self._wheel_joints:
            p.changeDynamics(body, link, lateralFriction=self.friction.mu_static,
                             anisotropicFriction=self._anisotropy(self.friction.mu_static),
                             rollingFriction=0.0, spinningFriction=0.0,
                             contactStiffness=cfg.contact_stiffness_n_per_m,
                             contactDamping=cfg.contact_damping_n_s_per_m)
        for j in range(p.getNumJoints(body)):
            if p.getJointInfo(body, j)[12].decode().endswith('_guard'):
                p.changeDynamics(body, j, lateralFriction=0.0,
                                 contactStiffness=cfg.contact_stiffness_n_per_m,
                                 contactDamping=cfg.contact_damping_n_s_per_m)
        # The base's reported pose is its centre-of-mass frame; keep the offset to base_link.
        self._base_inertial = np.array(p.getDynamicsInfo(body, -1)[3])
        yaw = self.scenario.start_yaw_rad
        x, y = self.scenario.start_xy_m
        quat = p.getQuaternionFromEuler([0.0, 0.0, yaw])
        com = np.array([x, y, self.vehicle.wheel_radius_m]) + \
            _rotation(quat) @ self._base_inertial
        p.resetBasePositionAndOrientation(body, com.tolist(), quat)
        for _ in range(int(round(cfg.settle_s * cfg.physics_rate_hz))):
            self._physics_step()

    def _physics_step(self):
        p, body = self._client, self._body
        self._update_friction()
        p.setJointMotorControlArray(body, self._wheel_joints, p.TORQUE_CONTROL,
                                    forces=self._torque.tolist())
        p.stepSimulation()

    def _update_friction(self):
        """Set each wheel's μ for the next step from its contact slip (static / kinetic)."""
        p, body = self._client, self._body
        links = p.getLinkStates(body, self._wheel_joints, computeLinkVelocity=1)
        axles = axle_directions(links)
        contacts = [c for c in p.getContactPoints(bodyA=body) if c[2] != body]
        slip, contact = contact_slip_speeds(contacts, self._wheel_index, links, axles)
        mu = self._wheel_friction.update(slip, contact)
        for i in np.flatnonzero(mu != self._wheel_mu):     # only the contacts that switched
            p.changeDynamics(body, self._wheel_joints[i], lateralFriction=float(mu[i]),
                             anisotropicFriction=self._anisotropy(float(mu[i])))
        self._wheel_mu = mu

    def _anisotropy(self, mu: float) -> list:
        """Return a wheel's anisotropic friction factors for tread coefficient ``mu``.

        Bullet scales the friction along the wheel link's local y (its axle) by the middle
        factor: ``roller_resistance / (μ · ground_mu)`` makes the force along the axle
        bounded by ``roller_resistance · N`` whatever the tread's stick/slide state, so the
        rollers' resistance does not switch with μs/μk (0: ideal free rollers).
        """
        axial = self.config.roller_resistance / (mu * self.config.ground_mu)
        return [1.0, min(axial, 1.0), 1.0]

    @property
    def wheel_sliding(self) -> np.ndarray:
        """Return which wheel contacts slide (kinetic friction) in the current step."""
        return self._wheel_friction.sliding.copy()

    @property
    def wheel_mu(self) -> np.ndarray:
        """Return each wheel's current Coulomb coefficient (μs sticking, μk sliding)."""
        return self._wheel_mu.copy()

    # ------------------------------------------------------------------ public API
    @property
    def control_period_s(self) -> float:
        """Return the control period [s]."""
        return self.config.control_period_ns * 1e-9

    @property
    def step_count(self) -> int:
        """Return the number of control periods simulated since t = 0."""
        return self._step

    @property
    def t_s(self) -> float:
        """Return the simulated time [s] of the latest sample."""
        return self._sample.t_s

    @property
    def status(self) -> ScenarioStatus:
        """Return the scenario status as of the latest sample."""
        return self._status

    @property
    def torques_nm(self) -> np.ndarray:
        """Return a copy of the torques held for the next period [N·m]."""
        return self._torque.copy()

    def sample(self) -> SimSample:
        """Return the latest sample, at :attr:`t_s` (cheap: no new noise is drawn)."""
        return self._sample

    def apply_torques(self, torques) -> np.ndarray:
        """Set the wheel torques [N·m] held from now on; return them after clamping.

        Values beyond the motor limit are clamped to ±``torque_limit_nm``.

        :raises ChugoError: for a wrong length or a non-finite value (nothing is applied).
        """
        tau = np.asarray(torques, dtype=float) if not isinstance(torques, np.ndarray) \
            else torques.astype(float)
        if tau.shape != (self._n,):
            raise ChugoError(f'expected {self._n} wheel torques, got shape {tau.shape}')
        if not np.all(np.isfinite(tau)):
            raise ChugoError(f'non-finite wheel torque in {tau.tolist()}')
        self._torque = np.clip(tau, -self.torque_limit_nm, self.torque_limit_nm)
        return self._torque.copy()

    def step(self) -> SimSample:
        """Advance one control period with the held torques; return the new sample.

        :raises ChugoError: if the simulator was closed.
        """
        if self._closed:
            raise ChugoError('the simulator is closed')
        for _ in range(self.config.substeps):
            self._physics_step()
        self._step += 1
        self._sample = self._measure()
        return self._sample

    def close(self):
        """Disconnect the physics client (idempotent)."""
        if not self._closed:
            self._closed = True
            try:
                self._client.disconnect()
            except pybullet.error:
                pass

    def __enter__(self) -> 'VehicleSimulator':
        """Return self (closed on exit)."""
        return self

    def __exit__(self, *exc):
        """Close the simulator."""
        self.close()

    def __del__(self):
        """Close the physics client if the owner forgot."""
        try:
            self.close()
        except Exception:   # interpreter shutdown: nothing left to release
            pass

    # ------------------------------------------------------------------ measurement
    def _measure(self) -> SimSample:
        p, body = self._client, self._body
        states = p.getJointStates(body, self._wheel_joints + [self._joint_1, self._joint_2])
        wheel_pos = np.array([s[0] for s in states[:self._n]])
        wheel_vel = np.array([s[1] for s in states[:self._n]])
        theta_a, roll_2 = states[self._n][0], states[self._n + 1][0]
        com, quat = p.getBasePositionAndOrientation(body)
        lin, ang = p.getBaseVelocity(body)
        rot = _rotation(quat)
        offset = rot @ self._base_inertial
        base_pos = np.array(com) - offset
        ang = np.array(ang)
        base_vel = np.array(lin) + _cross(ang, -offset)
        roll, pitch, yaw = p.getEulerFromQuaternion(quat)
        heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        links = p.getLinkStates(body, self._wheel_joints, computeLinkVelocity=1)
        axle_pos = np.array([s[4] for s in links])
        axle_vel = np.array([s[6] for s in links])
        normal_force = np.zeros(self._n)
        normals = np.zeros((self._n, 3))
        for i, link in enumerate(self._wheel_joints):
            for c in p.getContactPoints(bodyA=body, linkIndexA=link):
                if c[2] == body:
                    continue
                normal_force[i] += c[9]
                normals[i] += c[9] * np.array(c[7])
        contact = normal_force > 0.0
        angles = np.zeros(self._n)
        speed = np.zeros(self._n)
        for i, link in enumerate(self._wheel_joints):
            n = normals[i] / np.linalg.norm(normals[i]) if contact[i] else np.array([0, 0, 1.])
            if contact[i]:
                angles[i] = self._elevation(n, heading)
            axle = _rotation(links[i][5])[:, 1]
            drive = self._signs[i] * _cross(axle, n)
            norm = np.linalg.norm(drive)
            speed[i] = float(axle_vel[i] @ drive / norm) if norm > 1e-9 else 0.0
        for g, members in enumerate(self._group_members):
            total = normals[members].sum(axis=0)
            if np.linalg.norm(total) > 0.0:
                self._alpha[g] = self._elevation(total / np.linalg.norm(total), heading)
        body_force = np.zeros(2)
        for k, link in enumerate((-1, self._front_link)):
            body_force[k] = sum(c[9] for c in p.getContactPoints(bodyA=body, linkIndexA=link)
                                if c[2] != body)
        truth = GroundTruth(
            base_position_m=base_pos, base_orientation_xyzw=np.array(quat),
            base_linear_velocity_mps=base_vel, base_angular_velocity_radps=ang,
            axle_position_m=axle_pos, axle_velocity_mps=axle_vel, axle_speed_mps=speed,
            contact=contact, normal_force_n=normal_force, contact_angle_rad=angles,
            body_contact_force_n=body_force, theta_a=float(theta_a), theta_b=float(-pitch),
            roll_joint_2=float(roll_2), pitch_rep103=float(pitch), roll_rep103=float(roll),
            yaw_rad=float(yaw), alpha=self._alpha.copy())
        analog = self._sensors.read(theta_a, roll_2, pitch, roll)
        sample = SimSample(step=self._step, stamp_ns=self._step * self.config.control_period_ns,
                           wheel_position_rad=wheel_pos, wheel_velocity_radps=wheel_vel,
                           wheel_effort_nm=self._torque.copy(), analog_v=analog, truth=truth)
        if self._step > 0 and not self._status.ended:
            self._status = self._judge(sample)
        return sample

    @staticmethod
    def _elevation(normal: np.ndarray, heading: np.ndarray) -> float:
        """Return the ground tangent's elevation ahead for a contact normal, in [−π/2, π/2]."""
        alpha = math.atan2(-float(normal @ heading), float(normal[2]))
        return max(-math.pi / 2, min(math.pi / 2, alpha))

    def _judge(self, sample: SimSample) -> ScenarioStatus:
        end, terrain, truth = self.scenario.end, self.scenario.terrain, sample.truth
        t, dt = sample.t_s, self.control_period_s
        groups_x = [truth.axle_position_m[m, 0].mean() for m in self._group_members]
        groups_z = [truth.axle_position_m[m, 2].mean() for m in self._group_members]
        if terrain.kind == 'flat':
            progress = float(np.linalg.norm(truth.base_position_m[:2] - self._start_xy))
            done = progress >= end.goal_distance_m
        else:
            progress = float(min(groups_x) - terrain.start_x_m)
            goal_x = terrain.top_x_m + end.success_margin_m
            top_z = terrain.height_m + self.vehicle.wheel_radius_m - 0.03
            done = all(x >= goal_x and z >= top_z and
                       ground_height_m(terrain, x) == terrain.height_m
                       for x, z in zip(groups_x, groups_z))
        status = ScenarioStatus(RunState.RUNNING, '', t, progress)
        if done:
            return ScenarioStatus(RunState.SUCCESS, '', t, progress)
        if abs(truth.roll_rep103) > end.tip_angle_rad or \
                abs(truth.pitch_rep103) > end.tip_angle_rad:
            return ScenarioStatus(RunState.FAILURE, 'tipped over', t, progress)
        yaw_error = math.remainder(truth.yaw_rad - self.scenario.start_yaw_rad, 2 * math.pi)
        if self.scenario.command[2] == 0.0 and abs(yaw_error) > end.max_yaw_error_rad:
            return ScenarioStatus(RunState.FAILURE, f'turned away ({yaw_error:+.2f} rad)', t,
                                  progress)
        if self.scenario.command[1] == 0.0 and end.max_lateral_error_m > 0.0:
            yaw0 = self.scenario.start_yaw_rad
            offset = truth.base_position_m[:2] - self._start_xy
            lateral = float(-math.sin(yaw0) * offset[0] + math.cos(yaw0) * offset[1])
            if abs(lateral) > end.max_lateral_error_m:
                return ScenarioStatus(RunState.FAILURE, f'left the line ({lateral:+.2f} m)', t,
                                      progress)
        for g, members in enumerate(self._group_members):
            airborne = not truth.contact[members].any()
            self._airborne_s[g] = self._airborne_s[g] + dt if airborne else 0.0
            if t > end.grace_s and self._airborne_s[g] >= end.no_contact_time_s:
                return ScenarioStatus(RunState.FAILURE, f'{GROUPS[g]} wheels without ground '
                                      f'contact for {self._airborne_s[g]:.1f} s', t, progress)
        # A climb is the wheels' work: the chassis resting on the terrain (high-centred on
        # an edge) ends the run, whatever the wheels do afterwards.
        if end.chassis_force_n > 0.0:
            loaded = float(np.max(truth.body_contact_force_n)) > end.chassis_force_n
            self._chassis_s = self._chassis_s + dt if loaded else 0.0
            if self._chassis_s >= end.chassis_time_s:
                return ScenarioStatus(RunState.FAILURE, 'chassis on the terrain '
                                      f'({float(np.max(truth.body_contact_force_n)):.0f} N)',
                                      t, progress)
        if progress > self._best_progress[0] + end.progress_step_m:
            self._best_progress = (progress, t)
        if end.no_progress_time_s > 0.0 and t - self._best_progress[1] >= end.no_progress_time_s:
            return ScenarioStatus(RunState.FAILURE, 'no progress for '
                                  f'{end.no_progress_time_s:.0f} s at progress {progress:.3f} m',
                                  t, progress)
        moving = float(np.linalg.norm(truth.base_linear_velocity_mps[:2])) + \
            0.3 * abs(float(truth.base_angular_velocity_radps[2]))
        self._stalled_s = self._stalled_s + dt if moving < end.stall_speed_mps else 0.0
        if end.stall_time_s > 0.0 and t > end.grace_s and self._stalled_s >= end.stall_time_s:
            return ScenarioStatus(RunState.FAILURE, f'stalled for {self._stalled_s:.1f} s '
                                  f'at progress {progress:.3f} m', t, progress)
        if t >= end.timeout_s:
            return ScenarioStatus(RunState.TIMEOUT, '', t, progress)
        return status
