"""Playback timing without ROS: which recorded messages are due at a given wall time.

Bag time advances as ``rate`` × wall time from the first played message (after
``start_offset``); with ``loop`` the bag restarts once the last message has been played.
"""
from __future__ import annotations

from typing import Callable, Iterable, Iterator

from chugo_vehicle.bag.reader import BagMessage


class Playback:
    """Hand out recorded messages when their (rate-scaled) time has come."""

    def __init__(self, messages: Callable[[], Iterable[BagMessage]], start_ns: int,
                 rate: float = 1.0, start_offset_ns: int = 0, loop: bool = False):
        if rate <= 0.0:
            raise ValueError('rate must be positive')
        self._messages = messages
        self.rate = float(rate)
        self.loop = bool(loop)
        self.bag_start_ns = int(start_ns) + int(start_offset_ns)
        self.played = 0
        self.loops = 0
        self.finished = False
        self._wall_start_ns = None
        self._iter: Iterator[BagMessage] | None = None
        self._next: BagMessage | None = None
        self._last_bag_ns = self.bag_start_ns

    def start(self, wall_ns: int) -> None:
        """Start (or restart) the bag's clock at this wall time."""
        self._wall_start_ns = int(wall_ns)
        self._iter = iter(self._messages())
        self._next = self._advance()
        if self._next is None:
            self.finished = True

    def _advance(self) -> BagMessage | None:
        for message in self._iter:
            if message.log_time_ns >= self.bag_start_ns:
                return message
        return None

    def bag_time(self, wall_ns: int) -> int:
        """Return the bag time [ns] that corresponds to a wall time."""
        if self._wall_start_ns is None:
            return self.bag_start_ns
        elapsed = max(0, int(wall_ns) - self._wall_start_ns)
        return self.bag_start_ns + int(elapsed * self.rate)

    def due(self, wall_ns: int) -> list[BagMessage]:
        """Return the messages whose time has come, in bag order (restarting when looping)."""
        if self._wall_start_ns is None:
            self.start(wall_ns)
        out = []
        now_bag = self.bag_time(wall_ns)
        while self._next is not None and self._next.log_time_ns <= now_bag:
            out.append(self._next)
            self._last_bag_ns = self._next.log_time_ns
            self.played += 1
            self._next = self._advance()
        if self._next is None and not self.finished:
            if self.loop and self.played:
                self.loops += 1
                self.start(wall_ns)
            else:
                self.finished = True
        return out

    def wall_until_next(self, wall_ns: int) -> int | None:
        """Return the wall time [ns] until the next message is due (None when finished)."""
        if self._next is None or self._wall_start_ns is None:
            return None
        wall_due = self._wall_start_ns + (self._next.log_time_ns - self.bag_start_ns) / self.rate
        return max(0, int(wall_due - wall_ns))
