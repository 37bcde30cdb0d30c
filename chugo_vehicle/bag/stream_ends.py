"""Which stamped streams of a bag stop short of its end (a recorder still waiting for them).

A reliable stream reaches its reader in order: when the middleware drops a sample on the
way (a reader starved of CPU lets its transport queue overflow), every later sample of that
stream waits until the writer repeats the lost one, which can take the writer's heartbeat
period (seconds). A recorder that closes its bag then loses the stream's tail although
every writer still holds it. The rule used here to see that from the bag alone:

- the end of the bag is the newest header stamp of any stamped stream, or the stamp the
  recorder was told (``end_stamp_s``: the graph knows its episode's last sample) if later;
- a stream with at least two stamps is complete when its next sample, one of its own
  periods (the last stamp difference) after its last, would come after that end: a stream
  at the control rate must reach the last sample, one at 1 Hz may stop up to 1 s before.

Stamps that go back (a new timeline) start the stream over. Only stamps of a simulated
clock are judged (below :data:`SIM_STAMP_LIMIT_NS`): wall-clock stamps of a running robot
have no common end a recorder could wait for.
"""
from __future__ import annotations

#: [ns] stamps at or beyond this (2001-09-09, 1e9 s) are wall-clock stamps, not sim time
SIM_STAMP_LIMIT_NS = 1_000_000_000 * 1_000_000_000


class StreamEnds:
    """The last two header stamps of every stamped stream, to find those short of the end."""

    def __init__(self):
        self._ends: dict[str, tuple[int | None, int]] = {}   # topic -> (previous, last) [ns]

    def observe(self, topic: str, stamp_ns: int) -> None:
        """Note a recorded message of ``topic`` stamped ``stamp_ns``."""
        if not 0 <= stamp_ns < SIM_STAMP_LIMIT_NS:
            return
        last = self._ends.get(topic)
        if last is None or stamp_ns < last[1]:
            self._ends[topic] = (None, stamp_ns)
        elif stamp_ns > last[1]:
            self._ends[topic] = (last[1], stamp_ns)

    def end_ns(self, known_ns: int | None = None) -> int | None:
        """Return the newest stamp of any stream, or ``known_ns`` if later (None: neither)."""
        ends = [last for _, last in self._ends.values()]
        if known_ns is not None:
            ends.append(known_ns)
        return max(ends, default=None)

    def short(self, known_ns: int | None = None) -> dict[str, int]:
        """Return topic -> last stamp [ns] of every stream whose next sample is still due.

        ``known_ns``: the end as the caller knows it (the last sample of an episode), when
        the streams themselves may all stop short of it.
        """
        end = self.end_ns(known_ns)
        if end is None:
            return {}
        return {topic: last for topic, (previous, last) in self._ends.items()
                if previous is not None and last + (last - previous) <= end}
