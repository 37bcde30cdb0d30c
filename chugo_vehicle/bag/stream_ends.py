"""Which stamped streams of a bag stop short of its end (a recorder still waiting for them).

A reliable stream reaches its reader in order: when the middleware drops a sample on the
way (a reader starved of CPU lets its transport queue overflow), every later sample of that
stream waits until the writer repeats the lost one, which can take the writer's heartbeat
period (seconds). A recorder that closes its bag then loses the stream's tail although
every writer still holds it. The rule used here to see that from the bag alone:

- the end of the bag is the newest header stamp of any stamped stream, or the stamp the
  recorder was told (``end_stamp_s``: the graph knows its episode's last sample) if later;
- a stream is judged only when it has a period: its last two stamp differences agree
  within :data:`PERIOD_TOLERANCE` (a stream published at a fixed rate of the sampled clock;
  in lockstep the differences are exact). A stream published on a wall-clock timer but
  stamped with sim time (``/diagnostics``) has differences that follow the host's speed;
  its next sample comes when the timer fires, up to its wall period after the episode's
  end, and no sample of it is missing;
- a judged stream is complete when its next sample, one period after its last, would come
  after that end: a stream at the control rate must reach the last sample, one at 1 Hz may
  stop up to 1 s before.

Stamps that go back (a new timeline) start the stream over. Only stamps of a simulated
clock are judged (below :data:`SIM_STAMP_LIMIT_NS`): wall-clock stamps of a running robot
have no common end a recorder could wait for.
"""
from __future__ import annotations

#: [ns] stamps at or beyond this (2001-09-09, 1e9 s) are wall-clock stamps, not sim time
SIM_STAMP_LIMIT_NS = 1_000_000_000 * 1_000_000_000
#: relative difference of a stream's last two stamp differences below which it has a period
PERIOD_TOLERANCE = 0.01


class StreamEnds:
    """The last three header stamps of every stamped stream, to find those short of the end."""

    def __init__(self):
        self._ends: dict[str, tuple[int, ...]] = {}   # topic -> up to 3 newest stamps [ns]

    def observe(self, topic: str, stamp_ns: int) -> None:
        """Note a recorded message of ``topic`` stamped ``stamp_ns``."""
        if not 0 <= stamp_ns < SIM_STAMP_LIMIT_NS:
            return
        stamps = self._ends.get(topic)
        if stamps is None or stamp_ns < stamps[-1]:
            self._ends[topic] = (stamp_ns,)
        elif stamp_ns > stamps[-1]:
            self._ends[topic] = (stamps + (stamp_ns,))[-3:]

    def end_ns(self, known_ns: int | None = None) -> int | None:
        """Return the newest stamp of any stream, or ``known_ns`` if later (None: neither)."""
        ends = [stamps[-1] for stamps in self._ends.values()]
        if known_ns is not None:
            ends.append(known_ns)
        return max(ends, default=None)

    def short(self, known_ns: int | None = None) -> dict[str, int]:
        """Return topic -> last stamp [ns] of every periodic stream whose next sample is due.

        ``known_ns``: the end as the caller knows it (the last sample of an episode), when
        the streams themselves may all stop short of it.
        """
        end = self.end_ns(known_ns)
        if end is None:
            return {}
        out = {}
        for topic, stamps in self._ends.items():
            period = _period(stamps)
            if period is not None and stamps[-1] + period <= end:
                out[topic] = stamps[-1]
        return out


def _period(stamps: tuple[int, ...]) -> int | None:
    """Return the stream's period [ns] if its last two stamp differences agree, else None."""
    if len(stamps) < 3:
        return None
    older, newer = stamps[1] - stamps[0], stamps[2] - stamps[1]
    return newer if abs(newer - older) <= PERIOD_TOLERANCE * newer else None
