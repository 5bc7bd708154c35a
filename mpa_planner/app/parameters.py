"""
The node's parameters: the table, their validation and a typed snapshot. ROS-free.

:data:`PARAMETERS` lists every parameter of ``planner_node`` (default, type,
description, range, read-only). :func:`coerce` turns a value as ROS delivers it
into the parameter's type (an integer where a double is wanted is accepted, as
a YAML file's ``penalty: 50`` is) or says in one line what is wrong with it;
:func:`check_all` does that for a set and also checks the values that depend
on each other. :class:`Settings` is the typed snapshot the node plans with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from ..core import ALGORITHMS, scenes

#: old names still read at start-up (a parameter file or ``-p``): old -> new
RENAMED = {"frame_id": "global_frame"}

__all__ = ["Spec", "PARAMETERS", "RENAMED", "ROBOT_POSE_TYPES", "Settings", "coerce", "check_all"]

#: types on ``robot_pose_topic`` (the node maps them to message classes)
ROBOT_POSE_TYPES = ("odometry", "pose_stamped", "pose_with_covariance_stamped")


@dataclass(frozen=True)
class Spec:
    """
    One parameter.

    ``kind`` is ``str``, ``int``, ``float``, ``bool``, ``list`` (of floats) or ``tuple`` (of
    strings); ``low``/``high`` an inclusive range of a number; ``choices`` the allowed strings;
    ``read_only``: read at start-up only (the node declares it read-only).
    """

    default: object
    kind: type
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple | None = None
    read_only: bool = False


PARAMETERS: dict[str, Spec] = {
    "algorithm": Spec(
        "mpa",
        str,
        "optimiser: mpa (Marine Predators Algorithm) or pso (the paper's " "baseline)",
        choices=ALGORITHMS,
    ),
    "num_agents": Spec(
        0, int, "search agents per population; 0: the planner's (20; on a map a quick first "
        "attempt with 10)", 0, 10000
    ),
    "max_iterations": Spec(
        0, int, "optimiser iterations; 0: the planner's (150; on a map a quick first attempt "
        "with 80)", 0, 100000
    ),
    "num_middle_points": Spec(
        0,
        int,
        "N, middle points of the spline (the 2N decision variables); " "0: from the route's turns",
        0,
        160,
    ),
    "num_interpolation_points": Spec(
        0,
        int,
        "M, samples of the spline for the length and the "
        "violation; 0: from N (and the route's length on a map)",
        0,
        100000,
    ),
    "penalty": Spec(
        100.0, float, "rho, weight of the violation in the cost L (1 + rho V)", 0.0, 1e9
    ),
    "robot_radius": Spec(
        0.0, float, "m, robot radius; margin = robot_radius + safety_distance", 0.0, 1e6
    ),
    "safety_distance": Spec(0.0, float, "m, extra clearance kept from every obstacle", 0.0, 1e6),
    "bounds": Spec(
        [-10.0, 10.0, -10.0, 10.0],
        list,
        "m, workspace [xmin, xmax, ymin, ymax] for the "
        "middle points (a map's extent replaces it while use_map_bounds)",
    ),
    "seed": Spec(
        -1, int, "random seed of each plan, 0 to 2^62; -1: a fresh one every plan", -1, 2**62
    ),
    "global_frame": Spec(
        "map", str, "frame the node plans in: of the path, obstacles and map (Nav2's "
        "global_frame); poses in other frames are transformed by TF when it knows them"
    ),
    "robot_base_frame": Spec(
        "base_link", str, "the robot's frame: a Nav2 goal without a start starts at "
        "global_frame -> robot_base_frame (TF)"
    ),
    "transform_tolerance": Spec(
        0.1, float, "s, how long a TF lookup may wait for the transform", 0.0, 60.0
    ),
    "max_obstacles": Spec(
        20000,
        int,
        "more obstacle circles (topic) are rejected (TOO_MANY_OBSTACLES); "
        "map cells are not counted",
        1,
        10**7,
    ),
    "map_occupied_threshold": Spec(
        65, int, "map cells with occupancy >= this (percent) are obstacles", 1, 100
    ),
    "map_unknown_is_occupied": Spec(True, bool, "treat unknown map cells (-1) as obstacles"),
    "use_map_bounds": Spec(True, bool, "when a map arrives, its extent becomes the bounds"),
    "max_map_cells": Spec(4000000, int, "larger maps are rejected (INVALID_INPUT)", 1, 10**9),
    "use_robot_pose": Spec(
        False,
        bool,
        "take the start from robot_pose_topic when no start pose was " "given (read at start-up)",
        read_only=True,
    ),
    "robot_pose_topic": Spec(
        "odom", str, "topic of the robot pose, in global_frame (read at start-up)", read_only=True
    ),
    "robot_pose_type": Spec(
        "odometry",
        str,
        "type on robot_pose_topic (read at start-up)",
        choices=ROBOT_POSE_TYPES,
        read_only=True,
    ),
    "costmap_topic": Spec(
        "global_costmap/costmap",
        str,
        "Nav2 costmap (nav_msgs/OccupancyGrid 0-100, -1 unknown); while one is known it replaces "
        "the map; '' for none (read at start-up)",
        read_only=True,
    ),
    "cost_threshold": Spec(
        100, int, "costmap cells with cost >= this are obstacles, kept robot_radius + "
        "safety_distance away (100: the lethal ones; 99 adds the inscribed ones)", 1, 100
    ),
    "cost_weight": Spec(
        2.0, float, "weight of the ground's cost in the path's cost: L + cost_weight * "
        "integral of (c / 252)^2 ds over the costmap's costs c (on maps and circles only with "
        "costs_on_maps); 0: the shortest certified path", 0.0, 1e6
    ),
    "costs_on_maps": Spec(
        False, bool, "without a costmap, cost the map and the obstacle circles by Nav2's "
        "inflation formula on the exact distance field (inflation_radius, cost_scaling_factor)"
    ),
    "inflation_radius": Spec(
        0.70, float, "m, costs_on_maps: how far from an obstacle the cost reaches (Nav2's "
        "inflation_radius)", 0.0, 1e3
    ),
    "cost_scaling_factor": Spec(
        3.0, float, "1/m, costs_on_maps: how fast the cost decays (Nav2's cost_scaling_factor)",
        0.0, 1e3
    ),
    "allow_unknown": Spec(True, bool, "plan through unknown costmap cells (-1), as Nav2 does"),
    "planner_ids": Spec(
        ("GridBased",), tuple, "planner_id values the Nav2 actions accept (and ''); others get "
        "INVALID_PLANNER"
    ),
    "compute_path_to_pose_action": Spec(
        "compute_path_to_pose", str, "name of the nav2_msgs ComputePathToPose action "
        "(read at start-up)", read_only=True
    ),
    "compute_path_through_poses_action": Spec(
        "compute_path_through_poses", str, "name of the nav2_msgs ComputePathThroughPoses action "
        "(read at start-up)", read_only=True
    ),
    "is_path_valid_service": Spec(
        "is_path_valid", str, "name of the mpa_planner_msgs IsPathValid service; '' for none "
        "(read at start-up)", read_only=True
    ),
    "nav2_is_path_valid_service": Spec(
        "nav2_is_path_valid", str, "name of the nav2_msgs IsPathValid service (Nav2's behaviour "
        "trees call is_path_valid); '' for none (read at start-up)", read_only=True
    ),
    "path_spacing": Spec(
        0.05, float, "m, distance between consecutive poses of a published path (about); "
        "0: the planner's own samples", 0.0, 1e3
    ),
    "max_planning_time": Spec(
        0.0, float, "s, a plan still running after this is stopped and answered TIMEOUT; "
        "0: no limit", 0.0, 1e6
    ),
    "costmap_update_timeout": Spec(
        1.0, float, "s a plan request waits for the first costmap received while it is being "
        "prepared (Nav2's planner_server parameter); then TIMEOUT", 0.0, 1e6
    ),
    "scene": Spec(
        "",
        str,
        "built-in paper scene giving the initial start and obstacles ('' for none)",
        choices=("", *scenes.names()),
    ),
    "replan_on_obstacles": Spec(
        True, bool, "replan the last goal when new obstacles invalidate the " "last path"
    ),
    "publish_markers": Spec(
        True, bool, "publish planner_markers (obstacles, margins, middle points)"
    ),
    "feedback_every": Spec(10, int, "action feedback every this many iterations", 1, 100000),
    "max_queued_queries": Spec(
        4,
        int,
        "plan_path calls that may wait for the query planner besides the "
        "running one; more are answered BUSY (read at start-up)",
        0,
        1000,
        read_only=True,
    ),
    "planning_process": Spec(
        False, bool, "plan in a child process of the node, so that its callbacks (goal "
        "acceptance, cancels, costmaps) never wait for a plan's computations (more memory: its "
        "own copy of the costmaps); false: in threads of the node (read at start-up)",
        read_only=True
    ),
    "action_result_timeout": Spec(
        30.0, float, "s a finished action goal's result is kept for a late get_result "
        "(rclpy's default is 900 s; Nav2's clients ask at once) (read at start-up)", 0.1, 86400.0,
        read_only=True,
    ),
}


def coerce(name: str, value):
    """``value`` as parameter ``name``'s type; raises ``ValueError`` with one line naming both."""
    spec = PARAMETERS[name]

    def bad(why):
        return ValueError(f"{name}={value!r}: {why}")

    if spec.kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad("must be a number")
        value = float(value)
        if not math.isfinite(value):
            raise bad("must be finite")
    elif spec.kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad("must be an integer")
    elif spec.kind is bool:
        if not isinstance(value, bool):
            raise bad("must be true or false")
    elif spec.kind is str:
        if not isinstance(value, str):
            raise bad("must be a string")
    elif spec.kind is tuple:  # of strings
        if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
            raise bad("must be a list of strings")
        value = tuple(value)
        if not all(isinstance(v, str) for v in value):
            raise bad("must be a list of strings")
    else:  # list of floats
        items = (
            None
            if isinstance(value, (str, bytes))
            else list(value) if hasattr(value, "__iter__") else None
        )
        if items is None or any(
            isinstance(v, bool) or not isinstance(v, (int, float)) for v in items
        ):
            raise bad("must be a list of numbers")
        value = [float(v) for v in items]
    if spec.low is not None and not spec.low <= value <= spec.high:
        raise bad(f"must be in [{spec.low:g}, {spec.high:g}]")
    if name == "num_agents" and value == 1:
        raise bad("must be 0 (the planner's) or in [2, 10000]")
    if spec.choices is not None and value not in spec.choices:
        raise bad(f"must be one of {spec.choices}")
    if name in ("global_frame", "robot_base_frame") and not value:
        raise bad("must be a non-empty string")
    if name == "bounds":
        if len(value) != 4 or not all(math.isfinite(v) for v in value):
            raise bad("must be 4 finite numbers [xmin, xmax, ymin, ymax]")
        if not (value[0] < value[1] and value[2] < value[3]):
            raise bad("need xmin < xmax and ymin < ymax")
    return value


