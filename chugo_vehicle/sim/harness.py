"""A ROS-free closed loop around :class:`VehicleSimulator` for tests and benchmarks.

References come from the kinematics core (eq. 15, ``Kinematics.wheel_references``) with the
simulator's *true* configuration (``FIXED``: the flat Jacobian, as the node graph's fixed
mode); the torques come from the package's own controller, :class:`WheelPid` of
``core/pid.py`` (eq. 17 with its anti-windup, then the common saturation of eqs. 18–19), with
the traction_controller's declared default gains unless told otherwise — so a harness run and
a node-graph run use one controller. A driver's heading hold (true yaw back to the start
heading, clamped to ±1 rad/s as ``chugo run``'s driver) is added to θ̇ for straight runs: a
vehicle wedged against a step otherwise yaws away on the smallest asymmetry.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from chugo_vehicle.core.commands import heading_hold_rate
from chugo_vehicle.core.kinematics import FLAT, Kinematics, ReferenceModel
from chugo_vehicle.core.params import default_pid_gains
from chugo_vehicle.core.pid import PidGains, WheelPid
from chugo_vehicle.sim.simulator import RunState, SimSample, VehicleSimulator


@dataclass(frozen=True)
class TrackerGains:
    """Controller gains of the harness and its driver's heading hold.

    ``pid`` None means the traction_controller's declared defaults
    (:func:`chugo_vehicle.core.params.default_pid_gains`) with τmax = the motor limit.
    """

    pid: PidGains | None = None
    heading_gain_per_s: float = 2.0    # driver's heading hold: θ̇ += k·(ψ_start − ψ); 0 = off


class ReferenceTracker:
    """Wheel references from the true configuration, :class:`WheelPid` torques (eqs. 17–19)."""

    def __init__(self, sim: VehicleSimulator, model: ReferenceModel = ReferenceModel.PROPOSED,
                 twist=None, gains: TrackerGains = TrackerGains()):
        self.kinematics = Kinematics(sim.vehicle)
        self.model = model
        self.twist = np.array(sim.scenario.command if twist is None else twist, dtype=float)
        self.gains = gains
        self.heading_rad = sim.scenario.start_yaw_rad
        self.dt = sim.control_period_s
        pid_gains = gains.pid if gains.pid is not None else \
            default_pid_gains(sim.torque_limit_nm)
        self.pid = WheelPid(len(sim.wheel_names), pid_gains)
        self.last_reference = np.zeros(len(sim.wheel_names))
        self.last_c = 1.0

    def reference(self, sample: SimSample) -> np.ndarray:
        """Return ω_ref [rad/s] for one sample (eq. 15 plus the driver's heading hold)."""
        q = sample.truth.configuration if self.model is not ReferenceModel.FIXED else FLAT
        twist = self.twist.copy()
        if self.gains.heading_gain_per_s > 0.0 and twist[2] == 0.0:
            twist[2] = heading_hold_rate(self.heading_rad, sample.truth.yaw_rad,
                                         self.gains.heading_gain_per_s)
        reference, _ = self.kinematics.wheel_references(twist, q, self.model)
        return reference

    def torques(self, reference, sample: SimSample) -> np.ndarray:
        """Return the saturated torques [N·m] of :class:`WheelPid` for ω_ref and the sample."""
        result = self.pid.update(reference, sample.wheel_velocity_radps, self.dt)
        self.last_reference = np.asarray(reference, dtype=float)
        self.last_c = result.c
        return result.torque_nm

    def __call__(self, sample: SimSample) -> np.ndarray:
        """Return the torques [N·m] answering one sample."""
        return self.torques(self.reference(sample), sample)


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
