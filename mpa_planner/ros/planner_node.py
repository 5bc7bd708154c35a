"""
planner_node: the rclpy face of the planner. Topics, services, actions and parameters; no maths.

Wiring only: the world model and its policy are :class:`~mpa_planner.app.session.PlannerSession`,
the parameters :mod:`~mpa_planner.app.parameters`, the planning threads
:class:`~mpa_planner.app.worker.PlannerWorker` (navigation goals from ``goal_pose``, the
``compute_path`` action, Nav2's actions and replanning: the latest wins; ``plan_path`` queries:
queued, each its own plan), Nav2's interfaces :mod:`~mpa_planner.ros.nav2_server` and TF
:mod:`~mpa_planner.ros.tf_poses` (both optional). :class:`PlannerNode` is the plain node
(``planner_node``), :class:`LifecyclePlannerNode` the managed one (``lifecycle_planner_node``)
for ``nav2_lifecycle_manager``. See README.md and docs/nav2.md.
"""

from __future__ import annotations

import ctypes
import hashlib
import itertools
import os
import queue
import signal
import sys
import threading
import time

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
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rclpy.signals import SignalHandlerOptions
from visualization_msgs.msg import MarkerArray

from . import conversions as conv
from . import node_parameters
from ..app.background import BackgroundJobs
from .nav2_server import HAVE_NAV2, Nav2Server
from ..app.plan_process import PlanProcess
from ..app.session import FeedbackLengths, PlannerSession
from ..app.status import Code, InputError
from .tf_poses import HAVE_TF, TfPoses
from ..app.throttle import RecentMessages, RepeatThrottle
from ..app.worker import PREEMPTED_MESSAGE, PlannerWorker, PlanRequest

try:  # Nav2's partial costmap updates (map_msgs: a ROS install, or ../shared/ros-extras)
    from map_msgs.msg import OccupancyGridUpdate

    HAVE_MAP_MSGS = True
except ImportError:
    HAVE_MAP_MSGS = False

LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: obstacles, map and costmap are taken from latched (transient_local) and ordinary (volatile)
#: publishers alike: one subscription of each durability; a message both deliver is applied once
WORLD_QOS = (LATCHED, QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
#: s, how often a service or action callback looks at its plan while it waits
SERVICE_POLL = 0.05
ACTION_POLL = 0.005
#: executor threads beside the waiting queries: action goals waiting at once (the running one and
#: the one preempting it, for our action and each of Nav2's two), and free threads for the rest
ACTION_WAITERS = 6
FREE_THREADS = 2
#: glibc malloc of the node's process (see _tune_malloc): at most this many arenas, and blocks
#: of at least this many bytes mapped apart (returned to the system when freed); mallopt's codes
MALLOC_ARENAS, MALLOC_MMAP_THRESHOLD = 2, 4 << 20
M_ARENA_MAX, M_MMAP_THRESHOLD = -8, -3
#: s a stopping node waits for each planning thread (daemons: a plan still computing is left)
WORKER_JOIN = 0.2
#: action feedback messages the feedback topic keeps (a fast plan sends them in bursts)
FEEDBACK_DEPTH = 100

ROBOT_POSE_MSGS = {"odometry": Odometry, "pose_stamped": PoseStamped,
                   "pose_with_covariance_stamped": PoseWithCovarianceStamped}


class PlannerMixin:
    """
    The planner on a node (plain or lifecycle); state changes only through validated inputs.

    ``_setup()`` declares the parameters and makes the world model; ``_create_interfaces()``
    makes topics, services, actions, TF and the planning threads, ``_destroy_interfaces()`` ends
    them. Goals are planned only while ``active``.
    """

    def _setup(self) -> None:
        self._settings = node_parameters.declare(self)
        self.add_pre_set_parameters_callback(node_parameters.coerce_before_set)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.session = PlannerSession()
        self.session.apply_scene(self._settings.scene)
        self._throttle = RepeatThrottle()
        self._recent = {k: RecentMessages()
                        for k in ("obstacles", "map", "costmap", "costmap_update")}
        self._updates = itertools.count()  # each partial update its own input job, in order
        self.active = False
        self._interfaces = []
        self._tf = self._nav2 = self._nav = self._queries = self._inputs = None
        self._runners = []
        self._costmap_said = False
        # a first costmap received and still being prepared: plans wait for it (Nav2's
        # costmap_update_timeout), instead of planning without it
        self._costmap_cv = threading.Condition()
        self._first_costmap_pending = False
        self._nav_order = threading.Lock()  # navigation goals: planned in the order they began
        self._nav_ticket = 0

    @property
    def settings(self):
        """Return the current :class:`~mpa_planner.app.parameters.Settings`."""
        return self._settings

    def _create_interfaces(self) -> None:
        s = self._settings
        log = self.get_logger()
        self._plan_pub = self.create_publisher(Path, "plan", LATCHED)
        self._status_pub = self.create_publisher(PlannerStatus, "plan_status", RELIABLE)
        self._marker_pub = self.create_publisher(MarkerArray, "planner_markers", LATCHED)
        subs = [
            self.create_subscription(PoseStamped, "goal_pose", self._on_goal, RELIABLE),
            self.create_subscription(PoseStamped, "start_pose", self._on_start, RELIABLE),
            self.create_subscription(
                PoseWithCovarianceStamped, "initialpose", self._on_start, RELIABLE
            ),
        ]
        for qos in WORLD_QOS:
            # (msg, info) callbacks: info tells one sample's two copies (see _new_sample)
            subs.append(self.create_subscription(
                ObstacleArray, "obstacles", lambda m, i: self._on_obstacles(m, i), qos))
            subs.append(self.create_subscription(
                OccupancyGrid, "map", lambda m, i: self._on_map(m, i), qos))
            if s.costmap_topic:
                subs.append(self.create_subscription(
                    OccupancyGrid, s.costmap_topic,
                    lambda m, i: self._on_costmap(m, i), qos))
            if s.costmap_topic and HAVE_MAP_MSGS:  # Nav2's costmap_updates
                subs.append(self.create_subscription(
                    OccupancyGridUpdate, s.costmap_topic + "_updates",
                    lambda m, i: self._on_costmap_update(m, i), qos))
        if s.use_robot_pose:
            subs.append(self.create_subscription(ROBOT_POSE_MSGS[s.robot_pose_type],
                                                 s.robot_pose_topic, self._on_robot_pose,
                                                 RELIABLE))
        slow = ReentrantCallbackGroup()  # service/action callbacks wait for their plan
        services = [
            self.create_service(PlanPath, "plan_path", self._on_plan_path, callback_group=slow)
        ]
        if s.is_path_valid_service:
            services.append(self.create_service(IsPathValid, s.is_path_valid_service,
                                                self._on_is_path_valid))
        self._action = ActionServer(
            self, ComputePath, "compute_path", self._execute_action,
            goal_callback=self._accept_goal,
            cancel_callback=lambda _handle: CancelResponse.ACCEPT, callback_group=slow,
            feedback_pub_qos_profile=QoSProfile(depth=FEEDBACK_DEPTH),
            result_timeout=s.action_result_timeout)
        self._interfaces = (
            [self._plan_pub, self._status_pub, self._marker_pub], subs, services
        )
        self._costmap_said = False  # the first costmap's line, again after cleanup -> configure
        self._first_costmap_pending = False
        self._inputs = BackgroundJobs(on_error=log.error)  # maps and costmaps, off the executor
        # each worker's plans in a process of its own (the navigation one started now: it
        # imports the core meanwhile), or on the worker's thread
        self._runners = [PlanProcess(), PlanProcess()] if s.planning_process else [None, None]
        if self._runners[0] is not None:
            self._runners[0].start()
        self._nav = PlannerWorker(self._on_plan_done, mode="latest", on_error=log.error,
                                  name="mpa_planner_navigation", runner=self._runners[0])
        self._queries = PlannerWorker(self._on_plan_done, mode="queue",
                                      max_pending=s.max_queued_queries, on_error=log.error,
                                      name="mpa_planner_queries", runner=self._runners[1])
        self._tf = TfPoses(self, lambda: self._settings) if HAVE_TF else None
        self._nav2 = Nav2Server(self, slow) if HAVE_NAV2 else None
        off = [what for what, have in (
            ("Nav2 actions and is_path_valid service (nav2_msgs is not installed)", HAVE_NAV2),
            ("robot pose and frames from TF (tf2_ros is not installed; the start comes from "
             "start_pose or the robot pose topic, poses must be in global_frame)", HAVE_TF),
            ("partial costmap updates (map_msgs is not installed: set Nav2's "
             "always_send_full_costmap)", HAVE_MAP_MSGS or not s.costmap_topic),
        ) if not have]
        for what in off:
            log.info(f"off: {what}")
        log.info(
            f"ready: frame '{s.global_frame}', scene '{s.scene}', "
            f"{len(self.session.obstacles)} obstacles, start {self.session.start}"
            + (f", Nav2 actions '{s.compute_path_to_pose_action}', "
               f"'{s.compute_path_through_poses_action}'" if HAVE_NAV2 else "")
        )

    def _destroy_interfaces(self) -> None:
        self.active = False
        self.stop_planning()
        if self._nav2 is not None:
            self._nav2.destroy()
            self._nav2 = None
        if self._tf is not None:
            self._tf.destroy()
            self._tf = None
        if not self._interfaces:
            return
        self._action.destroy()
        pubs, subs, services = self._interfaces
        for pub in pubs:
            self.destroy_publisher(pub)
        for sub in subs:
            self.destroy_subscription(sub)
        for srv in services:
            self.destroy_service(srv)
        self._interfaces = []

    # ------------------------------------------------------------ parameters
    def _on_set_parameters(self, params):
        result, settings = node_parameters.validate_set(self._settings, params)
        if settings is None:
            self.get_logger().warn(f"parameter rejected: {result.reason}")
            return result
        if settings.scene != self._settings.scene:
            self.session.apply_scene(settings.scene)
        self._settings = settings
        return result

    # ------------------------------------------------------------------ inputs
    def pose(self, field: str, msg):
        """Return ``(x, y, yaw)`` of a pose message in global_frame (TF for another frame)."""
        transform = self._tf.transform if self._tf is not None else None
        return conv.pose_from_msg(field, msg, self._settings.global_frame, transform)

    def robot_start(self):
        """Return the robot's pose, where a Nav2 goal with ``use_start`` false starts."""
        return self.session.start_for(self._settings, self._robot_pose_lookup(), robot_first=True)

    def _known_start(self):
        """Return the start of a request that names none (None: unknown, see the session)."""
        return self.session.start_for(self._settings, self._robot_pose_lookup())

    def _robot_pose_lookup(self):
        """Return the TF lookup of the robot's pose, None without tf2_ros."""
        return None if self._tf is None else self._tf.robot_pose

    def _on_start(self, msg) -> None:
        s = self._settings
        try:
            self.session.set_start(self.pose("start", msg), s)
        except InputError as e:
            self.reject(e, "start")  # the last good start stays

    def _on_robot_pose(self, msg) -> None:
        try:
            self.session.set_robot_pose(self.pose("robot_pose", msg))
        except InputError as e:
            self.reject(e, "robot pose", publish=False)

    def _new_sample(self, kind: str, msg, info=None) -> bool:
        """
        Tell a new sample on ``kind`` (True) from a copy of one already seen (False).

        Each message comes twice, once by each durability's subscription, and a middleware may
        deliver one again; ``_sample_key`` tells the copies of one publish (dropped) from equal
        content published again (taken: map A, B, then A again).
        """
        return self._recent[kind].first(_sample_key(msg, info))

    def _converted(self, kind: str, msg, convert):
        """
        Return ``convert(msg, settings)``, or None for a rejected message.

        A rejected message is logged and answered; the last good one stays.
        """
        try:
            return convert(msg, self._settings)
        except InputError as e:
            self.reject(e, kind)
            return None

    def _grid_too_large(self, kind: str, msg: OccupancyGrid) -> bool:
        """Refuse a map or costmap larger than max_map_cells from its header, before its data."""
        try:
            conv.check_grid_size(msg, kind, self._settings.max_map_cells)
        except InputError as e:
            self.reject(e, kind)
            return True
        return False

    def _on_map(self, msg: OccupancyGrid, info=None) -> None:
        """
        Take a map (map_server's: latched, rare) at once, so that a goal sent after it uses it.

        Nav2's costmaps, which change every cycle, go to the input thread instead.
        """
        if not self._new_sample("map", msg, info) or self._grid_too_large("map", msg):
            return
        self._take_map(msg)

    def _take_map(self, msg: OccupancyGrid) -> None:
        """Convert a map, build what plans need from it, then use it."""
        grid = self._converted("map", msg, lambda m, s: conv.map_to_grid(
            m, s.global_frame, s.map_occupied_threshold, s.map_unknown_is_occupied,
            s.max_map_cells))
        if grid is None:
            return
        grid.clearance_lattice()  # once per map, not in the first plan
        self.session.set_map(grid)
        self.get_logger().info(
            f"map {msg.info.width}x{msg.info.height} at {msg.info.resolution:.6g} m: "
            f"{int(grid.occupied.sum())} occupied cells, "
            f"{len(grid.exposed_squares())} facing free space, bounds "
            f"{_rounded(grid.bounds)}"
        )
        self._world_changed()

    def _on_costmap(self, msg: OccupancyGrid, info=None) -> None:
        if (self._inputs is None or not self._new_sample("costmap", msg, info)
                or self._grid_too_large("costmap", msg)):
            return
        if self.session.costmap is None:
            with self._costmap_cv:
                self._first_costmap_pending = True
        self._inputs.submit("costmap", lambda: self._take_costmap(msg))

    def _on_costmap_update(self, msg, info=None) -> None:
        if self._inputs is None or not self._new_sample("costmap_update", msg, info):
            return
        # in order, after the costmap they follow (never dropped: each changes some cells)
        self._inputs.submit(f"costmap_update {next(self._updates)}",
                            lambda: self._take_costmap_update(msg))

    def _take_costmap(self, msg: OccupancyGrid) -> None:
        """Input thread: convert a costmap, build what plans need from it, then use it."""
        try:
            costmap = self._converted("costmap", msg, lambda m, s: conv.costmap_from_msg(
                m, s.global_frame, s.cost_threshold, s.allow_unknown, s.max_map_cells,
                previous=self.session.costmap))
            if costmap is not None:
                self._use_costmap(costmap, msg.info)
        finally:  # (a refused first costmap ends the wait too: plans go on without it)
            with self._costmap_cv:
                self._first_costmap_pending = False
                self._costmap_cv.notify_all()

    def wait_for_costmap(self, stop=lambda: False) -> None:
        """
        Wait while the first costmap received is still being prepared (the input thread).

        As Nav2's planner server waits for a current costmap: at most ``costmap_update_timeout``
        s, then InputError TIMEOUT; at once when ``stop()`` (the goal was canceled or preempted)
        or once a costmap is in use.
        """
        limit = self._settings.costmap_update_timeout
        end = time.monotonic() + limit
        with self._costmap_cv:
            while self._first_costmap_pending and not stop():
                left = end - time.monotonic()
                if left <= 0.0:
                    raise InputError(
                        Code.TIMEOUT,
                        f"costmap: the first costmap received on {self._settings.costmap_topic} "
                        f"is still being prepared after costmap_update_timeout={limit:g} s")
                self._costmap_cv.wait(min(left, SERVICE_POLL))

    def costmap_pending(self) -> bool:
        """Whether the first costmap received is still being prepared."""
        with self._costmap_cv:
            return self._first_costmap_pending

    def _take_costmap_update(self, msg) -> None:
        """Input thread: Nav2's partial update of the last costmap."""
        costmap = self._converted("costmap_update", msg, lambda m, s: conv.costmap_with_update(
            m, self.session.costmap, s.global_frame))
        if costmap is not None:
            self._use_costmap(costmap)

    def _use_costmap(self, costmap, info=None) -> None:
        """Input thread: build what plans need from a new costmap, then plan on it."""
        s = self._settings
        first = not self._costmap_said
        if not self.session.use_costmap(costmap, s):  # prepared first: not in the first plan
            return  # the same obstacles (Nav2 publishes the whole costmap every cycle)
        if first and info is not None:
            self._costmap_said = True  # (once per configure)
            self.get_logger().info(
                f"costmap {info.width}x{info.height} at {info.resolution:.6g} m "
                f"(cost >= {s.cost_threshold} is an obstacle): it replaces the map"
            )
        self._publish_markers(None)  # Nav2 replans through its behaviour tree

    def _on_obstacles(self, msg: ObstacleArray, info=None) -> None:
        if not self._new_sample("obstacles", msg, info):
            return
        obstacles = self._converted("obstacles", msg, lambda m, s: conv.obstacles_from_msg(
            m, s.global_frame, s.max_obstacles))
        if obstacles is None:
            return
        self.session.set_obstacles(obstacles)
        self._world_changed()

    def _world_changed(self) -> None:
        """Markers, and a replan when the last published path no longer keeps the margin."""
        self._publish_markers(None)
        if not self.active:
            return
        try:
            req = self.session.replan_request(self._settings)
        except InputError as e:
            self.reject(e, "replan")
            return
        if req is not None:
            self.get_logger().info("obstacles changed and block the last path: replanning")
            self._nav.submit(req)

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
        if req.code == Code.NONE:
            path = conv.path_to_msg(res.path, frame, stamp, req.goal_yaw)
        req.reply = (path, status)
        if self.session.finished(req):  # the robot's plan (a query's path is not)
            self._plan_pub.publish(path)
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

    def executor_threads(self) -> int:
        """
        Threads the executor needs.

        Every waiting query and action goal holds one while it waits (queued queries, the running
        one, action goals and the ones preempting them), and subscriptions, parameters and
        is_path_valid must still be served beside them.
        """
        return self._settings.max_queued_queries + 1 + ACTION_WAITERS + FREE_THREADS

    def stop_planning(self) -> None:
        """Stop the workers: every request is answered at once; running plans stop at a check."""
        for worker in (self._nav, self._queries, self._inputs):
            if worker is not None:
                worker.stop(timeout=WORKER_JOIN)
        self._nav = self._queries = self._inputs = None
        for runner in self._runners:
            if runner is not None:
                runner.close()
        self._runners = []


class PlannerNode(PlannerMixin, Node):
    """The plain planner node: configured and active from the start."""

    def __init__(self, **kwargs):
        super().__init__("planner_node", **kwargs)
        self._setup()
        self._create_interfaces()
        self.active = True

    def destroy_node(self):
        self._destroy_interfaces()
        return super().destroy_node()


class LifecyclePlannerNode(PlannerMixin, LifecycleNode):
    """
    The managed planner node (rclpy lifecycle), for ``nav2_lifecycle_manager``.

    Parameters are declared at construction; ``configure`` makes topics, services, actions and
    TF, ``activate`` starts planning (goals are rejected before), ``deactivate`` stops it (the
    running plan is canceled), ``cleanup`` and ``shutdown`` remove everything.
    """

    def __init__(self, **kwargs):
        super().__init__("planner_node", **kwargs)
        self._setup()

    def on_configure(self, state) -> TransitionCallbackReturn:
        self._create_interfaces()
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state) -> TransitionCallbackReturn:
        self.active = True
        return super().on_activate(state)

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self.active = False
        for worker in (self._nav, self._queries):
            if worker is not None:
                worker.cancel_all()
        return super().on_deactivate(state)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        self._destroy_interfaces()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        self._destroy_interfaces()
        return TransitionCallbackReturn.SUCCESS

    def destroy_node(self):
        self._destroy_interfaces()
        return super().destroy_node()


