"""The trail: a polyline of axle-centre positions in the sagittal plane, with arc length.

The front axle draws it and the other axles are placed on it (``core/estimator.py``,
``docs/estimator.md``). Lookups by arc length (:meth:`Trail.at`, :meth:`Trail.tangent`) and
the nearest trail point of a query point (:meth:`Trail.project`) are what the estimator
asks of it several times per update.
"""
from __future__ import annotations

import math

import numpy as np


#: project() prunes far segments (exactly) when it would otherwise test more than this many.
PRUNE_MIN_SEGMENTS = 48
#: ... and at least this many points (one point against every segment is cheap already).
PRUNE_MIN_POINTS = 8
#: Closest segments (by bounding box) whose distances bound the search.
PRUNE_SEED_SEGMENTS = 6
#: Rounding margin of the pruning bound [m].
PRUNE_MARGIN_M = 1e-9

class Trail:
    """A polyline of axle-centre positions with arc-length lookup.

    The per-segment arrays (start, direction, squared length; x and z contiguous) are kept
    between calls and rebuilt only when the trail changes: :meth:`project` and :meth:`at`
    run several times per estimator update on the same trail.
    """

    def __init__(self, points: np.ndarray):
        self.points = np.asarray(points, dtype=float)
        self._update_arc()

    def _update_arc(self):
        pts = self.points
        seg = np.diff(pts, axis=0)
        self.seg_len = np.hypot(seg[:, 0], seg[:, 1])
        self.arc = np.concatenate([[0.0], np.cumsum(self.seg_len)])
        self._length = float(self.arc[-1])
        self._px = np.ascontiguousarray(pts[:, 0])
        self._pz = np.ascontiguousarray(pts[:, 1])
        self._ax, self._az = self._px[:-1], self._pz[:-1]
        self._dx = np.ascontiguousarray(seg[:, 0])
        self._dz = np.ascontiguousarray(seg[:, 1])
        self._length2 = np.maximum(self._dx * self._dx + self._dz * self._dz, 1e-18)
        self._sqrt_length2 = np.sqrt(self._length2)
        # Segment bounding boxes, for pruning in project().
        self._bx0 = np.minimum(self._px[:-1], self._px[1:])
        self._bx1 = np.maximum(self._px[:-1], self._px[1:])
        self._bz0 = np.minimum(self._pz[:-1], self._pz[1:])
        self._bz1 = np.maximum(self._pz[:-1], self._pz[1:])

    @property
    def length(self) -> float:
        return self._length

    def append(self, point: np.ndarray):
        self.points = np.vstack([self.points, point])
        self._update_arc()

    def prune_before(self, sigma: float) -> float:
        """Drop points entirely before arc length ``sigma``; return the arc shift."""
        keep = int(np.searchsorted(self.arc, sigma, side='right')) - 1
        if keep <= 0:
            return 0.0
        shift = float(self.arc[keep])
        self.points = self.points[keep:]
        self._update_arc()
        return shift

    def at(self, sigma):
        """Return the point(s) at arc length(s) ``sigma`` (clamped to the trail)."""
        sigma = np.clip(sigma, 0.0, self._length)
        x = np.interp(sigma, self.arc, self._px)
        z = np.interp(sigma, self.arc, self._pz)
        return np.stack([x, z], axis=-1)

    def at_xz(self, sigma: float) -> tuple[float, float]:
        """Return the point at one arc length as floats (as :meth:`at`)."""
        sigma = min(max(sigma, 0.0), self._length)
        return (float(np.interp(sigma, self.arc, self._px)),
                float(np.interp(sigma, self.arc, self._pz)))

    def tangent(self, sigma: float, half_chord: float) -> float:
        """Return the direction [rad] of the chord centred on ``sigma``."""
        length = self._length
        lo = max(0.0, sigma - half_chord)
        hi = min(length, sigma + half_chord)
        if hi - lo < 1e-9:
            lo, hi = max(0.0, length - 2 * half_chord), length
        ax, az = self.at_xz(lo)
        bx, bz = self.at_xz(hi)
        return math.atan2(bz - az, bx - ax)

    def project(self, points: np.ndarray, sigma_max: float | None = None):
        """Return (distance, arc length) of the nearest trail point for each of ``points``."""
        pts = np.atleast_2d(points)
        ax, az, dx, dz = self._ax, self._az, self._dx, self._dz
        length2 = self._length2
        sqrt_length2 = self._sqrt_length2
        n = len(dx)
        if sigma_max is not None:
            n = max(1, int(np.searchsorted(self.arc, sigma_max, side='right')))
        qx, qz = pts[:, 0:1], pts[:, 1:2]
        index = None
        if n > PRUNE_MIN_SEGMENTS and len(pts) >= PRUNE_MIN_POINTS:
            index = self._near_segments(pts, n)
            ax, az, dx, dz = ax[index], az[index], dx[index], dz[index]
            length2 = length2[index]
        elif n < len(dx):
            ax, az, dx, dz, length2 = ax[:n], az[:n], dx[:n], dz[:n], length2[:n]
        # Same operations, per component, as the (m, k, 2) form: identical numbers.
        u = np.clip(((qx - ax) * dx + (qz - az) * dz) / length2, 0.0, 1.0)   # (m, k)
        dist = np.hypot(qx - (ax + u * dx), qz - (az + u * dz))
        local = np.argmin(dist, axis=1)
        rows = np.arange(pts.shape[0])
        best = local if index is None else index[local]
        sigma = self.arc[best] + u[rows, local] * sqrt_length2[best]
        return dist[rows, local], sigma

    def _near_segments(self, pts: np.ndarray, n: int) -> np.ndarray:
        """Return, in order, the indices (< n) of every segment that can be nearest to a point.

        Exact pruning: a segment whose bounding box is farther from the points' bounding box
        than the worst nearest distance over a few close segments cannot be the nearest one
        of any point (a margin covers rounding), so :meth:`project` gives the same answer.
        """
        qx0, qz0 = pts.min(axis=0)
        qx1, qz1 = pts.max(axis=0)
        gap_x = np.maximum(np.maximum(self._bx0[:n] - qx1, qx0 - self._bx1[:n]), 0.0)
        gap_z = np.maximum(np.maximum(self._bz0[:n] - qz1, qz0 - self._bz1[:n]), 0.0)
        bound = np.hypot(gap_x, gap_z)
        seed = np.argpartition(bound, PRUNE_SEED_SEGMENTS)[:PRUNE_SEED_SEGMENTS]
        qx, qz = pts[:, 0:1], pts[:, 1:2]
        ax, az, dx, dz = self._ax[seed], self._az[seed], self._dx[seed], self._dz[seed]
        u = np.clip(((qx - ax) * dx + (qz - az) * dz) / self._length2[seed], 0.0, 1.0)
        worst = float(np.hypot(qx - (ax + u * dx), qz - (az + u * dz)).min(axis=1).max())
        return np.flatnonzero(bound <= worst + PRUNE_MARGIN_M)

