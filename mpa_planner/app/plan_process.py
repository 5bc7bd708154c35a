"""
Plans in a child process of their own, so that the node's callbacks never wait for them.

A plan computes in numpy and scipy, and some of its calls hold the interpreter's lock for tens of
milliseconds at a time (scipy's graph search over a warehouse-size costmap: 20-30 ms); a goal
arriving meanwhile waits for its acceptance. :class:`PlanProcess` runs
:func:`~mpa_planner.core.plan` (and :func:`~mpa_planner.core.plan_through`) in a child Python
process (``python -m mpa_planner.app.plan_process``) that has its own lock, for a worker thread of
the node that only waits on a pipe. ROS-free.

The protocol, over the child's stdin and stdout: frames of an 8-byte length and a pickle.

- ``("plan", scene, legs, kwargs, every, deadline)`` -> ``("feedback", it, cost, x, length)``
  every ``every``-th iteration, then ``("result", PlanResult)`` or ``("error", exception, text)``;
  ``("stop",)`` while it runs stops it at its next iteration (as a callback returning True).
- ``("exit",)`` ends the child; so does the end of its stdin (the node gone).

Maps and costs (:class:`~mpa_planner.core.grid.OccupancyMap`,
:class:`~mpa_planner.core.costfield.CostField`) are sent once each, as the data they are made
from (a map as the map it follows, when the child has that one: its lattice is updated where cells
changed, as the node's own is), and then named by a token; the child keeps the last
:data:`KEPT` of each kind, as the parent assumes. Their derived data (lattice, route graphs) is
built in the child when its plans need it.
"""

from __future__ import annotations

import io
import itertools
import math
import os
import pickle
import select
import signal
import struct
import subprocess
import sys
import threading
import time
import traceback
import weakref
from collections import OrderedDict
from functools import lru_cache

__all__ = ["PlanProcess", "PlanProcessError", "KEPT"]

#: maps (and cost fields) the child keeps, newest last: the one in use and the one before (a
#: costmap after another has its lattice updated from the one before); each holds its derived data
KEPT = 2
#: s between two looks at the stop condition while the child plans (a backstop: whoever stops a
#: plan says so with :meth:`PlanProcess.interrupt`, and the core keeps a time limit itself)
POLL = 0.25
#: s the child has to end after ``exit`` before it is killed (it holds nothing to save; the node
#: must end within a second of Ctrl-C)
EXIT_WAIT = 0.05
_HEADER = struct.Struct("<Q")


class PlanProcessError(RuntimeError):
    """The planning process failed (died, or answered what the protocol does not say)."""


# --------------------------------------------------------------------------- framing
def _write(fd: int, obj, pickler=None) -> None:
    data = pickle.dumps(obj, protocol=5) if pickler is None else pickler(obj)
    frame = _HEADER.pack(len(data)) + data
    view = memoryview(frame)
    while view:
        n = os.write(fd, view)
        view = view[n:]


def _read_exact(fd: int, n: int) -> bytes:
    chunks, left = [], n
    while left:
        chunk = os.read(fd, min(left, 1 << 20))
        if not chunk:
            raise EOFError("the pipe closed")
        chunks.append(chunk)
        left -= len(chunk)
    return b"".join(chunks)


def _read(fd: int, unpickler=None):
    (n,) = _HEADER.unpack(_read_exact(fd, _HEADER.size))
    data = _read_exact(fd, n)
    return pickle.loads(data) if unpickler is None else unpickler(data)


def _readable(fd: int, timeout: float) -> bool:
    return bool(select.select([fd], [], [], timeout)[0])


# ---------------------------------------------------------------- maps sent once each
@lru_cache(maxsize=None)
def _kinds():
    """Return ``(OccupancyMap, CostField)``, imported on first use (the child's imports)."""
    from ..core.costfield import CostField
    from ..core.grid import OccupancyMap

    return OccupancyMap, CostField


def _recipe(obj, token_of_held):
    """Return what ``obj`` (an OccupancyMap or CostField) is made from, to send it."""
    OccupancyMap, CostField = _kinds()
    if isinstance(obj, CostField):
        return ("costs", obj.values, obj.resolution, obj.origin, obj.power)
    return ("grid", obj.occupied, obj.resolution, obj.origin, obj.lattice_cap,
            None if obj.follows is None else token_of_held(obj.follows))


def _build(recipe, held):
    """Return the object of a recipe (in the child); ``held(token)``: a kept one, or None."""
    OccupancyMap, CostField = _kinds()
    if recipe[0] == "costs":
        _, values, res, origin, power = recipe
        return CostField(values, res, origin, power)
    _, occupied, res, origin, cap, previous = recipe
    grid = OccupancyMap(occupied, res, origin,
                        previous=None if previous is None else held(previous))
    if grid.lattice_cap != cap:
        grid.require_reach(cap - 2.0 * grid.resolution)
    return grid