def _tune_malloc() -> None:
    """
    Two glibc malloc arenas and a fixed mmap threshold in this process (unless set by env).

    Every thread that allocates (executor threads, the planning and input threads) gets an arena
    of its own by default, each grown to its high-water mark of messages and arrays: under Nav2's
    load the node's RSS then climbed ~130 MB in its first minute and swung +-25 MB a second. And
    glibc raises its mmap threshold to the size of each mapped block freed, so that map-size
    arrays (13 MB on a warehouse costmap) then come from the heap, which holds them: RSS crept up
    a map-size step at a time. With MALLOC_ARENAS arenas and arrays of MALLOC_MMAP_THRESHOLD bytes
    or more always mapped apart, RSS stays flat and ~130 MB lower (benchmarks/soak_nav2.py); the
    price is fresh pages for each such array (+20 ms per warehouse costmap on the input thread).
    MALLOC_ARENA_MAX / MALLOC_MMAP_THRESHOLD_ in the environment win. Nothing elsewhere.
    """
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL("libc.so.6")
        if not os.environ.get("MALLOC_ARENA_MAX"):
            libc.mallopt(M_ARENA_MAX, MALLOC_ARENAS)
        if not os.environ.get("MALLOC_MMAP_THRESHOLD_"):
            libc.mallopt(M_MMAP_THRESHOLD, MALLOC_MMAP_THRESHOLD)
    except (OSError, AttributeError):  # not glibc
        pass


