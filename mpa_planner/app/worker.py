"""
Planning threads: a navigation worker (the latest request wins) and a query worker (a queue).

``PlannerWorker(on_done)`` runs one plan at a time on its own thread. In the
default ``"latest"`` mode (the robot's navigation goals) ``submit`` never
blocks: it hands the request to the thread and answers the running one (if any)
``PREEMPTED`` at once; that plan stops at its next check (every optimiser
iteration). In ``"queue"`` mode
(queries: each gets its own plan) requests wait in order, at most
``max_pending`` of them; one more is answered ``BUSY`` at once.

Results come back through ``on_done(request)``, once per request, on the worker thread (or, for
a request preempted, canceled or stopped while it runs, at once on the thread that said so: the
plan still running is stopped and its result dropped); ``request.done`` is set afterwards, so a
service or action callback can wait on it; ``request.code``
(:class:`~mpa_planner.app.status.Code`) and ``request.message``
say how it ended. Whatever a plan raises is caught: a rejected scene is answered
with its input code, anything else ``UNKNOWN`` (``error`` and ``traceback`` say
what happened), and the thread goes on with the next request. ROS-free (it only
calls the core).
"""

from __future__ import annotations

import collections
import itertools
import math
import logging
import threading
import traceback
from dataclasses import dataclass, field
from typing import Callable

import time

import numpy as np

from ..core import PlanObserver, PlanStatus, SceneError, plan, plan_through
from .status import Code, error_from_scene

__all__ = ["PlanRequest", "PlannerWorker", "MODES"]

#: ``latest``: a new request preempts the running and the queued one; ``queue``: first come, first
#: served
MODES = ("latest", "queue")
#: requests a ``queue`` worker holds besides the running one, unless told otherwise
DEFAULT_MAX_PENDING = 4

PREEMPTED_MESSAGE = "preempted by a newer goal"
#: m between the poses of a lead-in or lead-out segment when the plan has no path_spacing
LEAD_SPACING = 0.05
CANCELED_MESSAGE = "canceled"
#: s a canceled plan has to stop by itself (and answer with its work) before it is answered
CANCEL_GRACE = 0.05

_log = logging.getLogger(__name__)


@dataclass
class PlanRequest:
    """
    One planning job. ``plan_kwargs`` go to :func:`mpa_planner.core.plan` with ``scene``.

    ``legs``: more scenes after ``scene`` (via points: :func:`~mpa_planner.core.plan_through`);
    ``time_limit`` (s, 0: none): a plan still running then is stopped and answered ``TIMEOUT``.
    """

    scene: object
    plan_kwargs: dict
    legs: tuple = ()
    #: ``(x, y)`` where the path begins before ``scene.start`` (and ends after the last goal):
    #: a start or goal too close to the costmap's obstacles, joined by a straight segment
    #: (:meth:`~mpa_planner.app.costmap.Costmap.escape_point`); None when the plan begins there
    lead_in: tuple | None = None
    lead_out: tuple | None = None
    time_limit: float = 0.0
    goal_yaw: float | None = None
    source: str = "topic"
    feedback: Callable | None = None  # feedback(iteration, best_cost, best_x)
    feedback_every: int = 10
    id: int = field(default_factory=itertools.count(1).__next__)
    cancel: threading.Event = field(default_factory=threading.Event)  # client asked to cancel
    preempted: threading.Event = field(
        default_factory=threading.Event
    )  # a newer request replaced it
    done: threading.Event = field(default_factory=threading.Event)
    #: taken by the one answer a request gets (see PlannerWorker._finish)
    answering: threading.Lock = field(default_factory=threading.Lock, repr=False)
    code: Code | None = None  # how it ended (NONE: a certified path)
    message: str = ""  # why, when not NONE
    result: object = None  # PlanResult of the plan (also when stopped early)
    error: Exception | None = None  # what the plan raised (INVALID_INPUT..., UNKNOWN)
    traceback: str = ""  # of ``error`` when the code is UNKNOWN
    cost: object = None  # set by the worker: what best_x of the running plan is measured by
    #: set once by whoever answers the request (the node: its path and status messages);
    #: opaque to this layer
    reply: object = None


