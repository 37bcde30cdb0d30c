"""Body-configuration-aware wheel kinematics (Chugo et al. 2009, section 3.3).

The vehicle is a planar two-link chain in its x–z plane: the rear link carries the rear and
(for the prototype) the middle axle line, the front link hangs on passive joint 1. Each axle
line moves along the tangent of the ground it touches, at the contact angle α of its group.
Because each link is rigid, the velocity components along a link agree at both of its ends.
That gives every group's axle speed as a multiple ``k_g(q)`` of the reference (middle) axle's
speed — the generalisation of the paper's eqs. (6)–(9). ``docs/kinematics.md`` derives it.

Angles are the paper's elevation angles (positive nose-up / ground rising ahead); see
``docs/interfaces.md`` for their relation to REP-103 pitch.

Symbols: K(q) (n × 3) maps the body twist [ẋ, ẏ, θ̇] to wheel angular velocities
(eqs. 15–16); J(q) (3 × n) is its least-squares left inverse, used for odometry (eq. 13).
ẋ is the speed of the reference (middle) axle along its ground tangent [m/s]; ẏ the lateral
speed [m/s]; θ̇ the yaw rate about the vertical through the reference axle [rad/s].
"""
from __future__ import annotations

from dataclasses import dataclass
import enum
import math
from typing import Sequence

import numpy as np

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.vehicle import GROUPS, VehicleDescription

#: Default smallest |cos| allowed in a group-ratio denominator (ratio bound 1/0.2 = 5).
DEFAULT_MIN_COS = 0.2
#: Default limit on |α| used for the proposed/traction references [rad]: π/2, i.e. none,
#: the paper's K(q). A lower limit keeps the groups behind a face turning (the rigid-chain
#: ratios stop them there); at the current plant it does not help (docs/kinematics.md 6b).
DEFAULT_ALPHA_MAX_RAD = math.pi / 2


class ReferenceModel(enum.Enum):
    """Which body configuration the references are computed from."""

    PROPOSED = 'proposed'   # the estimated configuration
    FIXED = 'fixed'         # the flat model whatever the body does (the paper's baseline)
    ORACLE = 'oracle'       # the simulator's ground truth (evaluation only)
    TRACTION = 'traction'   # proposed references + load-aware torque allocation (ours)

    @classmethod
    def parse(cls, text: str) -> 'ReferenceModel':
        """Return the model named ``text`` or raise :class:`ChugoError`."""
        try:
            return cls(str(text).strip().lower())
        except ValueError:
            names = ', '.join(m.value for m in cls)
            raise ChugoError(f'unknown reference model {text!r} (expected one of {names})') \
                from None


@dataclass(frozen=True)
class BodyConfiguration:
    """The body configuration q (angles in rad, elevation convention)."""

    theta_a: float = 0.0        # passive joint 1: front link relative to rear link
    theta_b: float = 0.0        # rear-link inclination from the tilt meters
    alpha_rear: float = 0.0     # ground contact angle of each axle group
    alpha_middle: float = 0.0
    alpha_front: float = 0.0

    NAMES = ('theta_a', 'theta_b', 'alpha_rear', 'alpha_middle', 'alpha_front')

    def as_array(self) -> np.ndarray:
        """Return the five values in :attr:`NAMES` order."""
        return np.array([self.theta_a, self.theta_b, self.alpha_rear, self.alpha_middle,
                         self.alpha_front], dtype=float)

    @classmethod
    def from_sequence(cls, values: Sequence[float]) -> 'BodyConfiguration':
        """Build from five values in :attr:`NAMES` order."""
        if len(values) != 5:
            raise ChugoError(f'body configuration needs 5 values, got {len(values)}')
        return cls(*(float(v) for v in values))

    def is_finite(self) -> bool:
        """Return True if every value is finite."""
        return bool(np.all(np.isfinite(self.as_array())))


FLAT = BodyConfiguration()

#: The controller modes by name: the one list every CLI, node and report takes them from.
MODEL_NAMES = tuple(m.value for m in ReferenceModel)
#: The modes whose references come from the estimated configuration (clipped at α_max).
ESTIMATED_MODELS = (ReferenceModel.PROPOSED, ReferenceModel.TRACTION)


def limit_alpha(q: BodyConfiguration, alpha_max_rad: float) -> BodyConfiguration:
    """Return q with every contact angle clipped to ±alpha_max_rad (θa, θb unchanged)."""
    if alpha_max_rad >= math.pi / 2:
        return q
    a = alpha_max_rad
    return BodyConfiguration(q.theta_a, q.theta_b, min(a, max(-a, q.alpha_rear)),
                             min(a, max(-a, q.alpha_middle)), min(a, max(-a, q.alpha_front)))


