"""The vectorised form of K(q): the oracle the package's scalar path is tested against.

``core/kinematics.py`` computes K(q) one configuration at a time in ``math`` scalars (the
nodes and the engines ask for one q per sample). This is the same derivation written over
numpy arrays for a batch (N, 5) — what the package used before — kept here so that
``test/test_kinematics_fast_path.py`` can check the package's numbers against an independent
formulation, bit for bit. It reads the constants a :class:`Kinematics` precomputes.
"""
from __future__ import annotations

import math

import numpy as np


def _rot(vx, vz, phi):
    """Rotate the x–z vector (vx, vz) nose-up by phi (arrays broadcast)."""
    c, s = np.cos(phi), np.sin(phi)
    return vx * c - vz * s, vx * s + vz * c


def _divide(kin, num, den):
    """Return (num / den, |den|), |num| / min_cos where |den| < min_cos."""
    abs_den = np.abs(den)
    safe = np.where(abs_den < kin.min_cos, 1.0, den)
    ratio = np.where(abs_den < kin.min_cos, np.abs(num) / kin.min_cos, num / safe)
    return ratio, abs_den


def _group_ratios(kin, q: np.ndarray):
    """Return (k_rear, k_front, min|cos|, (phi_rear, phi_front)) for q (N, 5)."""
    theta_a, theta_b = q[..., 0], q[..., 1]
    a_r, a_m, a_f = q[..., 2], q[..., 3], q[..., 4]
    phi_rear_link = theta_b
    phi_front_link = theta_b + theta_a
    if kin._anchor_front:
        phi_anchor, phi_other = phi_front_link, phi_rear_link
        far, far_alpha = kin._front, a_f          # the group on the anchor link
        other, other_alpha = kin._rear, a_r       # the group across the joint
    else:
        phi_anchor, phi_other = phi_rear_link, phi_front_link
        far, far_alpha = kin._rear, a_r
        other, other_alpha = kin._front, a_f
    # Anchor link: reference axle M (origin) and the far group's axle A; rigid link:
    # s_A·cos(α_A − φ) = s_M·cos(α_M − φ).
    ax, az = _rot(far[0], far[1], phi_anchor)
    phi_ma = np.arctan2(az, ax)
    k_far, cos_far = _divide(kin, np.cos(a_m - phi_ma), np.cos(far_alpha - phi_ma))
    # Anchor link's pitch rate per unit reference speed: (V_A − V_M)·n / |MA|.
    length = math.hypot(*far)
    vax = k_far * np.cos(far_alpha) - np.cos(a_m)
    vaz = k_far * np.sin(far_alpha) - np.sin(a_m)
    omega = (vax * -az + vaz * ax) / length ** 2
    # Joint velocity: V_J = V_M + ω × (J − M).
    jx, jz = _rot(kin._joint[0], kin._joint[1], phi_anchor)
    vjx = np.cos(a_m) - omega * jz
    vjz = np.sin(a_m) + omega * jx
    # Other link: joint J and the other group's axle B; components along JB agree.
    bx, bz = _rot(other[0] - kin._joint[0], other[1] - kin._joint[1], phi_other)
    phi_jb = np.arctan2(bz, bx)
    k_other, abs_den = _divide(kin, vjx * np.cos(phi_jb) + vjz * np.sin(phi_jb),
                               np.cos(other_alpha - phi_jb))
    min_cos = np.minimum(cos_far, abs_den)
    if kin._anchor_front:
        k_rear, k_front = k_other, k_far
    else:
        k_rear, k_front = k_far, k_other
    return k_rear, k_front, min_cos, (phi_rear_link, phi_front_link)


def _horizontal_x(kin, phis) -> np.ndarray:
    """Horizontal x of every wheel relative to the reference axle (N, n)."""
    phi_rear = np.asarray(phis[0])[..., None]
    phi_front = np.asarray(phis[1])[..., None]
    wx, wz = kin._wheel_xz[:, 0], kin._wheel_xz[:, 1]
    jx0, jz0 = kin._joint
    anchor_phi = phi_front if kin._anchor_front else phi_rear
    other_phi = phi_rear if kin._anchor_front else phi_front
    on_other = kin._on_front != kin._anchor_front
    same_x, _ = _rot(wx, wz, anchor_phi)
    joint_x, _ = _rot(jx0, jz0, anchor_phi)
    rel_x, _ = _rot(wx - jx0, wz - jz0, other_phi)
    return np.where(on_other, joint_x + rel_x, same_x)


def inverse_arrays(kin, q: np.ndarray):
    """Return (K (N, n, 3), ratios (N, 3), min_abs_cos (N,)) for a finite (N, 5) batch."""
    q = np.asarray(q, dtype=float)
    k_rear, k_front, min_cos, phis = _group_ratios(kin, q)
    ratios = np.stack([k_rear, np.ones_like(k_rear), k_front], axis=-1)   # (N, 3)
    k_wheel = ratios[:, kin._group_index]                                 # (N, n)
    x_h = _horizontal_x(kin, phis)                                        # (N, n)
    matrix = np.empty((q.shape[0], kin._n, 3))
    matrix[:, :, 0] = kin._sign_over_r * kin._dx * k_wheel
    matrix[:, :, 1] = kin._sign_over_r * kin._dy
    matrix[:, :, 2] = kin._sign_over_r * (-kin._y * kin._dx + x_h * kin._dy)
    return matrix, ratios, min_cos
