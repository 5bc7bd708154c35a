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
import gc
import itertools
import os
import signal
import sys
import threading

import rclpy
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from mpa_planner_msgs.action import ComputePath
from mpa_planner_msgs.msg import ObstacleArray, PlannerStatus
from mpa_planner_msgs.srv import IsPathValid, PlanPath
from nav_msgs.msg import OccupancyGrid, Odometry, Path
from rclpy.action import ActionServer, CancelResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from visualization_msgs.msg import MarkerArray

from . import node_parameters
from ..app.background import BackgroundJobs
from .nav2_server import HAVE_NAV2, Nav2Server
from .node_inputs import NodeInputs
from .node_requests import NodeRequests
from ..app.plan_process import PlanProcess
from ..app.session import PlannerSession
from .tf_poses import HAVE_TF, TfPoses
from ..app.throttle import RecentMessages, RepeatThrottle
from ..app.worker import PlannerWorker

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


class PlannerMixin(NodeInputs, NodeRequests):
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
        """Make topics, services, actions, TF and the planning threads; log what is off."""
        self._interfaces = (self._create_publishers(), self._create_subscriptions(),
                            self._create_services())
        self._costmap_said = False  # the first costmap's line, again after cleanup -> configure
        self._first_costmap_pending = False
        self._start_workers()
        self._tf = TfPoses(self, lambda: self._settings) if HAVE_TF else None
        self._nav2 = Nav2Server(self, self._slow) if HAVE_NAV2 else None
        self._log_ready()

    def _create_publishers(self) -> list:
        self._plan_pub = self.create_publisher(Path, "plan", LATCHED)
        self._status_pub = self.create_publisher(PlannerStatus, "plan_status", RELIABLE)
        self._marker_pub = self.create_publisher(MarkerArray, "planner_markers", LATCHED)
        return [self._plan_pub, self._status_pub, self._marker_pub]

    def _create_subscriptions(self) -> list:
        s = self._settings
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
        return subs

    def _create_services(self) -> list:
        """Make plan_path, is_path_valid and compute_path (their callbacks wait: reentrant)."""
        s = self._settings
        self._slow = slow = ReentrantCallbackGroup()  # service/action callbacks wait for plans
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
        return services

    def _start_workers(self) -> None:
        """Start the input thread and the two planning threads (and their processes)."""
        s, log = self._settings, self.get_logger()
        # maps and costmaps, off the executor; each waits while the robot's plan computes (up
        # to HOLD_MAX s), as Nav2's planners hold the costmap while they plan
        self._inputs = BackgroundJobs(on_error=log.error, hold=self._navigation_planning)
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

    def _navigation_planning(self) -> bool:
        nav = self._nav
        return nav is not None and nav.planning

    def _log_ready(self) -> None:
        s, log = self._settings, self.get_logger()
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


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def _freeze_start_up_objects() -> None:
    """
    Keep what start-up made (modules, classes, the node) out of the cyclic collector's passes.

    A full pass of Python's collector holds the interpreter's lock while it visits every tracked
    object: with rclpy, numpy and scipy imported that is over 100k objects, 33-110 ms a pass on
    the 2-core machine (measured in the Nav2 soak), and every goal that arrived meanwhile waited
    to be accepted. Collected once, then frozen (``gc.freeze``): later passes visit only what came
    since; reference counting still frees everything as before.
    """
    gc.collect()
    gc.freeze()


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
        _freeze_start_up_objects()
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