def check_all(values: dict) -> dict:
    """
    Every ``name: value`` of ``values`` coerced (see :func:`coerce`).

    Raises ``ValueError`` (one line) for the first bad one.
    """
    out = {name: coerce(name, v) for name, v in values.items()}
    ours, nav2 = out.get("is_path_valid_service"), out.get("nav2_is_path_valid_service")
    if ours and ours == nav2:
        raise ValueError(
            f"nav2_is_path_valid_service={nav2!r}: is_path_valid_service has that name (one "
            "service name, two types); rename one of them"
        )
    return out


@dataclass(frozen=True)
class Settings:
    """A typed snapshot of the parameters, taken once per request."""

    algorithm: str
    num_agents: int
    max_iterations: int
    num_middle_points: int
    num_interpolation_points: int
    penalty: float
    robot_radius: float
    safety_distance: float
    bounds: tuple
    seed: int
    global_frame: str
    robot_base_frame: str
    transform_tolerance: float
    max_obstacles: int
    map_occupied_threshold: int
    map_unknown_is_occupied: bool
    use_map_bounds: bool
    max_map_cells: int
    use_robot_pose: bool
    robot_pose_topic: str
    robot_pose_type: str
    costmap_topic: str
    cost_threshold: int
    cost_weight: float
    costs_on_maps: bool
    inflation_radius: float
    cost_scaling_factor: float
    allow_unknown: bool
    planner_ids: tuple
    compute_path_to_pose_action: str
    compute_path_through_poses_action: str
    is_path_valid_service: str
    nav2_is_path_valid_service: str
    path_spacing: float
    max_planning_time: float
    costmap_update_timeout: float
    scene: str
    replan_on_obstacles: bool
    publish_markers: bool
    feedback_every: int
    max_queued_queries: int
    planning_process: bool
    action_result_timeout: float

    @classmethod
    def from_values(cls, values: dict) -> "Settings":
        """From ``name: value`` of every parameter (coerced; ``ValueError`` on a bad one)."""
        v = check_all({f.name: values[f.name] for f in fields(cls)})
        v["bounds"] = tuple(v["bounds"])
        return cls(**v)

    @property
    def margin(self) -> float:
        """m, clearance kept from every obstacle: ``robot_radius + safety_distance``."""
        return self.robot_radius + self.safety_distance

    @property
    def bounds_pairs(self) -> tuple:
        """``((xmin, xmax), (ymin, ymax))`` of the ``bounds`` parameter."""
        b = self.bounds
        return ((b[0], b[1]), (b[2], b[3]))

    def plan_kwargs(self) -> dict:
        """Keyword arguments of :func:`mpa_planner.core.plan` (0 for N or M: automatic)."""
        return dict(
            algorithm=self.algorithm,
            num_agents=self.num_agents or None,
            max_iterations=self.max_iterations or None,
            num_middle_points=self.num_middle_points or None,
            num_interpolation_points=self.num_interpolation_points or None,
            penalty=self.penalty,
            margin=self.margin,
            seed=None if self.seed < 0 else self.seed,
            path_spacing=self.path_spacing or None,
            cost_weight=self.cost_weight,
            inflation_radius=self.inflation_radius,
            cost_scaling_factor=self.cost_scaling_factor,
        )
