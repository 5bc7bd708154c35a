"""planner_node: the rclpy face of the planner. Topics, services, action and parameters; no maths.

Goals from ``goal_pose``, the ``plan_path`` service or the ``compute_path``
action become :class:`~mpa_planner.worker.PlanRequest` objects for the
planning thread; the latest wins. See README.md for topics, parameters and QoS.
"""
from __future__ import annotations

import math
import queue
import signal
import threading

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from mpa_planner_msgs.action import ComputePath
from mpa_planner_msgs.msg import ObstacleArray, PlannerStatus
from mpa_planner_msgs.srv import IsPathValid, PlanPath
from nav_msgs.msg import OccupancyGrid, Odometry, Path
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType,
                                SetParametersResult)
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from visualization_msgs.msg import MarkerArray

from . import conversions as conv
from .core import ALGORITHMS, PathCost, Scene, SceneError, polyline_clearance, scenes
from .worker import Outcome, PlannerWorker, PlanRequest

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)

ROBOT_POSE_TYPES = {"odometry": Odometry, "pose_stamped": PoseStamped,
                    "pose_with_covariance_stamped": PoseWithCovarianceStamped}

_I, _F, _S, _B, _FA = (ParameterType.PARAMETER_INTEGER, ParameterType.PARAMETER_DOUBLE,
                       ParameterType.PARAMETER_STRING, ParameterType.PARAMETER_BOOL,
                       ParameterType.PARAMETER_DOUBLE_ARRAY)

#: name: (default, type, description, (min, max) or None)
PARAMETERS = {
    "algorithm": ("mpa", _S, "optimiser: mpa (Marine Predators Algorithm) or pso (the paper's baseline)", None),
    "num_agents": (20, _I, "search agents per population", (2, 10000)),
    "max_iterations": (150, _I, "optimiser iterations", (1, 100000)),
    "num_middle_points": (0, _I, "N, middle points of the spline (the 2N decision variables); "
                          "0: from the route's turns", (0, 160)),
    "num_interpolation_points": (0, _I, "M, samples of the spline for the length and the violation; "
                                 "0: from N (and the route's length on a map)", (0, 100000)),
    "penalty": (100.0, _F, "rho, weight of the violation in the cost L (1 + rho V)", (0.0, 1e9)),
    "robot_radius": (0.0, _F, "m, robot radius; margin = robot_radius + safety_distance", (0.0, 1e6)),
    "safety_distance": (0.0, _F, "m, extra clearance kept from every obstacle", (0.0, 1e6)),
    "bounds": ([-10.0, 10.0, -10.0, 10.0], _FA, "m, workspace [xmin, xmax, ymin, ymax] for the middle points",
               None),
    "seed": (-1, _I, "random seed of each plan; negative: a fresh one every plan", (-1, 2 ** 62)),
    "frame_id": ("map", _S, "frame of poses, obstacles and the published path", None),
    "max_obstacles": (20000, _I, "more obstacle circles (topic) are rejected (TOO_MANY_OBSTACLES); map cells are not counted",
                      (1, 10 ** 7)),
    "map_occupied_threshold": (65, _I, "map cells with occupancy >= this (percent) are obstacles", (1, 100)),
    "map_unknown_is_occupied": (True, _B, "treat unknown map cells (-1) as obstacles", None),
    "use_map_bounds": (True, _B, "when a map arrives, its extent becomes the bounds", None),
    "max_map_cells": (4000000, _I, "larger maps are rejected (INVALID_INPUT)", (1, 10 ** 9)),
    "use_robot_pose": (False, _B, "take the start from robot_pose_topic when no start pose was given", None),
    "robot_pose_topic": ("odom", _S, "topic of the robot pose, in frame_id (read at start-up)", None),
    "robot_pose_type": ("odometry", _S, "type on robot_pose_topic: odometry | pose_stamped | "
                                        "pose_with_covariance_stamped (read at start-up)", None),
    "scene": ("", _S, "built-in paper scene giving the initial start and obstacles ('' for none)", None),
    "replan_on_obstacles": (True, _B, "replan the last goal when new obstacles invalidate the last path", None),
    "publish_markers": (True, _B, "publish planner_markers (obstacles, margins, middle points)", None),
    "feedback_every": (10, _I, "action feedback every this many iterations", (1, 100000)),
}


