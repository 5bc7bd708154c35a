"""
A thread for the node's heavy input work (maps and costmaps), off the executor's threads. ROS-free.

``BackgroundJobs.submit(kind, job)`` runs ``job()`` on its own thread; of the jobs of one kind
still waiting only the newest runs (a costmap that arrives while the last is processed replaces
any waiting one: only the latest world matters). Whatever a job raises is reported through
``on_error(text)`` and the thread goes on.

With ``hold`` (a callable: True while a plan computes) a job waits to start while it says so,
at most ``hold_max`` s: as Nav2's planners hold the costmap's lock while they plan, a costmap
that arrives meanwhile is taken once the plan ends, so that its processing does not slow the plan
down (it shares the interpreter's lock with it), and a newer one arriving meanwhile replaces it.
"""

from __future__ import annotations

import logging
import threading
import time
import traceback
from collections import OrderedDict
from typing import Callable

__all__ = ["BackgroundJobs", "HOLD_MAX", "HOLD_POLL"]

_log = logging.getLogger(__name__)

#: s a job waits at most for ``hold`` to end (a long plan does not keep the world out for long)
HOLD_MAX = 0.5
#: s between two looks at ``hold`` while a job waits
HOLD_POLL = 0.01


class BackgroundJobs:
    """One daemon thread running the newest waiting job of each kind, oldest kind first."""

    def __init__(self, on_error: Callable[[str], None] | None = None,
                 name: str = "mpa_planner_inputs", hold: Callable[[], bool] | None = None,
                 hold_max: float = HOLD_MAX):
        self._on_error = on_error or _log.error
        self._hold, self._hold_max = hold, float(hold_max)
        self._cv = threading.Condition()
        self._waiting: OrderedDict[str, Callable[[], None]] = OrderedDict()
        self._stopping = False
        self.busy = False
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self._thread.start()

    def submit(self, kind: str, job: Callable[[], None]) -> bool:
        """Queue ``job`` (it replaces a waiting one of ``kind``); False once stopped."""
        with self._cv:
            if self._stopping:
                return False
            self._waiting.pop(kind, None)
            self._waiting[kind] = job
            self._cv.notify()
            return True

    def wait_idle(self, timeout: float | None = None) -> bool:
        """Wait until no job runs or waits (tests); False on timeout."""
        with self._cv:
            return self._cv.wait_for(lambda: not self._waiting and not self.busy, timeout)

    def _held(self) -> bool:
        try:
            return bool(self._hold())
        except Exception:  # (a failing hold holds nothing)
            return False

    def stop(self, timeout: float = 0.2) -> None:
        """Drop the waiting jobs; the running one is waited for at most ``timeout`` s."""
        with self._cv:
            self._stopping = True
            self._waiting.clear()
            self._cv.notify_all()
        self._thread.join(timeout)

    def _loop(self) -> None:
        while True:
            with self._cv:
                while not self._waiting and not self._stopping:
                    self._cv.wait()
                if self._hold is not None:  # (the job stays waiting: a newer one replaces it)
                    until = time.monotonic() + self._hold_max
                    while (not self._stopping and time.monotonic() < until
                           and self._held()):
                        self._cv.wait(HOLD_POLL)
                if self._stopping:
                    return
                _, job = self._waiting.popitem(last=False)
                self.busy = True
            try:
                job()
            except Exception:
                self._on_error(f"processing an input failed; the node goes on:\n"
                               f"{traceback.format_exc()}")
            finally:
                with self._cv:
                    self.busy = False
                    self._cv.notify_all()
