"""Load-aware torque allocation for the ``traction`` mode (no ROS).

Each wheel i can pass at most ``μ̂·N̂_i`` of traction to the ground, i.e. a torque of
``L_i = μ̂·N̂_i·r``. The PID's torques (eq. 17) ignore that: a lightly loaded wheel asked for
more spins, a heavily loaded one keeps headroom. The rule (``docs/traction.md`` §2):

1. Only x-driving wheels whose grounds have parallel tangents can stand in for each other:
   a wheel's traction acts along its group's ground tangent (contact angle α), and at a face
   (α ≈ 90°) the normal load N̂ is itself the reaction to the push of the wheels behind —
   moving their torque to the wheel at the face lowers the very load that limit stands on.
   The x-driving wheels are therefore split into *tangent sets*: groups whose α differ by at
   most :data:`TANGENT_TOLERANCE_RAD` (single linkage). The lateral wheels are left alone:
   two lateral wheels at different x cannot trade force without a yaw moment.
2. In each set every push ``p_i = sign_i·τ_i`` is kept inside ``±L_i`` by the smallest change
   weighted by the load, ``min Σ Δ_i²/N̂_i``, that keeps the set's total push Σp (the force
   along the tangent) *and* its yaw moment Σ y_i·p_i (an active-set least squares: wheels
   beyond their limit are fixed at it, the others share the rest in proportion to N̂,
   shifted along y so the moment stays).
3. If a set cannot meet both sums inside its limits the allocation is infeasible: the plain
   PID torques are returned and the caller counts and warns.
4. While any group stands at a face (α ≥ :data:`FACE_ANGLE_RAD`) nothing is capped: the
   face's normal load — the lift its wheel can get — grows with every newton the others push,
   and a cap below their true limit (N̂ is 10–30 N off there) takes lift away, while torque
   above it only spins a wheel that slips already.
5. Eq. (19)'s common saturation c = min(τmax/|τ_i|) is applied last, in every case.

Before that, :meth:`TorqueAllocator.share_integrals` moves the integral terms of each tangent
set toward their load-proportional split (same set push, same yaw moment): per-wheel
integrators on wheels the ground ties together otherwise wind against each other into an
internal force that the caps then make larger (docs/traction.md §6–7).
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.pid import saturate_common
from chugo_vehicle.core.vehicle import VehicleDescription

#: Default μ̂: Table I's static friction (the ``paper`` profile).
DEFAULT_TRACTION_MU = 0.4
#: Default share of :meth:`TorqueAllocator.share_integrals` per control step (chosen on the
#: tuning plants, ``bench/traction_slope.py --part sharing``; docs/traction.md §7).
DEFAULT_INTEGRAL_SHARING = 0.2
#: Groups whose contact angles differ by at most this share a tangent set [rad]: a force
#: moved between tangents δ apart turns by δ, a side force of ≤ 17 % of the moved force.
TANGENT_TOLERANCE_RAD = math.radians(10.0)
#: A group whose contact angle is at least this stands at a face [rad] (cos = ½: more face
#: than floor, the kinematics' α limit): the allocation then leaves every torque alone.
FACE_ANGLE_RAD = math.radians(60.0)


@dataclass(frozen=True)
class AllocationResult:
    """The torques the motors get and how they were found."""

    torque_nm: np.ndarray      # (n,) after the allocation and the common saturation
    c: float                   # common saturation factor of eq. (19), (0, 1]
    feasible: bool             # False: fell back to the plain PID torques
    moved_nm: float            # total |Δτ| the allocation moved between wheels [N·m]


class TorqueAllocator:
    """Redistribute PID torques inside each wheel's friction limit μ̂·N̂·r.

    :param vehicle: the validated description.
    :param mu: the friction coefficient assumed, μ̂ > 0.
    """

    def __init__(self, vehicle: VehicleDescription, mu: float = DEFAULT_TRACTION_MU):
        self.r = vehicle.wheel_radius_m
        self.n = len(vehicle.wheels)
        self.mu = self._check_mu(mu)
        self._sign = np.array([float(w.sign) for w in vehicle.wheels])
        # Push along base_link x: sign·drive_x (a mirrored x wheel pushes along −drive).
        self._x_wheels = np.array([i for i, w in enumerate(vehicle.wheels) if w.drives_x])
        self._x_dir = np.array([math.copysign(1.0, w.drive[0]) for w in vehicle.wheels])
        self._y = np.array([w.position_m[1] for w in vehicle.wheels])
        self._last_ground = None      # (key, result) of the last _ground call

    def _ground(self, loads: np.ndarray, alpha: np.ndarray):
        """Return (clean loads, clean angles, tangent sets or None at a face).

        Non-finite or negative loads count as 0 (capped at 1e9 N), non-finite angles as 0.
        While a group stands at a face (:data:`FACE_ANGLE_RAD`) the sets are None: neither
        the allocation nor the integral sharing acts. The traction step asks twice per
        sample with the same arrays (:func:`allocate_traction`): the last answer is kept.
        """
        key = loads.tobytes() + alpha.tobytes()
        if self._last_ground is not None and self._last_ground[0] == key:
            return self._last_ground[1]
        loads = np.where(np.isfinite(loads) & (loads > 0.0), np.minimum(loads, 1e9), 0.0)
        alpha = np.where(np.isfinite(alpha), alpha, 0.0)
        # At a face the face's normal load is the push of the others: every newton they push
        # is lift for the wheel at the face, so none of them is capped (docs/traction.md §2).
        at_face = bool(np.any(alpha[self._x_wheels] >= FACE_ANGLE_RAD))
        result = (loads, alpha, None if at_face else self.tangent_sets(alpha))
        self._last_ground = (key, result)
        return result

    @staticmethod
    def _check_mu(mu: float) -> float:
        if isinstance(mu, bool) or not isinstance(mu, (int, float)) or \
                not math.isfinite(mu) or mu <= 0.0:
            raise ChugoError(f'traction_mu must be finite and > 0, got {mu!r}')
        return float(mu)

    def set_mu(self, mu: float) -> None:
        """Replace μ̂."""
        self.mu = self._check_mu(mu)

    def allocate(self, torques: Sequence[float], wheel_loads_n: Sequence[float],
                 torque_max_nm: float,
                 contact_angles_rad: Sequence[float] | None = None) -> AllocationResult:
        """Return the allocated, commonly saturated torques.

        :param torques: the PID torques τ_i of eq. (17) [N·m], finite.
        :param wheel_loads_n: N̂_i per wheel [N]; non-finite or negative entries count as 0.
        :param torque_max_nm: τmax of eq. (18), > 0.
        :param contact_angles_rad: α of each wheel's group [rad] (``LoadEstimate.wheel_alpha``);
            None: every ground parallel (flat). Non-finite entries count as 0.
        :raises ChugoError: on wrong lengths, non-finite torques or a bad τmax.
        """
        tau = np.asarray(torques, dtype=float)
        loads = np.asarray(wheel_loads_n, dtype=float)
        alpha = np.zeros(self.n) if contact_angles_rad is None else \
            np.asarray(contact_angles_rad, dtype=float)
        if tau.shape != (self.n,) or loads.shape != (self.n,) or alpha.shape != (self.n,):
            raise ChugoError(f'allocation: expected {self.n} torques, loads and angles, got '
                             f'{tau.shape}, {loads.shape} and {alpha.shape}')
        if not np.all(np.isfinite(tau)):
            raise ChugoError('allocation: non-finite torque')
        if not math.isfinite(torque_max_nm) or torque_max_nm <= 0.0:
            raise ChugoError(f'allocation: torque_max_nm must be finite and > 0, '
                             f'got {torque_max_nm}')
        loads, alpha, sets = self._ground(loads, alpha)
        push = self._sign * self._x_dir * tau        # traction torque along +x [N·m]
        limit = self.mu * loads * self.r
        out = push.copy()
        feasible = True
        for members in sets or []:
            moved = self._redistribute(push[members], limit[members], loads[members],
                                       self._y[members])
            if moved is None:
                feasible = False
                break
            out[members] = moved
        allocated = self._sign * self._x_dir * out if feasible else tau
        saturated, c = saturate_common(allocated, torque_max_nm)      # eq. (19), last
        return AllocationResult(torque_nm=saturated, c=c, feasible=feasible,
                                moved_nm=float(np.sum(np.abs(allocated - tau))))

    def share_integrals(self, integral_nm: Sequence[float], wheel_loads_n: Sequence[float],
                        contact_angles_rad: Sequence[float], share: float) -> np.ndarray:
        """Return the integral torques moved ``share`` of the way to each set's split.

        For every tangent set of three or more x wheels (two: the split that keeps both sums
        is the pushes themselves), the integral pushes ``I_i`` are replaced by
        ``I_i + share·(N̂_i·(λ₁ + λ₂·y_i) − I_i)``, λ chosen so that the set's Σ I and
        Σ y·I are kept: the part of the integrators that pushes wheels against each other
        decays by ``1 − share`` per control step, the part that moves the body stays.
        Lateral wheels, sets whose loaded wheels cannot carry both sums (unloaded, or one
        loaded wheel) and every wheel while a group stands at a face
        (:data:`FACE_ANGLE_RAD`, as :meth:`allocate`) keep their integrals.

        :param integral_nm: ki·∫e of every wheel [N·m] (:attr:`WheelPid.integral_torque_nm`).
        :param wheel_loads_n: N̂_i [N]; non-finite or negative entries count as 0.
        :param contact_angles_rad: α of each wheel's group [rad]; non-finite count as 0.
        :param share: fraction in [0, 1] moved per call.
        """
        integral = np.asarray(integral_nm, dtype=float)
        loads = np.asarray(wheel_loads_n, dtype=float)
        alpha = np.asarray(contact_angles_rad, dtype=float)
        if integral.shape != (self.n,) or loads.shape != (self.n,) or \
                alpha.shape != (self.n,) or not np.all(np.isfinite(integral)):
            raise ChugoError(f'allocation: expected {self.n} finite integral torques, loads '
                             'and angles')
        if not 0.0 <= share <= 1.0:
            raise ChugoError(f'allocation: integral share must be in [0, 1], got {share}')
        if share == 0.0:
            return integral.copy()
        loads, alpha, sets = self._ground(loads, alpha)
        if sets is None:
            return integral.copy()
        direction = self._sign * self._x_dir
        push = direction * integral
        out = push.copy()
        for members in sets:
            if len(members) < 3 or loads[members].sum() <= 0.0:
                continue
            w, y = np.maximum(loads[members], 1e-9), self._y[members]
            a = np.vstack([np.ones_like(y), y])           # rows: Σ I, Σ y·I
            target = a @ push[members]
            lam, *_ = np.linalg.lstsq((a * w) @ a.T, target, rcond=None)
            split = w * (a.T @ lam)
            scale = max(1.0, float(np.max(np.abs(push[members]))))
            if not np.all(np.isfinite(split)) or \
                    float(np.max(np.abs(a @ split - target))) > 1e-9 * scale:
                continue        # the loaded wheels cannot carry both sums: leave the set
            out[members] += share * (split - push[members])
        shared = direction * out
        return shared if np.all(np.isfinite(shared)) else integral.copy()

    def tangent_sets(self, alpha: np.ndarray) -> list:
        """Return the x-driving wheels split by their grounds' tangent (index arrays)."""
        idx = self._x_wheels
        order = idx[np.argsort(alpha[idx], kind='stable')]
        sets, current = [], [order[0]]
        for i in order[1:]:
            if alpha[i] - alpha[current[-1]] <= TANGENT_TOLERANCE_RAD:
                current.append(i)
            else:
                sets.append(np.array(sorted(current)))
                current = [i]
        sets.append(np.array(sorted(current)))
        return sets

    @staticmethod
    def _redistribute(push, limit, loads, y):
        """Return one set's pushes within ±limit keeping Σp and Σy·p, or None if impossible.

        Active-set weighted least squares: ``min Σ Δ²/N̂`` subject to the two sums, the wheels
        beyond their limit fixed at it; at most one round per wheel.
        """
        if np.all(np.abs(push) <= limit):
            return push
        a = np.vstack([np.ones_like(y), y])           # rows: Σp, Σy·p
        target = a @ push
        scale = max(1.0, float(np.max(np.abs(push))))
        fixed = np.zeros(len(push), dtype=bool)
        q = push.copy()
        for _ in range(len(push) + 1):
            over = ~fixed & (np.abs(q) > limit * (1.0 + 1e-12))
            if not over.any():
                break
            fixed |= over
            q = np.where(fixed, np.clip(q, -limit, limit), push)
            free = ~fixed
            if not free.any():
                break
            w = np.maximum(loads[free], 1e-12 * max(1.0, float(loads.max())))
            af = a[:, free]
            rhs = target - a @ q
            lam, *_ = np.linalg.lstsq((af * w) @ af.T, rhs, rcond=None)
            q[free] = q[free] + w * (af.T @ lam)
        residual = float(np.max(np.abs(a @ q - target)))
        if not np.all(np.isfinite(q)) or residual > 1e-9 * scale or \
                np.any(np.abs(q) > limit * (1.0 + 1e-9) + 1e-12):
            return None
        return np.clip(q, -limit, limit)


