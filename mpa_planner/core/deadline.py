"""
A plan's time limit: the observer that stops it in time to certify and answer.

:class:`Deadline` wraps the caller's callback for a plan with ``time_limit``; one clock serves
all attempts, windows and legs of that plan. :class:`WindowShares` splits the time left between
the windows of a long route, so that every window runs.
"""

from __future__ import annotations

import time

from .observer import PlanObserver, tell_measure

__all__ = ["Deadline", "WindowShares"]

#: time_limit: the optimiser stops this long (s), and this much a sample of M, before the limit,
#: for the certificate and the published path (a certificate of a curve along 1-cell corridors,
#: every piece near walls, measured 140-150 us a sample for M of 9,000-17,000 on a slow machine
#: when its first pass searched a k-d tree; 43 us, M 12,513, with the map's cells instead, on a
#: machine 4x faster that then took 130 us by the tree)
CERTIFY_SECONDS = 0.02
CERTIFY_SECONDS_PER_SAMPLE = 1e-4
#: ... and a windowed plan starts its certificate only if by that estimate it ends within this
#: much (s) past the limit (an answer is due by the limit + 0.1 s); else it answers "timeout"
CERTIFY_GRACE = 0.05
#: a time-limited sweep gives each window a share of the time left (see WindowShares), this
#: fraction of it to the optimiser and the rest to the refinement (which mends most)
WINDOW_MPA_SHARE = 0.25


class Deadline(PlanObserver):
    """
    The callback of a plan with a ``time_limit`` (s): stops it in time to certify and answer.

    Wraps the caller's ``callback`` (None: none); :attr:`timed_out` tells a stop by time from
    one by the caller. It stops the optimiser :attr:`reserve` s before the limit: the time the
    final certificate and the published path take (CERTIFY_SECONDS + CERTIFY_SECONDS_PER_SAMPLE
    a sample, at most half the limit), set by :meth:`reserve_for` once M is known.
    """

    def __init__(self, limit: float, callback):
        self.limit, self.callback = limit, callback
        self.start = time.perf_counter()
        self.reserve = min(0.5 * limit, CERTIFY_SECONDS)
        self.timed_out = False
        self.offset = 0  # iterations of earlier attempts or legs, added to the caller's count

    def measured_by(self, cost) -> None:
        tell_measure(self.callback, cost)

    def reserve_for(self, num_samples: int) -> None:
        """Keep the certificate's time for a curve of ``num_samples`` samples (M)."""
        self.reserve = min(0.5 * self.limit,
                           CERTIFY_SECONDS + CERTIFY_SECONDS_PER_SAMPLE * num_samples)

    def can_certify(self, num_samples: int) -> bool:
        """
        Whether a certificate of ``num_samples`` samples (M) started now ends by the limit.

        By the reserve's own estimate, with CERTIFY_GRACE to spare: a long route's set-up (its
        search and seed) can take what the reserve kept.
        """
        need = CERTIFY_SECONDS + CERTIFY_SECONDS_PER_SAMPLE * num_samples
        return time.perf_counter() - self.start + need <= self.limit + CERTIFY_GRACE

    def left(self) -> float:
        """Return the time (s) left before the optimiser must stop (negative: past it)."""
        return self.limit - self.reserve - (time.perf_counter() - self.start)

    def expired(self) -> bool:
        """Return whether the optimiser's time is up (and remember it: :attr:`timed_out`)."""
        if self.left() < 0:
            self.timed_out = True
        return self.timed_out

    def __call__(self, it, best_cost, best_x) -> bool:
        if self.callback is not None and self.callback(self.offset + it, best_cost, best_x):
            return True
        return self.expired()


def clock_of(callback):
    """Return ``callback`` if it is a :class:`Deadline`, else None."""
    return callback if isinstance(callback, Deadline) else None


class WindowShares:
    """
    A time-limited sweep's shares of the time left, one a window, so that every window runs.

    Window ``k`` of ``count`` may use ``(deadline - now) / (count - k)`` s: WINDOW_MPA_SHARE of
    it for the optimiser, the rest for its refinement; a window that ends early leaves its time
    to the next. A window whose share is used is done (its best points kept) and the sweep goes
    on; only the plan's own clock or the caller's callback stop the sweep (:attr:`stopped`).
    """

    def __init__(self, clock: Deadline, count: int):
        self.clock, self.count, self.stopped = clock, count, False
        self.cut = 0  # windows whose share ended their optimiser or refinement

    def begin(self, k: int, callback, size: int = 1):
        """
        Return window ``k``'s ``(optimiser, refinement)`` callbacks, each over ``callback``.

        ``size``: windows ``k .. k + size - 1`` run together (a stack): their shares at once.
        """
        now = time.perf_counter()
        share = max(self.clock.left(), 0.0) * size / (self.count - k)
        return self._until(now + WINDOW_MPA_SHARE * share, callback), \
            self._until(now + share, callback)

    def _until(self, t_end: float, callback):
        """Return ``callback`` that also stops (counted in :attr:`cut`) after ``t_end``."""
        def cb(it, best_cost, best_x):
            if callback(it, best_cost, best_x):
                self.stopped = True
                return True
            if time.perf_counter() > t_end:
                self.cut += 1
                return True
            return False
        return cb
