"""Potentiometer and tilt-meter calibration (volts → rad) and the angle filter.

The I/O card delivers volts. Each channel maps linearly to an angle:

    angle [rad] = sign · gain [rad/V] · (volts − offset [V])

The nominal prototype transfer (``config/controller.yaml``, matching the simulator's I/O card)
is volts = 2.5 + 2.0·angle, i.e. offset 2.5 V, gain 0.5 rad/V, sign +1. A reading outside the
card's voltage range (default 0–5 V) or an angle outside the channel's range is rejected.

Filter (:class:`AngleFilter`): a first-order low-pass on the angle,
``y_k = y_{k−1} + a·(x_k − y_{k−1})`` with ``a = dt/(τ + dt)`` — the exact zero-order-hold
discretisation's first-order approximation. For signals slower than 1/τ its lag is τ
(group delay of 1/(1 + sτ) at low frequency); its −3 dB corner is 1/(2πτ). The rate is the
backward difference of the filtered angle, low-passed again with the same τ, so the rate
lags by about 2τ + dt/2. τ = 0 passes the angle through unfiltered (the rate is then the
raw difference).
"""
from __future__ import annotations

from dataclasses import dataclass
import math

from chugo_vehicle.core.errors import ChugoError

#: The I/O card's analog channels, in ``analog_inputs`` order (docs/interfaces.md).
CHANNELS = ('pot_joint_1', 'pot_joint_2', 'tilt_1', 'tilt_2')


@dataclass(frozen=True)
class ChannelCalibration:
    """Linear calibration of one analog channel."""

    offset_v: float = 2.5          # volts at angle 0 [V]
    gain_rad_per_v: float = 0.5    # [rad/V]
    sign: int = 1                  # +1 or −1 (mounting direction)
    min_rad: float = -1.2          # plausible angle range [rad]
    max_rad: float = 1.2
    min_v: float = 0.0             # the I/O card's input range [V]
    max_v: float = 5.0

    def validate(self, name: str = 'channel') -> 'ChannelCalibration':
        """Return self if consistent, else raise ChugoError naming the field."""
        for field in ('offset_v', 'gain_rad_per_v', 'min_rad', 'max_rad', 'min_v', 'max_v'):
            value = getattr(self, field)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ChugoError(f'calibration {name}: {field} must be finite, got {value!r}')
        if self.gain_rad_per_v <= 0.0:
            raise ChugoError(f'calibration {name}: gain_rad_per_v must be > 0')
        if self.sign not in (1, -1):
            raise ChugoError(f'calibration {name}: sign must be 1 or -1, got {self.sign!r}')
        if not self.min_rad < self.max_rad:
            raise ChugoError(f'calibration {name}: min_rad must be below max_rad')
        if not self.min_v < self.max_v:
            raise ChugoError(f'calibration {name}: min_v must be below max_v')
        return self

    def to_angle(self, volts: float) -> float:
        """Return the angle [rad] for a reading, or raise ChugoError if it is implausible."""
        if not isinstance(volts, (int, float)) or not math.isfinite(volts):
            raise ChugoError(f'non-finite reading {volts!r}')
        if not self.min_v <= volts <= self.max_v:
            raise ChugoError(f'reading {volts:.4g} V outside [{self.min_v}, {self.max_v}] V')
        angle = self.sign * self.gain_rad_per_v * (volts - self.offset_v)
        if not self.min_rad <= angle <= self.max_rad:
            raise ChugoError(f'angle {angle:.4g} rad outside [{self.min_rad}, {self.max_rad}]')
        return angle


class AngleFilter:
    """First-order low-pass on an angle and its rate (see the module docstring for the lag).

    :param time_constant_s: τ [s], >= 0.
    :param max_gap_s: a sample gap longer than this (or a stamp going backwards) restarts
        the filter at the new reading instead of smoothing across the gap.
    """

    def __init__(self, time_constant_s: float = 0.02, max_gap_s: float = 0.5):
        if not math.isfinite(time_constant_s) or time_constant_s < 0.0:
            raise ChugoError(f'filter time constant must be >= 0, got {time_constant_s}')
        self.time_constant_s = float(time_constant_s)
        self.max_gap_s = float(max_gap_s)
        self.reset()

    def reset(self) -> None:
        """Forget the state; the next sample initialises it."""
        self._t = None
        self._angle = 0.0
        self._rate = 0.0

    @property
    def lag_s(self) -> float:
        """Return the low-frequency lag of the angle output [s] (= τ)."""
        return self.time_constant_s

    def update(self, t_s: float, angle_rad: float) -> tuple[float, float]:
        """Filter one sample taken at ``t_s``; return (angle [rad], rate [rad/s])."""
        if not (math.isfinite(t_s) and math.isfinite(angle_rad)):
            raise ChugoError('filter: non-finite sample')
        if self._t is None or not 0.0 < t_s - self._t <= self.max_gap_s:
            if self._t is not None and t_s == self._t:
                return self._angle, self._rate        # duplicate sample: no new information
            self._t, self._angle, self._rate = t_s, float(angle_rad), 0.0
            return self._angle, self._rate
        dt = t_s - self._t
        a = dt / (self.time_constant_s + dt)
        angle = self._angle + a * (angle_rad - self._angle)
        raw_rate = (angle - self._angle) / dt
        self._rate += a * (raw_rate - self._rate)
        self._t, self._angle = t_s, angle
        return self._angle, self._rate
