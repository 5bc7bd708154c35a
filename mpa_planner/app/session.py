"""
The node's world model and policy, ROS-free: what it knows, what a request plans, when to replan.

:class:`PlannerSession` holds the start (given, or the robot's pose), the topic's
obstacles, the map, and the last published path; it validates every input before
it changes anything (bad input raises :class:`~mpa_planner.app.status.InputError` and
the last good state stays), builds :class:`~mpa_planner.app.worker.PlanRequest` objects
from a :class:`~mpa_planner.app.parameters.Settings` snapshot, and checks paths exactly
against what it knows. Thread-safe: ROS callbacks and the worker call it at once.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from ..core import Scene, SceneError, polyline_clearance, prepare, scenes
from .parameters import Settings
from .status import Code, InputError, error_from_scene
from .worker import PlanRequest

__all__ = ["PlannerSession", "PathCheck", "FeedbackLengths"]


@dataclass(frozen=True)
class PathCheck:
    """
    A polyline checked against the obstacles and map cells.

    ``clearance`` (m, beyond the margin: negative where it comes closer), ``first_invalid`` (index
    of the first pose of the first segment that comes closer; -1 when none does), ``invalid``
    (the first pose of every segment that comes closer).
    """

    clearance: float
    first_invalid: int
    invalid: tuple = ()

    @property
    def valid(self) -> bool:
        return self.first_invalid < 0


def _bounds(grid, settings: Settings):
    """Return the map's extent while ``use_map_bounds`` and a map is known, else ``bounds``."""
    if grid is not None and settings.use_map_bounds:
        return grid.bounds
    return settings.bounds_pairs


def _check_clear(scene: Scene, margin: float, fields) -> None:
    """``scene.check_clear(margin)`` with the errors naming ``fields`` (start, goal)."""
    try:
        scene.check_clear(margin)
    except SceneError as e:
        raise _named(e, fields) from None


def _named(e: SceneError, fields) -> SceneError:
    """Return ``e`` naming ``fields[0]`` for the scene's start, ``fields[1]`` for its goal."""
    if fields == ("start", "goal") or e.field not in ("start", "goal"):
        return e
    return type(e)(fields[0] if e.field == "start" else fields[1], e.value, e.reason)


