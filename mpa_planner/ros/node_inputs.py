"""
The node's inputs: start and robot poses, map, costmap (and its partial updates), obstacles.

Each message is converted and validated (:mod:`~mpa_planner.ros.conversions`) before the
session takes it; a bad one is rejected with its code and the last good state stays. Maps and
costmaps are taken on the input thread (:class:`~mpa_planner.app.background.BackgroundJobs`),
off the executor's threads; one sample delivered by both subscriptions (latched and volatile)
is taken once (:func:`_sample_key`).
"""

from __future__ import annotations

import hashlib
import time

from nav_msgs.msg import OccupancyGrid
from rclpy.serialization import serialize_message

from . import conversions as conv
from ..app.status import Code, InputError
from mpa_planner_msgs.msg import ObstacleArray

#: s, how often a request waiting for the first costmap looks at it
COSTMAP_POLL = 0.05


class NodeInputs:
    """The planner node's input callbacks (a mixin of :class:`~.planner_node.PlannerMixin`)."""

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
        grid = self._converted("map", msg, lambda m, s: conv.occupancy_map_from_msg(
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
                self._costmap_cv.wait(min(left, COSTMAP_POLL))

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
