"""The planning thread without ROS: latest request wins, preemption within an iteration, clean stop."""
import threading
import time

from mpa_planner.core import scenes
from mpa_planner.worker import Outcome, PlannerWorker, PlanRequest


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
    assert req.outcome == Outcome.SUCCESS and req.result.feasible
    w.stop()
    assert done == [req]


def test_latest_request_wins_and_preempts_quickly():
    done, on_done = _collect()
    w = PlannerWorker(on_done)
    its = []
    long = PlanRequest(scene=scenes.get("1a"), plan_kwargs=dict(seed=0, max_iterations=100000),
                       feedback=lambda it, c, x: its.append(it), feedback_every=1)
    w.submit(long)
    t0 = time.monotonic()
    while not its and time.monotonic() - t0 < 5:
        time.sleep(0.005)
    queued = PlanRequest(scene=scenes.get("1b"), plan_kwargs=dict(seed=0, max_iterations=100000))
    latest = PlanRequest(scene=scenes.get("1c"), plan_kwargs=dict(seed=0))
    w.submit(queued)
    w.submit(latest)
    assert long.done.wait(2) and queued.done.wait(2)
    assert long.outcome == Outcome.PREEMPTED and queued.outcome == Outcome.PREEMPTED
    assert long.result.status == "stopped" and long.result.iterations < 100000
    assert latest.done.wait(10) and latest.outcome == Outcome.SUCCESS
    w.stop()
    assert [r.outcome for r in done][-1] == Outcome.SUCCESS


def test_cancel_and_stop():
    done, on_done = _collect()
    w = PlannerWorker(on_done)
    req = PlanRequest(scene=scenes.get("1a"), plan_kwargs=dict(seed=0, max_iterations=100000))
    w.submit(req)
    time.sleep(0.2)
    req.cancel.set()
    assert req.done.wait(2) and req.outcome == Outcome.CANCELED
    running = PlanRequest(scene=scenes.get("1a"), plan_kwargs=dict(seed=0, max_iterations=100000))
    w.submit(running)
    time.sleep(0.2)
    t0 = time.monotonic()
    w.stop()
    assert time.monotonic() - t0 < 1.0
    assert running.done.is_set() and running.outcome == Outcome.CANCELED
    assert running in done
