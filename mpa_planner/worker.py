"""The planning thread: one plan at a time, the latest request wins.

``submit`` never blocks: it hands the request to the thread and asks the
running plan (if any) to stop; the optimiser checks that flag every
iteration, so a preempted plan ends within one iteration and reports
``PREEMPTED``. Results come back through ``on_done(request)`` on the worker
thread; ``request.done`` is set afterwards, so a service or action callback
can wait on it. ROS-free (it only calls the core).
"""
from __future__ import annotations

import itertools
import threading
import time
from dataclasses import dataclass, field
from typing import Callable

from .core import SceneError, plan

__all__ = ["PlanRequest", "PlannerWorker", "Outcome"]


class Outcome:
    """Outcome kinds (the node maps them to PlannerStatus codes)."""

    SUCCESS = "success"
    NO_VALID_PATH = "no_valid_path"
    PREEMPTED = "preempted"
    CANCELED = "canceled"
    INVALID = "invalid"


@dataclass
class PlanRequest:
    """One planning job. ``plan_kwargs`` go to :func:`mpa_planner.core.plan` with ``scene``."""

    scene: object
    plan_kwargs: dict
    goal_yaw: float | None = None
    source: str = "topic"
    feedback: Callable | None = None          # feedback(iteration, best_cost, best_x)
    feedback_every: int = 10
    id: int = field(default_factory=itertools.count(1).__next__)
    cancel: threading.Event = field(default_factory=threading.Event)    # client asked to cancel
    preempted: threading.Event = field(default_factory=threading.Event)  # a newer request replaced it
    done: threading.Event = field(default_factory=threading.Event)
    outcome: str | None = None
    result: object = None
    error: Exception | None = None
    status: object = None                     # set by the node: PlannerStatus of the outcome
    cost: object = None                       # set by the worker: the PathCost of the running plan
    path: object = None                       # set by the node: nav_msgs/Path (empty unless success)
    submitted: float = field(default_factory=time.monotonic)


class PlannerWorker:
    """Runs :func:`mpa_planner.core.plan` for the latest :class:`PlanRequest` on its own thread."""

    def __init__(self, on_done: Callable[[PlanRequest], None]):
        self._on_done = on_done
        self._cv = threading.Condition()
        self._pending: PlanRequest | None = None
        self._running: PlanRequest | None = None
        self._stopping = False
        self._thread = threading.Thread(target=self._loop, name="mpa_planner_worker", daemon=True)
        self._thread.start()

    def submit(self, req: PlanRequest) -> None:
        """Queue ``req``; the running and any queued request are preempted."""
        with self._cv:
            if self._stopping:
                raise RuntimeError("worker is stopped")
            dropped = self._replace_pending(req, "preempted")
        self._drop(dropped, "preempted", Outcome.PREEMPTED)

    def busy(self) -> bool:
        with self._cv:
            return self._running is not None or self._pending is not None

    def stop(self, timeout: float = 2.0) -> None:
        """Stop the thread: the running plan ends within one iteration; queued requests are canceled."""
        with self._cv:
            self._stopping = True
            dropped = self._replace_pending(None, "cancel")
        self._drop(dropped, "cancel", Outcome.CANCELED)
        self._thread.join(timeout)

    def _replace_pending(self, req: PlanRequest | None, flag: str) -> PlanRequest | None:
        """With the lock held: set the running request's ``flag`` event (``preempted`` or
        ``cancel``), queue ``req`` in place of the pending one and wake the thread; returns the
        pending request it dropped."""
        if self._running is not None:
            getattr(self._running, flag).set()
        dropped, self._pending = self._pending, req
        self._cv.notify()
        return dropped

    def _drop(self, req: PlanRequest | None, flag: str, outcome: str) -> None:
        """Answer a request that never ran (outside the lock)."""
        if req is not None:
            getattr(req, flag).set()
            self._finish(req, outcome)

    # ----------------------------------------------------------------- thread
    def _loop(self) -> None:
        while True:
            with self._cv:
                while self._pending is None and not self._stopping:
                    self._cv.wait()
                if self._stopping:
                    return
                req, self._pending = self._pending, None
                self._running = req
            try:
                self._run(req)
            finally:
                with self._cv:
                    self._running = None

    def _run(self, req: PlanRequest) -> None:
        if req.cancel.is_set() or req.preempted.is_set():
            self._finish(req, Outcome.CANCELED if req.cancel.is_set() else Outcome.PREEMPTED)
            return
        every = max(1, int(req.feedback_every))

        def callback(it, best_cost, best_x):
            if req.feedback is not None and it % every == 0:
                try:
                    req.feedback(it, best_cost, best_x)
                except Exception:               # feedback must never kill the plan
                    pass
            return req.cancel.is_set() or req.preempted.is_set() or self._stopping

        callback.on_cost = lambda cost: setattr(req, "cost", cost)       # what best_x is measured by
        try:
            res = plan(req.scene, callback=callback, **req.plan_kwargs)
        except SceneError as e:
            req.error = e
            self._finish(req, Outcome.INVALID)
            return
        req.result = res
        if self._stopping:
            self._finish(req, Outcome.CANCELED)
        elif req.preempted.is_set():
            self._finish(req, Outcome.PREEMPTED)
        elif req.cancel.is_set():
            self._finish(req, Outcome.CANCELED)
        elif res.success:
            self._finish(req, Outcome.SUCCESS)
        else:
            self._finish(req, Outcome.NO_VALID_PATH)

    def _finish(self, req: PlanRequest, outcome: str) -> None:
        req.outcome = outcome
        try:
            self._on_done(req)
        finally:
            req.done.set()
