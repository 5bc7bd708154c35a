"""
The planning threads without ROS.

Latest request wins, preemption within an iteration, a query queue with a bound, any failure
answered without killing the thread, clean stop.
"""

import threading
import time

from mpa_planner.core import scenes
from mpa_planner.app.status import Code
from mpa_planner.app.worker import PlannerWorker, PlanRequest
import mpa_planner.app.worker as worker_module


def _collect():
    done, lock = [], threading.Lock()

    def on_done(req):
        with lock:
            done.append(req)

    return done, on_done


def test_single_request_succeeds():
    done, on_done = _collect()
    w = PlannerWorker(on_done)
    req = PlanRequest(scene=scenes.get("1a"), plan_kwargs=dict(seed=0))
    w.submit(req)
    assert req.done.wait(10)
    assert req.code == Code.NONE and req.result.feasible
    w.stop()
    assert done == [req]


def test_latest_request_wins_and_preempts_quickly():
    done, on_done = _collect()
    w = PlannerWorker(on_done)
    its = []
    long = _long_request(its)
    w.submit(long)
    _wait_running(its)
    queued = PlanRequest(scene=scenes.get("1b"), plan_kwargs=dict(seed=0, max_iterations=100000))
    latest = PlanRequest(scene=scenes.get("1c"), plan_kwargs=dict(seed=0))
    w.submit(queued)
    t0 = time.monotonic()
    w.submit(latest)
    # answered at once, by the thread that preempted them, whatever the plan is doing
    assert long.done.is_set() and queued.done.is_set()
    assert time.monotonic() - t0 < 0.1
    assert long.code == Code.PREEMPTED and queued.code == Code.PREEMPTED
    assert long.result is None  # the preempted plan's result is dropped
    n = len(its)
    assert latest.done.wait(10) and latest.code == Code.NONE
    assert len(its) - n < 100  # and it stopped at its next check
    assert [r.code for r in done].count(Code.PREEMPTED) == 2  # each answered once
    w.stop()
    assert [r.code for r in done][-1] == Code.NONE


def test_planning_says_whether_a_plan_computes():
    done, on_done = _collect()
    w = PlannerWorker(on_done)
    assert not w.planning
    its = []
    long = _long_request(its)
    w.submit(long)
    _wait_running(its)
    assert w.planning  # (what holds the node's costmaps back while the robot's plan computes)
    long.cancel.set()
    assert long.done.wait(5)
    t0 = time.monotonic()
    while w.planning and time.monotonic() - t0 < 5:
        time.sleep(0.005)
    assert not w.planning
    w.stop()


def test_cancel_and_stop():
    done, on_done = _collect()
    w = PlannerWorker(on_done)
    req = PlanRequest(scene=scenes.get("1a"), plan_kwargs=dict(seed=0, max_iterations=100000))
    w.submit(req)
    time.sleep(0.2)
    req.cancel.set()  # seen at the plan's next check
    assert req.done.wait(2) and req.code == Code.CANCELED
    other = PlanRequest(scene=scenes.get("1a"), plan_kwargs=dict(seed=0, max_iterations=100000))
    w.submit(other)
    time.sleep(0.2)
    w.cancel(other)  # answered at once
    assert other.done.is_set() and other.code == Code.CANCELED
    running = PlanRequest(scene=scenes.get("1a"), plan_kwargs=dict(seed=0, max_iterations=100000))
    w.submit(running)
    time.sleep(0.2)
    t0 = time.monotonic()
    w.stop()
    assert time.monotonic() - t0 < 1.0
    assert running.done.is_set() and running.code == Code.CANCELED
    assert running in done


def _long_request(its):
    """Return a request that plans for many seconds, recording every iteration in ``its``."""
    return PlanRequest(scene=scenes.get("1a"), plan_kwargs=dict(seed=0, max_iterations=100000),
                       feedback=lambda it, c, x: its.append(it), feedback_every=1)


def _wait_running(its, timeout=5.0):
    t0 = time.monotonic()
    while not its and time.monotonic() - t0 < timeout:
        time.sleep(0.005)
    assert its, "the plan never started"