@dataclass(frozen=True)
class InverseResult:
    """K(q) and how trustworthy it is."""

    matrix: np.ndarray          # n × 3
    group_ratios: dict          # group -> k_g, axle speed per unit reference speed
    near_singular: bool         # a ratio denominator was clamped
    min_abs_cos: float          # the smallest |cos| met (1 = far from singular)


class Kinematics:
    """Inverse and forward kinematics of one vehicle description.

    :param vehicle: the validated description.
    :param min_cos: smallest |cos| accepted in a ratio denominator; below it the
        denominator is clamped (bounded references) and the result is flagged.
    :param alpha_max_rad: the proposed and traction models clip every contact angle to
        ±alpha_max_rad before K(q) (π/2 = the paper's unclipped K(q)); oracle never clips.
    """

    def __init__(self, vehicle: VehicleDescription, min_cos: float = DEFAULT_MIN_COS,
                 alpha_max_rad: float = DEFAULT_ALPHA_MAX_RAD):
        if not 0.0 < min_cos < 1.0:
            raise ChugoError(f'min_cos must be in (0, 1), got {min_cos}')
        if not 0.0 < alpha_max_rad <= math.pi / 2:
            raise ChugoError(f'alpha_max_rad must be in (0, pi/2], got {alpha_max_rad}')
        self.vehicle = vehicle
        self.min_cos = float(min_cos)
        self.alpha_max_rad = float(alpha_max_rad)
        self.wheel_names = vehicle.wheel_names
        r = vehicle.wheel_radius_m
        self._n = len(vehicle.wheels)
        # Static per-wheel data, in description order.
        self._sign_over_r = np.array([w.sign / r for w in vehicle.wheels])
        self._dx = np.array([w.drive[0] for w in vehicle.wheels])
        self._dy = np.array([w.drive[1] for w in vehicle.wheels])
        self._y = np.array([w.position_m[1] for w in vehicle.wheels])
        self._group_index = np.array([GROUPS.index(w.group) for w in vehicle.wheels])
        self._on_front = np.array([w.link == 'front' for w in vehicle.wheels])
        # Sagittal geometry (x, z) at the flat configuration, relative to the reference axle.
        mx, mz = vehicle.group_position('middle')
        self._anchor_front = vehicle.group_link('middle') == 'front'
        jx, jz = vehicle.pitch_joint.position_m[0], vehicle.pitch_joint.position_m[2]
        self._rear = np.subtract(vehicle.group_position('rear'), (mx, mz))
        self._front = np.subtract(vehicle.group_position('front'), (mx, mz))
        self._joint = np.array([jx - mx, jz - mz])
        self._wheel_xz = np.array([[w.position_m[0] - mx, w.position_m[2] - mz]
                                   for w in vehicle.wheels])
        self._prepare_scalar()
        self._memo = None            # (q tuple, InverseResult) of the last inverse() call
        self._flat = self.inverse(FLAT)

    def _prepare_scalar(self):
        """Precompute the constants of :meth:`_inverse_scalar`."""
        if self._anchor_front:
            far, other = self._front, self._rear
        else:
            far, other = self._rear, self._front
        self._s_far = (float(far[0]), float(far[1]))
        self._s_length2 = math.hypot(*far) ** 2
        self._s_joint = (float(self._joint[0]), float(self._joint[1]))
        self._s_other_rel = (float(other[0] - self._joint[0]),
                             float(other[1] - self._joint[1]))
        wx, wz = self._wheel_xz[:, 0], self._wheel_xz[:, 1]
        self._s_wx, self._s_wz = wx, wz
        self._s_rel_wx, self._s_rel_wz = wx - self._joint[0], wz - self._joint[1]
        self._s_on_other = self._on_front != self._anchor_front
        self._s_col0 = self._sign_over_r * self._dx
        self._s_col1 = self._sign_over_r * self._dy
        self._s_neg_y_dx = -self._y * self._dx

    # ------------------------------------------------------------------ K(q)
    def inverse_batch(self, q: np.ndarray):
        """Return K for a batch of configurations (row by row, as :meth:`inverse`).

        :param q: array (N, 5) in :attr:`BodyConfiguration.NAMES` order.
        :returns: (K (N, n, 3), near_singular (N,), min_abs_cos (N,)).
        """
        q = np.asarray(q, dtype=float)
        if q.ndim != 2 or q.shape[1] != 5:
            raise ChugoError(f'configuration batch must have shape (N, 5), got {q.shape}')
        if not np.all(np.isfinite(q)):
            raise ChugoError('configuration batch contains non-finite values')
        matrix = np.empty((q.shape[0], self._n, 3))
        min_cos = np.empty(q.shape[0])
        for i, row in enumerate(q.tolist()):
            matrix[i], _, min_cos[i] = self._inverse_scalar(*row)
        return matrix, min_cos < self.min_cos, min_cos

    def _divide_scalar(self, num: float, den: float):
        """Return (num / den, |den|), bounded where |den| < min_cos.

        Near the singularity the sign of the ratio is arbitrary (it flips across it); a group
        moving backwards while the reference moves forwards is not physical there, so the
        bounded value is taken positive: |num| / min_cos.
        """
        abs_den = abs(den)
        if abs_den < self.min_cos:
            return abs(num) / self.min_cos, abs_den
        return num / den, abs_den

    def _inverse_scalar(self, theta_a, theta_b, a_r, a_m, a_f):
        """Return (K (n, 3), [k_rear, 1, k_front], min_abs_cos) for one configuration.

        The one implementation of K(q) (docs/kinematics.md), in ``math`` scalars: one q per
        call is what the nodes and the engines ask for, and numpy's per-call overhead on
        1-element arrays made the vectorised form 5x slower there. Each link is rigid, so
        the speeds of two points on it agree along it: s_here·cos(α_here − φ) =
        s_other·cos(α_other − φ). The anchor link (the one carrying the reference axle) gives
        the far group's ratio and the link's pitch rate; the joint's velocity then gives the
        group across the joint. ``test/kinematics_oracle.py`` keeps the vectorised form the
        test compares against, bit for bit.
        """
        k_rear, k_front, min_cos, c, s, c2, s2 = self._ratios_scalar(theta_a, theta_b, a_r,
                                                                     a_m, a_f)
        ratios = [k_rear, 1.0, k_front]
        # Horizontal x of every wheel relative to the reference axle.
        same_x = self._s_wx * c - self._s_wz * s
        jx0, jz0 = self._s_joint
        joint_x = jx0 * c - jz0 * s
        rel_x = self._s_rel_wx * c2 - self._s_rel_wz * s2
        x_h = np.where(self._s_on_other, joint_x + rel_x, same_x)
        matrix = np.empty((self._n, 3))
        matrix[:, 0] = self._s_col0 * np.array(ratios)[self._group_index]
        matrix[:, 1] = self._s_col1
        matrix[:, 2] = self._sign_over_r * (self._s_neg_y_dx + x_h * self._dy)
        return matrix, ratios, min_cos

    def _ratios_scalar(self, theta_a, theta_b, a_r, a_m, a_f):
        """Return (k_rear, k_front, min_abs_cos) and the links' cos, sin (anchor, other).

        The group ratios of :meth:`_inverse_scalar` (its first part), without K's rows.
        """
        cos, sin = math.cos, math.sin
        phi_rear_link = theta_b
        phi_front_link = theta_b + theta_a
        if self._anchor_front:
            phi_anchor, phi_other = phi_front_link, phi_rear_link
            far_alpha, other_alpha = a_f, a_r
        else:
            phi_anchor, phi_other = phi_rear_link, phi_front_link
            far_alpha, other_alpha = a_r, a_f
        c, s = cos(phi_anchor), sin(phi_anchor)
        fx, fz = self._s_far
        ax, az = fx * c - fz * s, fx * s + fz * c
        phi_ma = float(np.arctan2(az, ax))      # numpy's atan2 differs from libm's in ulps
        k_far, cos_far = self._divide_scalar(cos(a_m - phi_ma), cos(far_alpha - phi_ma))
        cos_m, sin_m = cos(a_m), sin(a_m)
        vax = k_far * cos(far_alpha) - cos_m
        vaz = k_far * sin(far_alpha) - sin_m
        omega = (vax * -az + vaz * ax) / self._s_length2
        jx0, jz0 = self._s_joint
        jx, jz = jx0 * c - jz0 * s, jx0 * s + jz0 * c
        vjx = cos_m - omega * jz
        vjz = sin_m + omega * jx
        c2, s2 = cos(phi_other), sin(phi_other)
        ox, oz = self._s_other_rel
        bx, bz = ox * c2 - oz * s2, ox * s2 + oz * c2
        phi_jb = float(np.arctan2(bz, bx))
        k_other, abs_den = self._divide_scalar(vjx * cos(phi_jb) + vjz * sin(phi_jb),
                                               cos(other_alpha - phi_jb))
        min_cos = min(cos_far, abs_den)
        if self._anchor_front:
            k_rear, k_front = k_other, k_far
        else:
            k_rear, k_front = k_far, k_other
        return float(k_rear), float(k_front), float(min_cos), c, s, c2, s2

    def inverse(self, q: BodyConfiguration) -> InverseResult:
        """Return K(q) (eq. 16, corrected) with its singularity flag.

        The result of the last call is kept: asking again for the same q returns the same
        (read-only) object.

        :raises ChugoError: if q has a non-finite value.
        """
        key = (q.theta_a, q.theta_b, q.alpha_rear, q.alpha_middle, q.alpha_front)
        memo = self._memo
        if memo is not None and memo[0] == key:
            return memo[1]
        if not all(math.isfinite(v) for v in key):
            raise ChugoError(f'non-finite body configuration {q}')
        matrix, ratios, min_cos = self._inverse_scalar(*(float(v) for v in key))
        matrix.setflags(write=False)
        result = InverseResult(matrix=matrix, group_ratios=dict(zip(GROUPS, ratios)),
                               near_singular=min_cos < self.min_cos, min_abs_cos=min_cos)
        self._memo = (key, result)
        return result

    @property
    def flat(self) -> InverseResult:
        """Return K at the flat configuration (the fixed model)."""
        return self._flat

    def inverse_for(self, q: BodyConfiguration, model: ReferenceModel) -> InverseResult:
        """Return K for a reference model: the flat K for FIXED, K(q) otherwise.

        This is the kinematics (odometry uses it); the α limit of the references is applied
        by :meth:`wheel_references` only.
        """
        if model is ReferenceModel.FIXED:
            return self._flat
        return self.inverse(q)

    def wheel_references(self, twist: Sequence[float], q: BodyConfiguration = FLAT,
                         model: ReferenceModel = ReferenceModel.PROPOSED):
        """Return (ω_ref (n,) [rad/s], InverseResult) for a body twist [ẋ, ẏ, θ̇] (eq. 15).

        PROPOSED and TRACTION clip every α to ±:attr:`alpha_max_rad` first (the face rule of
        docs/kinematics.md); ORACLE uses the true q as it is, FIXED the flat K.
        """
        twist = np.asarray(twist, dtype=float)
        if twist.shape != (3,) or not np.all(np.isfinite(twist)):
            raise ChugoError(f'body twist must be 3 finite numbers, got {twist!r}')
        if model in ESTIMATED_MODELS:
            q = limit_alpha(q, self.alpha_max_rad)
        result = self.inverse_for(q, model)
        return result.matrix @ twist, result

    def forward(self, q: BodyConfiguration = FLAT,
                model: ReferenceModel = ReferenceModel.PROPOSED) -> np.ndarray:
        """Return J(q) (3 × n), the least-squares left inverse of K(q) (eq. 13, corrected)."""
        return np.linalg.pinv(self.inverse_for(q, model).matrix)

    def body_twist(self, wheel_velocities: Sequence[float], q: BodyConfiguration = FLAT,
                   model: ReferenceModel = ReferenceModel.PROPOSED) -> np.ndarray:
        """Return the least-squares body twist [ẋ, ẏ, θ̇] from wheel velocities [rad/s]."""
        omega = np.asarray(wheel_velocities, dtype=float)
        if omega.shape != (self._n,) or not np.all(np.isfinite(omega)):
            raise ChugoError(f'expected {self._n} finite wheel velocities, got {omega!r}')
        return self.forward(q, model) @ omega

    def group_ratios(self, q: BodyConfiguration) -> dict:
        """Return each group's axle speed per unit reference speed, k_g(q).

        The numbers of ``inverse(q).group_ratios`` (the same code), without building K.

        :raises ChugoError: if q has a non-finite value.
        """
        key = (q.theta_a, q.theta_b, q.alpha_rear, q.alpha_middle, q.alpha_front)
        memo = self._memo
        if memo is not None and memo[0] == key:
            return memo[1].group_ratios
        if not all(math.isfinite(v) for v in key):
            raise ChugoError(f'non-finite body configuration {q}')
        k_rear, k_front, *_ = self._ratios_scalar(*(float(v) for v in key))
        return dict(zip(GROUPS, (k_rear, 1.0, k_front)))
