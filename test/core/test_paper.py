"""The paper's own numbers: Tables 1 and 5, and what they reveal."""

import numpy as np
import pytest

from mpa_planner.core import evaluate, plan, scenes

# Result column of Tables 1 and 5, typed in from the paper (independent of scenes.py).
PAPER_RESULT = {
    "1a": 7.546620,
    "1b": 11.516975,
    "1c": 12.069715,
    "4a": 7.250949,
    "4b": 12.400865,
    "4c": 13.826446,
}


def test_builtin_scene_names():
    assert scenes.names() == ["1a", "1b", "1c", "4a", "4b", "4c"]


@pytest.mark.parametrize("name", list(PAPER_RESULT))
@pytest.mark.parametrize("objective", ["paper", "certified"])
def test_table_middle_points_give_table_length(name, objective):
    ev = evaluate(scenes.get(name), scenes.paper_middle_points(name), objective=objective)
    assert abs(ev.length - PAPER_RESULT[name]) < 1e-5


def test_paper_1a_path_enters_obstacle_between_samples():
    sc = scenes.get("1a")
    ev = evaluate(sc, scenes.paper_middle_points("1a"), objective="paper")
    assert ev.violation == 0.0  # every sample is outside ...
    assert ev.cost == pytest.approx(ev.length)
    assert -2e-4 < ev.min_clearance < -5e-5  # ... yet the curve dips ~1e-4 into (1.2, 1.5, 0.8)
    assert not ev.feasible


def test_paper_4a_middle_point_inside_obstacle_gives_infinite_cost():
    sc = scenes.get("4a")
    ev = evaluate(sc, scenes.paper_middle_points("4a"), objective="paper")
    p2 = np.array(scenes.paper_middle_points("4a")[1])
    assert np.hypot(*(p2 - (1.2, 1.5))) < 0.8  # second middle point inside (1.2, 1.5, 0.8)
    assert ev.cost == np.inf and not ev.feasible


def test_paper_preset_reproduces_table1_scene_1a():
    res = plan(scenes.get("1a"), preset="paper", seed=0)
    assert res.evaluations == 25 * 500 * 2
    assert res.iterations == 500 and res.history.shape == (500,)
    assert res.feasible and res.success
    assert res.length <= 1.001 * PAPER_RESULT["1a"]


@pytest.mark.parametrize("name", ["1a", "1b", "1c", "4b", "4c"])
def test_default_plan_within_paper_result(name):
    res = plan(scenes.get(name), seed=1)
    assert res.feasible
    assert res.min_clearance >= 0.0
    assert res.length <= 1.001 * PAPER_RESULT[name]


def test_default_plan_is_feasible_on_4a():
    res = plan(scenes.get("4a"), seed=1)
    assert res.feasible and res.min_clearance >= 0.0


def test_history_is_monotone_and_ends_at_cost():
    res = plan(scenes.get("1b"), preset="paper", seed=3)
    assert np.all(np.diff(res.history) <= 0)
    assert res.history[-1] == pytest.approx(res.cost)