class _Watch(PlanObserver):
    """A plan's observer in this thread: feedback every ``every`` iterations, ``stop()``."""

    def __init__(self, req, every: int, stop):
        self.req, self.every, self.stop = req, every, stop

    def __call__(self, it, best_cost, best_x) -> bool:
        time.sleep(0)  # hand the interpreter to the node's callbacks (goals wait for it)
        if it % self.every == 0:
            _feedback(self.req, it, best_cost, best_x)
        return self.stop()

    def measured_by(self, cost) -> None:
        self.req.cost = cost  # what best_x is measured by (its length in the feedback)


def _feedback(req: PlanRequest, it: int, best_cost: float, best_x) -> None:
    """Give ``req`` its feedback (if it wants any); a failing feedback never kills the plan."""
    if req.feedback is not None:
        try:
            req.feedback(it, best_cost, best_x)
        except Exception:
            pass


class _FeedbackLengths:
    """``length_of(x)`` of the middle points a plan elsewhere reported (the last few)."""

    def __init__(self, keep: int = 64):
        self._lengths: collections.OrderedDict = collections.OrderedDict()
        self._keep = keep
        self._lock = threading.Lock()

    def record(self, x, length: float) -> None:
        with self._lock:
            self._lengths[np.asarray(x, float).tobytes()] = float(length)
            while len(self._lengths) > self._keep:
                self._lengths.popitem(last=False)

    def length_of(self, x) -> float:
        """Length (m) reported with middle points ``x``; nan for others."""
        with self._lock:
            return self._lengths.get(np.asarray(x, float).tobytes(), float("nan"))


