"""
ROS-free planning core: numpy and scipy only; never imports rclpy.

Maps: ``plan(scene_from_grid(data, resolution, origin, start=..., goal=...), margin=m)``.

>>> from mpa_planner.core import plan, scenes
>>> res = plan(scenes.get("1a"), seed=0)
>>> res.feasible
True
"""

from . import scenes
from .costfield import CostField
from .geometry import Clearance, polyline_clearance, spline_clearance
from .grid import OccupancyMap, load_map_file, map_from_grid, scene_from_grid
from .objective import PathCost
from .observer import PlanObserver
from .optimizers import minimize_mpa, minimize_pso
from .planner import (
    ALGORITHMS,
    PRESETS,
    PlanResult,
    PlanStatus,
    evaluate,
    plan,
    plan_through,
    prepare,
)
from .scene import (
    CircleObstacle,
    InvalidValueError,
    OccupiedError,
    OutsideBoundsError,
    Scene,
    SceneError,
    minimum_enclosing_circle,
)
from .scene_io import load_scene
from .shortest_path import ShortestPath, shortest_path

__all__ = [
    "Scene",
    "CostField",
    "CircleObstacle",
    "SceneError",
    "InvalidValueError",
    "OutsideBoundsError",
    "OccupiedError",
    "minimum_enclosing_circle",
    "plan",
    "plan_through",
    "evaluate",
    "prepare",
    "PlanResult",
    "PlanStatus",
    "PlanObserver",
    "PRESETS",
    "ALGORITHMS",
    "PathCost",
    "minimize_mpa",
    "minimize_pso",
    "scenes",
    "spline_clearance",
    "polyline_clearance",
    "Clearance",
    "shortest_path",
    "ShortestPath",
    "load_scene",
    "scene_from_grid",
    "map_from_grid",
    "OccupancyMap",
    "load_map_file",
]
