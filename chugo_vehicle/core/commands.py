"""Body-twist command shaping shared by the reference_generator node and the in-process loop.

A command [ẋ, ẏ, θ̇] is clamped to the velocity limits and then rate-limited against the
previous one; every limit of 0 is off (``config/controller.yaml``, ``reference_generator``).
"""
from __future__ import annotations

from collections import deque
import math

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


def command_in_effect(stamped: deque, t: float, first: bool, now_s: float):
    """Return (age [s], twist) of the stamped command in effect at sample ``t``, or None.

    ``stamped`` holds (stamp [s] or None, receipt [s], twist) in arrival order. The
    last-arrived eligible command wins: unstamped, or stamped before ``t`` (at ``t`` too for
    the first sample); the commands that arrived before it are dropped from ``stamped``.
    An unstamped command's age is counted from its receipt (``now_s``, the same clock).
    """
    chosen = None
    for index, (stamp, _, _) in enumerate(stamped):
        if stamp is None or stamp < t or (first and stamp <= t):
            chosen = index
    if chosen is None:
        return None
    for _ in range(chosen):
        stamped.popleft()
    stamp, receipt, twist = stamped[0]
    return (t - stamp if stamp is not None else now_s - receipt), twist


#: The driver's largest heading-hold yaw rate [rad/s].
HEADING_RATE_LIMIT_RADPS = 1.0


def heading_hold_rate(heading_rad: float, yaw_rad: float, gain_per_s: float) -> float:
    """Return the driver's yaw-rate command θ̇ = gain·(ψ₀ − ψ), clamped to ±1 rad/s."""
    error = math.remainder(heading_rad - yaw_rad, 2.0 * math.pi)
    limit = HEADING_RATE_LIMIT_RADPS
    return max(-limit, min(limit, gain_per_s * error))
