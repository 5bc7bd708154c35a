"""
Nav2's planner interfaces on the planner node (nav2_msgs, optional): a drop-in planner server.

``ComputePathToPose`` and ``ComputePathThroughPoses`` (action names from parameters), answered
as Nav2's planner server answers them: ``planner_id`` '' or one of ``planner_ids`` (else
INVALID_PLANNER), the start from TF when ``use_start`` is false, poses in other frames
transformed by TF, Nav2's error codes (:data:`~mpa_planner.app.status.NAV2_ERRORS`), a newer goal
aborts the older one with an empty result, a cancel ends the goal canceled. Goals run on the
node's navigation worker (the latest wins there). ``IsPathValid`` (nav2_msgs) checks a path from
its pose nearest the robot on, exactly, against the obstacles, map and costmap with the margin
(the way out of the inflation zone around the robot that a plan may take counts as free).
"""

from __future__ import annotations

import numpy as np
from rclpy.action import ActionServer, CancelResponse, GoalResponse

from . import conversions as conv
from ..app.status import Code, InputError, nav2_error_name

try:
    from nav2_msgs.action import ComputePathThroughPoses, ComputePathToPose
    from nav2_msgs.srv import IsPathValid

    HAVE_NAV2 = True
except ImportError:  # nav2_msgs is not on PyPI: a ROS install, or ../shared/ros-extras, has it
    HAVE_NAV2 = False

__all__ = ["HAVE_NAV2", "Nav2Server"]

#: s, how often an action callback looks at its plan while it waits (for a cancel request; the
#: end of the plan wakes it at once)
POLL = 0.05


class Nav2Refusal(Exception):
    """A goal refused before planning; ``name`` is the Nav2 error constant."""

    def __init__(self, name: str, message: str):
        self.name = name
        super().__init__(message)


class Nav2Server:
    """
    The Nav2 action servers and IsPathValid service of a planner node.

    ``node`` gives ``settings``, ``session``, ``active``, ``pose(field, msg)``,
    ``robot_start()``, ``begin_navigation()``, ``submit_navigation(req, ticket)``,
    ``cancel_navigation(req)``, ``answer(req)``, ``reject(err, what)``, ``refused_inactive(what)``.
    """

    def __init__(self, node, callback_group):
        s = node.settings
        self._node = node
        self._servers = [
            ActionServer(
                node, action, name, lambda handle, a=action: self._execute(handle, a),
                goal_callback=self._on_goal,
                cancel_callback=lambda _handle: CancelResponse.ACCEPT,
                callback_group=callback_group,
                result_timeout=s.action_result_timeout,
            )
            for action, name in (
                (ComputePathToPose, s.compute_path_to_pose_action),
                (ComputePathThroughPoses, s.compute_path_through_poses_action),
            )
        ]
        self._service = None
        if s.nav2_is_path_valid_service:
            self._service = node.create_service(
                IsPathValid, s.nav2_is_path_valid_service, self._on_is_path_valid
            )

    def destroy(self) -> None:
        for server in self._servers:
            server.destroy()
        if self._service is not None:
            self._node.destroy_service(self._service)

    # ----------------------------------------------------------------- actions
    def _on_goal(self, _goal) -> GoalResponse:
        """Accept at once (as Nav2), unless the node is not active (lifecycle: logged)."""
        if not self._node.active:
            self._node.refused_inactive("nav2 goal")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _request(self, goal, through: bool):
        node = self._node
        s = node.settings
        if goal.planner_id and goal.planner_id not in s.planner_ids:
            raise Nav2Refusal(
                "INVALID_PLANNER",
                f"planner_id={goal.planner_id!r}: not one of planner_ids {list(s.planner_ids)}",
            )
        poses = list(goal.goals) if through else [goal.goal]
        if not poses:
            raise Nav2Refusal("NO_VIAPOINTS_GIVEN", "goals=[]: no poses to plan through")
        start = node.pose("start", goal.start) if goal.use_start else node.robot_start()
        stops = [
            node.pose(f"goals[{i}]" if through else "goal", p) for i, p in enumerate(poses)
        ]
        return node.session.request(stops[-1], s, start=start, source="nav2", vias=stops[:-1])

    def _execute(self, handle, action):
        node = self._node
        began = node.get_clock().now()
        result = action.Result()
        through = action is ComputePathThroughPoses
        ticket = node.begin_navigation()  # as Nav2's planner server: a newer goal preempts now
        try:
            node.wait_for_costmap(
                lambda: handle.is_cancel_requested or not node.is_current(ticket))
            req = self._request(handle.request, through)
        except (Nav2Refusal, InputError) as e:
            name = e.name if isinstance(e, Nav2Refusal) else nav2_error_name(e.code)
            if isinstance(e, InputError):
                node.reject(e, "nav2 goal")
            else:
                node.get_logger().warn(f"nav2 goal refused: {e}")
            result.error_code, result.error_msg = getattr(action.Result, name), str(e)
            handle.abort()
            return result
        node.submit_navigation(req, ticket)
        node.wait_for_plan(req, POLL, lambda: handle.is_cancel_requested, node.cancel_navigation)
        path, _status = node.answer(req)
        if req.code == Code.NONE:
            result.path = path
            result.planning_time = (node.get_clock().now() - began).to_msg()
            handle.succeed()
        elif req.code == Code.CANCELED and handle.is_cancel_requested:
            handle.canceled()  # an empty result, as Nav2's server
        elif req.code in (Code.PREEMPTED, Code.CANCELED):
            handle.abort()  # a newer goal replaced it, or the node stops: empty, as Nav2's
        else:
            result.error_code = getattr(action.Result, nav2_error_name(req.code))
            result.error_msg = req.message
            handle.abort()
        return result

    # ----------------------------------------------------------------- service
    def _on_is_path_valid(self, request, response):
        node = self._node
        s = node.settings
        response.is_valid, response.invalid_pose_indices = False, []
        try:
            pts = conv.path_from_msg(request.path, s.global_frame)
        except InputError as e:
            node.reject(e, "nav2 is_path_valid", publish=False)
            return response
        first, robot = 0, None
        try:  # as Nav2: the poses the robot has passed are not checked
            robot = node.robot_start()
            first = int(np.argmin(np.hypot(pts[:, 0] - robot[0], pts[:, 1] - robot[1])))
        except InputError:
            pass
        check = node.session.check_path(pts[first:], s.margin, robot=robot)
        response.is_valid = check.valid
        response.invalid_pose_indices = [first + i for i in check.invalid]
        return response
