"""The trail: a polyline of axle-centre positions in the sagittal plane, with arc length.

The front axle draws it and the other axles are placed on it (``core/estimator.py``,
``docs/estimator.md``). Lookups by arc length (:meth:`Trail.at`, :meth:`Trail.tangent`) and
the nearest trail point of a query point (:meth:`Trail.project`) are what the estimator
asks of it several times per update.
"""
from __future__ import annotations

from bisect import bisect_right
import math

import numpy as np


#: project() prunes far segments (exactly) when it would otherwise test more than this many.
PRUNE_MIN_SEGMENTS = 48
#: ... and at least this many points (one point against every segment is cheap already).
PRUNE_MIN_POINTS = 8
#: Rounding margin of the pruning bound [m].
PRUNE_MARGIN_M = 1e-9
#: The pruning's first guess of the worst nearest distance: this times the last call's, plus
#: the floor [m] (a wrong guess costs a second pass, never a different answer).
PRUNE_LIMIT_GAIN = 1.5
PRUNE_LIMIT_FLOOR_M = 0.002
#: (point, segment) index arrays of _project_range's flat layout, by (points, segments).
_FLAT = {}


def _point_segment(qx, qz, ax, az, dx, dz, length2):
    """Return (u, distance) of points (qx, qz) from segments, element by element.

    ``u`` ∈ [0, 1] is the nearest point's place along the segment from its start (ax, az)
    in the direction (dx, dz) of squared length ``length2``. The operations of the (m, k, 2)
    form, per component and in place: identical numbers (minimum/maximum are np.clip's values
    for the finite numbers here, at less cost).
    """
    u = (qx - ax) * dx
    u += (qz - az) * dz
    u /= length2
    np.maximum(u, 0.0, out=u)
    np.minimum(u, 1.0, out=u)
    ex = u * dx
    ex += ax
    np.subtract(qx, ex, out=ex)
    ez = u * dz
    ez += az
    np.subtract(qz, ez, out=ez)
    return u, np.hypot(ex, ez, out=ex)