def allocate_traction(allocator: TorqueAllocator, pid, raw: np.ndarray,
                      wheel_loads_n: np.ndarray, contact_angles_rad: np.ndarray,
                      torque_max_nm: float, share: float) -> AllocationResult:
    """Run the traction mode's step after eq. (17): shared integrals, then the allocation.

    ``pid`` (a :class:`~chugo_vehicle.core.pid.WheelPid` just updated, whose raw torques are
    ``raw``) gets its integrators moved by :meth:`TorqueAllocator.share_integrals`, ``raw``
    the same change; then :meth:`TorqueAllocator.allocate` (eq. 19 last). One function for
    the node and the core engine.
    """
    if share > 0.0 and pid.gains.ki > 0.0:
        before = pid.integral_torque_nm
        pid.set_integral_torque(allocator.share_integrals(before, wheel_loads_n,
                                                          contact_angles_rad, share))
        raw = np.asarray(raw, dtype=float) + (pid.integral_torque_nm - before)
    return allocator.allocate(raw, wheel_loads_n, torque_max_nm, contact_angles_rad)


def matched_configuration(configs, t: float, timeout_s: float):
    """Return the configuration the allocation uses for the wheel sample at ``t`` [s].

    ``configs``: (stamp [s], configuration) pairs in stamp order. The newest one stamped
    strictly before ``t`` — the reference's rule — if it is at most ``timeout_s`` older;
    else None (no fresh configuration: eq. (19) alone).
    """
    for stamp, value in reversed(configs):
        if stamp < t:
            return value if t - stamp <= timeout_s else None
    return None
