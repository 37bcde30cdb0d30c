"""The one stamp policy of every control node (ROS-free).

Each input stream of a node keeps one :class:`StampGuard`. For every sample's stamp t [s]
it answers with a :class:`Verdict`:

- t = 0, t < 0 or t non-finite: ``INVALID`` (dropped; a zero stamp is never a restart).
- the first stamp (or the first after :meth:`StampGuard.reset`): ``ACCEPT``.
- last < t <= last + ``MAX_STAMP_JUMP_S``: ``ACCEPT``.
- t < last − ``RESTART_BACK_S``: ``RESTART`` — time went back (a restarted simulation or
  bag): the node resets its state and continues from t.
- anything else (a jump ahead beyond the bound, a duplicate, a small step back): ``DROP``,
  unless it is the ``confirm``-th of consecutive dropped samples that agree with each other
  (each after the previous by at most ``MAX_STAMP_JUMP_S``): then the new timeline has
  persisted and it is a ``RESTART`` too. A single garbage stamp therefore never locks a
  stream out, and after an outage the stream resynchronises from its next consistent
  samples.
"""
from __future__ import annotations

import enum
import math

#: A stamp further than this beyond the newest accepted one is garbage until confirmed [s].
MAX_STAMP_JUMP_S = 1.0
#: A stamp further than this before the newest accepted one is a restart of time [s].
RESTART_BACK_S = 1.0
#: Consecutive agreeing out-of-line stamps that make a new timeline (a restart).
CONFIRM_SAMPLES = 3


class Verdict(enum.Enum):
    """What a node does with a sample, by its stamp."""

    ACCEPT = 'accept'        # in line: use it
    RESTART = 'restart'      # a new timeline: reset the state, then use it
    DROP = 'drop'            # out of line (jump ahead, duplicate, small step back)
    INVALID = 'invalid'      # zero, negative or non-finite


def stamp_seconds(sec: int, nanosec: int) -> float:
    """Return a (sec, nanosec) stamp as float seconds."""
    return sec + nanosec * 1e-9


class StampGuard:
    """Decide per sample whether its stamp continues, restarts or breaks one stream's time.

    :param max_jump_s: the largest accepted step ahead [s].
    :param restart_back_s: a step back by more than this is a restart [s].
    :param confirm: consecutive agreeing out-of-line stamps that make a restart (>= 2).
    """

    def __init__(self, max_jump_s: float = MAX_STAMP_JUMP_S,
                 restart_back_s: float = RESTART_BACK_S, confirm: int = CONFIRM_SAMPLES):
        if not (max_jump_s > 0.0 and restart_back_s >= 0.0 and confirm >= 2):
            raise ValueError('StampGuard needs max_jump_s > 0, restart_back_s >= 0, '
                             'confirm >= 2')
        self.max_jump_s = float(max_jump_s)
        self.restart_back_s = float(restart_back_s)
        self.confirm = int(confirm)
        self.last: float | None = None
        self._candidates: list[float] = []
        self.reason = ''

    def reset(self) -> None:
        """Forget the timeline: the next valid stamp is accepted."""
        self.last = None
        self._candidates = []

    def check(self, t: float) -> Verdict:
        """Return the verdict for a sample stamped ``t`` [s] and advance the guard.

        ``reason`` then says why a sample was dropped or restarted (one short phrase).
        """
        if not math.isfinite(t) or t <= 0.0:
            self.reason = f'stamp {t} is zero, negative or non-finite'
            return Verdict.INVALID
        last = self.last
        if last is None:
            return self._take(t, Verdict.ACCEPT)
        if last < t <= last + self.max_jump_s:
            return self._take(t, Verdict.ACCEPT)
        if t < last - self.restart_back_s:
            self.reason = f'stamp {t:.4f} s is {last - t:.3f} s before {last:.4f} s'
            return self._take(t, Verdict.RESTART)
        c = self._candidates
        if c and not c[-1] < t <= c[-1] + self.max_jump_s:
            c.clear()
        c.append(t)
        if len(c) >= self.confirm:
            self.reason = (f'{len(c)} consecutive stamps from {c[0]:.4f} s agree against '
                           f'{last:.4f} s')
            return self._take(t, Verdict.RESTART)
        if t > last:
            self.reason = f'stamp {t:.4f} s jumps {t - last:.3f} s ahead of {last:.4f} s'
        else:
            self.reason = f'stamp {t:.4f} s not after {last:.4f} s'
        return Verdict.DROP

    def _take(self, t: float, verdict: Verdict) -> Verdict:
        self.last = t
        self._candidates = []
        return verdict
