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

from chugo_vehicle.core.commands import limit_twist
from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.estimator import ConfigurationEstimator, ConfigurationOdometry
from chugo_vehicle.core.kinematics import BodyConfiguration, Kinematics, ReferenceModel
from chugo_vehicle.core.params import CHANNELS
from chugo_vehicle.core.pid import WheelPid
from chugo_vehicle.core.sensors import AngleFilter
from chugo_vehicle.core.vehicle import VehicleDescription

#: body_estimator: a stamp this far ahead of the newest accepted one is dropped [s].
MAX_STAMP_JUMP_S = 5.0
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
        self._last_stamp = None
        self.dropped = 0

    def update(self, t: float, volts) -> dict | None:
        """Return {output: (angle, rate)} for one reading, or None if the node drops it."""
        try:
            if not all(math.isfinite(v) for v in volts):
                raise ChugoError('non-finite position')
            if t < 0.0:
                raise ChugoError('negative header stamp')
            if self._last_stamp is not None and t < self._last_stamp:
                raise ChugoError('stamp goes backwards')
            angles = {ch: self.settings.channels[ch].to_angle(float(v))
                      for ch, v in zip(CHANNELS, volts)}
        except ChugoError:
            self.dropped += 1
            return None
        self._last_stamp = t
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
        self.dropped = 0

    def _stamp_ok(self, t: float) -> bool:
        return math.isfinite(t) and t >= 0.0 and not (
            self._last_t is not None and t > self._last_t + MAX_STAMP_JUMP_S)

    def update(self, t: float, bridged: dict | None, omega: np.ndarray) -> np.ndarray | None:
        """Return θa, θb, α_rear, α_middle, α_front at ``t``, or None if nothing is published."""
        if bridged is None or not self._stamp_ok(t):
            self.dropped += 1
            return None
        theta_a = float(bridged['joint_1'][0])
        limit = self.vehicle.pitch_joint
        pitch, roll = float(bridged['pitch'][0]), float(bridged['roll'][0])
        if not limit.lower_rad - 0.2 <= theta_a <= limit.upper_rad + 0.2 or \
                not (math.isfinite(pitch) and math.isfinite(roll)) or \
                abs(roll) > math.pi / 2 or abs(pitch) > math.pi / 2 or \
                not np.isfinite(omega).all() or \
                np.max(np.abs(omega)) > self.settings.max_wheel_speed_radps:
            self.dropped += 1
            return None
        if self._last_t is not None and t <= self._last_t and t > self._last_t - 1.0:
            return None                       # done already
        if self._last_t is not None and t < self._last_t - 1.0:
            self.estimator.reset()
            self.odometry.reset()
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
        self.kinematics = Kinematics(vehicle, min_cos=settings.min_cos)
        self._stamped = deque(maxlen=CMD_QUEUE)   # (stamp [s] or None, receipt [s], twist)
        self._last_twist = None
        self._last_t = None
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

    def _in_effect(self, t: float, first: bool, now_s: float):
        chosen = None
        for index, (stamp, _, _) in enumerate(self._stamped):
            if stamp is None or stamp < t or (first and stamp <= t):
                chosen = index
        if chosen is None:
            return None
        for _ in range(chosen):
            self._stamped.popleft()
        stamp, receipt, twist = self._stamped[0]
        return (t - stamp if stamp is not None else now_s - receipt), twist

    def update(self, t: float, values: np.ndarray | None, now_s: float) -> np.ndarray | None:
        """Return ω_ref for the configuration sample at ``t`` (None: nothing published)."""
        if values is None:
            return None
        if t < 0.0 or not np.isfinite(values).all() or np.max(np.abs(values)) > math.pi:
            self.dropped += 1
            return None
        q = BodyConfiguration.from_sequence(values)
        if self._last_t is not None and t <= self._last_t and t > self._last_t - 1.0:
            self.dropped += 1
            return None
        first = self._last_t is None
        dt = 0.0 if first else t - self._last_t
        self._last_t = t
        s = self.settings
        twist = np.zeros(3)
        command = self._in_effect(t, first, now_s)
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
    """traction_controller: the previous sample's reference + ω → PID torques, common c."""

    def __init__(self, n: int, settings):
        self.settings = settings
        self.n = n
        self.pid = WheelPid(n, settings.gains)
        self._refs = deque(maxlen=32)
        self._prev_sample_t = None
        self._last_answer_t = None
        self.reference_timeouts = 0
        self.saturated_cycles = 0

    def _valid(self, t: float, values: np.ndarray, last_t) -> bool:
        return math.isfinite(t) and t >= 0.0 and \
            not (last_t is not None and t > last_t + MAX_STAMP_JUMP_S) and \
            bool(np.isfinite(values).all()) and \
            float(np.max(np.abs(values))) <= self.settings.max_wheel_speed_radps

    def reference(self, t: float, omega_ref: np.ndarray | None) -> None:
        """Store the reference stamped ``t`` (None: none was published)."""
        if omega_ref is None:
            return
        last = self._refs[-1][0] if self._refs else None
        if not self._valid(t, omega_ref, last):
            return
        if last is not None and t <= last:
            if t < last - 1.0:
                self._refs.clear()
            else:
                return
        self._refs.append((t, np.asarray(omega_ref, dtype=float)))

    def answer(self, t: float, omega: np.ndarray) -> np.ndarray | None:
        """Return the torques answering the wheel sample at ``t`` (None: sample dropped)."""
        if not self._valid(t, omega, self._prev_sample_t):
            return None
        if self._prev_sample_t is not None and t <= self._prev_sample_t:
            if t < self._prev_sample_t - 1.0:
                self._refs.clear()
                self._prev_sample_t = None
                self._last_answer_t = None
                self.pid.reset()
            else:
                return None
        self._prev_sample_t = t
        s = self.settings
        ref = next(((rt, v) for rt, v in reversed(self._refs) if rt < t), None)
        if ref is None or t - ref[0] > s.reference_timeout_s:
            self.pid.reset()
            self._last_answer_t = None
            self.reference_timeouts += 1
            return np.zeros(self.n)
        dt = s.control_period_s if self._last_answer_t is None else t - self._last_answer_t
        if not 0.0 < dt <= 10.0 * s.control_period_s:
            self.pid.reset()
            dt = s.control_period_s
        try:
            result = self.pid.update(ref[1], omega, dt)
            torque, c = result.torque_nm, result.c
        except ChugoError:
            torque, c = np.zeros(self.n), 1.0
            self.pid.reset()
        self._last_answer_t = t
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
            error = math.remainder(self._yaw0 - yaw, 2.0 * math.pi)
            self.angular[2] = max(-1.0, min(1.0, self.heading_gain * error))
        return True
