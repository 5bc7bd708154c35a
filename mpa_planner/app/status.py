"""
One status vocabulary from the worker to the node: :class:`Code`. ROS-free.

``Code`` has the numbers of ``mpa_planner_msgs/msg/PlannerStatus`` (a test
checks that they agree); :class:`InputError` is bad input with its code and a
message naming the field and the value.
"""

from __future__ import annotations

import enum

from ..core import OccupiedError, OutsideBoundsError, SceneError

__all__ = ["Code", "InputError", "error_from_scene", "NAV2_ERRORS", "nav2_error_name"]


class Code(enum.IntEnum):
    """How a request ended, or why it was refused (``PlannerStatus.error_code``)."""

    NONE = 0  # a certified collision-free path
    INVALID_INPUT = 1  # NaN/inf in a pose, a bad radius or polygon, a bad request
    FRAME_MISMATCH = 2  # header.frame_id differs from the frame_id parameter
    START_OUTSIDE_BOUNDS = 3
    GOAL_OUTSIDE_BOUNDS = 4
    START_OCCUPIED = 5  # start inside an obstacle inflated by the margin
    GOAL_OCCUPIED = 6
    NO_VALID_PATH = 7  # no route at the margin, or the optimiser found none certified
    PREEMPTED = 8  # a newer goal replaced this one before it finished
    CANCELED = 9  # the client canceled, or the node stopped
    TOO_MANY_OBSTACLES = 10  # more obstacles than max_obstacles
    NO_START = 11  # no start pose known yet
    UNKNOWN = 12  # the plan failed unexpectedly (the node logs the traceback)
    BUSY = 13  # plan_path: max_queued_queries calls already wait
    TF_ERROR = 14  # no transform to the robot's pose (global_frame -> robot_base_frame)
    TIMEOUT = 15  # the plan ran longer than max_planning_time


class InputError(ValueError):
    """Bad input; ``code`` (:class:`Code`) says which kind."""

    def __init__(self, code: int, message: str):
        self.code = Code(code)
        super().__init__(message)


def error_from_scene(exc: SceneError) -> InputError:
    """Return the :class:`InputError` of a core validation error (same field and value)."""
    if isinstance(exc, OccupiedError):
        code = Code.START_OCCUPIED if exc.field == "start" else Code.GOAL_OCCUPIED
    elif isinstance(exc, OutsideBoundsError):
        code = Code.START_OUTSIDE_BOUNDS if exc.field == "start" else Code.GOAL_OUTSIDE_BOUNDS
    else:
        code = Code.INVALID_INPUT
    return InputError(code, str(exc))


#: Nav2's planner error (a constant's name in the ComputePathToPose / ComputePathThroughPoses
#: result) for each of our codes; PREEMPTED and CANCELED end the goal with an empty result (code
#: NONE), as Nav2's planner server does
NAV2_ERRORS = {
    Code.NONE: "NONE",
    Code.INVALID_INPUT: "UNKNOWN",
    Code.FRAME_MISMATCH: "TF_ERROR",
    Code.START_OUTSIDE_BOUNDS: "START_OUTSIDE_MAP",
    Code.GOAL_OUTSIDE_BOUNDS: "GOAL_OUTSIDE_MAP",
    Code.START_OCCUPIED: "START_OCCUPIED",
    Code.GOAL_OCCUPIED: "GOAL_OCCUPIED",
    Code.NO_VALID_PATH: "NO_VALID_PATH",
    Code.PREEMPTED: "NONE",
    Code.CANCELED: "NONE",
    Code.TOO_MANY_OBSTACLES: "UNKNOWN",
    Code.NO_START: "TF_ERROR",
    Code.UNKNOWN: "UNKNOWN",
    Code.BUSY: "UNKNOWN",
    Code.TF_ERROR: "TF_ERROR",
    Code.TIMEOUT: "TIMEOUT",
}


def nav2_error_name(code: int) -> str:
    """Return the name of Nav2's planner error for our ``code`` (see :data:`NAV2_ERRORS`)."""
    return NAV2_ERRORS[Code(code)]
