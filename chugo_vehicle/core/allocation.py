"""Load-aware torque allocation for the ``traction`` mode (no ROS).

Each wheel i can pass at most ``μ̂·N̂_i`` of traction to the ground, i.e. a torque of
``L_i = μ̂·N̂_i·r``. The PID's torques (eq. 17) ignore that: a lightly loaded wheel asked for
more spins, a heavily loaded one keeps headroom. The rule (``docs/traction.md``):

1. Wheels are classed by their push direction (the unit ``drive`` vector up to sign): the
   x-driving wheels and the lateral ones form separate classes, since only wheels pushing
   along the same line can stand in for each other.
2. In each class every wheel's push force ``f_i = sign_i·τ_i / r`` is clipped to ``±L_i/r``;
   the clipped-off excess of each sign is given to the class's wheels pushing the same way
   that have headroom, in proportion to their load N̂ (a wheel never beyond its own limit):
   the class's total push — the body force along that line — is kept.
3. If the headroom of a class is too small for its excess the allocation is infeasible: the
   plain PID torques are returned and the caller counts and warns.
4. Eq. (19)'s common saturation c = min(τmax/|τ_i|) is applied last, in every case.

Left–right symmetric wheels with equal loads receive equal shares, so a straight run gets no
yaw moment from the redistribution.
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
        classes = {}
        for i, w in enumerate(vehicle.wheels):
            dx, dy = w.drive
            key = (round(abs(dx), 6), round(dy if dx == 0.0 else math.copysign(1, dx) * dy, 6))
            classes.setdefault(key, []).append(i)
        self._classes = [np.array(c) for c in classes.values()]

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
                 torque_max_nm: float) -> AllocationResult:
        """Return the allocated, commonly saturated torques.

        :param torques: the PID torques τ_i of eq. (17) [N·m], finite.
        :param wheel_loads_n: N̂_i per wheel [N]; non-finite or negative entries count as 0.
        :param torque_max_nm: τmax of eq. (18), > 0.
        :raises ChugoError: on wrong lengths, non-finite torques or a bad τmax.
        """
        tau = np.asarray(torques, dtype=float)
        loads = np.asarray(wheel_loads_n, dtype=float)
        if tau.shape != (self.n,) or loads.shape != (self.n,):
            raise ChugoError(f'allocation: expected {self.n} torques and loads, got '
                             f'{tau.shape} and {loads.shape}')
        if not np.all(np.isfinite(tau)):
            raise ChugoError('allocation: non-finite torque')
        if not math.isfinite(torque_max_nm) or torque_max_nm <= 0.0:
            raise ChugoError(f'allocation: torque_max_nm must be finite and > 0, '
                             f'got {torque_max_nm}')
        loads = np.where(np.isfinite(loads) & (loads > 0.0), loads, 0.0)
        push = self._sign * tau                      # f_i·r along +drive [N·m]
        limit = np.minimum(self.mu * loads * self.r, 1e9)
        out = push.copy()
        feasible = True
        for members in self._classes:
            moved = self._redistribute(push[members], limit[members], loads[members])
            if moved is None:
                feasible = False
                break
            out[members] = moved
        if not feasible:
            out = push
        allocated = self._sign * out
        saturated, c = saturate_common(allocated, torque_max_nm)      # eq. (19), last
        return AllocationResult(torque_nm=saturated, c=c, feasible=feasible,
                                moved_nm=float(np.sum(np.abs(allocated - tau))))

    @staticmethod
    def _redistribute(push, limit, loads):
        """Return one class's pushes within ±limit with the sum of each sign kept, or None."""
        clipped = np.clip(push, -limit, limit)
        for sign in (1.0, -1.0):
            excess = float(np.sum(sign * (push - clipped) * (sign * push > 0.0)))
            if excess <= 0.0:
                continue
            # Wheels already pushing this way (or idle) with headroom take the excess.
            takers = (sign * clipped >= 0.0) & (sign * clipped < limit)
            room = np.where(takers, limit - sign * clipped, 0.0)
            if float(room.sum()) < excess:
                return None
            tolerance = 1e-12 * max(1.0, float(np.max(np.abs(push))))
            for _ in range(len(push)):            # water-filling: at most n rounds
                weight = np.where(takers, np.maximum(loads, 1e-12), 0.0)
                give = np.minimum(excess * weight / weight.sum(), room)
                clipped = clipped + sign * give
                room = room - give
                excess -= float(give.sum())
                takers = takers & (room > tolerance)
                if excess <= tolerance or not np.any(takers):
                    break
        return clipped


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
