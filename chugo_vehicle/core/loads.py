"""Normal-load estimate of every wheel from the body configuration (statics, no ROS).

The vehicle is the planar two-link chain of :mod:`chugo_vehicle.core.kinematics`: the rear
link carries the rear and middle axle lines, the front link hangs on the passive pitch joint
J. Each axle group g touches its ground at the contact angle α_g; its contact force is
``F_g = N_g·n_g + T_g·t_g`` with the tangent ``t_g = (cos α, sin α)`` and the normal
``n_g = (−sin α, cos α)``, applied at ``P_g = axle_g − r·n_g``.

Quasi-static equilibrium gives four equations (``docs/traction.md`` derives them): the whole
vehicle's forces along x and z and its moment about J, and the front link's moment about J
(the joint is passive, so it carries no moment). The six unknowns N_g, T_g need two
assumptions: every group uses the same share of its load as traction, ``T_g = s·N_g``
(the load-proportional split an ideal allocation aims at), so s is the *friction needed*;
and within a group the load splits equally over its wheels (a rigid axle line on equally
compliant contacts, roll level). The four equations are then linear in N for a given s and
consistent only at the roots of a cubic in s; the root of least |s| is taken.

Within a group the wheels of one axle line share its load on equally compliant contacts,
except that a lateral wheel (one pushing along y) is a disc whose plane contains y: when its
link pitches by φ the disc cambers and its lowest rim point rises by r·(1 − cos φ) against the
x-driving wheels, which are discs in the x–z plane and keep their reach. Beyond a few degrees
that lift exceeds the contacts' static sinkage and the lateral wheel carries nothing
(:data:`LATERAL_UNLOAD_RAD`; ``docs/traction.md`` §1).
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.kinematics import BodyConfiguration
from chugo_vehicle.core.vehicle import GROUPS, VehicleDescription

#: Standard gravity [m/s²].
GRAVITY_MPS2 = 9.80665
#: The friction share s is searched within ±this (beyond it no real vehicle holds).
MAX_FRICTION_DEMAND = 10.0
#: Link pitch at which a lateral wheel's camber lift r·(1 − cos φ) reaches the static sinkage
#: of the x-driving wheels (≈ 0.25 mm: ≈ 25 N on 1e5 N/m contacts, r = 66 mm → 5°); its
#: share of the axle line's load falls linearly in (1 − cos φ) from 1 at level to 0 here.
LATERAL_UNLOAD_RAD = math.radians(5.0)


@dataclass(frozen=True)
class LoadEstimate:
    """N̂ per group and per wheel, and the friction the configuration needs."""

    group_n: np.ndarray        # (3,) rear, middle, front normal load [N], >= 0
    wheel_n: np.ndarray        # (n,) per wheel, description order [N], >= 0
    wheel_alpha: np.ndarray    # (n,) contact angle α of each wheel's group [rad]
    friction_demand: float     # s = T_g / N_g, the same for every group (signed, + = forward)
    consistent: bool           # False: no static solution, a clipped fallback was returned


def _rot(x: float, z: float, phi: float):
    c, s = math.cos(phi), math.sin(phi)
    return x * c - z * s, x * s + z * c


def _cross(r, f) -> float:
    """Moment about y (x–z plane, counter-clockwise = nose-up positive) of f at r."""
    return r[0] * f[1] - r[1] * f[0]


class LoadModel:
    """Quasi-static normal loads of one vehicle description.

    :param vehicle: the validated description.
    :param gravity_mps2: gravitational acceleration [m/s²].
    """

    def __init__(self, vehicle: VehicleDescription, gravity_mps2: float = GRAVITY_MPS2):
        if not math.isfinite(gravity_mps2) or gravity_mps2 <= 0.0:
            raise ChugoError(f'gravity must be finite and > 0, got {gravity_mps2}')
        self.vehicle = vehicle
        self.g = float(gravity_mps2)
        self.r = vehicle.wheel_radius_m
        jx, _, jz = vehicle.pitch_joint.position_m
        self._joint = (jx, jz)
        self._axles = {g: vehicle.group_position(g) for g in GROUPS}
        self._links = {name: (link.mass_kg, (link.com_m[0], link.com_m[2]))
                       for name, link in vehicle.links.items()}
        self._group_link = {g: vehicle.group_link(g) for g in GROUPS}
        self._group_index = np.array([GROUPS.index(w.group) for w in vehicle.wheels])
        self._lateral = np.array([not w.drives_x for w in vehicle.wheels])
        self._on_front = np.array([w.link == 'front' for w in vehicle.wheels])
        self.weight_n = vehicle.total_mass_kg * self.g

    def _place(self, x: float, z: float, link: str, q: BodyConfiguration):
        """Return the world (x, z) relative to J of a flat-configuration point on ``link``."""
        jx, jz = self._joint
        phi = q.theta_b if link == 'rear' else q.theta_b + q.theta_a
        if link == 'rear':
            # The rear link rotates about the base_link origin; express relative to J.
            wx, wz = _rot(x, z, phi)
            jwx, jwz = _rot(jx, jz, q.theta_b)
            return wx - jwx, wz - jwz
        return _rot(x - jx, z - jz, phi)

    def _system(self, q: BodyConfiguration):
        """Return (A0, A1, b): the equilibrium A(s)·N = b with A(s) = A0 + s·A1 (4 × 3)."""
        alphas = (q.alpha_rear, q.alpha_middle, q.alpha_front)
        a0 = np.zeros((4, 3))
        a1 = np.zeros((4, 3))
        for k, group in enumerate(GROUPS):
            al = alphas[k]
            normal = (-math.sin(al), math.cos(al))
            tangent = (math.cos(al), math.sin(al))
            ax, az = self._place(*self._axles[group], self._group_link[group], q)
            contact = (ax - self.r * normal[0], az - self.r * normal[1])
            on_front = self._group_link[group] == 'front'
            for col, vec in ((a0, normal), (a1, tangent)):
                col[0, k] = vec[0]
                col[1, k] = vec[1]
                col[2, k] = _cross(contact, vec)
                col[3, k] = _cross(contact, vec) if on_front else 0.0
        b = np.zeros(4)
        for name, (mass, (cx, cz)) in self._links.items():
            weight = (0.0, -mass * self.g)
            moment = _cross(self._place(cx, cz, name, q), weight)
            b[1] -= weight[1]
            b[2] -= moment
            if name == 'front':
                b[3] -= moment
        return a0, a1, b

    def estimate(self, q: BodyConfiguration) -> LoadEstimate:
        """Return the load estimate for configuration q.

        :raises ChugoError: if q has a non-finite value.
        """
        if not q.is_finite():
            raise ChugoError(f'non-finite body configuration {q}')
        a0, a1, b = self._system(q)
        best = None
        for share in self._friction_shares(a0, a1, b):
            group, *_ = np.linalg.lstsq(a0 + share * a1, b, rcond=None)
            if np.all(np.isfinite(group)) and np.all(group >= -1e-6 * self.weight_n):
                best = (share, np.clip(group, 0.0, None))
                break
        consistent = best is not None
        if best is None:
            # No static solution with every group pressing: a group lifts off or the chain
            # would move. Fall back to the traction-free loads, clipped at zero.
            group, *_ = np.linalg.lstsq(a0, b, rcond=None)
            if not np.all(np.isfinite(group)):
                group = np.full(3, self.weight_n / 3.0)
            best = (0.0, np.clip(group, 0.0, None))
        s, group = best
        alphas = np.array([q.alpha_rear, q.alpha_middle, q.alpha_front])
        return LoadEstimate(group_n=group, wheel_n=self.split(group, q),
                            wheel_alpha=alphas[self._group_index], friction_demand=float(s),
                            consistent=consistent)

    def split(self, group_n: np.ndarray, q: BodyConfiguration) -> np.ndarray:
        """Return the per-wheel loads of the group loads ``group_n`` at configuration q.

        x-driving wheels of a group share equally; a lateral wheel takes the share
        ``f = max(0, 1 − (1 − cos φ)/(1 − cos φ0))`` of one wheel, φ its link's pitch
        (θb rear, θb + θa front), φ0 = :data:`LATERAL_UNLOAD_RAD`.
        """
        pitch = np.where(self._on_front, q.theta_b + q.theta_a, q.theta_b)
        lift = (1.0 - np.cos(pitch)) / (1.0 - math.cos(LATERAL_UNLOAD_RAD))
        weight = np.where(self._lateral, np.clip(1.0 - lift, 0.0, 1.0), 1.0)
        total = np.bincount(self._group_index, weights=weight, minlength=3)
        return np.asarray(group_n)[self._group_index] * weight / total[self._group_index]

    @staticmethod
    def _friction_shares(a0, a1, b):
        """Return the real s making [A0 + s·A1 | b] singular, least |s| first."""
        samples = np.array([-1.0, 0.0, 1.0, 2.0])
        dets = [np.linalg.det(np.column_stack([a0 + s * a1, b])) for s in samples]
        coeffs = np.polyfit(samples, dets, 3)
        scale = max(float(np.max(np.abs(coeffs))), 1e-300)
        coeffs = np.where(np.abs(coeffs) < 1e-12 * scale, 0.0, coeffs)
        coeffs = np.trim_zeros(coeffs, 'f')
        if coeffs.size == 0:
            return [0.0]             # every s balances (degenerate): no traction needed
        if coeffs.size == 1:
            return []
        roots = np.roots(coeffs)
        real = roots[np.abs(roots.imag) <= 1e-9 * np.maximum(1.0, np.abs(roots.real))].real
        real = real[np.abs(real) <= MAX_FRICTION_DEMAND]
        return [float(v) for v in real[np.argsort(np.abs(real))]]
