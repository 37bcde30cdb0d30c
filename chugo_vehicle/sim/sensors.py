"""The I/O card: potentiometers on the passive joints and tilt meters on the rear body → volts.

Per channel ``volts = offset + gain · angle + bias + noise`` (noise ~ N(0, σ²) from a seeded
``numpy.random.Generator``), clipped to the card's range and quantised to ``2**bits − 1``
steps over it. Nominal transfer (``config/sim.yaml``; ``sensor_bridge`` inverts it):
``pot_joint_1 = 2.5 + 2.0·θa``, ``pot_joint_2 = 2.5 + 2.0·roll_joint_2``,
``tilt_1 = 2.5 + 2.0·pitch_rep103`` (= −θb), ``tilt_2 = 2.5 + 2.0·roll_rep103``.
"""
from __future__ import annotations

import numpy as np

from chugo_vehicle.sim.config import SENSOR_CHANNELS, SensorConfig


class SensorModel:
    """Turn true angles into the I/O card's readings."""

    names = SENSOR_CHANNELS

    def __init__(self, config: SensorConfig, rng: np.random.Generator):
        self.config = config
        self._rng = rng
        ch = [config.channels[n] for n in SENSOR_CHANNELS]
        self._offset = np.array([c.offset_v + c.bias_v for c in ch])
        self._gain = np.array([c.gain_v_per_rad for c in ch])
        self._noise = np.array([c.noise_std_v for c in ch])
        span = config.v_max - config.v_min
        self._lsb = span / (2 ** config.bits - 1) if config.bits else 0.0

    def quantise(self, volts: np.ndarray) -> np.ndarray:
        """Return volts clipped to the card's range and rounded to its resolution."""
        cfg = self.config
        volts = np.clip(volts, cfg.v_min, cfg.v_max)
        if self._lsb:
            volts = cfg.v_min + np.round((volts - cfg.v_min) / self._lsb) * self._lsb
        return volts

    def read(self, theta_a: float, roll_joint_2: float, pitch_rep103: float,
             roll_rep103: float) -> np.ndarray:
        """Return the four readings [V] in :attr:`names` order for the true angles [rad]."""
        angles = np.array([theta_a, roll_joint_2, pitch_rep103, roll_rep103], dtype=float)
        noise = self._rng.standard_normal(4) * self._noise
        return self.quantise(self._offset + self._gain * angles + noise)
