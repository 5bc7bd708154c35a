"""The plan's observer contract: iterations counted once across attempts and legs, its measure."""

import numpy as np
import pytest

from mpa_planner.core import PlanObserver, Scene, plan, plan_through, scene_from_grid, scenes


class Watch(PlanObserver):
    """Record every call and every measure; stop after ``stop_at`` calls (None: never)."""

    def __init__(self, stop_at=None):
        self.calls, self.measures, self.stop_at = [], [], stop_at

    def __call__(self, it, best_cost, best_x):
        self.calls.append((it, float(best_cost), np.array(best_x)))
        return self.stop_at is not None and len(self.calls) >= self.stop_at

    def measured_by(self, cost):
        self.measures.append(cost)


def _walled_map():
    """Return a 6 m room with a wall and a 1 m door: plans on it run attempts (a grid route)."""
    data = np.zeros((60, 60), np.int8)
    data[:, 30] = 100
    data[25:35, 30] = 0
    return scene_from_grid(data, 0.1, start=(0.5, 0.5), goal=(5.5, 5.5))


@pytest.mark.parametrize("time_limit", [None, 30.0])
def test_the_measure_gives_the_length_of_the_result_and_each_call_has_a_fresh_iteration(
        time_limit):
    sc = _walled_map()
    watch = Watch()
    res = plan(sc, margin=0.2, seed=1, callback=watch, time_limit=time_limit)
    assert res.success, res.message
    its = [it for it, _, _ in watch.calls]
    assert its == sorted(its) and len(set(its)) == len(its)  # one count over all attempts
    assert watch.measures, "the observer never heard what best_x is measured by"
    length = watch.measures[-1].length_of(res.middle_points.ravel())
    assert length == pytest.approx(res.length, rel=1e-9)


def test_a_plain_function_is_still_a_callback_and_stops_the_plan():
    calls = []

    def callback(it, best_cost, best_x):
        calls.append(it)
        return len(calls) >= 3

    res = plan(scenes.get("1a"), seed=0, callback=callback)
    assert res.status == "stopped" and len(calls) == 3


def test_legs_are_counted_on_and_each_leg_is_measured():
    a = scenes.get("1a")
    middle = (3.5, 1.0)  # clear of every obstacle
    legs = (Scene(a.start, middle, a.obstacles, a.bounds), Scene(middle, a.goal, (), a.bounds))
    watch = Watch()
    res = plan_through(legs, seed=3, callback=watch, max_iterations=30)
    assert res.feasible
    its = [it for it, _, _ in watch.calls]
    assert its == sorted(its) and len(set(its)) == len(its) == res.iterations
    assert len(watch.measures) >= 2  # one measure at least for each leg