class PlannerNode(Node):
    """The planner node; state changes only through validated inputs."""

    def __init__(self, **kwargs):
        super().__init__("planner_node", **kwargs)
        for name, (default, ptype, desc, rng) in PARAMETERS.items():
            d = ParameterDescriptor(description=desc, type=ptype)
            if rng is not None and ptype == _I:
                d.integer_range = [IntegerRange(from_value=rng[0], to_value=rng[1], step=1)]
            elif rng is not None and ptype == _F:
                d.floating_point_range = [FloatingPointRange(from_value=rng[0], to_value=rng[1], step=0.0)]
            self.declare_parameter(name, default, d)
        self._lock = threading.Lock()
        self._start = None                      # (x, y, yaw) given by start_pose / initialpose / the scene
        self._start_given = False               # a start pose was received (it wins over the robot pose)
        self._robot_pose = None                 # (x, y, yaw) from robot_pose_topic
        self._topic_obstacles: tuple = ()       # from the obstacles topic (or the scene)
        self._map = None                        # OccupancyMap: the map's occupied cells, exactly
        self._map_bounds = None
        self._last_goal = None                  # (x, y, yaw) of the last successful plan
        self._last_path = None                  # (K, 2) of the last published path
        problem = self._check_parameters(self._parameters.values())
        if problem:
            raise SystemExit(f"planner_node: bad parameter: {problem}")
        self._apply_scene(self.get_parameter("scene").value)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._plan_pub = self.create_publisher(Path, "plan", LATCHED)
        self._status_pub = self.create_publisher(PlannerStatus, "plan_status", RELIABLE)
        self._marker_pub = self.create_publisher(MarkerArray, "planner_markers", LATCHED)
        self.create_subscription(PoseStamped, "goal_pose", self._on_goal, RELIABLE)
        self.create_subscription(PoseStamped, "start_pose", self._on_start, RELIABLE)
        self.create_subscription(PoseWithCovarianceStamped, "initialpose", self._on_start, RELIABLE)
        self.create_subscription(ObstacleArray, "obstacles", self._on_obstacles, LATCHED)
        self.create_subscription(OccupancyGrid, "map", self._on_map, LATCHED)
        if self.get_parameter("use_robot_pose").value:
            self.create_subscription(ROBOT_POSE_TYPES[self.get_parameter("robot_pose_type").value],
                                     self.get_parameter("robot_pose_topic").value, self._on_robot_pose, RELIABLE)
        slow = ReentrantCallbackGroup()         # service/action callbacks wait for their plan
        self.create_service(PlanPath, "plan_path", self._on_plan_path, callback_group=slow)
        self.create_service(IsPathValid, "is_path_valid", self._on_is_path_valid)
        self._action = ActionServer(self, ComputePath, "compute_path", self._execute_action,
                                    goal_callback=lambda _goal: GoalResponse.ACCEPT,
                                    cancel_callback=lambda _handle: CancelResponse.ACCEPT,
                                    callback_group=slow,
                                    # a fast plan sends its feedback in bursts: keep them all
                                    feedback_pub_qos_profile=QoSProfile(depth=100))
        self._worker = PlannerWorker(self._on_plan_done)
        self.get_logger().info(
            f"ready: frame '{self.frame_id}', scene '{self.get_parameter('scene').value}', "
            f"{len(self._obstacles)} obstacles, start {self._start}")

    @property
    def _obstacles(self) -> tuple:
        return self._topic_obstacles

    def _scene(self, start, goal, obstacles, grid) -> Scene:
        return Scene(start, goal, obstacles, self._bounds(), grid=grid)

    def _bounds(self):
        if self._map_bounds is not None and self.get_parameter("use_map_bounds").value:
            return self._map_bounds
        b = self.get_parameter("bounds").value
        return ((b[0], b[1]), (b[2], b[3]))
        self._publish_markers(None)

    # ------------------------------------------------------------ parameters
    @property
    def frame_id(self) -> str:
        return self.get_parameter("frame_id").value

    @property
    def margin(self) -> float:
        return float(self.get_parameter("robot_radius").value + self.get_parameter("safety_distance").value)

    def _check_parameters(self, params) -> str:
        for p in params:
            v = p.value
            if p.name == "algorithm" and v not in ALGORITHMS:
                return f"algorithm={v!r}: must be one of {ALGORITHMS}"
            if p.name == "frame_id" and (not isinstance(v, str) or not v):
                return f"frame_id={v!r}: must be a non-empty string"
            if p.name == "scene" and v not in ("", *scenes.names()):
                return f"scene={v!r}: must be '' or one of {scenes.names()}"
            if p.name == "robot_pose_type" and v not in ROBOT_POSE_TYPES:
                return f"robot_pose_type={v!r}: must be one of {tuple(ROBOT_POSE_TYPES)}"
            if p.name == "bounds":
                b = list(v) if v is not None else []
                if len(b) != 4 or not all(math.isfinite(x) for x in b):
                    return f"bounds={b!r}: must be 4 finite numbers [xmin, xmax, ymin, ymax]"
                if not (b[0] < b[1] and b[2] < b[3]):
                    return f"bounds={b!r}: need xmin < xmax and ymin < ymax"
        return ""

    def _on_set_parameters(self, params) -> SetParametersResult:
        problem = self._check_parameters(params)
        if problem:
            self.get_logger().warn(f"parameter rejected: {problem}")
            return SetParametersResult(successful=False, reason=problem)
        for p in params:
            if p.name == "scene":
                self._apply_scene(p.value)
        return SetParametersResult(successful=True)

    def _apply_scene(self, name: str) -> None:
        if not name:
            return
        sc = scenes.get(name)
        with self._lock:
            self._start = (sc.start[0], sc.start[1], None)
            self._start_given = False
            self._topic_obstacles = sc.obstacles

    def _plan_kwargs(self) -> dict:
        g = self.get_parameter
        seed = g("seed").value
        return dict(algorithm=g("algorithm").value, num_agents=g("num_agents").value,
                    max_iterations=g("max_iterations").value,
                    num_middle_points=g("num_middle_points").value or None,
                    num_interpolation_points=g("num_interpolation_points").value or None,
                    penalty=float(g("penalty").value), margin=self.margin, seed=None if seed < 0 else seed)

    # ------------------------------------------------------------------ inputs
    def _on_start(self, msg) -> None:
        try:
            x, y, yaw = conv.pose_from_msg("start", msg, self.frame_id)
            with self._lock:
                obstacles, grid = self._obstacles, self._map
            try:
                self._scene((x, y), (x, y), obstacles, grid).check_clear(self.margin)
            except SceneError as e:
                raise conv.error_from_scene(e) from None
        except conv.InputError as e:
            self._reject(e, "start")             # the last good start stays
            return
        with self._lock:
            self._start = (x, y, yaw)
            self._start_given = True

    def _on_robot_pose(self, msg) -> None:
        try:
            pose = conv.pose_from_msg("robot_pose", msg, self.frame_id)
        except conv.InputError as e:
            self.get_logger().warn(f"robot pose ignored: {e}", throttle_duration_sec=5.0)
            return
        with self._lock:
            self._robot_pose = pose

    def _on_map(self, msg: OccupancyGrid) -> None:
        try:
            grid = conv.map_to_grid(
                msg, self.frame_id, self.get_parameter("map_occupied_threshold").value,
                self.get_parameter("map_unknown_is_occupied").value, self.get_parameter("max_map_cells").value)
        except conv.InputError as e:
            self._reject(e, "map")               # the last good map stays
            return
        grid.clearance_lattice()                 # once per map, not in the first plan
        with self._lock:
            self._map = grid
            self._map_bounds = grid.bounds
        self.get_logger().info(f"map {msg.info.width}x{msg.info.height} at {msg.info.resolution} m: "
                               f"{int(grid.occupied.sum())} occupied cells, "
                               f"{len(grid.exposed_squares())} facing free space, bounds {grid.bounds}")
        self._obstacles_changed()

    def _on_obstacles(self, msg: ObstacleArray) -> None:
        try:
            obstacles = conv.obstacles_from_msg(msg, self.frame_id, self.get_parameter("max_obstacles").value)
        except conv.InputError as e:
            self._reject(e, "obstacles")         # the last good obstacles stay
            return
        with self._lock:
            self._topic_obstacles = obstacles
        self._obstacles_changed()

    def _obstacles_changed(self) -> None:
        """Markers, and a replan when the last published path no longer keeps the margin."""
        self._publish_markers(None)
        with self._lock:
            last_goal, last_path = self._last_goal, self._last_path
        if not (self.get_parameter("replan_on_obstacles").value and last_goal is not None):
            return
        clearance, _ = self._path_clearance(last_path)
        if clearance >= 0.0:
            return                               # the published path still keeps the margin
        self.get_logger().info(f"obstacles changed, last path blocked (clearance {clearance:.3f}): replanning")
        try:
            self._worker.submit(self._request(last_goal, source="replan"))
        except conv.InputError as e:
            self._reject(e, "replan")

    def _on_goal(self, msg: PoseStamped) -> None:
        try:
            goal = conv.pose_from_msg("goal", msg, self.frame_id)
            req = self._request(goal, source="topic")
        except conv.InputError as e:
            self._reject(e, "goal_pose")
            return
        self._worker.submit(req)

    def _request(self, goal, start=None, source="topic", **kw) -> PlanRequest:
        """A validated PlanRequest from the current state (raises InputError)."""
        with self._lock:
            if start is None:
                use_robot = (self.get_parameter("use_robot_pose").value and not self._start_given
                             and self._robot_pose is not None)
                start = self._robot_pose if use_robot else self._start
            obstacles, grid = self._obstacles, self._map
        if start is None:
            raise conv.InputError(PlannerStatus.NO_START, "no start pose yet: publish start_pose or initialpose")
        try:
            scene = self._scene(start[:2], goal[:2], obstacles, grid)
            scene.check_clear(self.margin)
        except SceneError as e:
            raise conv.error_from_scene(e) from None
        return PlanRequest(scene=scene, plan_kwargs=self._plan_kwargs(), goal_yaw=goal[2], source=source,
                           feedback_every=self.get_parameter("feedback_every").value, **kw)

    def _reject(self, err: conv.InputError, what: str) -> None:
        self.get_logger().warn(f"{what} rejected: {err}")
        self._status_pub.publish(conv.status_msg(self.get_clock().now().to_msg(), self.frame_id, err.code,
                                                 str(err), algorithm=self.get_parameter("algorithm").value))

    # ----------------------------------------------------------------- results
    def _code(self, req: PlanRequest) -> tuple[int, str]:
        if req.outcome == Outcome.SUCCESS:
            return PlannerStatus.NONE, ""
        if req.outcome == Outcome.PREEMPTED:
            return PlannerStatus.PREEMPTED, "preempted by a newer goal"
        if req.outcome == Outcome.CANCELED:
            return PlannerStatus.CANCELED, "canceled"
        if req.outcome == Outcome.INVALID:
            err = conv.error_from_scene(req.error)
            return err.code, str(err)
        res = req.result
        if res.status == "unreachable":                  # nothing to optimise: no route at this margin
            return PlannerStatus.NO_VALID_PATH, res.message
        return PlannerStatus.NO_VALID_PATH, (f"no certified collision-free path found by the optimiser: "
                                             f"min clearance {res.min_clearance:.4g} < margin {res.margin:.4g}")

    def _on_plan_done(self, req: PlanRequest) -> None:
        """Worker thread: publish the status of every request, the path of a successful one."""
        code, message = self._code(req)
        stamp = self.get_clock().now().to_msg()
        res = req.result if req.outcome in (Outcome.SUCCESS, Outcome.NO_VALID_PATH) else None
        req.status = conv.status_msg(stamp, self.frame_id, code, message, res,
                                     algorithm=req.plan_kwargs.get("algorithm", ""))
        req.path = Path()
        req.path.header.frame_id, req.path.header.stamp = self.frame_id, stamp
        if code == PlannerStatus.NONE:
            req.path = conv.path_to_msg(req.result.path, self.frame_id, stamp, req.goal_yaw)
            with self._lock:
                self._last_goal = (req.scene.goal[0], req.scene.goal[1], req.goal_yaw)
                self._last_path = req.result.path
            self._plan_pub.publish(req.path)
            self._publish_markers(req.result.middle_points)
            self.get_logger().info(
                f"plan {req.id} ({req.source}): length {res.length:.4f} m, clearance {res.min_clearance:.4f} m, "
                f"{res.evaluations} evaluations, {1000 * res.wall_time:.1f} ms")
        elif code != PlannerStatus.PREEMPTED:
            self.get_logger().warn(f"plan {req.id} ({req.source}) failed: {message}")
        self._status_pub.publish(req.status)

    def _publish_markers(self, middle_points) -> None:
        if not self.get_parameter("publish_markers").value:
            return
        with self._lock:
            obstacles = self._obstacles
        self._marker_pub.publish(conv.markers_msg(obstacles, self.margin, middle_points, self.frame_id,
                                                  self.get_clock().now().to_msg()))

    # ------------------------------------------------------- service / action
    def _request_from(self, request, **kw) -> PlanRequest:
        goal = conv.pose_from_msg("goal", request.goal, self.frame_id)
        start = conv.pose_from_msg("start", request.start, self.frame_id) if request.use_start else None
        return self._request(goal, start=start, **kw)

    def _immediate(self, err: conv.InputError):
        self._reject(err, "request")
        status = conv.status_msg(self.get_clock().now().to_msg(), self.frame_id, err.code, str(err),
                                 algorithm=self.get_parameter("algorithm").value)
        path = Path()
        path.header.frame_id = self.frame_id
        return path, status

    def _on_plan_path(self, request, response):
        try:
            req = self._request_from(request, source="service")
        except conv.InputError as e:
            response.path, response.status = self._immediate(e)
            return response
        self._worker.submit(req)
        while not req.done.wait(0.05):
            if not rclpy.ok(context=self.context):
                req.cancel.set()
        response.path, response.status = req.path, req.status
        return response

    def _execute_action(self, goal_handle):
        result = ComputePath.Result()
        try:
            req = self._request_from(goal_handle.request, source="action")
        except conv.InputError as e:
            result.path, result.status = self._immediate(e)
            goal_handle.abort()
            return result
        updates = queue.SimpleQueue()                 # every feedback_every-th iteration, in order
        req.feedback = lambda it, cost, x: updates.put((it, cost, np.array(x, dtype=float)))
        lengths = {}                                  # the running plan's PathCost, once it is known

        def publish_updates():
            while True:
                try:
                    it, cost, x = updates.get_nowait()
                except queue.Empty:
                    return
                cost_fn = req.cost
                if cost_fn is not None and "fn" not in lengths:
                    # a copy of the plan's cost for this thread (PathCost is one per thread)
                    lengths["fn"] = PathCost(req.scene, cost_fn.num_middle_points, cost_fn.num_samples,
                                             margin=cost_fn.margin, knots_t=cost_fn.basis.knots_t)
                fn = lengths.get("fn")
                length = float(fn.terms(x[None, :]).length[0]) if fn is not None else float("nan")
                goal_handle.publish_feedback(ComputePath.Feedback(
                    iteration=int(it), best_cost=float(cost), best_length=length))

        self._worker.submit(req)
        while not req.done.wait(0.005):
            if goal_handle.is_cancel_requested or not rclpy.ok(context=self.context):
                req.cancel.set()
            publish_updates()
        publish_updates()                             # the last ones before the result
        result.path, result.status = req.path, req.status
        if req.outcome == Outcome.SUCCESS:
            goal_handle.succeed()
        elif req.outcome == Outcome.CANCELED and goal_handle.is_cancel_requested:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        return result

    def _on_is_path_valid(self, request, response):
        try:
            pts = conv.path_from_msg(request.path, self.frame_id)
        except conv.InputError as e:
            self._reject(e, "is_path_valid")
            response.is_valid, response.first_invalid_index, response.min_clearance = False, -1, float("nan")
            return response
        if len(pts) == 0:
            response.is_valid, response.first_invalid_index, response.min_clearance = True, -1, float("inf")
            return response
        clearance, per_seg = self._path_clearance(np.vstack([pts, pts[-1:]]) if len(pts) == 1 else pts)
        bad = np.nonzero(per_seg < 0.0)[0]
        response.is_valid = len(bad) == 0
        response.first_invalid_index = int(bad[0]) if len(bad) else -1
        response.min_clearance = float(clearance)
        return response

    def _path_clearance(self, pts: np.ndarray):
        """Exact clearance beyond the margin (m) of the polyline ``(K, 2)`` to the current obstacles
        and map cells: ``(minimum, per segment (K - 1,))``, negative where it comes closer."""
        with self._lock:
            obstacles, grid = self._obstacles, self._map
        obs = np.array([o.as_tuple() for o in obstacles], dtype=float).reshape(-1, 3)
        squares = grid.exposed_squares() if grid is not None else None
        clearance, per_seg = polyline_clearance(pts[:, 0] + 1j * pts[:, 1], obs, squares=squares)
        return clearance - self.margin, per_seg - self.margin

    def stop_planning(self) -> None:
        """Stop the worker: the running plan ends within one iteration and its waiters are answered."""
        self._worker.stop()

    def destroy_node(self):
        self._worker.stop()
        self._action.destroy()
        return super().destroy_node()


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def main(args=None):
    """Entry point. Ctrl-C and SIGTERM stop the plan, let waiting callbacks answer, then close cleanly."""
    # Our own handlers, so the context stays valid until the callbacks have finished.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _raise_interrupt)
    signal.signal(signal.SIGTERM, _raise_interrupt)
    node = None
    executor = MultiThreadedExecutor(num_threads=4)
    try:
        node = PlannerNode()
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
        executor.shutdown(timeout_sec=1.0)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
