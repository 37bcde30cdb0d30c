"""The estimator's α error against the simulator's ground truth, matched by stamp (no ROS).

``body_configuration`` (the estimate) and ``sim/body_configuration`` (the truth) arrive as
two streams; a sample counts once both stamps have been seen.
"""
from __future__ import annotations

import numpy as np

#: The joint names of the three group angles, in the order of the summary.
ALPHA_NAMES = ('alpha_rear', 'alpha_middle', 'alpha_front')
#: Unmatched samples kept per stream before the oldest is forgotten.
PENDING_LIMIT = 200


class AlphaErrorMonitor:
    """Match estimate and truth by stamp; summarise |α̂ − α| per group."""

    def __init__(self):
        self._pending = {}
        self.errors = []          # (|Δα_rear|, |Δα_middle|, |Δα_front|) [rad]

    def reset(self) -> None:
        """Forget every sample (a new episode)."""
        self._pending = {}
        self.errors = []

    def add(self, stamp, names, positions, truth: bool) -> None:
        """Take one configuration sample (``truth``: from the simulator)."""
        names = list(names)
        try:
            values = [positions[names.index(n)] for n in ALPHA_NAMES]
        except (ValueError, IndexError):
            return
        other = self._pending.pop(stamp, None)
        if other is None:
            self._pending[stamp] = (truth, values)
            if len(self._pending) > PENDING_LIMIT:
                self._pending.pop(next(iter(self._pending)))
        elif other[0] != truth:
            self.errors.append([abs(a - b) for a, b in zip(values, other[1])])

    def summary(self) -> dict | None:
        """Return mean / p95 / max |α̂ − α| per group [deg] over the matched samples."""
        if not self.errors:
            return None
        err = np.degrees(np.array(self.errors))
        return {'samples': int(err.shape[0]),
                **{f'{stat}_deg': dict(zip(('rear', 'middle', 'front'),
                                           (round(float(v), 2) for v in values)))
                   for stat, values in (('mean', err.mean(axis=0)),
                                        ('p95', np.percentile(err, 95, axis=0)),
                                        ('max', err.max(axis=0)))}}
