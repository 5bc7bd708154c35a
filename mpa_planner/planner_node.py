"""
planner_node: the rclpy face of the planner. Topics, services, action and parameters; no maths.

Wiring only: the world model and its policy are :class:`~mpa_planner.session.PlannerSession`,
the parameters :mod:`~mpa_planner.parameters`, the planning threads
:class:`~mpa_planner.worker.PlannerWorker` (navigation goals from ``goal_pose``, the
``compute_path`` action and replanning: the latest wins; ``plan_path`` queries: queued, each
its own plan). See README.md for topics, parameters and QoS.
"""

from __future__ import annotations

import queue
import signal

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from mpa_planner_msgs.action import ComputePath
from mpa_planner_msgs.msg import ObstacleArray, PlannerStatus
from mpa_planner_msgs.srv import IsPathValid, PlanPath
from nav_msgs.msg import OccupancyGrid, Odometry, Path
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from visualization_msgs.msg import MarkerArray

from . import conversions as conv
from . import node_parameters
from .session import FeedbackLengths, PlannerSession
from .status import Code, InputError
from .throttle import RecentMessages, RepeatThrottle
from .worker import PlannerWorker, PlanRequest

LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: obstacles and map are taken from latched (transient_local) and ordinary (volatile) publishers
#: alike: one subscription of each durability; a message both deliver is applied once
WORLD_QOS = (LATCHED, QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
#: s, how often a service or action callback looks at its plan while it waits
SERVICE_POLL = 0.05
ACTION_POLL = 0.005
#: executor threads beside the waiting queries: action goals waiting at once (the running one and
#: the one preempting it), and free threads for everything else
ACTION_WAITERS = 2
FREE_THREADS = 2
#: action feedback messages the feedback topic keeps (a fast plan sends them in bursts)
FEEDBACK_DEPTH = 100

ROBOT_POSE_MSGS = {"odometry": Odometry, "pose_stamped": PoseStamped,
                   "pose_with_covariance_stamped": PoseWithCovarianceStamped}


class PlannerNode(Node):
    """The planner node; state changes only through validated inputs."""

    def __init__(self, **kwargs):
        super().__init__("planner_node", **kwargs)
        self._settings = node_parameters.declare(self)
        self.add_pre_set_parameters_callback(node_parameters.coerce_before_set)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._session = PlannerSession()
        self._session.apply_scene(self._settings.scene)
        self._throttle = RepeatThrottle()
        self._recent = {"obstacles": RecentMessages(), "map": RecentMessages()}

        self._plan_pub = self.create_publisher(Path, "plan", LATCHED)
        self._status_pub = self.create_publisher(PlannerStatus, "plan_status", RELIABLE)
        self._marker_pub = self.create_publisher(MarkerArray, "planner_markers", LATCHED)
        self.create_subscription(PoseStamped, "goal_pose", self._on_goal, RELIABLE)
        self.create_subscription(PoseStamped, "start_pose", self._on_start, RELIABLE)
        self.create_subscription(
            PoseWithCovarianceStamped, "initialpose", self._on_start, RELIABLE
        )
        for qos in WORLD_QOS:
            self.create_subscription(ObstacleArray, "obstacles", self._on_obstacles, qos)
            self.create_subscription(OccupancyGrid, "map", self._on_map, qos)
        s = self._settings
        if s.use_robot_pose:
            self.create_subscription(ROBOT_POSE_MSGS[s.robot_pose_type], s.robot_pose_topic,
                                     self._on_robot_pose, RELIABLE)
        slow = ReentrantCallbackGroup()  # service/action callbacks wait for their plan
        self.create_service(PlanPath, "plan_path", self._on_plan_path, callback_group=slow)
        self.create_service(IsPathValid, "is_path_valid", self._on_is_path_valid)
        self._action = ActionServer(
            self, ComputePath, "compute_path", self._execute_action,
            goal_callback=lambda _goal: GoalResponse.ACCEPT,
            cancel_callback=lambda _handle: CancelResponse.ACCEPT, callback_group=slow,
            feedback_pub_qos_profile=QoSProfile(depth=FEEDBACK_DEPTH))
        log_error = self.get_logger().error
        self._nav = PlannerWorker(
            self._on_plan_done, mode="latest", on_error=log_error, name="mpa_planner_navigation"
        )
        self._queries = PlannerWorker(self._on_plan_done, mode="queue",
                                      max_pending=s.max_queued_queries, on_error=log_error,
                                      name="mpa_planner_queries")
        self.get_logger().info(
            f"ready: frame '{s.frame_id}', scene '{s.scene}', "
            f"{len(self._session.obstacles)} obstacles, start {self._session.start}"
        )

    # ------------------------------------------------------------ parameters
    def _on_set_parameters(self, params):
        result, settings = node_parameters.validate_set(self._settings, params)
        if settings is None:
            self.get_logger().warn(f"parameter rejected: {result.reason}")
            return result
        if settings.scene != self._settings.scene:
            self._session.apply_scene(settings.scene)
        self._settings = settings
        return result

    # ------------------------------------------------------------------ inputs
    def _on_start(self, msg) -> None:
        s = self._settings
        try:
            self._session.set_start(conv.pose_from_msg("start", msg, s.frame_id), s)
        except InputError as e:
            self._reject(e, "start")  # the last good start stays

    def _on_robot_pose(self, msg) -> None:
        try:
            self._session.set_robot_pose(
                conv.pose_from_msg("robot_pose", msg, self._settings.frame_id)
            )
        except InputError as e:
            self._reject(e, "robot pose", publish=False)

    def _on_map(self, msg: OccupancyGrid) -> None:
        if not self._recent["map"].first(msg):  # the other durability's copy
            return
        s = self._settings
        try:
            grid = conv.map_to_grid(msg, s.frame_id, s.map_occupied_threshold,
                                    s.map_unknown_is_occupied, s.max_map_cells)
        except InputError as e:
            self._reject(e, "map")  # the last good map stays
            return
        grid.clearance_lattice()  # once per map, not in the first plan
        self._session.set_map(grid)
        self.get_logger().info(
            f"map {msg.info.width}x{msg.info.height} at {msg.info.resolution} m: "
            f"{int(grid.occupied.sum())} occupied cells, "
            f"{len(grid.exposed_squares())} facing free space, bounds {grid.bounds}"
        )
        self._world_changed()

    def _on_obstacles(self, msg: ObstacleArray) -> None:
        if not self._recent["obstacles"].first(msg):
            return
        s = self._settings
        try:
            self._session.set_obstacles(conv.obstacles_from_msg(msg, s.frame_id, s.max_obstacles))
        except InputError as e:
            self._reject(e, "obstacles")  # the last good obstacles stay
            return
        self._world_changed()

    def _world_changed(self) -> None:
        """Markers, and a replan when the last published path no longer keeps the margin."""
        self._publish_markers(None)
        try:
            req = self._session.replan_request(self._settings)
        except InputError as e:
            self._reject(e, "replan")
            return
        if req is not None:
            self.get_logger().info("obstacles changed and block the last path: replanning")
            self._nav.submit(req)

    def _on_goal(self, msg: PoseStamped) -> None:
        s = self._settings
        try:
            req = self._session.request(
                conv.pose_from_msg("goal", msg, s.frame_id), s, source="topic"
            )
        except InputError as e:
            self._reject(e, "goal_pose")
            return
        self._nav.submit(req)

    def _reject(self, err: InputError, what: str, publish: bool = True) -> None:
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
        return conv.status_msg(self.get_clock().now().to_msg(), self._settings.frame_id, code,
                               message, result, algorithm=algorithm)

    # ----------------------------------------------------------------- results
    def _on_plan_done(self, req: PlanRequest) -> None:
        """Worker thread: the status of every request; a navigation plan's path is published."""
        frame = self._settings.frame_id
        stamp = self.get_clock().now().to_msg()
        req.status = conv.status_msg(stamp, frame, req.code, req.message, req.result,
                                     algorithm=req.plan_kwargs.get("algorithm", ""))
        req.path = Path()
        req.path.header.frame_id, req.path.header.stamp = frame, stamp
        res = req.result
        if req.code == Code.NONE:
            req.path = conv.path_to_msg(res.path, frame, stamp, req.goal_yaw)
            if req.source != "service":  # a query never replaces the robot's plan
                self._session.record_success(req)
                self._plan_pub.publish(req.path)
                self._publish_markers(res.middle_points)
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
        self._status_pub.publish(req.status)

    def _publish_markers(self, middle_points) -> None:
        s = self._settings
        if s.publish_markers:
            stamp = self.get_clock().now().to_msg()
            self._marker_pub.publish(conv.markers_msg(self._session.obstacles, s.margin,
                                                      middle_points, s.frame_id, stamp))

    def _answer(self, req: PlanRequest):
        """``(path, status)`` of a finished request (an UNKNOWN status if answering it failed)."""
        if req.status is None:
            return self._empty_path(), self._status(
                Code.UNKNOWN, f"plan {req.id}: no answer was made"
            )
        return req.path, req.status

    def _empty_path(self) -> Path:
        path = Path()
        path.header.frame_id = self._settings.frame_id
        return path

    # ------------------------------------------------------- service / action
    def _request_from(self, request, source: str, **kw) -> PlanRequest:
        s = self._settings
        goal = conv.pose_from_msg("goal", request.goal, s.frame_id)
        start = (
            conv.pose_from_msg("start", request.start, s.frame_id) if request.use_start else None
        )
        return self._session.request(goal, s, start=start, source=source, **kw)

    def _refused(self, err: InputError):
        self._reject(err, "request")
        return self._empty_path(), self._status(err.code, str(err))

    def _on_plan_path(self, request, response):
        try:
            req = self._request_from(request, "service")
        except InputError as e:
            response.path, response.status = self._refused(e)
            return response
        self._queries.submit(req)
        while not req.done.wait(SERVICE_POLL):
            if not rclpy.ok(context=self.context):
                req.cancel.set()
        response.path, response.status = self._answer(req)
        return response

    def _execute_action(self, goal_handle):
        result = ComputePath.Result()
        try:
            req = self._request_from(goal_handle.request, "action")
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

        self._nav.submit(req)
        while not req.done.wait(ACTION_POLL):
            if goal_handle.is_cancel_requested or not rclpy.ok(context=self.context):
                req.cancel.set()
            publish_updates()
        publish_updates()  # the last ones before the result
        result.path, result.status = self._answer(req)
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
            pts = conv.path_from_msg(request.path, s.frame_id)
        except InputError as e:  # not checked: said so, never "valid"
            self._reject(e, "is_path_valid", publish=False)
            response.min_clearance, response.error_code = float("nan"), e.code
            response.error_msg = str(e)
            return response
        check = self._session.check_path(pts, s.margin)
        response.is_valid, response.first_invalid_index = check.valid, check.first_invalid
        response.min_clearance = check.clearance + s.margin
        response.error_code = Code.NONE
        return response

    def executor_threads(self) -> int:
        """
        Threads the executor needs.

        Every waiting query and action goal holds one while it waits (queued queries, the running
        one, an action goal and the one preempting it), and subscriptions, parameters and
        is_path_valid must still be served beside them.
        """
        return self._settings.max_queued_queries + 1 + ACTION_WAITERS + FREE_THREADS

    def stop_planning(self) -> None:
        """Stop the workers: running plans end within one iteration; their waiters are answered."""
        self._nav.stop()
        self._queries.stop()

    def destroy_node(self):
        self.stop_planning()
        self._action.destroy()
        return super().destroy_node()


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def main(args=None):
    """
    Entry point.

    Ctrl-C and SIGTERM stop the plan, let waiting callbacks answer, then close cleanly.
    """
    # Our own handlers, so the context stays valid until the callbacks have finished.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _raise_interrupt)
    signal.signal(signal.SIGTERM, _raise_interrupt)
    node = executor = None
    try:
        node = PlannerNode()
        executor = MultiThreadedExecutor(num_threads=node.executor_threads())
        executor.add_node(node)
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        if node is not None:
            node.stop_planning()
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
