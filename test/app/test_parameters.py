"""The node's parameter table without ROS: coercion, one-line errors, the typed snapshot."""

import pytest

from mpa_planner.app.parameters import PARAMETERS, Settings, check_all, coerce


def defaults():
    return {name: spec.default for name, spec in PARAMETERS.items()}


def test_defaults_make_settings_and_plan_arguments():
    s = Settings.from_values(defaults())
    assert s.margin == 0.0 and s.bounds_pairs == ((-10.0, 10.0), (-10.0, 10.0))
    kw = s.plan_kwargs()
    assert (
        kw["num_middle_points"] is None and kw["num_interpolation_points"] is None
    )  # 0: automatic
    assert kw["seed"] is None and kw["algorithm"] == "mpa" and isinstance(kw["penalty"], float)


def test_an_integer_is_accepted_where_a_double_is_wanted():
    assert coerce("penalty", 50) == 50.0 and isinstance(coerce("penalty", 50), float)
    assert coerce("bounds", [-5, 5, -5, 5]) == [-5.0, 5.0, -5.0, 5.0]
    v = {**defaults(), "robot_radius": 1, "safety_distance": 0}
    assert Settings.from_values(v).margin == 1.0


@pytest.mark.parametrize(
    "name, value, words",
    [
        ("num_agents", -3, "num_agents=-3: must be in [0, 10000]"),
        ("num_agents", 1, "num_agents=1: must be 0 (the planner's) or in [2, 10000]"),
        ("num_agents", 2.5, "num_agents=2.5: must be an integer"),
        ("num_agents", True, "must be an integer"),
        ("penalty", "high", "penalty='high': must be a number"),
        ("penalty", float("nan"), "must be finite"),
        ("robot_radius", -0.1, "robot_radius=-0.1: must be in [0, 1e+06]"),
        ("algorithm", "ga", "algorithm='ga': must be one of ('mpa', 'pso')"),
        ("bounds", [0.0, 1.0, 2.0], "must be 4 finite numbers"),
        ("bounds", [1.0, 0.0, 0.0, 1.0], "need xmin < xmax"),
        ("bounds", "0 1 0 1", "must be a list of numbers"),
        ("global_frame", "", "global_frame='': must be a non-empty string"),
        ("scene", "9z", "scene='9z': must be one of"),
        ("robot_pose_type", "twist", "must be one of"),
        ("use_map_bounds", 1, "must be true or false"),
        ("seed", -2, "seed=-2: must be in [-1,"),
    ],
)
def test_a_bad_value_gives_one_line_naming_it(name, value, words):
    with pytest.raises(ValueError) as e:
        check_all({name: value})
    assert words in str(e.value) and "\n" not in str(e.value)


def test_every_parameter_has_a_description_and_a_valid_default():
    for name, spec in PARAMETERS.items():
        assert spec.description and coerce(name, spec.default) == spec.default, name
    assert {n for n, s in PARAMETERS.items() if s.read_only} >= {
        "use_robot_pose",
        "robot_pose_topic",
        "robot_pose_type",
    }


def test_the_two_is_path_valid_services_may_not_share_a_name():
    from mpa_planner.app.parameters import check_all

    with pytest.raises(ValueError, match="nav2_is_path_valid_service='is_path_valid'"):
        check_all({"is_path_valid_service": "is_path_valid",
                   "nav2_is_path_valid_service": "is_path_valid"})
    check_all({"is_path_valid_service": "", "nav2_is_path_valid_service": ""})


def test_planner_ids_are_strings():
    from mpa_planner.app.parameters import coerce

    assert coerce("planner_ids", ["GridBased", "MPA"]) == ("GridBased", "MPA")
    for bad in ("GridBased", [1, 2]):
        with pytest.raises(ValueError, match="planner_ids"):
            coerce("planner_ids", bad)


def test_every_code_has_a_nav2_error():
    from mpa_planner.app.status import NAV2_ERRORS, Code

    assert set(NAV2_ERRORS) == set(Code)
    assert NAV2_ERRORS[Code.START_OUTSIDE_BOUNDS] == "START_OUTSIDE_MAP"
    assert NAV2_ERRORS[Code.FRAME_MISMATCH] == "TF_ERROR"