class _Kept:
    """The tokens of the maps the child holds (the same rule on both sides: the last KEPT)."""

    def __init__(self):
        self.order = {"grid": OrderedDict(), "costs": OrderedDict()}

    def use(self, kind: str, token: str, value=None) -> None:
        """Mark ``token`` used (added with ``value`` when new); the oldest beyond KEPT go."""
        kept = self.order[kind]
        if token in kept:
            kept.move_to_end(token)
        else:
            kept[token] = value
        while len(kept) > KEPT:
            kept.popitem(last=False)


class _RefPickler(pickle.Pickler):
    """A pickler that hands maps and cost fields to ``ref(obj)`` (their persistent ids)."""

    def __init__(self, file, ref):
        super().__init__(file, protocol=5)
        self._ref = ref

    def persistent_id(self, obj):
        return self._ref(obj) if isinstance(obj, _kinds()) else None


# ------------------------------------------------------------------------------ parent
class PlanProcess:
    """
    A child process that runs the core's plans (see the module docstring); one plan at a time.

    :meth:`plan` blocks its caller (a worker thread), which waits on the pipe; the child starts on
    first use (about a second: it imports numpy, scipy and the core) or with :meth:`start`.
    """

    def __init__(self):
        self._lock = threading.Lock()  # one plan at a time
        self._write_lock = threading.Lock()  # frames to the child: whole, from any thread
        self._running = False
        self._proc: subprocess.Popen | None = None
        self._tokens = weakref.WeakKeyDictionary()  # object -> token
        self._count = itertools.count()
        self._kept = _Kept()

    # ------------------------------------------------------------ lifecycle
    def start(self) -> None:
        """Start the child now (else on the first plan)."""
        with self._lock:
            self._ensure()

    def _ensure(self) -> None:
        if self._proc is not None and self._proc.poll() is None:
            return
        # a session of its own: a Ctrl-C or SIGTERM to the node's process group is the node's,
        # which then ends this one (as does the end of its stdin, should the node die)
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "mpa_planner.app.plan_process"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=dict(os.environ),
            close_fds=True, start_new_session=True)
        self._kept = _Kept()  # a new child holds nothing

    def close(self) -> None:
        """End the child (``exit``, then a kill after EXIT_WAIT s)."""
        proc, self._proc = self._proc, None
        if proc is None:
            return
        try:
            _write(proc.stdin.fileno(), ("exit",))
        except OSError:
            pass
        try:
            proc.wait(EXIT_WAIT)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        for f in (proc.stdin, proc.stdout):
            try:
                f.close()
            except OSError:
                pass

    def interrupt(self) -> None:
        """Stop the running plan at its next iteration (from any thread; nothing when idle)."""
        with self._write_lock:
            proc = self._proc
            if not self._running or proc is None:
                return
            try:
                _write(proc.stdin.fileno(), ("stop",))
            except OSError:
                pass

    @property
    def pid(self) -> int | None:
        """Return the child's process id (None before it starts)."""
        return None if self._proc is None else self._proc.pid

    # ------------------------------------------------------------ one plan
    def plan(self, scene, legs=(), kwargs=None, *, stop=lambda: False, feedback=None,
             every: int = 10, deadline: float = math.inf):
        """
        Plan ``scene`` in the child and return its PlanResult (``plan_through`` with ``legs``).

        ``stop()`` is asked every POLL s and after each feedback (a backstop: :meth:`interrupt`
        stops it at once): True stops the plan at its next iteration, which then answers as a
        callback's stop does. ``feedback(it, cost, x,
        length)`` every ``every``-th iteration (``length``: m, of middle points ``x``).
        ``deadline`` (``time.monotonic()``, the same clock there): the plan stops at the first
        iteration after it, as a callback's stop does. Raises
        what the plan raises (SceneError with its field), or PlanProcessError when the child
        died (the next plan starts a new one).
        """
        with self._lock:
            self._ensure()
            proc = self._proc
            out_fd, in_fd = proc.stdin.fileno(), proc.stdout.fileno()
            try:
                with self._write_lock:
                    _write(out_fd, ("plan", scene, tuple(legs), dict(kwargs or {}), int(every),
                                    float(deadline)), self._dumps)
                    self._running = True
                stopped = False
                while True:
                    if not stopped and stop():
                        self.interrupt()
                        stopped = True
                    if not _readable(in_fd, POLL):
                        continue
                    msg = _read(in_fd)
                    if msg[0] == "feedback":
                        if feedback is not None:
                            feedback(*msg[1:])
                    elif msg[0] == "result":
                        self._idle()
                        return msg[1]
                    elif msg[0] == "error":
                        self._idle()
                        exc, text = msg[1], msg[2]
                        if isinstance(exc, BaseException):
                            raise exc
                        raise PlanProcessError(f"the plan failed in the planning process:\n{text}")
                    else:
                        raise PlanProcessError(f"unexpected answer {msg[0]!r}")
            except (EOFError, OSError, pickle.UnpicklingError) as e:
                self._idle()
                self._proc = None
                try:
                    proc.kill()
                    proc.wait(1.0)
                except Exception:
                    pass
                raise PlanProcessError(f"the planning process ended ({type(e).__name__}: {e}); "
                                       "the next plan starts a new one") from None

    def _idle(self) -> None:
        with self._write_lock:
            self._running = False

    def _dumps(self, obj) -> bytes:
        buf = io.BytesIO()
        _RefPickler(buf, self._ref).dump(obj)
        return buf.getvalue()

    def _token(self, obj) -> str:
        if isinstance(obj, _kinds()[0]):  # (the map a new one follows is named by its serial)
            return f"grid {obj.serial}"
        token = self._tokens.get(obj)
        if token is None:
            token = self._tokens[obj] = f"costs {next(self._count)}"
        return token

    def _ref(self, obj):
        """``("have", kind, token)`` when the child holds ``obj``; else its recipe, marked held."""
        kind = "costs" if isinstance(obj, _kinds()[1]) else "grid"
        token = self._token(obj)
        held = token in self._kept.order[kind]
        if held:
            self._kept.use(kind, token)
            return ("have", kind, token)
        recipe = _recipe(obj, self._held_grid)
        self._kept.use(kind, token)
        return ("new", kind, token, recipe)

    def _held_grid(self, serial: int) -> str | None:
        """Return the token of map number ``serial`` when the child holds it, else None."""
        token = f"grid {serial}"
        return token if token in self._kept.order["grid"] else None


