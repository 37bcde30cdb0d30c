"""The four control nodes' per-sample logic around the core classes, without ROS.

Each stage does what its node does with one message: the same input checks (a sample the
node drops is dropped here), the same core calls in the same order, the same float64 values
(stamps in seconds as the nodes compute them). :mod:`chugo_vehicle.eval.pipeline` chains them
in the lockstep graph's order; ``test/test_episode_engines.py`` checks the result against the
graph bit for bit. A change to a node's logic belongs in its stage too.
"""
from __future__ import annotations

from collections import deque
import math

import numpy as np

from chugo_vehicle.core.allocation import allocate_traction, matched_configuration, \
    TorqueAllocator
from chugo_vehicle.core.commands import command_in_effect, heading_hold_rate, limit_twist
from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.estimator import ConfigurationEstimator
from chugo_vehicle.core.kinematics import BodyConfiguration, Kinematics, ReferenceModel
from chugo_vehicle.core.loads import LoadModel
from chugo_vehicle.core.odometry import ConfigurationOdometry
from chugo_vehicle.core.params import CHANNELS
from chugo_vehicle.core.pid import ControlStep, WheelPid
from chugo_vehicle.core.sensors import AngleFilter
from chugo_vehicle.core.stamps import StampGuard, Verdict
from chugo_vehicle.core.vehicle import VehicleDescription

#: reference_generator's queue of stamped commands.
CMD_QUEUE = 50


def stamp_s(stamp_ns: int) -> float:
    """Return a stamp in seconds exactly as the nodes compute it (``sec + nanosec·1e-9``)."""
    return stamp_ns // 1_000_000_000 + (stamp_ns % 1_000_000_000) * 1e-9


class BridgeStage:
    """sensor_bridge: volts → (joint_1, joint_2, pitch, roll) as (angle, rate) pairs."""

    OUTPUTS = {'pot_joint_1': 'joint_1', 'pot_joint_2': 'joint_2', 'tilt_1': 'pitch',
               'tilt_2': 'roll'}

    def __init__(self, settings):
        self.settings = settings
        self._filters = {ch: AngleFilter(settings.filter_time_constant_s, settings.max_gap_s)
                         for ch in CHANNELS}
        self._stamps = StampGuard()
        self.dropped = 0

    def update(self, t: float, volts) -> dict | None:
        """Return {output: (angle, rate)} for one reading, or None if the node drops it."""
        try:
            if not all(math.isfinite(v) for v in volts):
                raise ChugoError('non-finite position')
            angles = {ch: self.settings.channels[ch].to_angle(float(v))
                      for ch, v in zip(CHANNELS, volts)}
            verdict = self._stamps.check(t)
            if verdict in (Verdict.INVALID, Verdict.DROP):
                raise ChugoError(self._stamps.reason)
        except ChugoError:
            self.dropped += 1
            return None
        if verdict is Verdict.RESTART:
            for f in self._filters.values():
                f.reset()
        return {self.OUTPUTS[ch]: self._filters[ch].update(t, a) for ch, a in angles.items()}


class EstimatorStage:
    """body_estimator: joints + tilt + wheel speeds → the configuration values (or None)."""

    def __init__(self, vehicle: VehicleDescription, settings):
        self.vehicle = vehicle
        self.settings = settings
        self.estimator = ConfigurationEstimator(vehicle, settings.estimator)
        self.odometry = ConfigurationOdometry(vehicle)
        self.kinematics = self.odometry.kinematics
        self._last_t = None
        self._stamps = {k: StampGuard() for k in ('passive_joint_states', 'body_tilt',
                                                  'wheel_states')}
        self.dropped = 0

    def _accept(self, stream: str, t: float) -> bool:
        verdict = self._stamps[stream].check(t)
        if verdict in (Verdict.INVALID, Verdict.DROP):
            return False
        if verdict is Verdict.RESTART and stream == 'wheel_states':
            self._last_t = None
            self.estimator.reset()
            self.odometry.reset()
        return True

    def update(self, t: float, bridged: dict | None, omega: np.ndarray) -> np.ndarray | None:
        """Return θa, θb, α_rear, α_middle, α_front at ``t``, or None if nothing is published.

        The node's three inputs (joints, tilt, wheels) carry the same stamp here; each is
        checked, and stamp-guarded, as its own subscription is; all three make a sample.
        """
        ok = {}
        if bridged is not None:
            theta_a = float(bridged['joint_1'][0])
            limit = self.vehicle.pitch_joint
            pitch, roll = float(bridged['pitch'][0]), float(bridged['roll'][0])
            ok['joints'] = limit.lower_rad - 0.2 <= theta_a <= limit.upper_rad + 0.2 and \
                self._accept('passive_joint_states', t)
            ok['tilt'] = math.isfinite(pitch) and math.isfinite(roll) and \
                abs(roll) <= math.pi / 2 and abs(pitch) <= math.pi / 2 and \
                self._accept('body_tilt', t)
        ok['wheels'] = bool(np.isfinite(omega).all()) and \
            np.max(np.abs(omega)) <= self.settings.max_wheel_speed_radps and \
            self._accept('wheel_states', t)
        if bridged is None or not all(ok.values()):
            self.dropped += 1
            return None
        if self._last_t is not None and t <= self._last_t:
            return None                       # superseded
        self._last_t = t
        theta_b = -pitch                      # θb = −pitch (REP-103)
        try:
            q = self.estimator.update(t, theta_a, theta_b, omega).q
            self.kinematics.inverse(q)        # the node's singularity flag (may raise)
            self.odometry.update(t, omega, q)
        except ChugoError:
            self.dropped += 1
            return None
        return q.as_array()


