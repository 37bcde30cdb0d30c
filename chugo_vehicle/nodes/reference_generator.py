"""reference_generator: cmd_vel + body configuration → wheel_references through K(q).

Each ``body_configuration`` sample (``sim/body_configuration`` in the ``oracle`` model) is the
trigger: the command in effect (zero if older than ``cmd_vel_timeout_s``) goes through K(q)
(eq. 15 with the corrected eq. 16 of the kinematics core) and the seven ω_ref are published
on ``wheel_references`` with the configuration sample's stamp. ``fixed`` uses the flat K
whatever q is (the paper's baseline).

Which command is in effect: with plain ``Twist`` the latest received, its age taken on the
node clock at receipt. With ``use_stamped_cmd_vel`` (``TwistStamped``) a command stamped s
takes effect from the first sample stamped after s and its age is the sample's stamp minus
s, so a lockstep run applies each command at the same sample however fast the machine is
(the first sample also takes a command stamped at its own stamp). A zero stamp means
"unstamped": in effect at once, its age taken on the node clock as for ``Twist``.

With ``lockstep_cmd_period_s`` P > 0 as well (``chugo run`` in lockstep) the driver stamps a
command at every multiple of P and the simulator waits for it before its next sample; the
command and the sample reach this node by different paths, so a sample waits (wall time, at
most ``cmd_wait_s``, else counted as ``cmd_vel_late``) until the episode's first command and,
after a multiple of P, the command stamped at that multiple are here; the samples that
come meanwhile wait behind it, in order. Every run then computes each sample with the same
command. In lockstep a stamped command that cannot be of the current timeline (a late copy
from the episode before ``~/reset``) is dropped (``stale_cmd_vel``).
"""
from __future__ import annotations

from collections import deque
import copy
import math
import time

from geometry_msgs.msg import Twist, TwistStamped
import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState

from chugo_vehicle.core.commands import command_in_effect, limit_twist
from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.kinematics import BodyConfiguration, Kinematics, ReferenceModel
from chugo_vehicle.core.params import reference_settings, reference_specs
from chugo_vehicle.core.stamps import StampGuard, Verdict
from chugo_vehicle.nodes._common import (admit_sample, COMMAND_QOS, CONTROL_QOS, declare_all,
                                         Diagnostics, float_array, load_vehicle_param,
                                         named_values,
                                         offer_reset, OK, on_parameter_change, PUBLISH_QOS,
                                         stamp_to_ns, stamp_to_s, steady_clock, WARN)
from chugo_vehicle.nodes._main import run_node

#: Stamped commands kept while waiting for the sample they take effect at.
CMD_QUEUE = 50
#: Configuration samples at most held in lockstep for their commands (then the oldest goes).
HELD_MAX = 20