class PlannerSession:
    """World model: start, robot pose, obstacles, map, last path (see the module docstring)."""

    def __init__(self):
        self._lock = threading.Lock()
        self.start = None  # (x, y, yaw) given by start_pose / initialpose / a scene
        self.start_given = False  # a start pose was received (it wins over the robot pose)
        self.robot_pose = None  # (x, y, yaw) from the robot pose topic
        self.obstacles: tuple = ()  # CircleObstacle from the obstacles topic (or a scene)
        self.map = None  # OccupancyMap: the map's occupied cells, exactly
        self.costmap = None  # Costmap from Nav2: while known it replaces the map
        self.last_goal = None  # (x, y, yaw) of the last successful plan
        self.last_path = None  # (K, 2) of the last published path

    # ------------------------------------------------------------------ state
    def bounds(self, settings: Settings):
        """
        ``((xmin, xmax), (ymin, ymax))``.

        The map's extent while ``use_map_bounds``, else the parameter.
        """
        with self._lock:
            grid = self._obstacle_grid()
        return _bounds(grid, settings)

    def _obstacle_grid(self):
        """Return the costmap's cells while one is known, else the map's (lock held)."""
        return self.costmap.grid if self.costmap is not None else self.map

    def apply_scene(self, name: str) -> None:
        """Start and obstacles of a built-in paper scene (``''``: nothing changes)."""
        if not name:
            return
        sc = scenes.get(name)
        with self._lock:
            self.start, self.start_given = (sc.start[0], sc.start[1], None), False
            self.obstacles = sc.obstacles

    def set_start(self, pose, settings: Settings) -> None:
        """Set the start ``(x, y, yaw)``; InputError outside the bounds or within the margin."""
        try:
            scene, _, _ = self._scene(pose, pose, settings)
            scene.check_clear(settings.margin)
        except SceneError as e:
            raise error_from_scene(e) from None
        with self._lock:
            self.start, self.start_given = tuple(pose), True

    def set_robot_pose(self, pose) -> None:
        with self._lock:
            self.robot_pose = tuple(pose)

    def set_obstacles(self, obstacles: tuple) -> None:
        with self._lock:
            self.obstacles = tuple(obstacles)

    def set_map(self, grid) -> None:
        with self._lock:
            self.map = grid

    def prepare_costmap(self, costmap, settings: Settings) -> None:
        """
        Build what plans on ``costmap`` with ``settings`` need, before it is used (prepare).

        With ``planning_process`` the plans run in another process, which builds its route
        structures itself: here only what checking starts, goals and paths needs.
        """
        prepare(costmap.grid, settings.margin, costs=costmap.costs,
                cost_weight=settings.cost_weight, bounds=_bounds(costmap.grid, settings),
                routes=not settings.planning_process)

    def use_costmap(self, costmap, settings: Settings) -> bool:
        """
        Take ``costmap`` prepared for ``settings`` (:meth:`prepare_costmap`), then plan on it.

        False (nothing built) when its obstacles are the same as the last one's.
        """
        with self._lock:
            last = self.costmap
        if costmap.same_obstacles(last):
            return False
        self.prepare_costmap(costmap, settings)
        with self._lock:
            self.costmap = costmap
        return True

    def set_costmap(self, costmap) -> bool:
        """Take a :class:`~mpa_planner.app.costmap.Costmap`: False if it has the same obstacles."""
        with self._lock:
            if costmap.same_obstacles(self.costmap):
                return False
            self.costmap = costmap
            return True

    def finished(self, req: PlanRequest) -> bool:
        """
        Take a finished request; return True when its path is the robot's plan, to publish.

        A navigation plan's certified path is (its goal is then replanned when obstacles block
        that path); a query's (``source == "service"``) never replaces it, nor does a failure.
        """
        if req.code != Code.NONE or req.source == "service":
            return False
        goal = req.lead_out or (req.legs[-1] if req.legs else req.scene).goal
        with self._lock:
            self.last_goal = (goal[0], goal[1], req.goal_yaw)
            self.last_path = req.result.path
        return True

    # --------------------------------------------------------------- requests
    def _scene(self, start, goal, settings: Settings, fields=("start", "goal"),
               escape=(True, True)):
        """
        Return ``(scene, lead_in, lead_out)`` from ``start`` to ``goal``.

        On a costmap a start (goal) closer to its obstacles than the margin, where ``escape``
        allows, is replaced by its escape point and returned as ``lead_in`` (``lead_out``).
        """
        with self._lock:
            obstacles, grid, costmap = self.obstacles, self.map, self.costmap
        costs, leads = None, [None, None]
        ends = [tuple(start[:2]), tuple(goal[:2])]
        if costmap is not None:
            grid, costs = costmap.grid, costmap.costs
            for k in (0, 1):
                q = costmap.escape_point(fields[k], ends[k], settings.margin)
                if q is not None and escape[k]:
                    leads[k], ends[k] = ends[k], q
        bounds = _bounds(grid, settings)
        try:
            scene = Scene(ends[0], ends[1], obstacles, bounds, grid=grid, costs=costs)
        except SceneError as e:
            raise _named(e, fields) from None
        return scene, leads[0], leads[1]

    def _plan_kwargs(self, settings: Settings, costmap: bool) -> dict:
        """Return the core's arguments: the cost term on a costmap (on maps: costs_on_maps)."""
        kw = settings.plan_kwargs()
        kw["cost_weight"] = settings.cost_weight if costmap or settings.costs_on_maps else 0.0
        return kw

    def default_start(self, settings: Settings):
        """Return the given start, or the robot pose (use_robot_pose) while none was given."""
        with self._lock:
            use_robot = (
                settings.use_robot_pose and not self.start_given and self.robot_pose is not None
            )
            return self.robot_pose if use_robot else self.start

    def start_for(self, settings: Settings, robot_pose=None, robot_first: bool = False):
        """
        Return ``(x, y, yaw)`` where a request that names no start begins, or None if unknown.

        ``robot_pose``: a function returning the robot's pose from TF (raises InputError when TF
        does not know it), None without TF. A request of our own interfaces begins at the
        :meth:`default_start` (the start pose, or the robot pose topic), else at the robot's pose
        from TF when TF knows it. ``robot_first`` (a Nav2 goal with ``use_start`` false, which
        means the robot's pose): TF's pose (its InputError raised), and without TF the
        :meth:`default_start`, else InputError TF_ERROR.
        """
        if robot_first:
            if robot_pose is not None:
                return robot_pose()
            start = self.default_start(settings)
            if start is None:
                raise InputError(Code.TF_ERROR, "robot pose: tf2_ros is not installed and no "
                                 "start pose or robot pose was received")
            return start
        start = self.default_start(settings)
        if start is None and robot_pose is not None:
            try:
                start = robot_pose()
            except InputError:
                pass
        return start

    def request(
        self, goal, settings: Settings, start=None, source: str = "topic", vias=(), **kw
    ) -> PlanRequest:
        """
        Return a validated PlanRequest to ``goal`` ``(x, y, yaw)``, or raise InputError.

        ``start`` defaults to :meth:`default_start`. ``vias``: poses to pass through, in order,
        before ``goal`` (one leg each).
        """
        if start is None:
            start = self.default_start(settings)
        if start is None:
            where = "start_pose or initialpose"
            if settings.use_robot_pose:
                where += f" (or the robot's pose on {settings.robot_pose_topic})"
            raise InputError(Code.NO_START, f"no start pose yet: publish {where}")
        stops = [start, *vias, goal]
        scenes, lead_in, lead_out = [], None, None
        try:
            for k in range(1, len(stops)):
                fields = (
                    "start" if k == 1 else f"goals[{k - 2}]",
                    "goal" if not vias else f"goals[{k - 1}]",
                )
                # the start and the last goal may take a way out; via poses keep the margin
                scene, lead, out = self._scene(stops[k - 1], stops[k], settings, fields,
                                               escape=(k == 1, k == len(stops) - 1))
                lead_in = lead if k == 1 else lead_in
                lead_out = out if k == len(stops) - 1 else lead_out
                _check_clear(scene, settings.margin, fields)
                scenes.append(scene)
        except SceneError as e:
            raise error_from_scene(e) from None
        return PlanRequest(
            scene=scenes[0],
            legs=tuple(scenes[1:]),
            lead_in=lead_in,
            lead_out=lead_out,
            plan_kwargs=self._plan_kwargs(settings, scenes[0].costs is not None),
            goal_yaw=goal[2],
            time_limit=settings.max_planning_time,
            source=source,
            feedback_every=settings.feedback_every,
            **kw,
        )

    def replan_request(self, settings: Settings) -> PlanRequest | None:
        """
        After the obstacles or the map changed.

        A request to the last goal when its published path no longer keeps the margin (None when it
        does, or when nothing was planned).
        """
        with self._lock:
            goal, path = self.last_goal, self.last_path
        if not settings.replan_on_obstacles or goal is None:
            return None
        if self.check_path(path, settings.margin, robot=path[0]).valid:  # (its way out allowed)
            return None
        return self.request(goal, settings, source="replan")

    def check_path(self, pts: np.ndarray, margin: float, robot=None) -> PathCheck:
        """
        Exact check of the polyline ``(K, 2)`` (K >= 1) against the obstacles and map cells.

        ``robot`` ``(x, y)``: on a costmap, a robot closer to the obstacles than the margin may
        get out as a plan from there does (:meth:`~mpa_planner.app.costmap.Costmap.escape_point`):
        the segments before the path first keeps the margin count as valid while they come no
        closer than the robot is.
        """
        pts = np.asarray(pts, dtype=float).reshape(-1, 2)
        if len(pts) == 1:
            pts = np.vstack([pts, pts])
        with self._lock:
            obstacles, grid, costmap = self.obstacles, self._obstacle_grid(), self.costmap
        obs = np.array([o.as_tuple() for o in obstacles], dtype=float).reshape(-1, 3)
        squares = grid.exposed_squares() if grid is not None else None
        z = pts[:, 0] + 1j * pts[:, 1]
        clearance, per_seg = polyline_clearance(z, obs, squares=squares)
        need = np.full(len(per_seg), float(margin))
        if costmap is not None and robot is not None:
            here = costmap.clearance_of(*robot[:2])
            if here < margin:  # a way out: up to the first pose that keeps the margin
                _, at_pose = polyline_clearance(np.repeat(z, 2), obs, squares=squares)
                keeps = np.flatnonzero(at_pose[::2] >= margin)
                first = int(keeps[0]) if len(keeps) else len(per_seg)
                need[:first] = here * (1.0 - 1e-9)
        bad = np.flatnonzero(per_seg < need)
        return PathCheck(
            float(clearance) - margin, int(bad[0]) if len(bad) else -1, tuple(bad.tolist())
        )


class FeedbackLengths:
    """
    ``lengths(x)``: length (m) of middle points ``x`` ``(2N,)`` of a running request's plan.

    For action feedback, from the caller's thread: measured by what the plan said ``x`` means
    (``req.cost``, whose ``length_of`` is thread-safe; ``nan`` before it has one).
    """

    def __init__(self, req: PlanRequest):
        self._req = req

    def __call__(self, x) -> float:
        cost = self._req.cost
        if cost is None:
            return float("nan")
        return cost.length_of(x)
