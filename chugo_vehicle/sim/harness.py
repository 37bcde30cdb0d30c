"""A ROS-free closed loop around :class:`VehicleSimulator` for tests and benchmarks.

References come from the kinematics core (eq. 15, ``Kinematics.wheel_references``) with the
simulator's *true* configuration; each wheel runs a PI torque loop (eq. 17 without the D
term) and all torques share one saturation factor ``c = min(τmax / |τi|)`` (eqs. 18–19), so
the direction of travel is kept when a motor saturates. The integral is frozen while c < 1.
A driver's heading hold (true yaw back to the start heading) is added to θ̇ for straight runs:
a vehicle wedged against a step otherwise yaws away on the smallest asymmetry.
This is a stand-in for the control nodes, not the project's controller.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np

from chugo_vehicle.core.kinematics import FLAT, Kinematics, ReferenceModel
from chugo_vehicle.sim.simulator import RunState, SimSample, VehicleSimulator


@dataclass(frozen=True)
class TrackerGains:
    """PI gains per wheel."""

    kp_nm_s_per_rad: float = 0.3
    ki_nm_per_rad: float = 3.0
    heading_gain_per_s: float = 2.0    # driver's heading hold: θ̇ += k·(ψ_start − ψ); 0 = off


class ReferenceTracker:
    """Wheel references from the true configuration, PI torques with common saturation."""

    def __init__(self, sim: VehicleSimulator, model: ReferenceModel = ReferenceModel.PROPOSED,
                 twist=None, gains: TrackerGains = TrackerGains()):
        self.kinematics = Kinematics(sim.vehicle)
        self.model = model
        self.twist = np.array(sim.scenario.command if twist is None else twist, dtype=float)
        self.gains = gains
        self.heading_rad = sim.scenario.start_yaw_rad
        self.dt = sim.control_period_s
        self.tau_max = sim.torque_limit_nm
        self._integral = np.zeros(len(sim.wheel_names))
        self.last_reference = np.zeros(len(sim.wheel_names))
        self.last_c = 1.0

    def __call__(self, sample: SimSample) -> np.ndarray:
        """Return the torques [N·m] answering one sample."""
        q = sample.truth.configuration if self.model is not ReferenceModel.FIXED else FLAT
        twist = self.twist.copy()
        if self.gains.heading_gain_per_s > 0.0 and twist[2] == 0.0:
            error = math.remainder(self.heading_rad - sample.truth.yaw_rad, 2 * math.pi)
            twist[2] = self.gains.heading_gain_per_s * error
        reference, _ = self.kinematics.wheel_references(twist, q, self.model)
        error = reference - sample.wheel_velocity_radps
        g = self.gains
        tau = g.kp_nm_s_per_rad * error + g.ki_nm_per_rad * (self._integral + error * self.dt)
        peak = float(np.max(np.abs(tau)))
        c = min(1.0, self.tau_max / peak) if peak > 0.0 else 1.0      # eqs. (18)-(19)
        if c >= 1.0:
            self._integral += error * self.dt
        self.last_reference = reference
        self.last_c = c
        return c * tau


@dataclass
class RunTrace:
    """What a closed-loop run did, one row per control period."""

    status: object = None
    t_s: list = field(default_factory=list)
    base_xyz_m: list = field(default_factory=list)
    configuration: list = field(default_factory=list)     # θa, θb, α_r, α_m, α_f
    normal_force_n: list = field(default_factory=list)
    torque_nm: list = field(default_factory=list)
    reference_radps: list = field(default_factory=list)
    wheel_velocity_radps: list = field(default_factory=list)
    axle_speed_mps: list = field(default_factory=list)
    saturation_c: list = field(default_factory=list)
    body_contact_n: list = field(default_factory=list)
    analog_v: list = field(default_factory=list)
    pitch_rep103: list = field(default_factory=list)

    def arrays(self) -> dict:
        """Return every column as a numpy array."""
        return {k: np.asarray(v) for k, v in self.__dict__.items() if k != 'status'}


def run_closed_loop(sim: VehicleSimulator, model: ReferenceModel = ReferenceModel.PROPOSED,
                    twist=None, gains: TrackerGains = TrackerGains(),
                    max_steps: int | None = None, trace: bool = True) -> RunTrace:
    """Drive ``sim`` until its scenario ends (or ``max_steps``); return the trace."""
    tracker = ReferenceTracker(sim, model, twist, gains)
    out = RunTrace()
    sample = sim.sample()
    steps = 0
    while sim.status.state is RunState.RUNNING and (max_steps is None or steps < max_steps):
        tau = sim.apply_torques(tracker(sample))
        if trace:
            truth = sample.truth
            out.t_s.append(sample.t_s)
            out.base_xyz_m.append(truth.base_position_m)
            out.configuration.append(truth.configuration.as_array())
            out.normal_force_n.append(truth.normal_force_n)
            out.torque_nm.append(tau)
            out.reference_radps.append(tracker.last_reference)
            out.wheel_velocity_radps.append(sample.wheel_velocity_radps)
            out.axle_speed_mps.append(truth.axle_speed_mps)
            out.saturation_c.append(tracker.last_c)
            out.body_contact_n.append(truth.body_contact_force_n)
            out.analog_v.append(sample.analog_v)
            out.pitch_rep103.append(truth.pitch_rep103)
        sample = sim.step()
        steps += 1
    out.status = sim.status
    return out
