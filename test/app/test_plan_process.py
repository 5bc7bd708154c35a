"""
Plans in a child process (mpa_planner.app.plan_process): the same answers as in this process.

Checked against the core run here with the same seed (bitwise the same path), for circles, a map,
a costmap that follows another (sent as the cells it is made of) and via points; a stop from
another thread; the core's input errors raised here with their field; a child that dies answered
by an error and replaced; the worker's feedback lengths from the child.
"""

import os
import signal
import threading
import time

import numpy as np
import pytest
from scipy import ndimage

from mpa_planner.core import Scene, SceneError, plan, plan_through, scenes
from mpa_planner.core.costfield import CostField
from mpa_planner.core.grid import OccupancyMap
from mpa_planner.app.parameters import PARAMETERS, Settings
from mpa_planner.app.plan_process import PlanProcess, PlanProcessError
from mpa_planner.app.worker import PlannerWorker, PlanRequest


@pytest.fixture(scope="module")
def proc():
    p = PlanProcess()
    p.start()
    yield p
    p.close()


def _rooms(n=120, door=(50, 70)):
    occ = np.zeros((n, n), bool)
    occ[:, n // 2] = True
    occ[door[0]:door[1], n // 2] = False
    occ[n // 4, : n // 2 - 10] = True
    return occ


def _on(grid, start=(0.5, 0.5), goal=(5.5, 5.0)):
    return Scene(start, goal, (), grid.bounds, grid=grid)


def test_a_plan_there_is_the_plan_here(proc):
    kw = dict(seed=3, margin=0.1)
    for scene in (scenes.get("1c"), _on(OccupancyMap(_rooms(), 0.05))):
        here = plan(scene, **kw)
        there = proc.plan(scene, (), kw)
        assert here.success and there.success
        np.testing.assert_array_equal(here.path, there.path)
        assert there.length == here.length and there.min_clearance == here.min_clearance


def test_a_costmap_after_another_and_via_points_give_the_same_plans(proc):
    occ = _rooms()
    d = ndimage.distance_transform_edt(~occ) * 0.05
    first = OccupancyMap(occ, 0.05)
    costs = CostField(np.clip(1.0 - d / 0.5, 0.0, 1.0), 0.05)
    moved = occ.copy()
    moved[90:95, 20:25] = True  # a box appears: the next map follows the first
    second = OccupancyMap(moved, 0.05, previous=first)
    assert second.follows == first.serial
    kw = dict(seed=5, margin=0.1, cost_weight=1.0)
    for grid in (first, second, first):  # (the first again: kept there)
        scene = _on(grid).with_costs(costs)
        here, there = plan(scene, **kw), proc.plan(scene, (), kw)
        assert here.success and there.success
        np.testing.assert_array_equal(here.path, there.path)
    a = _on(first, goal=(2.0, 4.0))
    b = a.with_ends((2.0, 4.0), (5.5, 5.0))
    here = plan_through((a, b), seed=2, margin=0.1)
    there = proc.plan(a, (b,), dict(seed=2, margin=0.1))
    assert here.success and there.success
    np.testing.assert_array_equal(here.path, there.path)


def test_interrupt_from_another_thread_stops_the_plan_and_it_answers(proc):
    scene = _on(OccupancyMap(_rooms(), 0.05))
    seen = []

    def feedback(it, cost, x, length):
        seen.append((it, length))
        if len(seen) == 2:
            threading.Thread(target=proc.interrupt).start()

    res = proc.plan(scene, (), dict(seed=1, preset="paper", margin=0.1, max_iterations=5000),
                    feedback=feedback, every=1)
    assert res.status == "stopped" and len(seen) >= 2
    assert res.iterations < 5000
    assert all(np.isfinite(length) and length > 0 for _, length in seen)


def test_a_bad_argument_is_raised_here_with_its_field(proc):
    with pytest.raises(SceneError) as e:
        proc.plan(scenes.get("1a"), (), dict(margin=-1.0))
    assert e.value.field == "margin"
    assert proc.plan(scenes.get("1a"), (), dict(seed=0)).success  # and it goes on


def test_a_child_that_dies_is_an_error_and_the_next_plan_starts_another():
    p = PlanProcess()
    try:
        assert p.plan(scenes.get("1a"), (), dict(seed=0)).success
        pid = p.pid
        os.kill(pid, signal.SIGKILL)
        with pytest.raises(PlanProcessError):
            p.plan(scenes.get("1a"), (), dict(seed=0))
        assert p.plan(scenes.get("1a"), (), dict(seed=0)).success and p.pid != pid
    finally:
        p.close()
    deadline = time.monotonic() + 5
    while os.path.exists(f"/proc/{pid}") and time.monotonic() < deadline:
        time.sleep(0.05)


def test_the_worker_plans_there_with_feedback_lengths_and_preemption(proc):
    s = Settings.from_values({n: sp.default for n, sp in PARAMETERS.items()})
    done = []
    worker = PlannerWorker(done.append, runner=proc)
    try:
        lengths, costs = [], []

        def feedback(it, cost, x):
            lengths.append(req.cost.length_of(np.array(x)))
            costs.append(cost)

        req = PlanRequest(scenes.get("1c"), dict(s.plan_kwargs(), seed=4), feedback_every=5)
        req.feedback = feedback
        worker.submit(req)
        assert req.done.wait(60)
        assert req.code == 0 and req.result.success
        here = plan(scenes.get("1c"), **dict(s.plan_kwargs(), seed=4))
        np.testing.assert_array_equal(req.result.path, here.path)
        assert lengths and all(np.isfinite(v) for v in lengths)
        # the last reported is no better than the end (by the cost minimised: with the ground's
        # cost in it, a path of lower cost may be a little longer), and near it
        assert costs[-1] >= here.cost - 1e-9, (costs[-1], here.cost)
        assert abs(lengths[-1] - here.length) <= 0.01 * here.length
        long = PlanRequest(scenes.get("4c"), dict(preset="paper", seed=1, max_iterations=100000))
        worker.submit(long)
        time.sleep(0.5)
        newer = PlanRequest(scenes.get("1a"), dict(seed=2))
        worker.submit(newer)  # the running one is preempted, its plan stopped there
        assert long.done.wait(5) and long.code.name == "PREEMPTED"
        assert newer.done.wait(60) and newer.code == 0
    finally:
        worker.stop()
