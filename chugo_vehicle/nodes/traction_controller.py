"""traction_controller: wheel_references + wheel_states → PID torques with common saturation.

Each ``wheel_states`` sample at stamp t is answered by one ``wheel_effort_commands`` message
with stamp t (lockstep matches on it). The reference used is the newest one stamped strictly
before t — in lockstep, the one computed from sample t−1, since the reference for t needs
three more hops (bridge → estimator → generator). If the reference for the previous sample
has not arrived yet, the answer waits for it at most ``reference_wait_s`` (wall time), which
keeps lockstep runs deterministic without stalling on a lost message. Torques: eq. (17) per
wheel, then the common factor c of eqs. (18)–(19) (:mod:`chugo_vehicle.core.pid`).

With ``allocation: load`` (the ``traction`` mode) the torques of eq. (17) are first
redistributed so that every wheel stays inside ``traction_mu``·N̂ (:mod:`chugo_vehicle.core.
allocation`; before that, ``integral_sharing`` moves each tangent set's integrators toward
their load-proportional split), N̂ from the ``body_configuration`` matched like the reference
(the newest one stamped strictly before t) through :mod:`chugo_vehicle.core.loads`; eq. (19)
stays the last step. No fresh configuration, or an infeasible allocation, falls back to
eq. (19) alone (counted, throttled warning). In this mode the answer also waits (same
bound) for the previous sample's configuration, so that lockstep stays deterministic when
both messages are pending in the executor at once.

Safety: no reference, or one older than ``reference_timeout_s`` against the sample, while
wheel samples keep coming → the wheels are brought to rest: the last reference is scaled
down (one factor for all wheels, so the direction of travel is kept) at
``stop_decel_radps2`` and the PID tracks it, then holds 0 (zero torque if no reference was
ever used since the start or a restart). No ``wheel_states`` for ``sensor_timeout_s`` of
node time (wall time; sim time under ``use_sim_time``) → one zero-torque command stamped
with the node clock. Both are counted on ``diagnostics``. In lockstep the sim clock stands
while the simulator waits, so a stalled machine does not trip the watchdog and reset the
PID: the answers stay those of the core engine however slow the host is.

ros2_control: with ``effort_array_topic`` set (``chugo run --interface ros2_control`` sets
``effort_controller/commands``) every command also goes out as a std_msgs/Float64MultiArray
in the order of ``command_joints`` (the JointGroupEffortController's ``joints``; robot names
mapped to wheel_1…wheel_7 by ``wheel_joint_names``), ``layout.dim[0].label`` naming them.
"""
from __future__ import annotations

from collections import deque
import math
import time

import numpy as np
from rclpy.node import Node
from rclpy.time import Time
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from chugo_vehicle.core.allocation import allocate_traction, matched_configuration, \
    TorqueAllocator
from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.kinematics import BodyConfiguration
from chugo_vehicle.core.loads import LoadModel
from chugo_vehicle.core.lockstep import inputs_ready, PendingSample
from chugo_vehicle.core.params import (command_joints_spec, command_specs, controller_settings,
                                       controller_specs)
from chugo_vehicle.core.pid import ControlStep, WheelPid
from chugo_vehicle.core.ros2_control import command_order, effort_array
from chugo_vehicle.core.stamps import StampGuard, Verdict
from chugo_vehicle.nodes._common import (admit_sample, CONTROL_QOS, declare_all, Diagnostics,
                                         ERROR, float_array, load_vehicle_param, named_values,
                                         offer_reset, OK, on_parameter_change, PUBLISH_QOS,
                                         stamp_to_ns,
                                         stamp_to_s, steady_clock, WARN)
from chugo_vehicle.nodes._intra import header_copy
from chugo_vehicle.nodes._main import run_node


