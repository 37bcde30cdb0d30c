"""Static/kinetic Coulomb friction per contact, switched by the contact's slip speed.

Bullet has one friction coefficient per body pair (the product of the two bodies' values) and
no static/dynamic distinction. :class:`StaticKineticFriction` keeps one stick/slide state per
contact and returns the coefficient to set before the next physics step: μs while the contact
sticks, μk while it slides. Transition (hysteretic, so a contact at the threshold does not
chatter between the two values on alternate steps):

- a sticking contact starts sliding when its slip speed exceeds ``slide_speed_mps`` (10 mm/s);
- a sliding contact sticks again when its slip speed falls below ``stick_speed_mps`` (5 mm/s).

A contact without ground contact resets to sticking (a wheel lands at rest relative to the
ground as far as we know). The slip speed is that of the wheel's material point at the contact,
along the wheel's drive direction (:func:`contact_slip_speeds`): an omni wheel's free rollers
move along the axle without slip, so that component is no friction slip.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from chugo_vehicle.core.errors import ChugoError

SLIDE_SPEED_MPS = 0.010     # stick → slide above this contact slip speed
STICK_SPEED_MPS = 0.005     # slide → stick below this


@dataclass(frozen=True)
class FrictionPair:
    """Static and kinetic friction coefficients (μk ≤ μs)."""

    mu_static: float
    mu_kinetic: float

    def __post_init__(self):
        """Check 0 < μk ≤ μs (finite)."""
        s, k = float(self.mu_static), float(self.mu_kinetic)
        if not (np.isfinite(s) and np.isfinite(k)) or k <= 0.0 or s <= 0.0:
            raise ChugoError(f'friction: mu_static ({s}) and mu_kinetic ({k}) must be '
                             'finite and > 0')
        if k > s:
            raise ChugoError(f'friction: mu_kinetic ({k}) must not exceed mu_static ({s})')


class StaticKineticFriction:
    """Stick/slide state machine per contact; :meth:`update` returns each contact's μ."""

    def __init__(self, pair: FrictionPair, n: int, slide_speed_mps: float = SLIDE_SPEED_MPS,
                 stick_speed_mps: float = STICK_SPEED_MPS):
        if not 0.0 < stick_speed_mps <= slide_speed_mps:
            raise ChugoError('friction: need 0 < stick_speed_mps <= slide_speed_mps')
        self.pair = pair
        self.slide_speed_mps = float(slide_speed_mps)
        self.stick_speed_mps = float(stick_speed_mps)
        self.sliding = np.zeros(n, dtype=bool)
        self._mu = np.array([pair.mu_static, pair.mu_kinetic])

    @property
    def mu(self) -> np.ndarray:
        """Return the coefficient of each contact for its current state."""
        return np.where(self.sliding, self._mu[1], self._mu[0])

    def update(self, slip_speed_mps: np.ndarray, in_contact: np.ndarray) -> np.ndarray:
        """Advance the states from the slip speeds [m/s] of one step; return μ per contact."""
        slip = np.abs(np.asarray(slip_speed_mps, dtype=float))
        contact = np.asarray(in_contact, dtype=bool)
        start = ~self.sliding & (slip > self.slide_speed_mps)
        stop = self.sliding & (slip < self.stick_speed_mps)
        self.sliding = (self.sliding | start) & ~stop & contact
        return self.mu


def contact_slip_speeds(contacts, link_index: dict, link_states, axles) -> tuple:
    """Return (slip speed [m/s], in contact) per wheel from one ``getContactPoints`` answer.

    :param contacts: the robot's contact points (``getContactPoints(bodyA=robot)``); contacts
        with the robot itself are skipped by the caller.
    :param link_index: Bullet link index → wheel position in the result.
    :param link_states: ``getLinkStates(..., computeLinkVelocity=1)`` of the wheel links, in
        wheel order ([0] CoM position, [6] linear, [7] angular velocity, world frame).
    :param axles: per wheel the unit axle direction (world, 3 floats), or ``None`` for the
        full tangential slip (a body without rollers).

    Each wheel's slip is the force-weighted mean over its contact points of the material
    point's velocity along the drive direction ``axle × normal``. Plain float arithmetic:
    this runs every physics step on a handful of contacts, where numpy's per-call overhead
    would cost more than Bullet's step itself.
    """
    n = len(link_states)
    weighted = [0.0] * n
    force = [0.0] * n
    for c in contacts:
        i = link_index.get(c[3])
        f = c[9]
        if i is None or f <= 0.0:
            continue
        state = link_states[i]
        (px, py, pz), (cx, cy, cz) = c[5], state[0]
        (vx, vy, vz), (wx, wy, wz) = state[6], state[7]
        ox, oy, oz = px - cx, py - cy, pz - cz
        vx, vy, vz = vx + wy * oz - wz * oy, vy + wz * ox - wx * oz, vz + wx * oy - wy * ox
        nx, ny, nz = c[7]
        vn = vx * nx + vy * ny + vz * nz
        tx, ty, tz = vx - vn * nx, vy - vn * ny, vz - vn * nz
        if axles is None:
            slip = math.sqrt(tx * tx + ty * ty + tz * tz)
        else:
            ax, ay, az = axles[i]
            dx, dy, dz = ay * nz - az * ny, az * nx - ax * nz, ax * ny - ay * nx
            norm = math.sqrt(dx * dx + dy * dy + dz * dz)
            slip = abs(tx * dx + ty * dy + tz * dz) / norm if norm > 1e-9 else 0.0
        weighted[i] += f * slip
        force[i] += f
    contact = np.array(force) > 0.0
    slip = np.array([w / f if f > 0.0 else 0.0 for w, f in zip(weighted, force)])
    return slip, contact


def axle_directions(link_states) -> list:
    """Return each wheel link's local y axis (its axle) in the world, from its quaternion."""
    out = []
    for state in link_states:
        x, y, z, w = state[1]
        out.append((2.0 * (x * y - z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + x * w)))
    return out
