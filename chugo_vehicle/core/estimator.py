"""Online body-configuration estimate (θa, θb, α per axle group).

The paper measures θa (potentiometer) and θb (tilt meter) but does not say where the contact
angle α comes from. This estimator obtains it online, without ground truth, from the
two-link geometry (``docs/estimator.md`` has the derivation and the measured errors):

1. Every axle centre of a group travels along the *same* curve in the sagittal plane — the
   ground offset by the wheel radius — because the groups drive in file over the same ground.
   The front axle traces it first: its position ``F = M + L_f·e(θa + θb)`` relative to the
   middle axle ``M`` follows from the measured angles alone, so the estimator records the
   front axle's path (the *trail*, ``core/trail.py``) as it goes. (``M`` there is blended
   with the middle axle as the rear link places it from the rear axle's trail point,
   ``rear_anchor``: the odometric ``M`` runs ahead while the wheels slip.)
2. ``M`` advances along the trail by the wheel odometry: the slower of the middle-axle
   speeds the two rear-link groups imply (a slipping wheel over-reads, and on a climb all
   groups slip together), or the median over the three groups (``speed_rule``). The
   bridge's first-order lag on θa, θb is partly undone first (``input_lag_s``).
3. The rear link gives a geometric check: ``R = M − L_r·e(θb)`` must also lie on the trail.
   Each update searches a small window of trail positions for ``M`` and picks the one that
   best puts ``R`` back on the trail, weighed against the odometry (this removes slip drift
   wherever the trail under the rear link is not straight, e.g. at a step).
4. α of a group is the trail's tangent direction where the group's axle is: at ``M`` for the
   middle group, at the projection of ``R`` for the rear group, and the direction in which the
   trail is growing (the front axle's own motion) for the front group.

Angles use the paper's elevation convention (``docs/interfaces.md``); the trail lives in a
local sagittal frame (x forward along the initial heading, z up) whose origin is the middle
axle at the first sample.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.kinematics import BodyConfiguration, Kinematics
from chugo_vehicle.core.trail import Trail
from chugo_vehicle.core.vehicle import GROUPS, VehicleDescription


#: How the middle axle's speed comes from the groups' (:class:`EstimatorSettings`).
SPEED_RULES = ('median', 'slowest')


@dataclass(frozen=True)
class EstimatorSettings:
    """Tuning of :class:`ConfigurationEstimator` (lengths in m)."""

    trail_spacing_m: float = 0.003      # minimum distance between recorded trail points
    tangent_half_chord_m: float = 0.010  # half-length of the chord a tangent is taken over
    front_chord_m: float = 0.020        # chord of the front axle's direction of travel
    search_window_m: float = 0.03       # ± window of the rear-link position check
    search_steps: int = 31              # candidates in that window
    geometry_sigma_m: float = 0.004     # trust in "R lies on the trail"
    odometry_sigma_m: float = 0.02      # trust in the odometric position of M
    history_m: float = 0.5              # trail kept behind the rear axle
    min_evidence_m: float = 0.004       # the rear-link check acts if it moves R this much nearer
    max_skid: float = 0.5               # the axle may outrun its wheels by this fraction
    lead_fraction: float = 1.0          # α's chord starts at the axle (1) or is centred (0)
    rear_lead: float = 0.0              # the same for the rear group (scales the lead)
    max_alpha_rad: float = math.pi / 2  # |α| bound (a vertical step face)
    speed_rule: str = 'slowest'         # middle-axle speed from the groups: median | slowest
    input_lag_s: float = 0.0            # lag of the angle inputs to undo (≤ the bridge's τ) [s]
    front_average: int = 3              # front-axle positions averaged per trail point (1: off)
    corner_rad: float = 0.3             # an upward turn this sharp is a corner (0: off)
    corner_margin_m: float = 0.0        # an axle takes a corner's new side this far past it
    front_live: bool = True             # the front chord ends at the axle, not the trail's end
    corner_rear: bool = False           # the corner rule for the rear group too
    front_alpha_average: int = 1        # positions the front chord's end averages (0: all)
    rear_anchor: float = 0.25           # rear link's share in the front axle's anchor (0: off)
    reverse_m: float = 0.005            # backward travel that reverses the look-ahead (0: off)
    # When the front corner rule fires: α from the corner (placed in the last chord) to the
    # axle, at least this far behind it (0: off, the chord's newer half). A candidate, off
    # (docs/estimator.md, "The front's corner").
    front_corner_m: float = 0.0
    # Adaptive chord: where the trail is straight, α is read from a line fitted over up to
    # this much of it (per group; 0: off, the fixed chords above everywhere).
    straight_rear_m: float = 0.0
    straight_middle_m: float = 0.0
    straight_front_m: float = 0.0
    straight_tol_m: float = 0.001       # RMS distance from the fitted line that is straight
    straight_steps: int = 3             # fit lengths tried, longest first, down to the chord
    straight_agree_rad: float = 0.0     # ... and the fit within this of the chord (0: any)

    def validate(self) -> 'EstimatorSettings':
        """Return self if every setting is positive and finite, else raise ChugoError."""
        for name in ('trail_spacing_m', 'tangent_half_chord_m', 'front_chord_m',
                     'search_window_m', 'geometry_sigma_m', 'odometry_sigma_m', 'history_m',
                     'max_alpha_rad', 'min_evidence_m', 'max_skid'):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0.0:
                raise ChugoError(f'estimator: {name} must be finite and > 0, got {value}')
        if not 0.0 <= self.lead_fraction <= 1.0:
            raise ChugoError('estimator: lead_fraction must be in [0, 1]')
        if self.speed_rule not in SPEED_RULES:
            raise ChugoError(f'estimator: speed_rule must be one of {", ".join(SPEED_RULES)}, '
                             f'got {self.speed_rule!r}')
        if not 0.0 <= self.rear_anchor <= 1.0:
            raise ChugoError(f'estimator: rear_anchor must be in [0, 1], got {self.rear_anchor}')
        if not math.isfinite(self.input_lag_s) or self.input_lag_s < 0.0:
            raise ChugoError(f'estimator: input_lag_s must be finite and >= 0, '
                             f'got {self.input_lag_s}')
        if self.search_steps < 1:
            raise ChugoError('estimator: search_steps must be >= 1')
        if int(self.straight_steps) != self.straight_steps or self.straight_steps < 1:
            raise ChugoError('estimator: straight_steps must be an integer >= 1')
        if int(self.front_average) != self.front_average or self.front_average < 1:
            raise ChugoError('estimator: front_average must be an integer >= 1')
        if int(self.front_alpha_average) != self.front_alpha_average or \
                self.front_alpha_average < 0:
            raise ChugoError('estimator: front_alpha_average must be an integer >= 0')
        for name in ('corner_rad', 'corner_margin_m', 'reverse_m', 'front_corner_m',
                     'straight_rear_m',
                     'straight_middle_m', 'straight_front_m', 'straight_tol_m',
                     'straight_agree_rad'):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0.0:
                raise ChugoError(f'estimator: {name} must be finite and >= 0, got {value}')
        return self


@dataclass(frozen=True)
class ConfigurationEstimate:
    """One estimate q with the quantities behind it."""

    q: BodyConfiguration
    axle_speed_mps: float          # fused speed of the middle axle along its tangent
    correction_m: float            # how far the rear-link check moved M this update
    trail_points: int


class ConfigurationEstimator:
    """Estimate α per axle group from θa, θb and the wheel speeds (module docstring).

    :param vehicle: the vehicle description (link geometry, wheel radius, wheel groups).
    :param settings: tuning; defaults suit the prototype.
    """

    def __init__(self, vehicle: VehicleDescription, settings: EstimatorSettings | None = None):
        self.vehicle = vehicle
        self.settings = (settings or EstimatorSettings()).validate()
        self.kinematics = Kinematics(vehicle)
        rear, middle, front = (np.array(vehicle.group_position(g)) for g in GROUPS)
        joint = np.array([vehicle.pitch_joint.position_m[0], vehicle.pitch_joint.position_m[2]])
        if vehicle.group_link('middle') != 'rear':
            raise ChugoError('estimator: the middle group must sit on the rear link')
        # Flat-configuration geometry relative to the middle axle (x, z).
        self._rear = rear - middle
        self._joint = joint - middle
        self._front_from_joint = front - joint
        self.rear_length_m = float(np.hypot(*self._rear))
        # The same vectors as float pairs (the update works on floats, not 2-element arrays).
        self._rear_xz = tuple(float(v) for v in self._rear)
        self._joint_xz = tuple(float(v) for v in self._joint)
        self._front_from_joint_xz = tuple(float(v) for v in self._front_from_joint)
        r = vehicle.wheel_radius_m
        self._speed_rows = {}
        for g in GROUPS:
            rows = [(i, w.sign * w.drive[0] * r) for i, w in enumerate(vehicle.wheels)
                    if w.group == g and w.drives_x]
            self._speed_rows[g] = rows
        self._speed_lists = [[(i, float(k)) for i, k in self._speed_rows[g]] for g in GROUPS]
        self._n_wheels = len(vehicle.wheels)
        s = self.settings
        # np.linspace(-w, w, n), computed once: the candidates' offsets from the odometry.
        self._offsets = np.linspace(-s.search_window_m, s.search_window_m, s.search_steps)
        self.reset()

    def reset(self) -> None:
        """Forget the trail; the next update starts a new one."""
        self._trail = None
        self._sigma_m = 0.0
        self._t = None
        self._alpha = [0.0, 0.0, 0.0]
        self._last_front = None
        self._raw = None
        self._fronts = deque(maxlen=int(self.settings.front_average))
        self._forward = True
        self._excursion_m = 0.0

    # ------------------------------------------------------------------ geometry
    @staticmethod
    def _rotate_xz(vec, phi) -> tuple[float, float]:
        c, s = math.cos(phi), math.sin(phi)
        return vec[0] * c - vec[1] * s, vec[0] * s + vec[1] * c

    def _rotate(self, vec, phi):
        return np.array(self._rotate_xz(vec, phi))

    def _rear_offset(self, theta_b):
        return self._rotate(self._rear, theta_b)

    def _front_offset(self, theta_a, theta_b):
        return self._rotate(self._joint, theta_b) + \
            self._rotate(self._front_from_joint, theta_a + theta_b)

    def _front_offset_xz(self, theta_a, theta_b) -> tuple[float, float]:
        jx, jz = self._rotate_xz(self._joint_xz, theta_b)
        fx, fz = self._rotate_xz(self._front_from_joint_xz, theta_a + theta_b)
        return jx + fx, jz + fz

    def group_speeds(self, wheel_velocities) -> np.ndarray:
        """Return each group's axle speed along its drive direction [m/s] (x-drive wheels)."""
        return np.array(self._group_speeds(wheel_velocities))

    def _group_speeds(self, omega) -> list[float]:
        # The mean as np.mean takes it for fewer than 8 values: a running sum, then / n.
        speeds = []
        for rows in self._speed_lists:
            total = 0.0
            for i, k in rows:
                total += k * omega[i]
            speeds.append(total / len(rows))
        return speeds

    def _start(self, theta_a, theta_b):
        s = self.settings
        m = np.zeros(2)
        r = m + self._rear_offset(theta_b)
        f = m + self._front_offset(theta_a, theta_b)
        behind = r + (r - m) / max(self.rear_length_m, 1e-9) * s.history_m
        pts = [behind]
        for a, b in ((behind, r), (r, m), (m, f)):
            n = max(1, int(math.ceil(np.hypot(*(b - a)) / s.trail_spacing_m)))
            pts.extend(a + (b - a) * (k / n) for k in range(1, n + 1))
        self._trail = Trail(np.array(pts))
        self._sigma_m = float(self._trail.project(m)[1][0])
        self._alpha = [theta_b, theta_b, theta_a + theta_b]
        self._last_front = f

    # ------------------------------------------------------------------ update
    def update(self, t_s: float, theta_a: float, theta_b: float,
               wheel_velocities: Sequence[float]) -> ConfigurationEstimate:
        """Fold in one synchronised sample and return the estimate.

        :param t_s: sample time [s]; must increase (a repeat returns the last estimate).
        :param theta_a: passive joint 1 angle [rad], elevation convention.
        :param theta_b: rear-body inclination [rad], elevation convention.
        :param wheel_velocities: ω per wheel [rad/s], description order.
        :raises ChugoError: on non-finite input or a wrong number of wheels.
        """
        omega = np.asarray(wheel_velocities, dtype=float)
        if omega.shape != (self._n_wheels,):
            raise ChugoError(f'estimator: expected {self._n_wheels} wheel '
                             f'velocities, got {omega.shape}')
        omega = omega.tolist()
        if not (all(math.isfinite(w) for w in omega) and math.isfinite(theta_a)
                and math.isfinite(theta_b) and math.isfinite(t_s)):
            raise ChugoError('estimator: non-finite input')
        s = self.settings
        raw = (theta_a, theta_b)
        if s.input_lag_s > 0.0 and self._raw is not None and t_s > self._t:
            # Undo the bridge's first-order lag: x_k = y_k + τ·(y_k − y_{k−1})/dt inverts
            # y_k = y_{k−1} + a·(x_k − y_{k−1}) with a = dt/(τ + dt) exactly.
            gain = s.input_lag_s / (t_s - self._t)
            theta_a = theta_a + gain * (theta_a - self._raw[0])
            theta_b = theta_b + gain * (theta_b - self._raw[1])
        self._raw = raw
        if self._trail is None:
            self._t = t_s
            self._start(theta_a, theta_b)
            return self._estimate(theta_a, theta_b, 0.0, 0.0)
        dt = t_s - self._t
        if dt <= 0.0:
            return self._estimate(theta_a, theta_b, 0.0, 0.0)
        self._t = t_s
        dt = min(dt, 0.2)      # a long gap is not a licence to extrapolate far
        trail = self._trail
        # 2. Odometry: median of the middle-axle speeds the groups imply, s_M = s_g / k_g.
        speeds = self._group_speeds(omega)
        q_prev = BodyConfiguration(theta_a, theta_b, *self._alpha)
        ratios = self.kinematics.group_ratios(q_prev)
        implied = [speeds[i] / ratios[g] if abs(ratios[g]) > 1e-6 else speeds[1]
                   for i, g in enumerate(GROUPS)]
        if s.speed_rule == 'slowest':
            # A driven wheel that slips turns faster than its axle moves, and on a climb all
            # groups slip together (the median then reads the slip too): take the slower of
            # the rear-link groups. The front group's ratio needs α_front, the least sure.
            speed = float(min(implied[:2], key=abs))
        else:
            speed = float(sorted(implied)[1])      # the median of three
        sigma = min(max(self._sigma_m + speed * dt, 0.0), trail.length)
        # 3. Rear-link check: R = M + rear offset must lie on the trail behind M.
        rear_x, rear_z = self._rotate_xz(self._rear_xz, theta_b)
        # The candidates and M's own odometric position (last row) in one projection.
        where = np.empty(len(self._offsets) + 1)
        cand = where[:-1]
        np.add(sigma, self._offsets, out=cand)
        np.minimum(np.maximum(cand, 0.0, out=cand), trail.length, out=cand)
        where[-1] = sigma
        check = trail.at_shifted(where, rear_x, rear_z)
        dist, on_trail = trail.project(check, sigma_max=sigma)
        here = float(dist[-1])
        dist = dist[:-1]
        cost = (dist / s.geometry_sigma_m) ** 2 + ((cand - sigma) / s.odometry_sigma_m) ** 2
        best = float(cand[int(np.argmin(cost))])
        if here - float(dist.min()) < s.min_evidence_m:
            best = sigma            # the trail under the rear link is not telling: no pull
        # Slip bounds the correction: the axle moves between standing still and a fraction
        # more than the wheels claim, so a biased angle cannot drag it backwards for good.
        advance = speed * dt
        low, high = sorted((self._sigma_m, self._sigma_m + (1.0 + s.max_skid) * advance))
        best = min(max(best, low - s.trail_spacing_m), high + s.trail_spacing_m)
        correction = best - sigma
        self._sigma_m = best
        mx, mz = trail.at_xz(best)
        # 1. Record the front axle's path: F = anchor + front offset, the anchor being M on
        # the trail blended with M as the rear link places it from the rear axle's trail
        # point (while M's odometry runs ahead of it over a corner, the rear axle is still
        # on the straight trail behind, and θb alone says whether M has risen).
        off_x, off_z = self._front_offset_xz(theta_a, theta_b)
        # The rear axle's trail point (the trail up to M does not change below, so this is
        # also where α_rear is read).
        rear = (mx + rear_x, mz + rear_z)
        if best == sigma and rear == (float(check[-1, 0]), float(check[-1, 1])):
            # The check's last row projected this very point on the same segments already
            # (a projection's rows are independent): the same number, not searched twice.
            sigma_rear = float(on_trail[-1])
        else:
            sigma_rear = float(trail.project(np.array([rear]), sigma_max=best)[1][0])
        ax, az = mx, mz
        if s.rear_anchor > 0.0:
            rx, rz = trail.at_xz(sigma_rear)
            k = s.rear_anchor
            ax, az = mx + k * (rx - rear_x - mx), mz + k * (rz - rear_z - mz)
        front = (ax + off_x, az + off_z)
        if s.front_average > 1:
            # Average the last positions: on a straight path the mean lies on the path too,
            # so this thins the angle noise the trail records without bending it (corners
            # are rounded over the averaged distance).
            fronts = self._fronts
            fronts.append(front)
            n = len(fronts)
            front = (sum(f[0] for f in fronts) / n, sum(f[1] for f in fronts) / n)
        # The front chord ends at the axle's position now (averaged over fewer samples than
        # the trail: the trail needs the noise thinned, the direction the lag short).
        front_now = front
        if s.front_alpha_average and s.front_average > 1:
            recent = list(self._fronts)[-s.front_alpha_average:]
            k = len(recent)
            front_now = (sum(f[0] for f in recent) / k, sum(f[1] for f in recent) / k)
        last_x, last_z = trail.last()
        step_x, step_z = front[0] - last_x, front[1] - last_z
        step_len = float(np.hypot(step_x, step_z))
        if step_len >= s.trail_spacing_m:
            heading = trail.tangent(trail.length, s.trail_spacing_m)
            along = step_x * math.cos(heading) + step_z * math.sin(heading)
            if along > -0.7 * step_len:      # forward or climbing, not retreating
                trail.append(front)
        # 4. α per group from the trail's tangents.
        half = s.tangent_half_chord_m
        # Look ahead in the direction of travel: an axle pressed against a step face moves
        # along the trail ahead of it, not along the floor it is leaving.
        forward = self._direction(advance)
        lead = half * s.lead_fraction * (1.0 if forward else -1.0)
        alpha_middle = self._corner_tangent(best, forward)
        if alpha_middle is None:
            alpha_middle = trail.tangent(best + lead, half)
            alpha_middle = self._straight_tangent(best + lead, half, s.straight_middle_m,
                                                  alpha_middle)
        alpha_rear = self._corner_tangent(sigma_rear, forward and s.corner_rear)
        if alpha_rear is None:
            at = sigma_rear + lead * s.rear_lead
            alpha_rear = self._straight_tangent(at, half, s.straight_rear_m,
                                                trail.tangent(at, half))
        _, sigma_front = trail.project(np.array([front]))
        if trail.length - float(sigma_front[0]) < s.front_chord_m:
            # Leading: the direction the front axle's trail has been growing in.
            end = trail.length
            chord = s.front_chord_m / 2.0
            if s.front_live:
                alpha_front, recent, older = self._front_chords(trail, front_now, 2.0 * chord)
            else:
                alpha_front = trail.tangent(end - chord, chord)
                recent = trail.tangent(end - chord / 2.0, chord / 2.0)
                older = trail.tangent(end - 1.5 * chord, chord / 2.0)
            if s.corner_rad > 0.0 and forward and recent - older > s.corner_rad:
                # A corner in the last chord: the newer half is the direction now.
                alpha_front = recent
                if s.front_corner_m > 0.0 and s.front_live:
                    alpha_front = self._front_corner(trail, front_now, 2.0 * chord, recent)
            elif s.straight_front_m > s.front_chord_m and s.front_live:
                alpha_front = self._straight_front(trail, front_now, alpha_front)
        else:
            alpha_front = trail.tangent(float(sigma_front[0]), half)
        bound = s.max_alpha_rad
        self._alpha = [min(max(a, -bound), bound)
                       for a in (alpha_rear, alpha_middle, alpha_front)]
        # Keep the trail short: history behind the rear axle only.
        shift = trail.prune_before(sigma_rear - s.history_m)
        self._sigma_m -= shift
        return self._estimate(theta_a, theta_b, speed, correction)

    def _direction(self, advance: float) -> bool:
        """Return whether the axles travel forward, given this update's odometric advance.

        ``reverse_m`` 0: the sign of this update's speed. Otherwise the direction flips only
        once the odometry has travelled ``reverse_m`` against it since it last went the
        current way: a wheel pressed against a step face bounces back for a few samples
        (the fused speed goes negative by ≈ 1 mm), and read as a reversal that turns the
        middle group's chord round onto the floor behind it (α ≈ 0 against the face's 90°).
        """
        r = self.settings.reverse_m
        if r <= 0.0:
            return advance >= 0.0
        back = -advance if self._forward else advance
        self._excursion_m = max(0.0, self._excursion_m + back)
        if self._excursion_m > r:
            self._forward = not self._forward
            self._excursion_m = 0.0
        return self._forward

    def _straight_tangent(self, centre: float, half: float, longest: float,
                          chord: float) -> float:
        """Return the direction of the longest straight stretch of trail around a chord.

        The chord is ``centre ± half``. It is lengthened on both sides to fits of
        ``longest`` down to just over the chord (``straight_steps`` lengths), and the first fit
        whose RMS distance from its line is within ``straight_tol_m`` gives the direction:
        ≈ 1 mm of height noise on the trail reads as ≈ 3° through a 20 mm chord, a tenth
        of that through a 100 mm line, and where the trail bends (a corner or an edge in the
        window) no fit passes and ``chord``, the chord's own direction, is returned (also
        when ``longest`` does not exceed the chord: off). With ``straight_agree_rad`` a fit
        must also lie within that of the chord (a gentle bend, as round an edge, can pass
        the RMS test while the fit's direction lags the chord's).
        """
        s = self.settings
        extra = 0.5 * longest - half
        if extra <= 0.0:
            return chord
        n = s.straight_steps
        trail = self._trail
        for k in range(n, 0, -1):
            e = extra * k / n
            phi, rms = trail.line_fit(centre - half - e, centre + half + e)
            if rms <= s.straight_tol_m and self._agrees(phi, chord):
                return phi
        return chord

    def _agrees(self, phi: float, chord: float) -> bool:
        agree = self.settings.straight_agree_rad
        return agree <= 0.0 or abs(phi - chord) <= agree

    def _straight_front(self, trail, front, chord: float) -> float:
        """Return the front axle's direction of travel from its straight recent path.

        As :meth:`_straight_tangent`, for the path that ends at the front axle's position now:
        fits over the last ``straight_front_m`` down to just over ``front_chord_m``, else
        ``chord`` (the front chord's direction).
        """
        s = self.settings
        fx, fz = front
        lx, lz = trail.last()
        reach = trail.length + math.hypot(fx - lx, fz - lz)
        n = s.straight_steps
        extra = s.straight_front_m - s.front_chord_m
        for k in range(n, 0, -1):
            phi, rms = trail.line_fit(reach - s.front_chord_m - extra * k / n, trail.length,
                                      end=front)
            if rms <= s.straight_tol_m and self._agrees(phi, chord):
                return phi
        return chord

    @staticmethod
    def _front_chords(trail, front, chord: float) -> tuple[float, float, float]:
        """Return the directions of the chord ending at the front axle, its newer and older half.

        The chord runs from the trail, ``chord`` behind the axle, to the axle's position now
        (not to the last recorded trail point, which is up to a point spacing older).
        """
        fx, fz = front
        lx, lz = trail.last()
        reach = trail.length + math.hypot(fx - lx, fz - lz)
        ax, az = trail.at_xz(reach - chord)
        bx, bz = trail.at_xz(reach - chord / 2.0)
        return (math.atan2(fz - az, fx - ax), math.atan2(fz - bz, fx - bx),
                math.atan2(bz - az, bx - ax))

    def _front_corner(self, trail, front, chord: float, recent: float) -> float:
        """Return the direction from a corner in the front axle's last ``chord`` to the axle.

        The corner is placed where the direction from a trail point to the axle turns most
        from the trail's direction over the half chord before that point, among points at
        least ``front_corner_m`` behind the axle (1 mm apart); ``recent`` if none turns by
        more than ``corner_rad``.
        """
        s = self.settings
        fx, fz = front
        lx, lz = trail.last()
        reach = trail.length + math.hypot(fx - lx, fz - lz)
        best, alpha = s.corner_rad, recent
        d = s.front_corner_m
        while d <= chord + 1e-9:
            px, pz = trail.at_xz(reach - d)
            ox, oz = trail.at_xz(reach - d - chord / 2.0)
            new = math.atan2(fz - pz, fx - px)
            turn = new - math.atan2(pz - oz, px - ox)
            if turn > best:
                best, alpha = turn, new
            d += 0.001
        return alpha

    def _corner_tangent(self, sigma: float, forward: bool) -> float | None:
        """Return α at ``sigma`` if an upward corner of the trail is near it, else None.

        Where the ground turns upward (the foot of a ramp or of a step face) the axle path
        has a corner, not a bend: the wheel meets the new surface when its axle reaches
        the corner, and α jumps there. (Where it turns downward, over an edge, the axle
        rolls round the edge on an arc of the wheel radius and the centred chord is right.)
        A chord across a corner reads an angle in between; so if the chords behind and
        ahead of ``sigma`` turn upward by more than ``corner_rad``, the corner is placed
        where the turn over half chords is largest, and α is the chord on the axle's side
        of it, the new side from ``corner_margin_m`` past the corner on (the odometry runs
        ahead of the axle while the wheels slip).
        """
        s = self.settings
        if s.corner_rad <= 0.0 or not forward:
            return None
        trail = self._trail
        c = 2.0 * s.tangent_half_chord_m
        if trail.tangent(sigma + c / 2, c / 2) - trail.tangent(sigma - c / 2, c / 2) \
                <= s.corner_rad:
            return None
        q = c / 4
        best_turn, corner = -math.inf, sigma
        for k in range(-8, 9):
            at = sigma + k * c / 8
            turn = trail.tangent(at + q, q) - trail.tangent(at - q, q)
            if turn > best_turn:
                best_turn, corner = turn, at
        if sigma < corner + s.corner_margin_m:
            return trail.tangent(corner - c / 2, c / 2)
        return trail.tangent(corner + c / 2, c / 2)

    def _estimate(self, theta_a, theta_b, speed, correction) -> ConfigurationEstimate:
        q = BodyConfiguration(theta_a, theta_b, *(float(a) for a in self._alpha))
        return ConfigurationEstimate(q=q, axle_speed_mps=speed, correction_m=correction,
                                     trail_points=len(self._trail))
