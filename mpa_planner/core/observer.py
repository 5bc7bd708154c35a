"""
What a running plan tells whoever watches it: the contract between :func:`plan` and its callback.

A plain function ``callback(iteration, best_cost, best_x) -> bool`` watches a plan and stops it
by returning true (scipy's style). A :class:`PlanObserver` is such a callable that also hears
:meth:`~PlanObserver.measured_by`: the object that ``best_x`` is measured by from then on (a
:class:`~mpa_planner.core.objective.PathCost`, or for a plan in windows a
:class:`~mpa_planner.core.windows.WholeCurve`; both have a thread-safe ``length_of(x)`` in m),
so that a watcher can report the length of the best path so far. :class:`Offset` is the one
wrapper the planner puts between its attempts or legs and the caller's callback.
"""

from __future__ import annotations

__all__ = ["PlanObserver", "Offset", "tell_measure"]


class PlanObserver:
    """A plan's callback that also learns what its ``best_x`` (``(2N,)``) is measured by."""

    def __call__(self, iteration: int, best_cost: float, best_x) -> bool:
        """Hear the optimiser after ``iteration``; return True to stop the plan."""
        return False

    def measured_by(self, cost) -> None:
        """Take ``cost``: what the ``best_x`` of the calls that follow is measured by."""


class Offset(PlanObserver):
    """``callback`` with ``offset`` added to each iteration (attempts or legs after others)."""

    def __init__(self, callback, offset: int = 0):
        self.callback, self.offset = callback, int(offset)

    def __call__(self, iteration, best_cost, best_x) -> bool:
        return bool(self.callback(self.offset + iteration, best_cost, best_x))

    def measured_by(self, cost) -> None:
        tell_measure(self.callback, cost)


def tell_measure(callback, cost) -> None:
    """Tell ``callback`` (None, a function or a :class:`PlanObserver`) what ``cost`` measures."""
    if isinstance(callback, PlanObserver):
        callback.measured_by(cost)
