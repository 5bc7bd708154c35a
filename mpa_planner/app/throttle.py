"""Rate limit for repeated log lines, and a filter of repeated messages. ROS-free."""

from __future__ import annotations

import threading
import time

__all__ = ["RepeatThrottle", "RecentMessages", "DEFAULT_PERIOD"]

#: s, at most one line a key this often after the first
DEFAULT_PERIOD = 5.0


class RepeatThrottle:
    """
    ``throttle(key)``.

    ``None`` to hold a line back, else how many lines of ``key`` were held back since the last one
    let through (0 for the first). The first line of a key passes at once, later ones at most once
    every ``period`` seconds (``clock`` gives seconds).
    """

    def __init__(self, period: float = DEFAULT_PERIOD, clock=time.monotonic):
        self.period, self._clock = float(period), clock
        self._lock = threading.Lock()
        self._last: dict = {}  # key -> time of the last line let through
        self._held: dict = {}  # key -> lines held back since

    def __call__(self, key) -> int | None:
        now = self._clock()
        with self._lock:
            last = self._last.get(key)
            if last is not None and now - last < self.period:
                self._held[key] = self._held.get(key, 0) + 1
                return None
            self._last[key] = now
            return self._held.pop(key, 0)


#: messages a :class:`RecentMessages` remembers
RECENT_MESSAGES = 4


class RecentMessages:
    """
    ``first(key)``: False for a key equal to one of the last few, True (and remembered) else.

    Keys are small (the node gives a digest of a message's bytes with the identity of the sample
    that carried it, see node_inputs._sample_key): a map's data is not kept.
    """

    def __init__(self, size: int = RECENT_MESSAGES):
        self._size, self._seen, self._lock = int(size), [], threading.Lock()

    def first(self, key) -> bool:
        with self._lock:
            if key in self._seen:
                return False
            self._seen.append(key)
            del self._seen[: -self._size]
            return True
