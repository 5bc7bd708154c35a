"""The node's input thread (app/background.py): newest job per kind, held while a plan computes."""

import threading
import time

from mpa_planner.app.background import BackgroundJobs


class Flag:
    """A hold the test switches: True while "a plan computes"."""

    def __init__(self, on=False):
        self.on = on

    def __call__(self):
        return self.on


def test_the_newest_job_of_a_kind_runs_and_the_others_in_order():
    ran, gate = [], threading.Event()
    jobs = BackgroundJobs()
    try:
        jobs.submit("map", gate.wait)  # keeps the thread busy while the others queue
        for k in range(3):
            jobs.submit("costmap", lambda k=k: ran.append(("costmap", k)))
        jobs.submit("update 0", lambda: ran.append(("update", 0)))
        gate.set()
        assert jobs.wait_idle(5.0)
        assert ran == [("costmap", 2), ("update", 0)]
    finally:
        jobs.stop()


def test_a_job_waits_while_a_plan_computes_and_a_newer_one_replaces_it():
    hold, ran = Flag(True), []
    done = threading.Event()
    jobs = BackgroundJobs(hold=hold, hold_max=60.0)
    try:
        jobs.submit("costmap", lambda: ran.append(1))
        time.sleep(0.2)
        assert ran == []  # held: the plan computes
        jobs.submit("costmap", lambda: (ran.append(2), done.set()))
        time.sleep(0.1)
        assert ran == []
        hold.on = False  # the plan ended: the newest costmap is taken, the older never
        assert done.wait(5.0)
        assert jobs.wait_idle(5.0)
        assert ran == [2]
    finally:
        jobs.stop()


def test_a_hold_lasts_at_most_hold_max_and_a_failing_hold_holds_nothing():
    done = threading.Event()
    jobs = BackgroundJobs(hold=Flag(True), hold_max=0.3)  # a plan that never ends
    try:
        t0 = time.monotonic()
        jobs.submit("costmap", done.set)
        assert done.wait(10.0)
        assert time.monotonic() - t0 >= 0.3 - 1e-3  # it waited its hold_max first
    finally:
        jobs.stop()

    def broken():
        raise RuntimeError("no worker")

    done.clear()
    jobs = BackgroundJobs(hold=broken, hold_max=60.0)
    try:
        jobs.submit("costmap", done.set)
        assert done.wait(5.0)
    finally:
        jobs.stop()


def test_stop_during_a_hold_ends_at_once_and_drops_the_job():
    ran = []
    jobs = BackgroundJobs(hold=Flag(True), hold_max=60.0)
    jobs.submit("costmap", lambda: ran.append(1))
    time.sleep(0.05)
    t0 = time.monotonic()
    jobs.stop(timeout=5.0)
    assert time.monotonic() - t0 < 2.0 and not jobs._thread.is_alive()
    assert ran == []
    assert not jobs.submit("costmap", lambda: ran.append(2))


def test_a_failing_job_is_reported_and_the_thread_goes_on():
    errors, done = [], threading.Event()
    jobs = BackgroundJobs(on_error=errors.append)
    try:
        jobs.submit("map", lambda: 1 / 0)
        jobs.submit("costmap", done.set)
        assert done.wait(5.0)
        assert len(errors) == 1 and "ZeroDivisionError" in errors[0]
    finally:
        jobs.stop()