class ReferenceStage:
    """reference_generator with stamped cmd_vel: command in effect → limit → K(q)·Ẋ."""

    def __init__(self, vehicle: VehicleDescription, settings):
        self.settings = settings
        self.model = settings.model
        self.kinematics = Kinematics(vehicle, min_cos=settings.min_cos,
                                     alpha_max_rad=settings.alpha_max_rad)
        self._stamped = deque(maxlen=CMD_QUEUE)   # (stamp [s] or None, receipt [s], twist)
        self._last_twist = None
        self._last_t = None
        self._stamps = StampGuard()
        self.dropped = 0
        self.timeouts = 0

    @property
    def oracle(self) -> bool:
        """Return True if the references follow the simulator's ground truth."""
        return self.model is ReferenceModel.ORACLE

    def command(self, stamp: float, receipt_s: float, linear, angular) -> None:
        """Take one TwistStamped (``stamp`` 0 = unstamped) received at node time ``receipt_s``."""
        twist = np.array([linear[0], linear[1], angular[2]], dtype=float)
        rest = (linear[2], angular[0], angular[1])
        s = self.settings
        if not (np.all(np.isfinite(twist)) and all(math.isfinite(v) for v in rest)) or \
                np.max(np.abs(twist[:2])) > s.cmd_linear_max_mps or \
                abs(twist[2]) > s.cmd_angular_max_radps:
            self.dropped += 1
            return
        self._stamped.append((stamp if stamp > 0.0 else None, receipt_s, twist))

    def update(self, t: float, values: np.ndarray | None, now_s: float) -> np.ndarray | None:
        """Return ω_ref for the configuration sample at ``t`` (None: nothing published)."""
        if values is None:
            return None
        if not np.isfinite(values).all() or np.max(np.abs(values)) > math.pi:
            self.dropped += 1
            return None
        q = BodyConfiguration.from_sequence(values)
        verdict = self._stamps.check(t)
        if verdict in (Verdict.INVALID, Verdict.DROP):
            self.dropped += 1
            return None
        if verdict is Verdict.RESTART:
            self._last_t = None
            self._last_twist = None
        first = self._last_t is None
        dt = 0.0 if first else t - self._last_t
        self._last_t = t
        s = self.settings
        twist = np.zeros(3)
        command = command_in_effect(self._stamped, t, first, now_s)
        if command is not None:
            if command[0] > s.cmd_vel_timeout_s:
                self.timeouts += 1
            else:
                twist = command[1]
        twist = limit_twist(twist, self._last_twist, dt, s)
        self._last_twist = twist
        try:
            omega, _ = self.kinematics.wheel_references(twist, q, self.model)
        except ChugoError:
            self.dropped += 1
            return None
        return omega