# ------------------------------------------------------------------------------- child
def _serve(in_fd: int, out_fd: int) -> None:
    """Serve plans one at a time, until ``exit`` or the end of stdin (the child's loop)."""
    from ..core import plan, plan_through

    kept = _Kept()

    def load(pid):
        if pid[0] == "have":
            _, kind, token = pid
            kept.use(kind, token)
            return kept.order[kind][token]
        _, kind, token, recipe = pid
        obj = _build(recipe, kept.order["grid"].get)
        kept.use(kind, token, obj)
        return obj

    def loads(data):
        unpickler = pickle.Unpickler(io.BytesIO(data))
        unpickler.persistent_load = load
        return unpickler.load()

    while True:
        try:
            msg = _read(in_fd, loads)
        except EOFError:
            return
        if msg[0] == "exit":
            return
        if msg[0] == "stop":  # (one that came after its plan ended)
            continue
        _, scene, legs, kwargs, every, deadline = msg
        if _run(plan, plan_through, scene, legs, kwargs, every, deadline, in_fd, out_fd):
            return


@lru_cache(maxsize=None)
def _watch_class():
    """Return the child's plan observer class (the core imported on first use)."""
    from ..core import PlanObserver

    class ChildWatch(PlanObserver):
        """Feedback to the parent every ``every`` iterations; stop on its word or ``deadline``."""

        def __init__(self, in_fd, out_fd, every, deadline):
            self.in_fd, self.out_fd, self.every, self.deadline = in_fd, out_fd, every, deadline
            self.stop = self.exit = False
            self.cost = None  # what best_x is measured by

        def __call__(self, it, best_cost, best_x) -> bool:
            if not self.stop and _readable(self.in_fd, 0.0):
                try:
                    msg = _read(self.in_fd)
                except EOFError:
                    msg = ("exit",)
                self.stop = True  # ("stop", or "exit")
                self.exit = msg[0] == "exit"
            if it % self.every == 0:
                length = float("nan") if self.cost is None else self.cost.length_of(best_x)
                _write(self.out_fd, ("feedback", it, float(best_cost), best_x, length))
            return self.stop or time.monotonic() > self.deadline

        def measured_by(self, cost) -> None:
            self.cost = cost

    return ChildWatch


def _run(plan, plan_through, scene, legs, kwargs, every, deadline, in_fd, out_fd) -> bool:
    """Run one plan, answer it; True when ``exit`` came meanwhile."""
    callback = _watch_class()(in_fd, out_fd, every, deadline)
    try:
        if legs:
            res = plan_through((scene, *legs), callback=callback, **kwargs)
        else:
            res = plan(scene, callback=callback, **kwargs)
    except Exception as e:
        text = traceback.format_exc()
        try:
            pickle.loads(pickle.dumps(e, protocol=5))  # the parent raises this one
            _write(out_fd, ("error", e, text))
        except Exception:
            _write(out_fd, ("error", None, text))
        return callback.exit
    _write(out_fd, ("result", res))
    return callback.exit


def main() -> int:
    """Entry point of the child (``python -m mpa_planner.app.plan_process``)."""
    # the node's Ctrl-C and SIGTERM (sent to its process group) are the node's to handle: it ends
    # this process; so does the end of its stdin when the node is gone
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    in_fd = os.dup(0)
    out_fd = os.dup(1)
    os.dup2(2, 1)  # whatever prints goes to stderr, never into the protocol
    _serve(in_fd, out_fd)
    return 0


if __name__ == "__main__":
    sys.exit(main())
