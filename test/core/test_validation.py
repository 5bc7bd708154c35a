"""Bad input raises a ValueError subclass naming the field and the value."""

import subprocess
import sys

import numpy as np
import pytest

from mpa_planner.core import (
    CircleObstacle,
    InvalidValueError,
    OccupiedError,
    OutsideBoundsError,
    Scene,
    SceneError,
    evaluate,
    plan,
    scenes,
)


@pytest.mark.parametrize(
    "kwargs,exc,field,value",
    [
        (dict(start=(np.nan, 0), goal=(1, 1)), InvalidValueError, "start.x", "nan"),
        (dict(start=(0, 0), goal=(1, np.inf)), InvalidValueError, "goal.y", "inf"),
        (
            dict(start=(0, 0), goal=(1, 1), obstacles=[(2, 2, 0.0)]),
            InvalidValueError,
            "obstacles[0].r",
            "0.0",
        ),
        (
            dict(start=(0, 0), goal=(1, 1), obstacles=[(2, 2, 1), (3, 3, -1)]),
            InvalidValueError,
            "obstacles[1].r",
            "-1",
        ),
        (
            dict(start=(0, 0), goal=(1, 1), obstacles=[(2, float("nan"), 1)]),
            InvalidValueError,
            "obstacles[0].y",
            "nan",
        ),
        (
            dict(start=(0, 0), goal=(1, 1), bounds=((5, 5), (-1, 1))),
            InvalidValueError,
            "bounds.x",
            "(5.0, 5.0)",
        ),
        (
            dict(start=(0, 0), goal=(1, 1), bounds=((-1, 1), (3, -3))),
            InvalidValueError,
            "bounds.y",
            "(3.0, -3.0)",
        ),
        (
            dict(start=(0, 0), goal=(1, 1), bounds=((-1, float("inf")), (-1, 1))),
            InvalidValueError,
            "bounds.xmax",
            "inf",
        ),
        (dict(start=(20, 0), goal=(1, 1)), OutsideBoundsError, "start", "(20.0, 0.0)"),
        (dict(start=(0, 0), goal=(1, -11)), OutsideBoundsError, "goal", "(1.0, -11.0)"),
    ],
)
def test_scene_validation(kwargs, exc, field, value):
    with pytest.raises(exc) as e:
        Scene(**kwargs)
    assert isinstance(e.value, ValueError) and isinstance(e.value, SceneError)
    assert e.value.field == field
    assert field in str(e.value) and value in str(e.value)


def test_start_or_goal_inside_inflated_obstacle():
    sc = Scene((0, 0), (5, 0), [(1.0, 0.0, 0.5), (5.0, 1.0, 0.5)])
    plan(sc, max_iterations=5)  # clear with margin 0
    with pytest.raises(OccupiedError) as e:
        plan(sc, margin=0.6, max_iterations=5)  # start within 0.5 + 0.6 of (1, 0)
    assert (
        e.value.field == "start" and "(0.0, 0.0)" in str(e.value) and "margin 0.6" in str(e.value)
    )
    with pytest.raises(OccupiedError) as e:
        plan(Scene((0, 0), (5, 0.8), [(5.0, 1.0, 0.5)]), max_iterations=5)
    assert e.value.field == "goal"


@pytest.mark.parametrize(
    "kwargs,field",
    [
        (dict(num_agents=1), "num_agents"),
        (dict(max_iterations=0), "max_iterations"),
        (dict(num_middle_points=0), "num_middle_points"),
        (dict(num_interpolation_points=1), "num_interpolation_points"),
        (dict(penalty=-1.0), "penalty"),
        (dict(margin=float("nan")), "margin"),
        (dict(algorithm="ga"), "algorithm"),
        (dict(objective="exact"), "objective"),
        (dict(preset="fast"), "preset"),
        (dict(fadz=0.3), "options"),
        (dict(num_agents=2.5), "num_agents"),
        (dict(seed=-5), "seed"),
        (dict(seed=1.5), "seed"),
        (dict(seed=True), "seed"),
        (dict(penalty="high"), "penalty"),
        (dict(margin="wide"), "margin"),
        (dict(cost_weight="some"), "cost_weight"),
        (dict(route_seed="maybe"), "route_seed"),
        (dict(path_spacing=0.0), "path_spacing"),
        (dict(flank_cells=-1.0), "flank_cells"),
        (dict(time_limit=0.0), "time_limit"),
        (dict(refine=-1), "refine"),
        # the optimisers' options (MPA unless algorithm is given)
        (dict(fads=1.5), "fads"),
        (dict(fads="x"), "fads"),
        (dict(p=0.0), "p"),
        (dict(levy_beta=0.0), "levy_beta"),
        (dict(levy_beta=2.0), "levy_beta"),
        (dict(levy_scale=-0.1), "levy_scale"),
        (dict(variant="fast"), "variant"),
        (dict(num_populations=0), "num_populations"),
        (dict(init="sobol"), "init"),
        (dict(init=np.ones(3)), "init"),
        (dict(algorithm="pso", inertia=np.nan), "inertia"),
        (dict(algorithm="pso", inertia_damping=0.0), "inertia_damping"),
        (dict(algorithm="pso", c1=-1.0), "c1"),
        (dict(algorithm="pso", c2="x"), "c2"),
        (dict(algorithm="pso", alpha=0.0), "alpha"),
    ],
)
def test_plan_argument_validation(kwargs, field):
    with pytest.raises(InvalidValueError) as e:
        plan(scenes.get("1a"), **kwargs)
    assert e.value.field == field and field in str(e.value)


def test_plan_through_names_a_bad_seed():
    from mpa_planner.core import plan_through

    with pytest.raises(InvalidValueError) as e:
        plan_through([scenes.get("1a")], seed=-1)
    assert e.value.field == "seed"


def test_evaluate_validation_and_unknown_scene():
    with pytest.raises(InvalidValueError, match="middle_points"):
        evaluate(scenes.get("1a"), [[1, 2, 3]])
    with pytest.raises(InvalidValueError, match="middle_points"):
        evaluate(scenes.get("1a"), [[1, np.nan]])
    with pytest.raises(InvalidValueError, match="scene='9z'"):
        scenes.get("9z")
    with pytest.raises(InvalidValueError, match="polygon"):
        CircleObstacle.from_polygon([(1, 1), (1, 1)])


def test_core_imports_without_ros():
    code = (
        "import sys\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] in ('rclpy', 'rcl_interfaces', 'geometry_msgs', "
        "'nav_msgs', 'std_msgs'):\n"
        "            raise ImportError('ROS blocked for this test: ' + name)\n"
        "sys.meta_path.insert(0, Block())\n"
        "from mpa_planner.core import plan, scenes\n"
        "r = plan(scenes.get('1a'), seed=0, max_iterations=20)\n"
        "assert not any(m.split('.')[0] in ('rclpy', 'nav_msgs') for m in sys.modules), "
        "sorted(sys.modules)\n"
        "try:\n"
        "    import rclpy\n"
        "    raise SystemExit('rclpy imported although blocked')\n"
        "except ImportError:\n"
        "    pass\n"
        "print('core-ok', r.feasible)\n"
    )
    import os

    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    out = subprocess.run(
        [sys.executable, "-c", code],
        cwd=root,
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONPATH": root},
    )
    assert out.returncode == 0, out.stderr
    assert "core-ok" in out.stdout
