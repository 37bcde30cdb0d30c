"""Configuration-aware wheel odometry: the body twist Ẋ = J(q)·ω (eq. 13) integrated into a pose.

Used by the ``body_estimator`` node (topic ``odom``) with the estimated q of
``core/estimator.py``; ``docs/estimator.md`` ("Odometry") describes it.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.kinematics import BodyConfiguration, Kinematics, ReferenceModel
from chugo_vehicle.core.vehicle import VehicleDescription

#: Pose axes (x, y, z, roll, pitch, yaw) a planar step moves: x, y, z, yaw.
_POSE_AXES = (0, 1, 2, 5)
#: Twist axes the wheels observe (vx, vy, yaw rate); the others carry 1e3.
_TWIST_AXES = (0, 1, 5)
_UNOBSERVED_TWIST = (0.0, 0.0, 1e3, 1e3, 1e3, 0.0)
_POSE_BLOCK = np.ix_(_POSE_AXES, _POSE_AXES)
_TWIST_BLOCK = np.ix_(_TWIST_AXES, _TWIST_AXES)
_EYE3 = np.eye(3)
#: The covariances' fixed entries: 1e3 on the axes a planar step neither moves nor observes
#: (roll and pitch of the pose), zero elsewhere outside the blocks above.
_POSE_COVARIANCE = np.diag([0.0, 0.0, 0.0, 1e3, 1e3, 0.0])
_TWIST_COVARIANCE = np.diag(_UNOBSERVED_TWIST)


@dataclass(frozen=True)
class OdometryState:
    """Pose and twist of base_link in the odom frame, with covariances (REP-103)."""

    x_m: float
    y_m: float
    z_m: float
    yaw_rad: float
    twist: np.ndarray               # [ẋ along the tangent, ẏ, θ̇] (m/s, m/s, rad/s)
    velocity_xyz: np.ndarray        # linear velocity in base_link's yaw frame [m/s]
    pose_covariance: np.ndarray     # 6 × 6 (x, y, z, roll, pitch, yaw)
    twist_covariance: np.ndarray    # 6 × 6


class ConfigurationOdometry:
    """Integrate the body twist Ẋ = J(q)·ω (eq. 13) into a pose.

    The twist's ẋ is the middle axle's speed along its ground tangent, so the horizontal
    advance is ẋ·cos α_middle and the climb ẋ·sin α_middle. The twist covariance comes from
    the least-squares residual of the redundant wheels (σ² = |K·Ẋ − ω|² / (n − 3),
    Cov = σ²·(KᵀK)⁻¹, floored by ``min_wheel_sigma``); the pose covariance accumulates it.

    :param model: PROPOSED uses the estimated q; FIXED gives the flat odometry to compare.
    """

    def __init__(self, vehicle: VehicleDescription, model: ReferenceModel =
                 ReferenceModel.PROPOSED, min_wheel_sigma_radps: float = 0.05):
        self.kinematics = Kinematics(vehicle)
        self.model = model
        self.min_wheel_sigma = float(min_wheel_sigma_radps)
        self.reset()

    def reset(self) -> None:
        """Return to the origin with zero uncertainty."""
        self._pose = [0.0, 0.0, 0.0, 0.0]          # x, y, z, yaw
        self._pose_cov = np.zeros((4, 4))          # of x, y, z, yaw (_POSE_AXES)
        self._t = None

    def update(self, t_s: float, wheel_velocities: Sequence[float],
               q: BodyConfiguration) -> OdometryState:
        """Integrate up to ``t_s`` with the wheel velocities [rad/s] measured at ``t_s``."""
        omega = np.asarray(wheel_velocities, dtype=float)
        result = self.kinematics.inverse_for(q, self.model)
        k = result.matrix
        # Least squares through the normal equations, (KᵀK)⁻¹ shared with the covariance:
        # K has full column rank away from a singular configuration, where pinv takes over.
        ktk = k.T @ k
        try:
            ktk_inv = np.linalg.inv(ktk)
            exact = np.abs(ktk_inv @ ktk - _EYE3).max() < 1e-9
        except np.linalg.LinAlgError:
            exact = False
        if not exact:
            ktk_inv = np.linalg.pinv(ktk)
        twist = ktk_inv @ (k.T @ omega)
        v_fwd, v_lat, yaw_rate = twist.tolist()
        if not (math.isfinite(v_fwd) and math.isfinite(v_lat) and math.isfinite(yaw_rate)):
            raise ChugoError('odometry: non-finite twist')
        n = k.shape[0]
        residual = k @ twist - omega
        sigma2 = max(float(residual @ residual) / max(n - 3, 1), self.min_wheel_sigma ** 2)
        cov3 = sigma2 * ktk_inv
        alpha = 0.0 if self.model is ReferenceModel.FIXED else q.alpha_middle
        yaw = self._pose[3]
        cos_a, sin_a = math.cos(alpha), math.sin(alpha)
        vx = v_fwd * cos_a
        vz = v_fwd * sin_a
        dt = 0.0 if self._t is None else min(max(t_s - self._t, 0.0), 0.2)
        self._t = t_s if self._t is None else max(self._t, t_s)
        if dt > 0.0:
            mid_yaw = yaw + 0.5 * yaw_rate * dt
            c, s = math.cos(mid_yaw), math.sin(mid_yaw)
            pose = self._pose
            pose[0] += (vx * c - v_lat * s) * dt
            pose[1] += (vx * s + v_lat * c) * dt
            pose[2] += vz * dt
            pose[3] += yaw_rate * dt
            # Planar Jacobian of the pose step w.r.t. the twist: rows x, y, z, yaw of G.
            g = np.array([[cos_a * c * dt, -s * dt, 0.0], [cos_a * s * dt, c * dt, 0.0],
                          [sin_a * dt, 0.0, 0.0], [0.0, 0.0, dt]])
            self._pose_cov += g @ cov3 @ g.T
        twist_cov = _TWIST_COVARIANCE.copy()
        twist_cov[_TWIST_BLOCK] = cov3
        pose_cov = _POSE_COVARIANCE.copy()
        pose_cov[_POSE_BLOCK] = self._pose_cov
        return OdometryState(x_m=self._pose[0], y_m=self._pose[1], z_m=self._pose[2],
                             yaw_rad=float(math.remainder(self._pose[3], 2 * math.pi)),
                             twist=twist, velocity_xyz=np.array([vx, v_lat, vz]),
                             pose_covariance=pose_cov, twist_covariance=twist_cov)
