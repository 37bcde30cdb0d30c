"""Exact two-link kinematic scenes (step, slope) to test the estimator against (no ROS)."""
from __future__ import annotations

import math

import numpy as np


def axle_path_step(height_m: float, radius_m: float, face_x_m: float = 0.5,
                   length_m: float = 2.0, spacing_m: float = 0.0005) -> np.ndarray:
    """Return the axle-centre curve over a step (flat, face, corner arc, top) as (N, 2)."""
    pts = []
    start = -1.0
    x_face = face_x_m - radius_m
    pts += [(x, radius_m) for x in np.arange(start, x_face, spacing_m)]
    if height_m > radius_m:
        pts += [(x_face, z) for z in np.arange(radius_m, height_m, spacing_m)]
        arc_from = math.pi
    else:
        arc_from = math.pi - math.asin((radius_m - height_m) / radius_m)
    n = int(radius_m * (arc_from - math.pi / 2) / spacing_m) + 2
    for phi in np.linspace(arc_from, math.pi / 2, n):
        pts.append((face_x_m + radius_m * math.cos(phi), height_m + radius_m * math.sin(phi)))
    pts += [(x, height_m + radius_m) for x in np.arange(face_x_m, length_m, spacing_m)]
    return np.array(pts)


def axle_path_slope(angle_rad: float, height_m: float, radius_m: float,
                    foot_x_m: float = 0.5, length_m: float = 2.0,
                    spacing_m: float = 0.0005) -> np.ndarray:
    """Return the axle-centre curve over a ramp up to a plateau (flat, slope, flat) as (N, 2)."""
    xs = np.arange(-1.0, length_m, spacing_m)
    # Ground z(x); the axle curve is approximated by the ground shifted along its normal,
    # with the corners rounded by circles of the wheel radius (exact offset curve).
    ground = np.clip((xs - foot_x_m) * math.tan(angle_rad), 0.0, height_m)
    pts = np.stack([xs, ground], axis=1)
    out = []
    for p in np.linspace(-1.0, length_m, int((length_m + 1.0) / spacing_m)):
        # Highest wheel centre at horizontal position p resting on the ground polyline.
        dx = pts[:, 0] - p
        ok = np.abs(dx) <= radius_m
        z = np.max(pts[ok, 1] + np.sqrt(radius_m ** 2 - dx[ok] ** 2))
        out.append((p, z))
    return np.array(out)


class Scene:
    """The vehicle driving along an axle path with its middle axle at constant speed."""

    def __init__(self, path: np.ndarray, rear_m: float, front_m: float, radius_m: float):
        self.path = path
        seg = np.hypot(*np.diff(path, axis=0).T)
        self.arc = np.concatenate([[0.0], np.cumsum(seg)])
        self.rear_m, self.front_m, self.radius_m = rear_m, front_m, radius_m

    def at(self, sigma):
        """Return the path point at arc length sigma."""
        return np.array([np.interp(sigma, self.arc, self.path[:, 0]),
                         np.interp(sigma, self.arc, self.path[:, 1])])

    def tangent(self, sigma, h=0.002):
        """Return the path direction at sigma [rad]."""
        a, b = self.at(sigma - h), self.at(sigma + h)
        return math.atan2(b[1] - a[1], b[0] - a[0])

    def _chord(self, sigma_m, length, direction):
        m = self.at(sigma_m)
        lo, hi = (sigma_m, sigma_m + 3 * length) if direction > 0 else \
            (sigma_m - 3 * length, sigma_m)
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            d = np.hypot(*(self.at(mid) - m))
            if (d < length) == (direction > 0):
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)

    def pose(self, sigma_m):
        """Return (theta_a, theta_b, alphas (3,), sigmas (3,)) with M at arc sigma_m."""
        sigma_r = self._chord(sigma_m, self.rear_m, -1)
        sigma_f = self._chord(sigma_m, self.front_m, +1)
        m, r, f = self.at(sigma_m), self.at(sigma_r), self.at(sigma_f)
        theta_b = math.atan2(m[1] - r[1], m[0] - r[0])
        phi_f = math.atan2(f[1] - m[1], f[0] - m[0])
        alphas = np.array([self.tangent(s) for s in (sigma_r, sigma_m, sigma_f)])
        return phi_f - theta_b, theta_b, alphas, np.array([sigma_r, sigma_m, sigma_f])

    def run(self, start_m, stop_m, speed_mps, dt_s):
        """Yield (t, theta_a, theta_b, alphas, group speeds [m/s]) along the path."""
        sigma0 = np.interp(start_m, self.path[:, 0], self.arc)
        sigma1 = np.interp(stop_m, self.path[:, 0], self.arc)
        prev = None
        t = 0.0
        for sigma in np.arange(sigma0, sigma1, speed_mps * dt_s):
            theta_a, theta_b, alphas, sigmas = self.pose(sigma)
            speeds = np.full(3, speed_mps) if prev is None else (sigmas - prev) / dt_s
            prev = sigmas
            yield t, theta_a, theta_b, alphas, speeds
            t += dt_s
