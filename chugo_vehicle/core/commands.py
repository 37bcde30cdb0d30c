"""Body-twist command shaping shared by the reference_generator node and the in-process loop.

A command [ẋ, ẏ, θ̇] is clamped to the velocity limits and then rate-limited against the
previous one; every limit of 0 is off (``config/controller.yaml``, ``reference_generator``).
"""
from __future__ import annotations

import numpy as np


def limit_twist(twist: np.ndarray, previous: np.ndarray | None, dt_s: float,
                settings) -> np.ndarray:
    """Clamp a body twist [ẋ, ẏ, θ̇] to the velocity limits, then rate-limit it (0 = off)."""
    out = np.array(twist, dtype=float)
    v_max, w_max = settings.max_linear_velocity_mps, settings.max_angular_velocity_radps
    if v_max > 0.0:
        out[:2] = np.clip(out[:2], -v_max, v_max)
    if w_max > 0.0:
        out[2] = float(np.clip(out[2], -w_max, w_max))
    if previous is not None and dt_s > 0.0:
        a_max, alpha_max = settings.max_linear_accel_mps2, settings.max_angular_accel_radps2
        if a_max > 0.0:
            step = a_max * dt_s
            out[:2] = np.clip(out[:2], previous[:2] - step, previous[:2] + step)
        if alpha_max > 0.0:
            step = alpha_max * dt_s
            out[2] = float(np.clip(out[2], previous[2] - step, previous[2] + step))
    return out