def test_a_plan_that_raises_is_answered_and_the_thread_goes_on(monkeypatch):
    errors = []
    w = PlannerWorker(lambda req: None, on_error=errors.append)
    real_plan = worker_module.plan

    def failing_plan(scene, **kw):  # a fault inside the planner, not a bad argument
        if kw.get("seed") == 13:
            raise RuntimeError("a fault inside plan()")
        return real_plan(scene, **kw)
    monkeypatch.setattr(worker_module, "plan", failing_plan)
    bad = PlanRequest(scene=scenes.get("1a"), plan_kwargs=dict(seed=13))
    broken = PlanRequest(scene=scenes.get("1a"), plan_kwargs=dict(seed=0, no_such_option=1))
    w.submit(bad)
    assert bad.done.wait(5) and bad.code == Code.UNKNOWN
    assert "fault" in bad.message and "Traceback" in bad.traceback and bad.error is not None
    negative = PlanRequest(scene=scenes.get("1a"), plan_kwargs=dict(seed=-5))
    w.submit(negative)  # a bad seed is a bad argument: INVALID_INPUT, naming it
    assert negative.done.wait(5) and negative.code == Code.INVALID_INPUT
    assert "seed" in negative.message
    w.submit(broken)
    assert (
        broken.done.wait(5)
        and broken.code == Code.INVALID_INPUT
        and "no_such_option" in broken.message
    )
    good = PlanRequest(scene=scenes.get("1a"), plan_kwargs=dict(seed=0))
    w.submit(good)
    assert good.done.wait(10) and good.code == Code.NONE
    w.stop()
    assert errors == []


def test_a_failing_answer_is_reported_and_the_thread_goes_on():
    errors, calls = [], []

    def on_done(req):
        calls.append(req.id)
        if len(calls) == 1:
            raise RuntimeError("publisher gone")

    w = PlannerWorker(on_done, on_error=errors.append)
    first = PlanRequest(
        scene=scenes.get("1a"), plan_kwargs=dict(seed=0, max_iterations=5, refine=0)
    )
    second = PlanRequest(
        scene=scenes.get("1a"), plan_kwargs=dict(seed=0, max_iterations=5, refine=0)
    )
    w.submit(first)
    assert first.done.wait(5)
    w.submit(second)
    assert second.done.wait(5) and second.code == Code.NONE
    w.stop()
    assert len(errors) == 1 and "publisher gone" in errors[0] and f"plan {first.id}" in errors[0]


def test_queue_mode_runs_every_request_in_order_and_refuses_beyond_its_bound():
    done, on_done = _collect()
    w = PlannerWorker(on_done, mode="queue", max_pending=2)
    its = []
    first = PlanRequest(
        scene=scenes.get("1a"),
        plan_kwargs=dict(seed=0, max_iterations=400, refine=0),
        feedback=lambda it, c, x: its.append(it),
        feedback_every=1,
    )
    w.submit(first)
    _wait_running(its)
    queued = [PlanRequest(scene=scenes.get(n), plan_kwargs=dict(seed=0)) for n in ("1b", "1c")]
    for q in queued:
        w.submit(q)
    extra = PlanRequest(scene=scenes.get("1a"), plan_kwargs=dict(seed=0))
    w.submit(extra)
    assert (
        extra.done.is_set()
        and extra.code == Code.BUSY
        and "2 requests already wait" in extra.message
    )
    assert extra.result is None  # it never ran
    for r in (first, *queued):
        assert r.done.wait(20) and r.code == Code.NONE, (r.code, r.message)
    assert not first.preempted.is_set()
    assert [r.id for r in done] == [extra.id, first.id, queued[0].id, queued[1].id]
    w.stop()


def test_a_stopped_plan_reports_the_work_it_did():
    w = PlannerWorker(lambda req: None)
    its = []
    req = _long_request(its)
    w.submit(req)
    _wait_running(its)
    time.sleep(0.1)
    req.cancel.set()
    assert req.done.wait(2) and req.code == Code.CANCELED
    res = req.result
    assert res.status == "stopped" and res.iterations >= len(its) > 0
    assert res.evaluations >= res.iterations and res.wall_time > 0.1
    w.stop()


def test_a_plan_longer_than_its_time_limit_is_answered_timeout():
    import numpy as np

    from mpa_planner.core import scene_from_grid

    rng = np.random.default_rng(0)
    data = (rng.random((300, 300)) < 0.25).astype(np.int8) * 100
    data[:5, :] = data[-5:, :] = 0
    sc = scene_from_grid(data, 0.05, start=(0.1, 0.1), goal=(14.9, 14.9))
    done = []
    w = PlannerWorker(done.append)
    req = PlanRequest(scene=sc, plan_kwargs=dict(seed=1, max_iterations=100000, margin=0.0),
                      time_limit=0.2)
    t0 = time.perf_counter()
    w.submit(req)
    assert req.done.wait(60)
    w.stop()
    assert req.code == Code.TIMEOUT and "max_planning_time=0.2" in req.message
    assert req.result is not None and req.result.iterations < 100000
    assert time.perf_counter() - t0 < 30  # stopped, not run to its 100000 iterations