class Trail:
    """A polyline of axle-centre positions with arc-length lookup.

    The per-segment arrays (start, direction, squared length; x and z contiguous) are kept
    between calls and rebuilt only when the trail changes: :meth:`project` and :meth:`at`
    run several times per estimator update on the same trail.
    """

    def __init__(self, points: np.ndarray):
        pts = np.asarray(points, dtype=float)
        n = len(pts)
        self._cap = max(2 * n, 64)
        cap = self._cap
        self._buf_px, self._buf_pz, self._buf_arc = np.empty(cap), np.empty(cap), np.empty(cap)
        # Per segment k (points k, k + 1), one row each: start x, z, direction x, z, squared
        # length, length, its square root (as computed), and the bounding box as
        # (min x, min z, −max x, −max z) for project()'s pruning.
        self._buf_seg = np.empty((11, cap))
        self._limit_m = PRUNE_LIMIT_FLOOR_M
        # (arc, x, z) of the live points as lists, for at_xz(); None until asked for.
        self._lists = None
        self._lo, self._hi = 0, n
        self._buf_px[:n] = pts[:, 0]
        self._buf_pz[:n] = pts[:, 1]
        seg = np.diff(pts, axis=0)
        self._fill_segments(0, seg[:, 0], seg[:, 1])
        self._rebase()

    def _fill_segments(self, k: int, dx, dz):
        """Write the segment arrays from index ``k`` on, for the directions ``dx``, ``dz``."""
        m = k + len(dx)
        px, pz, b = self._buf_px, self._buf_pz, self._buf_seg
        b[0, k:m] = px[k:m]
        b[1, k:m] = pz[k:m]
        b[2, k:m] = dx
        b[3, k:m] = dz
        length2 = np.maximum(b[2, k:m] * b[2, k:m] + b[3, k:m] * b[3, k:m], 1e-18)
        b[4, k:m] = length2
        b[5, k:m] = np.hypot(dx, dz)
        b[6, k:m] = np.sqrt(length2)
        b[7, k:m] = np.minimum(px[k:m], px[k + 1:m + 1])
        b[8, k:m] = np.minimum(pz[k:m], pz[k + 1:m + 1])
        b[9, k:m] = -np.maximum(px[k:m], px[k + 1:m + 1])
        b[10, k:m] = -np.maximum(pz[k:m], pz[k + 1:m + 1])

    def _rebase(self):
        """Recompute the arc length from the first point (zero there) and refresh the views."""
        lo, hi = self._lo, self._hi
        arc = self._buf_arc
        arc[lo] = 0.0
        np.cumsum(self._buf_seg[5, lo:hi - 1], out=arc[lo + 1:hi])
        self._views()

    def _views(self):
        lo, hi = self._lo, self._hi
        b = self._buf_seg
        self.arc = self._buf_arc[lo:hi]
        self._length = float(self.arc[-1])
        self._px = self._buf_px[lo:hi]
        self._pz = self._buf_pz[lo:hi]
        self._seg = b[:, lo:hi - 1]
        self._ax, self._az, self._dx, self._dz, self._length2, self.seg_len, \
            self._sqrt_length2 = self._seg[:7]
        self._box = self._seg[7:]
        # tangent()'s answers for this state of the trail (an update asks for some twice).
        self._tangents = {}

    @property
    def points(self) -> np.ndarray:
        """Return the trail's points, (n, 2), first to last (a copy)."""
        return np.stack([self._px, self._pz], axis=-1)

    def __len__(self) -> int:
        return self._hi - self._lo

    def last(self) -> tuple[float, float]:
        """Return the last point (x, z)."""
        return float(self._buf_px[self._hi - 1]), float(self._buf_pz[self._hi - 1])

    @property
    def length(self) -> float:
        return self._length

    def append(self, point):
        """Add a point at the end (the arc length of the others is unchanged)."""
        if self._hi == self._cap:
            self._compact()
        hi = self._hi
        px, pz = self._buf_px, self._buf_pz
        px[hi], pz[hi] = point[0], point[1]
        # _fill_segments' operations for the one new segment, on floats: the same IEEE
        # operations (np.hypot as there, not math.hypot, whose rounding differs).
        x0, z0, x1, z1 = float(px[hi - 1]), float(pz[hi - 1]), float(px[hi]), float(pz[hi])
        dx, dz = x1 - x0, z1 - z0
        seg_len = float(np.hypot(dx, dz))
        length2 = max(dx * dx + dz * dz, 1e-18)
        self._buf_seg[:, hi - 1] = (x0, z0, dx, dz, length2, seg_len, math.sqrt(length2),
                                    min(x0, x1), min(z0, z1), -max(x0, x1), -max(z0, z1))
        arc = float(self._buf_arc[hi - 1]) + seg_len
        self._buf_arc[hi] = arc
        self._hi = hi + 1
        self._views()
        if self._lists is not None:
            for values, value in zip(self._lists, (arc, x1, z1)):
                values.append(value)

    def _compact(self):
        """Move the live points to the start of the buffers (growing them if half full)."""
        lo, hi = self._lo, self._hi
        n = hi - lo
        cap = self._cap if 2 * n <= self._cap else 2 * self._cap
        for name in ('_buf_px', '_buf_pz', '_buf_arc'):
            old = getattr(self, name)
            new = np.empty(cap)
            new[:n] = old[lo:hi]
            setattr(self, name, new)
        seg = np.empty((11, cap))
        seg[:, :n - 1] = self._buf_seg[:, lo:hi - 1]
        self._buf_seg = seg
        self._cap, self._lo, self._hi = cap, 0, n

    def prune_before(self, sigma: float) -> float:
        """Drop points entirely before arc length ``sigma``; return the arc shift."""
        lists = self._lists
        keep = (bisect_right(lists[0], sigma) if lists is not None else
                int(self.arc.searchsorted(sigma, 'right'))) - 1
        if keep <= 0:
            return 0.0
        shift = float(self.arc[keep])
        self._lo += keep
        self._rebase()
        if self._lists is not None:
            _, xs, zs = self._lists
            del xs[:keep], zs[:keep]
            self._lists = (self.arc.tolist(), xs, zs)       # every arc length moved
        return shift

    def at(self, sigma):
        """Return the point(s) at arc length(s) ``sigma`` (clamped to the trail)."""
        sigma = np.minimum(np.maximum(sigma, 0.0), self._length)
        x = np.interp(sigma, self.arc, self._px)
        z = np.interp(sigma, self.arc, self._pz)
        return np.stack([x, z], axis=-1)

    def at_shifted(self, sigma: np.ndarray, dx: float, dz: float) -> np.ndarray:
        """Return ``at(sigma) + (dx, dz)``, (n, 2), built in place (the same numbers)."""
        sigma = np.minimum(np.maximum(sigma, 0.0), self._length)
        out = np.empty((len(sigma), 2))
        np.add(np.interp(sigma, self.arc, self._px), dx, out=out[:, 0])
        np.add(np.interp(sigma, self.arc, self._pz), dz, out=out[:, 1])
        return out

    def at_xz(self, sigma: float) -> tuple[float, float]:
        """Return the point at one arc length as floats (as :meth:`at`, the same numbers).

        np.interp's formula, ``slope·(s − arc[j]) + p[j]`` on the segment with
        ``arc[j] ≤ s < arc[j + 1]``, on floats: one search instead of two interpolations.
        The search runs on list copies of the arrays (the same floats; ``bisect_right`` is
        ``searchsorted(side='right')`` on sorted values), kept while the trail is unchanged.
        """
        sigma = min(max(sigma, 0.0), self._length)
        lists = self._lists
        if lists is None:
            lists = self._lists = (self.arc.tolist(), self._px.tolist(), self._pz.tolist())
        arc, px, pz = lists
        j = bisect_right(arc, sigma) - 1
        if j >= len(arc) - 1:
            return px[-1], pz[-1]
        a0, a1 = arc[j], arc[j + 1]
        span = a1 - a0
        x0, z0, x1, z1 = px[j], pz[j], px[j + 1], pz[j + 1]
        u = sigma - a0
        x = (x1 - x0) / span * u + x0
        z = (z1 - z0) / span * u + z0
        if x != x or z != z:       # np.interp's fallback from the segment's far end
            x = (x1 - x0) / span * (sigma - a1) + x1
            z = (z1 - z0) / span * (sigma - a1) + z1
        return x, z

    def tangent(self, sigma: float, half_chord: float) -> float:
        """Return the direction [rad] of the chord centred on ``sigma``."""
        key = (sigma, half_chord)
        known = self._tangents.get(key)
        if known is not None:
            return known
        length = self._length
        lo = max(0.0, sigma - half_chord)
        hi = min(length, sigma + half_chord)
        if hi - lo < 1e-9:
            lo, hi = max(0.0, length - 2 * half_chord), length
        ax, az = self.at_xz(lo)
        bx, bz = self.at_xz(hi)
        phi = math.atan2(bz - az, bx - ax)
        if sigma and half_chord:     # not for a zero: 0.0 and -0.0 are one key
            self._tangents[key] = phi
        return phi

    def line_fit(self, lo: float, hi: float, end=None) -> tuple[float, float]:
        """Return (direction [rad], RMS distance [m]) of the line fitted to the trail on [lo, hi].

        The points are the trail's between arc lengths ``lo`` and ``hi`` (both clamped to the
        trail), the two interpolated end points, and ``end`` (x, z) if given — the front
        axle's position now, past the last recorded point. The line is the total-least-squares
        one (the principal axis of the points, so a step face fits as well as the floor); its
        direction is the one from the first point towards the last, and the RMS is the points'
        perpendicular distance from it: the trail's height noise where the trail is straight,
        more where it bends.
        """
        lo = min(max(lo, 0.0), self._length)
        hi = min(max(hi, lo), self._length)
        i = int(self.arc.searchsorted(lo, 'right'))
        j = int(self.arc.searchsorted(hi, 'left'))
        ax, az = self.at_xz(lo)
        bx, bz = self.at_xz(hi)
        xs = [ax, *self._px[i:j].tolist(), bx]
        zs = [az, *self._pz[i:j].tolist(), bz]
        if end is not None:
            xs.append(float(end[0]))
            zs.append(float(end[1]))
        x, z = np.array(xs), np.array(zs)
        dx, dz = x - x.mean(), z - z.mean()
        sxx, szz, sxz = float(dx @ dx), float(dz @ dz), float(dx @ dz)
        phi = 0.5 * math.atan2(2.0 * sxz, sxx - szz)
        if (x[-1] - x[0]) * math.cos(phi) + (z[-1] - z[0]) * math.sin(phi) < 0.0:
            phi = phi + math.pi if phi <= 0.0 else phi - math.pi
        # The smaller eigenvalue of the scatter matrix: the squared distances' sum.
        spread = 0.5 * (sxx + szz) - math.hypot(0.5 * (sxx - szz), sxz)
        return phi, math.sqrt(max(spread, 0.0) / len(x))

    def project(self, points: np.ndarray, sigma_max: float | None = None):
        """Return (distance, arc length) of the nearest trail point for each of ``points``.

        The nearest segment of a point is the first one at the least distance (numpy's
        argmin), among the segments that start before ``sigma_max`` if it is given. Every
        path below evaluates the same per-segment formula, elementwise, on a set of segments
        that holds each point's nearest one and all that tie with it, in trail order: the
        numbers are the full search's, only fewer of them are computed.
        """
        pts = points if points.ndim == 2 else np.atleast_2d(points)
        n = len(self._dx)
        if sigma_max is not None:
            n = max(1, int(self.arc.searchsorted(sigma_max, 'right')))
        if len(pts) == 1:
            return self._project_one(float(pts[0, 0]), float(pts[0, 1]), n)
        if n > PRUNE_MIN_SEGMENTS and len(pts) >= PRUNE_MIN_POINTS:
            return self._project_near(pts, n)
        return self._project_range(pts, 0, n)[:2]

    def _project_range(self, pts: np.ndarray, i: int, j: int):
        """Project ``pts`` on segments ``i`` to ``j - 1``; also return the worst distance.

        Every (point, segment) pair is one element of flat, contiguous arrays (point-major):
        numpy's broadcasting of (m, 1) against (k,) costs more than the arithmetic here.
        """
        m, k = len(pts), j - i
        index = _FLAT.get((m, k))
        if index is None:
            if len(_FLAT) > 256:
                _FLAT.clear()
            index = _FLAT[m, k] = (np.tile(np.arange(k), m), np.repeat(np.arange(m), k),
                                   np.arange(m) * k)
        cols, rows, starts = index
        ax, az, dx, dz, length2 = self._seg[:5, i:j].take(cols, axis=1)
        qx, qz = pts.T.take(rows, axis=1)
        u, dist = _point_segment(qx, qz, ax, az, dx, dz, length2)
        dist = dist.reshape(m, k)
        local = dist.argmin(axis=1)
        pair = starts + local
        near = dist.ravel().take(pair)
        best = local + i
        sigma = self.arc[best] + u.take(pair) * self._sqrt_length2[best]
        return near, sigma, float(near.max()) if len(near) else 0.0

    def _project_one(self, qx: float, qz: float, n: int):
        """Project one point on the first ``n`` segments (1-D arrays, the same numbers)."""
        u, dist = _point_segment(qx, qz, self._ax[:n], self._az[:n], self._dx[:n],
                                 self._dz[:n], self._length2[:n])
        k = int(dist.argmin())
        sigma = self.arc[k:k + 1] + u[k:k + 1] * self._sqrt_length2[k:k + 1]
        return dist[k:k + 1].copy(), sigma

    def _project_near(self, pts: np.ndarray, n: int):
        """Project ``pts`` (several) on the first ``n`` segments, skipping far ones exactly.

        A segment whose bounding box is farther (along x or z) from the points' bounding box
        than ``limit`` is nearer to none of them than ``limit``. So if every point's nearest
        distance among the remaining segments is within ``limit``, those hold every point's
        nearest segment and its ties (a margin covers rounding), and the answer is the full
        search's. Else the worst of those distances bounds every point's true nearest
        distance, and a second pass with it as ``limit`` is exact. ``limit`` starts from the
        last call's worst distance (it moves little between updates); it changes only how
        many segments are evaluated, never a result.
        """
        ext = np.concatenate((pts, -pts), axis=1).max(axis=0)[:, None]
        # Per segment: the largest gap along x or z (<= 0 where the boxes overlap).
        gap = (self._box[:, :n] - ext).max(axis=0)
        limit = self._limit_m
        for _ in range(2):
            near = np.flatnonzero(gap <= limit + PRUNE_MARGIN_M)
            if len(near):
                i, j = int(near[0]), int(near[-1]) + 1
            else:
                i = int(gap.argmin())
                j = i + 1
            # Segments i to j - 1 include every segment within limit (and maybe more).
            dist, sigma, worst = self._project_range(pts, i, j)
            if worst <= limit:
                break
            limit = worst
        self._limit_m = PRUNE_LIMIT_GAIN * worst + PRUNE_LIMIT_FLOOR_M
        return dist, sigma