def _rounded(bounds) -> tuple:
    """Bounds ``((x0, x1), (y0, y1))`` without float32 noise (a message's float32 fields)."""
    return tuple(tuple(float(f"{v:.7g}") for v in pair) for pair in bounds)


def _sample_key(msg, info=None) -> tuple:
    """
    Return what tells one published sample from another.

    ``info``: rclpy's MessageInfo (a dict). The publisher's source timestamp (ns) and publication
    sequence number are the same in every copy of one sample (each subscription's, a
    middleware's re-delivery) and new at each publish, even of equal content: the key, read
    without touching the message's data. An RMW that gives neither: a digest of the message's
    bytes (equal content taken for a copy).
    """
    info = info or {}
    stamp, number = info.get("source_timestamp"), info.get("publication_sequence_number")
    if stamp and number is not None:
        return "sample", stamp, number
    return "content", hashlib.blake2b(serialize_message(msg), digest_size=16).digest()


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def _run(make_node, args=None) -> None:
    """
    Spin a node made by ``make_node()``.

    Ctrl-C and SIGTERM stop the plan, let waiting callbacks answer, then close cleanly.
    """
    _tune_malloc()  # (before any thread allocates)
    # Our own handlers, so the context stays valid until the callbacks have finished.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    # a signal while the node is being made is taken once it is whole (an interrupt inside the
    # constructors of tf2_ros or rclpy objects leaves them half made, and their finalisers abort)
    deferred = []
    signal.signal(signal.SIGINT, lambda signum, frame: deferred.append(signum))
    signal.signal(signal.SIGTERM, lambda signum, frame: deferred.append(signum))
    node = executor = None
    try:
        node = make_node()
        executor = MultiThreadedExecutor(num_threads=node.executor_threads())
        executor.add_node(node)
        signal.signal(signal.SIGINT, _raise_interrupt)
        signal.signal(signal.SIGTERM, _raise_interrupt)
        if deferred:
            raise KeyboardInterrupt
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


def main(args=None):
    """Entry point of ``planner_node``: the plain node."""
    _run(PlannerNode, args)


def lifecycle_main(args=None):
    """Entry point of ``lifecycle_planner_node``: the managed node (configure, activate...)."""
    _run(LifecyclePlannerNode, args)


if __name__ == "__main__":
    main()
