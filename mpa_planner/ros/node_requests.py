"""
The node's requests: goals, services and actions made into plan requests, planned, answered.

``goal_pose``, ``compute_path`` and Nav2's actions are navigation (the latest wins: a newer goal
preempts the running one); ``plan_path`` is a query (queued, never the robot's plan). Every
request gets one answer: its path and status (:meth:`NodeRequests.answer`).
"""

from __future__ import annotations

import queue

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.action import GoalResponse

from . import conversions as conv
from .path_cdr import path_cdr
from ..app.session import FeedbackLengths
from ..app.status import Code, InputError
from ..app.worker import PREEMPTED_MESSAGE, PlanRequest
from mpa_planner_msgs.action import ComputePath

#: s, how often a service or action callback looks at its plan while it waits
SERVICE_POLL = 0.05
ACTION_POLL = 0.005


class NodeRequests:
    """The planner node's goal, service and action callbacks (a mixin of ``PlannerMixin``)."""

    def _on_goal(self, msg: PoseStamped) -> None:
        if not self.active:
            self.reject(InputError(Code.UNKNOWN, "goal_pose: the node is not active"), "goal")
            return
        ticket = self.begin_navigation()
        if self.costmap_pending():  # taken once the first costmap is in use (callbacks never wait)
            self._inputs.submit("goal", lambda: self._take_goal(msg, ticket))
            return
        self._take_goal(msg, ticket)

    def _take_goal(self, msg: PoseStamped, ticket: int) -> None:
        try:
            req = self.session.request(self.pose("goal", msg), self._settings,
                                       start=self._known_start(), source="topic")
        except InputError as e:
            self.reject(e, "goal_pose")
            return
        self.submit_navigation(req, ticket)

    def is_current(self, ticket: int) -> bool:
        """Whether no navigation goal began after the one of ``ticket`` (begin_navigation)."""
        with self._nav_order:
            return ticket == self._nav_ticket

    def begin_navigation(self) -> int:
        """
        Begin a navigation goal: the running one is answered PREEMPTED now, as Nav2's servers do.

        Returns the goal's ticket for :meth:`submit_navigation`: goals are planned in the order
        they began, whichever thread validates its goal first.
        """
        with self._nav_order:
            self._nav_ticket += 1
            ticket = self._nav_ticket
        if self._nav is not None:
            self._nav.preempt_all()
        return ticket

    def submit_navigation(self, req: PlanRequest, ticket: int | None = None) -> None:
        """
        Plan ``req`` on the navigation thread (it preempts the running navigation plan).

        With the ``ticket`` of :meth:`begin_navigation`: a goal that a newer one began after is
        answered PREEMPTED instead.
        """
        nav = self._nav
        if nav is None:
            raise InputError(Code.UNKNOWN, "the node is not active")
        with self._nav_order:
            stale = ticket is not None and ticket != self._nav_ticket
            if not stale:
                nav.submit(req)
        if stale:
            nav.answer(req, Code.PREEMPTED, PREEMPTED_MESSAGE)

    def cancel_navigation(self, req: PlanRequest) -> None:
        """Cancel a navigation request: answered CANCELED at once, its plan stopped."""
        nav = self._nav
        if nav is not None:
            nav.cancel(req)
        else:
            req.cancel.set()

    def reject(self, err: InputError, what: str, publish: bool = True) -> None:
        """
        Log a rejected input and publish its status.

        The first of a kind at once, then at most one line every few seconds with the count.
        """
        held = self._throttle((what, err.code))
        if held is not None:
            more = f" ({held} more like it since the last line)" if held else ""
            self.get_logger().warn(f"{what} rejected: {err}{more}")
        if publish:
            self._status_pub.publish(self._status(err.code, str(err)))

    def _status(self, code: int, message: str, result=None, algorithm: str | None = None):
        algorithm = self._settings.algorithm if algorithm is None else algorithm
        return conv.status_msg(self.get_clock().now().to_msg(), self._settings.global_frame,
                               code, message, result, algorithm=algorithm)

    # ----------------------------------------------------------------- results
    def _on_plan_done(self, req: PlanRequest) -> None:
        """Worker thread: the status of every request; a navigation plan's path is published."""
        frame = self._settings.global_frame
        stamp = self.get_clock().now().to_msg()
        status = conv.status_msg(stamp, frame, req.code, req.message, req.result,
                                 algorithm=req.plan_kwargs.get("algorithm", ""))
        path = Path()
        path.header.frame_id, path.header.stamp = frame, stamp
        res = req.result
        topic = path
        if req.code == Code.NONE:
            poses = conv.path_poses(res.path, req.goal_yaw)
            path = conv.path_msg(poses, frame, stamp)
            # the topic takes the same path as CDR bytes (see path_cdr: no second conversion of
            # a long path under the interpreter lock)
            topic = path_cdr(*poses, frame, stamp.sec, stamp.nanosec)
        req.reply = (path, status)
        if self.session.finished(req):  # the robot's plan (a query's path is not)
            self._plan_pub.publish(topic)
            self._publish_markers(res.middle_points)
        if req.code == Code.NONE:
            self.get_logger().info(
                f"plan {req.id} ({req.source}): length {res.length:.4f} m, clearance "
                f"{res.min_clearance:.4f} m, {res.evaluations} evaluations, "
                f"{1000 * res.wall_time:.1f} ms")
        elif req.code == Code.UNKNOWN:
            self.get_logger().error(
                f"plan {req.id} ({req.source}) failed unexpectedly; the node goes on:\n"
                f"{req.traceback}"
            )
        elif req.code != Code.PREEMPTED:
            self.get_logger().warn(f"plan {req.id} ({req.source}) failed: {req.message}")
        self._status_pub.publish(status)

    def _publish_markers(self, middle_points) -> None:
        s = self._settings
        if s.publish_markers and self._interfaces:
            stamp = self.get_clock().now().to_msg()
            self._marker_pub.publish(conv.markers_msg(self.session.obstacles, s.margin,
                                                      middle_points, s.global_frame, stamp))

    def answer(self, req: PlanRequest):
        """``(path, status)`` of a finished request (an UNKNOWN status if answering it failed)."""
        if req.reply is None:
            return self._empty_path(), self._status(
                Code.UNKNOWN, f"plan {req.id}: no answer was made"
            )
        return req.reply

    def _empty_path(self) -> Path:
        path = Path()
        path.header.frame_id = self._settings.global_frame
        return path

    # ------------------------------------------------------- service / action
    def _accept_goal(self, _goal) -> GoalResponse:
        if not self.active:
            self.refused_inactive("compute_path goal")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def refused_inactive(self, what: str) -> None:
        """Log (throttled) a goal refused because the node is not active (lifecycle)."""
        self.reject(InputError(Code.UNKNOWN, f"{what}: the node is not active"), what,
                    publish=False)

    def _request_from(self, request, source: str, stop=lambda: False, **kw) -> PlanRequest:
        if not self.active:
            raise InputError(Code.UNKNOWN, "the node is not active")
        self.wait_for_costmap(stop)
        s = self._settings
        goal = self.pose("goal", request.goal)
        start = self.pose("start", request.start) if request.use_start else self._known_start()
        return self.session.request(goal, s, start=start, source=source, **kw)

    def _refused(self, err: InputError):
        self.reject(err, "request")
        return self._empty_path(), self._status(err.code, str(err))

    def wait_for_plan(self, req, poll: float, cancelled, cancel, tick=None) -> None:
        """
        Wait for ``req`` (a service's or an action's plan) to finish, every ``poll`` s.

        ``cancel(req)`` once ``cancelled()`` (the client asked) or the context ends (the node
        stops); ``tick()`` after each poll (an action's feedback). The one wait of the callbacks.
        """
        while not req.done.wait(poll):
            if cancelled() or not self.context.ok():
                cancel(req)
            if tick is not None:
                tick()

    def _on_plan_path(self, request, response):
        try:
            req = self._request_from(request, "service")
        except InputError as e:
            response.path, response.status = self._refused(e)
            return response
        self._queries.submit(req)
        queries = self._queries
        self.wait_for_plan(req, SERVICE_POLL, lambda: False, queries.cancel)
        response.path, response.status = self.answer(req)
        return response

    def _execute_action(self, goal_handle):
        result = ComputePath.Result()
        ticket = self.begin_navigation()
        try:
            req = self._request_from(
                goal_handle.request, "action",
                stop=lambda: goal_handle.is_cancel_requested or not self.is_current(ticket))
        except InputError as e:
            result.path, result.status = self._refused(e)
            goal_handle.abort()
            return result
        updates = queue.SimpleQueue()  # every feedback_every-th iteration, in order
        req.feedback = lambda it, cost, x: updates.put((it, cost, np.array(x, dtype=float)))
        length_of = FeedbackLengths(req)

        def publish_updates():
            while not updates.empty():
                it, cost, x = updates.get_nowait()
                goal_handle.publish_feedback(
                    ComputePath.Feedback(
                        iteration=int(it), best_cost=float(cost), best_length=length_of(x)
                    )
                )

        self.submit_navigation(req, ticket)
        self.wait_for_plan(req, ACTION_POLL, lambda: goal_handle.is_cancel_requested,
                           self.cancel_navigation, publish_updates)
        publish_updates()  # the last ones before the result
        result.path, result.status = self.answer(req)
        if req.code == Code.NONE:
            goal_handle.succeed()
        elif req.code == Code.CANCELED and goal_handle.is_cancel_requested:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        return result

    def _on_is_path_valid(self, request, response):
        s = self._settings
        response.is_valid, response.first_invalid_index = False, -1
        try:
            pts = conv.path_from_msg(request.path, s.global_frame)
        except InputError as e:  # not checked: said so, never "valid"
            self.reject(e, "is_path_valid", publish=False)
            response.min_clearance, response.error_code = float("nan"), e.code
            response.error_msg = str(e)
            return response
        check = self.session.check_path(pts, s.margin)
        response.is_valid, response.first_invalid_index = check.valid, check.first_invalid
        response.min_clearance = check.clearance + s.margin
        response.error_code = Code.NONE
        return response