class ControllerStage:
    """traction_controller: the previous sample's reference + ω → PID torques, common c.

    With ``allocation: load`` (the ``traction`` mode) the PID's raw torques go through the
    :class:`TorqueAllocator` inside ``traction_mu``·N̂, N̂ from the configuration stamp-matched
    like the reference (:func:`matched_configuration`); eq. (19) last; the node's fallbacks
    (no fresh configuration, infeasible) are counted. Stale references with a reference used
    before: the node's ramp to rest. The step itself is the node's :class:`ControlStep`.
    """

    def __init__(self, vehicle: VehicleDescription, settings):
        self.settings = settings
        self.n = len(vehicle.wheel_names)
        self.pid = WheelPid(self.n, settings.gains)
        self.control = ControlStep(self.pid, settings)
        self.loads = LoadModel(vehicle)
        self.allocator = TorqueAllocator(vehicle, settings.traction_mu)
        self._refs = deque(maxlen=32)          # (stamp [s], ω_ref (n,))
        self._configs = deque(maxlen=32)       # (stamp [s], BodyConfiguration)
        self._wheel_stamps = StampGuard()
        self._ref_stamps = StampGuard()
        self._config_stamps = StampGuard()
        self._restart()
        self.reference_timeouts = 0
        self.saturated_cycles = 0
        self.fallbacks = {'allocation_no_configuration': 0, 'allocation_infeasible': 0}

    def _restart(self) -> None:
        self._refs.clear()
        self._ref_stamps.reset()
        self._configs.clear()
        self._config_stamps.reset()
        self.control.reset()

    def _valid(self, values: np.ndarray) -> bool:
        return bool(np.isfinite(values).all()) and \
            float(np.max(np.abs(values))) <= self.settings.max_wheel_speed_radps

    def reference(self, t: float, omega_ref: np.ndarray | None) -> None:
        """Store the reference stamped ``t`` (None: none was published)."""
        if omega_ref is None or not self._valid(omega_ref):
            return
        verdict = self._ref_stamps.check(t)
        if verdict in (Verdict.INVALID, Verdict.DROP):
            return
        if verdict is Verdict.RESTART:
            self._refs.clear()
        self._refs.append((t, np.asarray(omega_ref, dtype=float)))

    def configuration(self, t: float, values: np.ndarray | None) -> None:
        """Store the body configuration stamped ``t`` (None: none was published)."""
        if values is None or not np.isfinite(values).all() or \
                float(np.max(np.abs(values))) > math.pi:
            return
        verdict = self._config_stamps.check(t)
        if verdict in (Verdict.INVALID, Verdict.DROP):
            return
        if verdict is Verdict.RESTART:
            self._configs.clear()
        self._configs.append((t, BodyConfiguration.from_sequence(values)))

    def _allocate(self, t: float, raw: np.ndarray, torque: np.ndarray, c: float):
        q = matched_configuration(self._configs, t, self.settings.configuration_timeout_s)
        if q is None:
            self.fallbacks['allocation_no_configuration'] += 1
            return torque, c
        estimate = self.loads.estimate(q)
        result = allocate_traction(self.allocator, self.pid, raw, estimate.wheel_n,
                                   estimate.wheel_alpha, self.settings.gains.torque_max_nm,
                                   self.settings.integral_sharing)
        if not result.feasible:
            self.fallbacks['allocation_infeasible'] += 1
        return result.torque_nm, result.c

    def answer(self, t: float, omega: np.ndarray) -> np.ndarray | None:
        """Return the torques answering the wheel sample at ``t`` (None: sample dropped)."""
        if not self._valid(omega):
            return None
        verdict = self._wheel_stamps.check(t)
        if verdict in (Verdict.INVALID, Verdict.DROP):
            return None
        if verdict is Verdict.RESTART:
            self._restart()
        s = self.settings
        ref = next(((rt, v) for rt, v in reversed(self._refs) if rt < t), None)
        stale = ref is None or t - ref[0] > s.reference_timeout_s
        if stale:
            self.reference_timeouts += 1
        allocate = (lambda raw, torque, c: self._allocate(t, raw, torque, c)) \
            if s.allocation == 'load' else None
        out = self.control.step(t, None if stale else ref[1], omega, allocate)
        torque, c = out.torque_nm, out.c
        if c < 1.0:
            self.saturated_cycles += 1
        return torque


class Driver:
    """``chugo run``'s driver: the scenario's twist, heading hold from ``sim/odom``."""

    def __init__(self, command, heading_gain: float, period_ns: int):
        self.linear = [float(command[0]), float(command[1]), 0.0]
        self.angular = [0.0, 0.0, float(command[2])]
        self.heading_gain = heading_gain if command[2] == 0.0 else 0.0
        self.period_ns = period_ns
        self._yaw0 = None
        self._last_ns = None

    def on_odom(self, stamp_ns: int, quaternion) -> bool:
        """Take one sim/odom sample; return True if a command stamped with it goes out."""
        x, y, z, w = quaternion
        yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        if self._yaw0 is None:
            self._yaw0 = yaw
        previous, self._last_ns = self._last_ns, stamp_ns
        if previous is None or stamp_ns // self.period_ns <= previous // self.period_ns:
            return False
        if self.heading_gain > 0.0:
            self.angular[2] = heading_hold_rate(self._yaw0, yaw, self.heading_gain)
        return True