class PlannerWorker:
    """
    Runs :func:`mpa_planner.core.plan` for :class:`PlanRequest` objects on its own thread.

    ``mode``: one of :data:`MODES`; ``max_pending``: queued requests a ``queue`` worker holds.
    ``on_error(text)``: where a failure of ``on_done`` itself is reported (default: logging).
    ``runner``: a :class:`~mpa_planner.app.plan_process.PlanProcess` that plans in a process of its
    own (this thread then only waits for it); None: the plans run on this thread.
    """

    def __init__(
        self,
        on_done: Callable[[PlanRequest], None],
        *,
        mode: str = "latest",
        max_pending: int = DEFAULT_MAX_PENDING,
        on_error: Callable[[str], None] | None = None,
        name: str = "mpa_planner_worker",
        runner=None,
    ):
        if mode not in MODES:
            raise ValueError(f"mode={mode!r}: must be one of {MODES}")
        if mode == "queue" and max_pending < 0:
            raise ValueError(f"max_pending={max_pending!r}: must be >= 0")
        self._on_done = on_done
        self._on_error = on_error or _log.error
        self._runner = runner
        self.mode, self.max_pending = mode, int(max_pending)
        self._cv = threading.Condition()
        self._pending: collections.deque[PlanRequest] = collections.deque()
        self._running: PlanRequest | None = None
        self._stopping = False
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self._thread.start()

    @property
    def planning(self) -> bool:
        """Whether a plan is computing now (a request taken by the thread and not yet done)."""
        with self._cv:
            return self._running is not None

    def submit(self, req: PlanRequest) -> None:
        """
        Queue ``req``.

        ``latest``: the running and any queued request are preempted. ``queue``: ``req`` waits its
        turn, or is answered ``BUSY`` at once when the queue is full.
        """
        with self._cv:
            if self._stopping:
                raise RuntimeError("worker is stopped")
            dropped, busy = [], False
            if self.mode == "latest":
                if self._running is not None:  # answered now; its plan stops at its next check
                    self._running.preempted.set()
                    self._interrupt()
                    dropped.append(self._running)
                dropped += list(self._pending)
                self._pending.clear()
            elif len(self._pending) + (self._running is not None) > self.max_pending:
                busy = True  # (the thread may not have taken the first one yet)
            if not busy:
                self._pending.append(req)
                self._cv.notify()
        for old in dropped:
            old.preempted.set()
            self._finish(old, Code.PREEMPTED, PREEMPTED_MESSAGE)
        if busy:
            self._finish(
                req,
                Code.BUSY,
                f"busy: {self.max_pending} requests already wait for this "
                "planner; try again later",
            )

    def answer(self, req: PlanRequest, code: Code, message: str) -> None:
        """Answer ``req`` without planning it (unless it was answered already)."""
        self._finish(req, code, message)

    def _end_all(self, flag: str, code: Code, message: str, stopping: bool = False) -> None:
        """Answer the running and the queued requests ``code`` at once, their ``flag`` set."""
        with self._cv:
            self._stopping = self._stopping or stopping
            dropped = list(self._pending) + ([self._running] if self._running else [])
            self._pending.clear()
            self._cv.notify()
        for old in dropped:
            getattr(old, flag).set()
        self._interrupt()
        for old in dropped:
            self._finish(old, code, message)

    def preempt_all(self) -> None:
        """Answer the running and the queued requests PREEMPTED at once (a newer goal came)."""
        self._end_all("preempted", Code.PREEMPTED, PREEMPTED_MESSAGE)

    def cancel(self, req: PlanRequest, grace: float = CANCEL_GRACE) -> None:
        """
        Cancel ``req``: answered CANCELED within ``grace`` s.

        The running plan stops at its next check and answers with the work it did; one that
        does not within ``grace`` is answered without it.
        """
        req.cancel.set()
        with self._cv:
            queued = req in self._pending
            if queued:
                self._pending.remove(req)
            running = req is self._running
            if running:
                self._interrupt()
        if running and not queued:
            req.done.wait(grace)
        self._finish(req, Code.CANCELED, CANCELED_MESSAGE)

    def cancel_all(self) -> None:
        """Cancel the running and the queued requests (answered CANCELED); the thread goes on."""
        self._end_all("cancel", Code.CANCELED, CANCELED_MESSAGE)

    def stop(self, timeout: float = 0.5) -> None:
        """
        Stop: the running and the queued requests are answered CANCELED at once.

        The running plan stops at its next check; the (daemon) thread is waited for at most
        ``timeout`` s.
        """
        self._end_all("cancel", Code.CANCELED, CANCELED_MESSAGE, stopping=True)
        self._thread.join(timeout)

    # ----------------------------------------------------------------- thread
    def _loop(self) -> None:
        while True:
            with self._cv:
                while not self._pending and not self._stopping:
                    self._cv.wait()
                if self._stopping:
                    return
                req = self._running = self._pending.popleft()
            try:
                self._run(req)
            finally:
                with self._cv:
                    self._running = None

    def _run(self, req: PlanRequest) -> None:
        if req.cancel.is_set():
            self._finish(req, Code.CANCELED, CANCELED_MESSAGE)
            return
        if req.preempted.is_set():
            self._finish(req, Code.PREEMPTED, PREEMPTED_MESSAGE)
            return
        every = max(1, int(req.feedback_every))
        deadline = time.monotonic() + req.time_limit if req.time_limit > 0 else math.inf

        def stop():
            return (req.cancel.is_set() or req.preempted.is_set() or self._stopping
                    or time.monotonic() > deadline)

        callback = _Watch(req, every, stop)
        kw = dict(req.plan_kwargs)
        if req.time_limit > 0:  # the core keeps it, certificate included
            kw["time_limit"] = req.time_limit
        try:
            if self._runner is not None:  # in the planning process: this thread only waits
                res = self._run_elsewhere(req, kw, every, stop, deadline)
            elif req.legs:
                res = plan_through((req.scene, *req.legs), callback=callback, **kw)
            else:
                res = plan(req.scene, callback=callback, **kw)
        except SceneError as e:
            req.error = e
            err = error_from_scene(e)
            self._finish(req, err.code, str(err))
            return
        except Exception as e:  # any other failure answers this request only
            req.error, req.traceback = e, traceback.format_exc()
            self._finish(req, Code.UNKNOWN, f"the plan failed: {type(e).__name__}: {e}")
            return
        if req.answering.locked():  # answered already (preempted, canceled, stopped): dropped
            return
        if res.success and (req.lead_in is not None or req.lead_out is not None):
            _join_leads(res, req.lead_in, req.lead_out, kw.get("path_spacing") or LEAD_SPACING)
        req.result = res
        if self._stopping or req.cancel.is_set():
            self._finish(req, Code.CANCELED, CANCELED_MESSAGE)
        elif req.preempted.is_set():
            self._finish(req, Code.PREEMPTED, PREEMPTED_MESSAGE)
        elif res.success:  # (with a time limit: the best certified path found within it)
            self._finish(req, Code.NONE, "")
        elif res.status in (PlanStatus.TIMEOUT, PlanStatus.STOPPED) or time.monotonic() > deadline:
            self._finish(
                req, Code.TIMEOUT, f"no path within max_planning_time={req.time_limit:g} s"
            )
        else:  # no route at the margin, or none certified
            self._finish(req, Code.NO_VALID_PATH, res.message)

    def _interrupt(self) -> None:
        """Tell the runner's process to stop the running plan now (its flag is set)."""
        if self._runner is not None:
            self._runner.interrupt()

    def _run_elsewhere(self, req: PlanRequest, kw: dict, every: int, stop, deadline: float):
        """Plan ``req`` in the runner's process; feedback and lengths as a plan here gives."""
        lengths = _FeedbackLengths()
        req.cost = lengths

        def feedback(it, best_cost, best_x, length):
            lengths.record(best_x, length)
            _feedback(req, it, best_cost, best_x)

        return self._runner.plan(req.scene, req.legs, kw, stop=stop, feedback=feedback,
                                 every=every, deadline=deadline)

    def _finish(self, req: PlanRequest, code: Code, message: str) -> None:
        """
        Answer ``req`` once: ``on_done`` (whose failure is reported, never raised), then ``done``.

        A request already answered (or being answered) keeps its first answer.
        """
        if not req.answering.acquire(blocking=False):
            return
        req.code, req.message = code, message
        try:
            self._on_done(req)
        except Exception:
            self._on_error(
                f"answering plan {req.id} ({req.source}, {code.name}) failed:\n"
                f"{traceback.format_exc()}"
            )
        finally:
            req.done.set()


