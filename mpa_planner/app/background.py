"""
A thread for the node's heavy input work (maps and costmaps), off the executor's threads. ROS-free.

``BackgroundJobs.submit(kind, job)`` runs ``job()`` on its own thread; of the jobs of one kind
still waiting only the newest runs (a costmap that arrives while the last is processed replaces
any waiting one: only the latest world matters). Whatever a job raises is reported through
``on_error(text)`` and the thread goes on.
"""

from __future__ import annotations

import logging
import threading
import traceback
from collections import OrderedDict
from typing import Callable

__all__ = ["BackgroundJobs"]

_log = logging.getLogger(__name__)


class BackgroundJobs:
    """One daemon thread running the newest waiting job of each kind, oldest kind first."""

    def __init__(self, on_error: Callable[[str], None] | None = None,
                 name: str = "mpa_planner_inputs"):
        self._on_error = on_error or _log.error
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