class ReferenceGenerator(Node):
    """Turn the commanded body twist into per-wheel velocity references."""

    def __init__(self):
        super().__init__('reference_generator')
        self.vehicle = load_vehicle_param(self)
        self._specs = reference_specs()
        self.settings = reference_settings(declare_all(self, self._specs))
        self.kinematics = Kinematics(self.vehicle, min_cos=self.settings.min_cos,
                                     alpha_max_rad=self.settings.alpha_max_rad)
        on_parameter_change(self, self._specs, reference_settings, self._apply)
        self.diag = Diagnostics(self, None)
        self.diag.refresh.append(self._refresh_values)
        self._last_ratios = None           # group ratios of the last K(q)
        self._out = JointState(name=list(self.kinematics.wheel_names))
        self._cmd = None             # (receipt time [s, node clock], twist)
        # (stamp [s] or None if zero, receipt [s, node clock], twist), in arrival order
        self._stamped = deque(maxlen=CMD_QUEUE)
        self._last_twist = None
        self._last_t = None
        self._last_dt = 0.0                # sample period seen last [s]
        self._stamps = StampGuard()        # the one stamp policy (core/stamps.py)
        self._pub = self.create_publisher(JointState, 'wheel_references', PUBLISH_QOS)
        offer_reset(self, self.reset_episode)
        if self.settings.use_stamped_cmd_vel:
            self.create_subscription(TwistStamped, 'cmd_vel', self._on_cmd_stamped,
                                     COMMAND_QOS)
        else:
            self.create_subscription(Twist, 'cmd_vel', self._on_cmd, COMMAND_QOS)
        self.create_subscription(JointState, 'body_configuration',
                                 lambda m: self._on_configuration(m, oracle=False),
                                 CONTROL_QOS)
        self.create_subscription(JointState, 'sim/body_configuration',
                                 lambda m: self._on_configuration(m, oracle=True),
                                 CONTROL_QOS)
        self.diag.values['model'] = self.settings.model.value
        # Lockstep with a stamped driver: a configuration sample waits here (wall time) for
        # the command stamped at the last multiple of lockstep_cmd_period_s before it, and
        # every later sample waits behind it: (msg, oracle, wall deadline [s]), oldest first.
        self._held = deque()
        self._latest_cmd_ns = None         # stamp of the newest stamped command [ns]
        self._commanded = False            # a command has come this episode
        self._hold_timer = self.create_timer(0.002, self._on_hold_timer,
                                             clock=steady_clock())
        self._hold_timer.cancel()

    def reset_episode(self):
        """Forget the timeline, the commands and the rate limiter (``~/reset``).

        The driver sends its first command of the next episode after this, as on a fresh
        graph.
        """
        self._stamps.reset()
        self._cmd = None
        self._stamped.clear()
        self._held.clear()
        self._hold_timer.cancel()
        self._latest_cmd_ns = None
        self._commanded = False
        self._last_twist = None
        self._last_t = None
        self._last_dt = 0.0
        self._last_ratios = None

    def _apply(self, settings):
        self.settings = settings
        self.diag.values['model'] = settings.model.value

    # ---------------------------------------------------------------- cmd_vel
    def _on_cmd_stamped(self, msg: TwistStamped):
        twist = self._checked_twist(msg.twist)
        if twist is not None:
            if self._stale(msg):
                self.diag.count('stale_cmd_vel')
                return
            stamp = stamp_to_s(msg.header.stamp)
            self._stamped.append((stamp if stamp > 0.0 else None, self._now_s(), twist))
            self._commanded = True
            stamp_ns = stamp_to_ns(msg.header.stamp)
            if stamp_ns > 0 and (self._latest_cmd_ns is None or stamp_ns > self._latest_cmd_ns):
                self._latest_cmd_ns = stamp_ns
            self._release()

    def _stale(self, msg: TwistStamped) -> bool:
        """Return True if a stamped command in lockstep belongs to another timeline.

        The driver stamps a command with a sample it has seen, and the simulator publishes
        that sample only after this node has computed the one two steps before it; so a
        command stamped before this timeline's first sample is computed, or well beyond the
        newest computed one, is a late copy from the episode before ``~/reset`` (the driver
        repeats its last command while samples stall, also at an episode's end), not a
        command of this one. Unstamped commands and runs without lockstep take every stamp.
        """
        s = self.settings
        stamp_ns = stamp_to_ns(msg.header.stamp)
        if not s.use_stamped_cmd_vel or s.lockstep_cmd_period_s <= 0.0 or stamp_ns <= 0:
            return False
        if self._last_t is None:
            return True
        lead_s = max(2.0 * s.lockstep_cmd_period_s, 3.0 * self._last_dt)
        return stamp_ns * 1e-9 > self._last_t + lead_s

    def _must_wait(self, msg: JointState) -> bool:
        """Return True if the stamped command this sample is computed with is still due.

        In lockstep the driver stamps a command at every multiple of lockstep_cmd_period_s
        and the simulator waits for it before its next sample; the sample after that
        multiple must use it, whichever of the two messages the executor hands over first.
        """
        s = self.settings
        if not s.use_stamped_cmd_vel or s.lockstep_cmd_period_s <= 0.0:
            return False
        period_ns = round(s.lockstep_cmd_period_s * 1e9)
        if not self._commanded:            # the driver's first (unstamped) command
            return True
        due_ns = (stamp_to_ns(msg.header.stamp) - 1) // period_ns * period_ns
        return due_ns > 0 and (self._latest_cmd_ns is None or self._latest_cmd_ns < due_ns)

    def _release(self, late: bool = False):
        """Compute the held samples, oldest first, up to one that must still wait.

        ``late``: the oldest goes whatever it waits for (counted as ``cmd_vel_late``,
        computed with the command in effect).
        """
        while self._held:
            msg, oracle, _ = self._held[0]
            if late:
                self.diag.count('cmd_vel_late')
                late = False
            elif self._must_wait(msg):
                break
            self._held.popleft()
            self._compute(msg, oracle)
        if not self._held:
            self._hold_timer.cancel()

    def _on_hold_timer(self):
        if not self._held:
            self._hold_timer.cancel()
        elif time.monotonic() >= self._held[0][2]:
            self._release(late=True)

    def _on_cmd(self, msg: Twist):
        twist = self._checked_twist(msg)
        if twist is not None:
            self._cmd = (self._now_s(), twist)

    def _checked_twist(self, msg: Twist):
        """Return [ẋ, ẏ, θ̇] of a command, or None (counted as dropped) if it is unusable."""
        self.diag.tick('cmd_vel')
        twist = np.array([msg.linear.x, msg.linear.y, msg.angular.z], dtype=float)
        rest = (msg.linear.z, msg.angular.x, msg.angular.y)
        s = self.settings
        if not (np.all(np.isfinite(twist)) and all(math.isfinite(v) for v in rest)):
            self.diag.drop('bad_cmd_vel', 'non-finite cmd_vel')
            return None
        if np.max(np.abs(twist[:2])) > s.cmd_linear_max_mps or \
                abs(twist[2]) > s.cmd_angular_max_radps:
            self.diag.drop('bad_cmd_vel', f'cmd_vel {twist} beyond cmd_linear_max_mps / '
                           'cmd_angular_max_radps')
            return None
        return twist

    def _stamped_command(self, t: float, first: bool):
        """Return (age [s], twist) of the stamped command in effect at sample ``t``, or None."""
        return command_in_effect(self._stamped, t, first, self._now_s())

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # ---------------------------------------------------------------- trigger
    def _on_configuration(self, msg: JointState, oracle: bool):
        model = self.settings.model
        if oracle != (model is ReferenceModel.ORACLE):
            return
        if self._held or self._must_wait(msg):
            # The controller answers a sample with the reference of the one before, so the
            # next sample can come before the command a held one waits for: it waits
            # behind it. Held beyond this callback: a copy (in control_stack the message is
            # the estimator's own object, refilled with its next sample; nodes/_intra.py).
            if len(self._held) >= HELD_MAX:
                self._release(late=True)
            self._held.append((copy.deepcopy(msg), oracle,
                               time.monotonic() + self.settings.cmd_wait_s))
            self._hold_timer.reset()
            self._release()
            return
        self._compute(msg, oracle)

    def _compute(self, msg: JointState, oracle: bool):
        """Take one configuration sample and publish its wheel references."""
        stream = 'sim_body_configuration' if oracle else 'body_configuration'

        def parse():
            values = named_values(msg, BodyConfiguration.NAMES, 'position')
            if np.max(np.abs(values)) > math.pi:
                raise ChugoError('configuration angle beyond ±π')
            return stamp_to_s(msg.header.stamp), BodyConfiguration.from_sequence(values)

        taken = admit_sample(self.diag, stream, self._stamps, parse, f'bad_{stream}',
                             'out_of_order')
        if taken is None:
            return
        t, q, verdict = taken
        if verdict is Verdict.RESTART:
            # A new timeline: the rate limiter starts over (as the other nodes reset).
            self._last_t = None
            self._last_twist = None
            self.diag.count('resets')
        first = self._last_t is None
        dt = 0.0 if first else t - self._last_t
        self._last_t = t
        self._last_dt = dt
        s = self.settings
        twist = np.zeros(3)
        if s.use_stamped_cmd_vel:
            command = self._stamped_command(t, first)
        else:
            command = None if self._cmd is None else (self._now_s() - self._cmd[0],
                                                      self._cmd[1])
        if command is None:
            self.diag.values['cmd_vel'] = 'none yet'
        elif command[0] > s.cmd_vel_timeout_s:
            self.diag.count('cmd_vel_timeouts')
            self.diag.values['cmd_vel'] = 'timed out: zero references'
        else:
            twist = command[1]
            self.diag.values['cmd_vel'] = 'fresh'
        twist = limit_twist(twist, self._last_twist, dt, s)
        self._last_twist = twist
        try:
            omega, result = self.kinematics.wheel_references(twist, q, s.model)
        except ChugoError as exc:
            self.diag.drop('kinematics_rejected', str(exc))
            return
        out = self._out
        out.header.stamp = msg.header.stamp
        out.velocity = float_array(omega)
        self._pub.publish(out)
        self.diag.count('published')
        if result.near_singular:
            self.diag.count('near_singular')
            self.diag.set_status(WARN, f'near-singular K(q) (min |cos| '
                                 f'{result.min_abs_cos:.3f}): ratios clamped')
        else:
            self.diag.set_status(OK, 'ok')
        self._last_ratios = result.group_ratios

    def _refresh_values(self):
        """Format the last group ratios for the diagnostics report."""
        if self._last_ratios is not None:
            self.diag.values['group_ratios'] = ', '.join(
                f'{g}={k:.3f}' for g, k in self._last_ratios.items())


def main(args=None) -> int:
    """Run the reference_generator node."""
    return run_node(ReferenceGenerator, args=args)