def _join_leads(res, lead_in, lead_out, spacing: float) -> None:
    """Put the straight segments from ``lead_in`` and to ``lead_out`` on ``res``'s path."""
    parts = []
    if lead_in is not None:
        parts.append(_segment(np.asarray(lead_in, float), res.path[0], spacing)[:-1])
    parts.append(res.path)
    if lead_out is not None:
        parts.append(_segment(res.path[-1], np.asarray(lead_out, float), spacing)[1:])
    for lead, end in ((lead_in, res.path[0]), (lead_out, res.path[-1])):
        if lead is not None:
            res.length += float(np.hypot(*(np.asarray(lead, float) - end)))
    res.path = np.vstack(parts)
    ends = " and ".join(n for n, p in (("the start", lead_in), ("the goal", lead_out))
                        if p is not None)
    res.message = (res.message + "; " if res.message else "") + f"a straight way out at {ends}"


def _segment(a: np.ndarray, b: np.ndarray, spacing: float) -> np.ndarray:
    """``(K, 2)`` poses from ``a`` to ``b`` (both included), at most ``spacing`` apart."""
    n = max(1, int(np.ceil(np.hypot(*(b - a)) / spacing)))
    return a + (b - a) * np.linspace(0.0, 1.0, n + 1)[:, None]