class TractionController(Node):
    """PID torque control of every wheel (eq. 17) with the common saturation c (eq. 18–19)."""

    def __init__(self):
        super().__init__('traction_controller')
        self.vehicle = load_vehicle_param(self)
        self.wheel_names = self.vehicle.wheel_names
        limit = self.vehicle.motor.torque_limit_nm
        self._specs = controller_specs(limit)
        self.settings = controller_settings(declare_all(self, self._specs), limit)
        self.pid = WheelPid(len(self.wheel_names), self.settings.gains)
        self.control = ControlStep(self.pid, self.settings)   # eqs. (17)-(19), braking
        self.loads = LoadModel(self.vehicle)
        self.allocator = TorqueAllocator(self.vehicle, self.settings.traction_mu)
        self._configs = deque(maxlen=32)   # (stamp [s], BodyConfiguration)
        on_parameter_change(self, self._specs, lambda v: controller_settings(v, limit),
                            self._apply)
        self.diag = Diagnostics(self, 'wheel_states')
        self.diag.refresh.append(self._refresh_values)
        self._last_c = None                # c of the last answer
        self._last_age = None              # its reference's age [s]
        self._last_demand = None           # friction share s of the last load estimate
        self._out = JointState(name=list(self.wheel_names))
        self._refs = deque(maxlen=32)      # (stamp [s], ω_ref (n,))
        self._prev_sample_t = None         # stamp of the previous wheel sample [s]
        self._pending: PendingSample | None = None   # a sample waiting for its reference
        self._last_arrival = None          # node-clock time of the last wheel sample [ns]
        self._zeroed = False
        self._last_answered_ns = None      # stamp of the last answered sample [ns]
        self._wheel_stamps = StampGuard()  # the one stamp policy (core/stamps.py)
        self._ref_stamps = StampGuard()
        self._config_stamps = StampGuard()
        self._pub = self.create_publisher(JointState, 'wheel_effort_commands', PUBLISH_QOS)
        self._array_pub = None
        io = declare_all(self, command_specs(self.wheel_names))   # ros2_control: at start
        wheel_joints = io['wheel_joint_names']
        command_joints = declare_all(self, [command_joints_spec(wheel_joints)])[
            'command_joints']
        array_topic = io['effort_array_topic'].strip()
        if array_topic:
            self._order = command_order(command_joints, wheel_joints)
            self._array_msg = Float64MultiArray()
            self._array_msg.layout.dim = [MultiArrayDimension(
                label=','.join(command_joints), size=len(command_joints),
                stride=len(command_joints))]
            self._array_pub = self.create_publisher(Float64MultiArray, array_topic,
                                                    PUBLISH_QOS)
        self.create_subscription(JointState, 'wheel_references', self._on_reference,
                                 CONTROL_QOS)
        self.create_subscription(JointState, 'wheel_states', self._on_wheels, CONTROL_QOS)
        self.create_subscription(JointState, 'body_configuration', self._on_configuration,
                                 CONTROL_QOS)
        self._wait_timer = self.create_timer(0.002, self._on_wait_timer,
                                             clock=steady_clock())
        self._wait_timer.cancel()
        self.create_timer(min(self.settings.sensor_timeout_s / 2.0, 0.1), self._on_watchdog,
                          clock=steady_clock())
        self._update_values()
        offer_reset(self, self.reset_episode)

    def _apply(self, settings):
        self.pid.set_gains(settings.gains)
        self.control.settings = settings
        self.allocator.set_mu(settings.traction_mu)
        self.settings = settings
        self._update_values()

    def _update_values(self):
        g = self.settings.gains
        self.diag.values.update({'kp': g.kp, 'ki': g.ki, 'kd': g.kd,
                                 'torque_max_nm': g.torque_max_nm,
                                 'allocation': self.settings.allocation,
                                 'traction_mu': self.settings.traction_mu,
                                 'integral_sharing': self.settings.integral_sharing})

    # ---------------------------------------------------------------- inputs
    def _check(self, msg: JointState, field: str):
        t = stamp_to_s(msg.header.stamp)
        values = named_values(msg, self.wheel_names, field)
        if np.max(np.abs(values)) > self.settings.max_wheel_speed_radps:
            raise ChugoError(f'{field} beyond max_wheel_speed_radps')
        return t, values

    @staticmethod
    def _check_configuration(msg: JointState):
        t = stamp_to_s(msg.header.stamp)
        values = named_values(msg, BodyConfiguration.NAMES, 'position')
        if np.max(np.abs(values)) > math.pi:
            raise ChugoError('configuration angle beyond ±π')
        return t, values

    def _on_reference(self, msg: JointState):
        taken = admit_sample(self.diag, 'wheel_references', self._ref_stamps,
                             lambda: self._check(msg, 'velocity'), 'bad_wheel_references',
                             'out_of_order_references')
        if taken is None:
            return
        t, omega_ref, verdict = taken
        if verdict is Verdict.RESTART:
            self._refs.clear()             # a new timeline of references
            self.diag.count('reference_restarts')
        self._refs.append((t, omega_ref))
        if self._pending is not None and self._reference_ready(self._pending.t):
            self._answer_pending()

    def _on_configuration(self, msg: JointState):
        """Keep the body configuration for the load allocation (stamp-matched on use)."""
        taken = admit_sample(self.diag, 'body_configuration', self._config_stamps,
                             lambda: self._check_configuration(msg), 'bad_body_configuration',
                             'out_of_order_configuration')
        if taken is None:
            return
        t, values, verdict = taken
        if verdict is Verdict.RESTART:
            self._configs.clear()          # a new timeline of configurations
        self._configs.append((t, BodyConfiguration.from_sequence(values)))
        if self._pending is not None and self._reference_ready(self._pending.t):
            self._answer_pending()

    def _allocate(self, t: float, raw: np.ndarray, torque: np.ndarray, c: float):
        """Return (torque, c) after the load allocation, or the PID's own on any fallback."""
        q = matched_configuration(self._configs, t, self.settings.configuration_timeout_s)
        if q is None:
            self._fallback('allocation_no_configuration', 'no fresh body_configuration')
            return torque, c
        estimate = self.loads.estimate(q)
        result = allocate_traction(self.allocator, self.pid, raw, estimate.wheel_n,
                                   estimate.wheel_alpha, self.settings.gains.torque_max_nm,
                                   self.settings.integral_sharing)
        self._last_demand = estimate.friction_demand
        if not result.feasible:
            self._fallback('allocation_infeasible', 'traction demand beyond traction_mu * '
                           'N_hat')
        return result.torque_nm, result.c

    def _fallback(self, key: str, why: str):
        """Count an allocation fallback (eq. 19 alone) and warn about it, throttled."""
        self.diag.warn(key, key, f'{why}; common saturation only')

    def _on_wheels(self, msg: JointState):
        taken = admit_sample(self.diag, 'wheel_states', self._wheel_stamps,
                             lambda: self._check(msg, 'velocity'), 'bad_wheel_states',
                             'out_of_order_wheel_states')
        if taken is None:
            return
        t, omega, verdict = taken
        if verdict is Verdict.RESTART:
            self._restart()
        self._last_arrival = self.get_clock().now().nanoseconds
        self._zeroed = False
        if self._pending is not None:      # a newer sample supersedes the wait
            self.diag.count('reference_late')
            self._answer_pending()
        prev = self._prev_sample_t
        self._prev_sample_t = t
        if prev is None or self.settings.reference_wait_s <= 0.0 or \
                self._reference_ready(t, prev):
            self._answer(t, omega, msg.header)
        else:
            # The header is copied: in control_stack the message is the publisher's own
            # object, refilled with the next sample (nodes/_intra.py).
            self._pending = PendingSample(t, omega, header_copy(msg.header),
                                          time.monotonic() + self.settings.reference_wait_s,
                                          prev)
            self._wait_timer.reset()

    def reset_episode(self):
        """Forget the timelines, references and controller memory (``~/reset``)."""
        self._wait_timer.cancel()
        self._restart()
        self._wheel_stamps.reset()
        self._last_demand = None
        self._last_arrival = None
        self._zeroed = False

    def _restart(self):
        """Start over on a new timeline of wheel samples (the stamp policy's restart)."""
        self._refs.clear()
        self._ref_stamps.reset()
        self._configs.clear()
        self._config_stamps.reset()
        self._prev_sample_t = None
        self._pending = None
        self.control.reset()
        self.diag.count('resets')

    def _reference_ready(self, t: float, prev: float | None = None) -> bool:
        """Return True if the reference for the sample before ``t`` is there."""
        if prev is None and self._pending is not None:
            prev = self._pending.prev_t
        return inputs_ready(self._refs, self._configs, t, prev,
                            need_configuration=self.settings.allocation == 'load')

    def _answer_pending(self):
        pending = self._pending
        self._answer(pending.t, pending.omega, pending.header)

    def _on_wait_timer(self):
        if self._pending is None:
            self._wait_timer.cancel()
            return
        if time.monotonic() >= self._pending.deadline_s:
            self.diag.count('reference_late')
            self._answer_pending()

    def _on_watchdog(self):
        if self._last_arrival is None or self._zeroed:
            return
        silence_ns = self.get_clock().now().nanoseconds - self._last_arrival
        if silence_ns > self.settings.sensor_timeout_s * 1e9:
            self._zeroed = True
            self.control.last_answer_t = None     # the next answer starts dt afresh
            self.control.pid.reset()
            self.diag.count('sensor_timeouts')
            self.diag.set_status(ERROR, 'wheel_states timed out: zero torque')
            # A safety command never carries the stamp of a sample already answered (sim time
            # stands still once the simulator stops): the answer stays the only one per stamp.
            now_ns = self.get_clock().now().nanoseconds
            if self._last_answered_ns is not None and now_ns <= self._last_answered_ns:
                now_ns = self._last_answered_ns + 1
            msg = JointState()
            msg.header.stamp = Time(nanoseconds=now_ns).to_msg()
            msg.name = list(self.wheel_names)
            msg.effort = [0.0] * len(self.wheel_names)
            self._pub.publish(msg)
            self._publish_array(np.zeros(len(self.wheel_names)))

    def _publish_array(self, torque: np.ndarray):
        """Send the torques as the ros2_control effort array too (if configured)."""
        if self._array_pub is not None:
            self._array_msg.data = effort_array(torque, self._order)
            self._array_pub.publish(self._array_msg)

    # ---------------------------------------------------------------- control step
    def _answer(self, t: float, omega: np.ndarray, header):
        self._pending = None
        self._wait_timer.cancel()
        s = self.settings
        ref = None
        for rt, values in reversed(self._refs):
            if rt < t:
                ref = (rt, values)
                break
        stale = ref is None or t - ref[0] > s.reference_timeout_s
        if stale:
            self.diag.count('reference_timeouts')
        allocate = (lambda raw, torque, c: self._allocate(t, raw, torque, c)) \
            if s.allocation == 'load' else None
        out = self.control.step(t, None if stale else ref[1], omega, allocate)
        torque, c = out.torque_nm, out.c
        if out.error:
            self.diag.drop('pid_rejected', out.error)
        if out.zeroed:
            self.diag.set_status(WARN, 'no fresh wheel_references: zero torque')
        elif stale:
            self.diag.set_status(WARN, 'no fresh wheel_references: bringing the wheels to rest')
        else:
            self._last_age = t - ref[0]
            self.diag.set_status(OK, 'ok' if c >= 1.0 else 'saturated')  # c: in the report
        self._last_c = c
        if c < 1.0:
            self.diag.count('saturated_cycles')
        msg = self._out
        msg.header.stamp = header.stamp
        msg.header.frame_id = header.frame_id
        self._last_answered_ns = stamp_to_ns(header.stamp)
        msg.effort = float_array(torque)
        self._pub.publish(msg)
        self._publish_array(torque)
        self.diag.count('published')

    def _refresh_values(self):
        """Format the last answer's c and reference age for the diagnostics report."""
        if self._last_age is not None:
            self.diag.values['reference_age_s'] = f'{self._last_age:.4f}'
        if self._last_demand is not None:
            self.diag.values['friction_demand'] = f'{self._last_demand:.3f}'
        if self._last_c is not None:
            self.diag.values['c'] = f'{self._last_c:.4f}'
            if self.diag.level == OK and self.diag.message == 'saturated':
                self.diag.message = f'saturated, c = {self._last_c:.3f}'


def main(args=None) -> int:
    """Run the traction_controller node."""
    return run_node(TractionController, args=args)
