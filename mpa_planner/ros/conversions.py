"""
ROS messages <-> core types: the only module that knows both.

Every function that reads a message validates it and raises :class:`InputError`
with the matching ``PlannerStatus`` error code and a message naming the field
and the value.
"""

from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion
from mpa_planner_msgs.msg import PlannerStatus
from nav_msgs.msg import Path
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from ..core import CircleObstacle, InvalidValueError, SceneError
from ..core.grid import grid_geometry, grid_values, map_from_grid
from ..app.costmap import Costmap
from ..app.frames import yaw_of
from ..app.status import Code, InputError, error_from_scene  # noqa: F401 (re-exported)

__all__ = [
    "InputError",
    "pose_from_msg",
    "obstacles_from_msg",
    "occupancy_map_from_msg",
    "costmap_from_msg",
    "path_to_msg",
    "path_poses",
    "path_msg",
    "path_from_msg",
    "status_msg",
    "markers_msg",
    "error_from_scene",
    "yaw_from_quaternion",
]


def yaw_from_quaternion(q: Quaternion) -> float | None:
    """Yaw (rad) of a quaternion message; None for the all-zero one (see frames.yaw_of)."""
    return yaw_of((q.x, q.y, q.z, q.w))


def _check_frame(field: str, frame: str, frame_id: str) -> None:
    if frame not in ("", frame_id):
        raise InputError(
            Code.FRAME_MISMATCH, f"{field}.header.frame_id={frame!r}: expected {frame_id!r}"
        )


def pose_from_msg(
    field: str, msg, frame_id: str, transform=None
) -> tuple[float, float, float | None]:
    """
    ``(x, y, yaw or None)`` of a PoseStamped or PoseWithCovarianceStamped in ``frame_id``.

    A pose stamped in another frame is taken through ``transform(field, frame, position,
    orientation) -> (position, orientation)`` (TF; it raises InputError when it cannot), or
    refused with FRAME_MISMATCH when there is none.
    """
    frame = msg.header.frame_id
    if transform is None:
        _check_frame(field, frame, frame_id)
    pose = msg.pose.pose if hasattr(msg.pose, "covariance") else msg.pose
    p, q = pose.position, pose.orientation
    for name, v in (
        ("position.x", p.x),
        ("position.y", p.y),
        ("position.z", p.z),
        ("orientation.x", q.x),
        ("orientation.y", q.y),
        ("orientation.z", q.z),
        ("orientation.w", q.w),
    ):
        if not math.isfinite(v):
            raise InputError(Code.INVALID_INPUT, f"{field}.pose.{name}={v!r}: is not finite")
    if frame in ("", frame_id):
        return float(p.x), float(p.y), yaw_from_quaternion(q)
    position, orientation = transform(field, frame, (p.x, p.y, p.z), (q.x, q.y, q.z, q.w))
    return float(position[0]), float(position[1]), yaw_of(orientation)


def obstacles_from_msg(msg, frame_id: str, max_obstacles: int) -> tuple[CircleObstacle, ...]:
    """Circles of an ObstacleArray; each polygon becomes its minimum enclosing circle."""
    _check_frame("obstacles", msg.header.frame_id, frame_id)
    n = len(msg.circles) + len(msg.polygons)
    if n > max_obstacles:
        raise InputError(
            Code.TOO_MANY_OBSTACLES,
            f"obstacles: {n} obstacles, more than max_obstacles={max_obstacles}",
        )
    out = []
    try:
        for i, c in enumerate(msg.circles):
            try:
                out.append(CircleObstacle(c.center.x, c.center.y, c.radius))
            except SceneError as e:
                raise InvalidValueError(
                    f"circles[{i}].{'radius' if e.field.endswith('.r') else e.field}",
                    e.value,
                    e.reason,
                ) from None
        for i, poly in enumerate(msg.polygons):
            pts = [(p.x, p.y) for p in poly.points]
            if not pts:
                raise InvalidValueError(f"polygons[{i}]", pts, "has no points")
            try:
                out.append(CircleObstacle.from_polygon(pts))
            except SceneError as e:
                raise InvalidValueError(f"polygons[{i}]", pts, e.reason) from None
    except SceneError as e:
        raise InputError(Code.INVALID_INPUT, f"obstacles.{e}") from None
    return tuple(out)


def check_grid_size(msg, field: str, max_cells: int) -> int:
    """Return an OccupancyGrid's cells from its header, or raise InputError above ``max_cells``."""
    info = msg.info
    cells = int(info.width) * int(info.height)
    if cells > max_cells:
        raise InputError(
            Code.INVALID_INPUT,
            f"{field}: {info.width}x{info.height} = {cells} cells, more than "
            f"max_map_cells={max_cells}",
        )
    return cells


def _grid_data(msg, field: str, frame_id: str, max_cells: int):
    """Return ``(data (H, W) int8, resolution, origin (x, y, yaw))`` of an OccupancyGrid."""
    _check_frame(field, msg.header.frame_id, frame_id)
    info = msg.info
    cells = check_grid_size(msg, field, max_cells)
    if len(msg.data) != cells:
        raise InputError(
            Code.INVALID_INPUT,
            f"{field}.data: {len(msg.data)} values, expected width * height = {cells}",
        )
    yaw = yaw_from_quaternion(info.origin.orientation) or 0.0
    data = np.asarray(msg.data, dtype=np.int8).reshape(int(info.height), int(info.width))
    return data, info.resolution, (info.origin.position.x, info.origin.position.y, yaw)


def occupancy_map_from_msg(msg, frame_id: str, threshold: int, unknown_is_occupied: bool,
                           max_cells: int):
    """
    Return the :class:`~mpa_planner.core.grid.OccupancyMap` of a nav_msgs/OccupancyGrid.

    Its occupied cells, exactly; see :func:`mpa_planner.core.scene_from_grid`.
    """
    data, resolution, origin = _grid_data(msg, "map", frame_id, max_cells)
    try:
        return map_from_grid(
            data,
            resolution,
            origin,
            occupied_threshold=threshold,
            unknown_is_occupied=unknown_is_occupied,
        )
    except SceneError as e:
        raise InputError(Code.INVALID_INPUT, f"map.{e}") from None


def costmap_from_msg(msg, frame_id: str, threshold: int, allow_unknown: bool, max_cells: int,
                     previous=None):
    """
    Return the :class:`~mpa_planner.app.costmap.Costmap` of Nav2's costmap as an OccupancyGrid.

    ``previous``: the costmap before it, whose derived data is updated where cells changed.
    """
    data, resolution, origin = _grid_data(msg, "costmap", frame_id, max_cells)
    try:
        res, xy = grid_geometry(resolution, origin)
        return Costmap(grid_values(data), res, xy, threshold=threshold,
                       allow_unknown=allow_unknown, previous=previous)
    except SceneError as e:
        raise InputError(Code.INVALID_INPUT, f"costmap.{e}") from None


def costmap_with_update(msg, costmap, frame_id: str):
    """
    Return ``costmap`` (a :class:`~mpa_planner.app.costmap.Costmap`) with Nav2's partial update.

    ``msg``: a map_msgs/OccupancyGridUpdate (``x``, ``y``, ``width``, ``height`` in cells,
    row-major ``data``); InputError when there is no costmap yet or the patch does not fit in it.
    """
    field = "costmap_update"
    _check_frame(field, msg.header.frame_id, frame_id)
    if costmap is None:
        raise InputError(Code.INVALID_INPUT, f"{field}: no costmap yet to update")
    x, y, w, h = int(msg.x), int(msg.y), int(msg.width), int(msg.height)
    rows, cols = costmap.values.shape
    if w < 1 or h < 1 or x + w > cols or y + h > rows:
        raise InputError(Code.INVALID_INPUT, f"{field}: the patch x={x}, y={y}, {w}x{h} does not "
                         f"fit in the {cols}x{rows} costmap")
    if len(msg.data) != w * h:
        raise InputError(Code.INVALID_INPUT, f"{field}.data: {len(msg.data)} values, expected "
                         f"width * height = {w * h}")
    try:
        patch = grid_values(np.asarray(msg.data, dtype=np.int8).reshape(h, w))
    except SceneError as e:
        raise InputError(Code.INVALID_INPUT, f"{field}.{e}") from None
    return costmap.updated(x, y, patch)


def path_poses(points: np.ndarray, goal_yaw: float | None):
    """
    ``(xy (K, 2), qz (K,), qw (K,))`` of the poses of a path through ``points`` ``(K, 2)``.

    Each pose faces along the path (the chord of its neighbours), the last the goal yaw.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    d = np.empty_like(pts)
    if len(pts) > 2:
        d[1:-1] = pts[2:] - pts[:-2]
    if len(pts) > 1:
        d[0] = pts[1] - pts[0]
        d[-1] = pts[-1] - pts[-2]
    else:
        d[:] = (1.0, 0.0)
    yaw = np.arctan2(d[:, 1], d[:, 0])
    if goal_yaw is not None and len(yaw):
        yaw[-1] = goal_yaw
    return pts, np.sin(yaw / 2.0), np.cos(yaw / 2.0)


def path_to_msg(points: np.ndarray, frame_id: str, stamp, goal_yaw: float | None) -> Path:
    """
    nav_msgs/Path through ``points`` ``(K, 2)``.

    Each pose faces along the path, the last the goal yaw (see :func:`path_poses`).
    """
    return path_msg(path_poses(points, goal_yaw), frame_id, stamp)


def path_msg(poses, frame_id: str, stamp) -> Path:
    """
    nav_msgs/Path of ``poses`` ``(xy (K, 2), qz (K,), qw (K,))`` (:func:`path_poses`).

    Its poses share the path's header object (as rclpy's conversion copies it per pose, the
    message is the same).
    """
    pts, qz, qw = poses
    path = Path()
    path.header.frame_id = frame_id
    path.header.stamp = stamp
    pose = _new_pose if _SLOTS_AS_GENERATED else _pose_by_fields
    path.poses = [pose(path.header, x, y, z, w)
                  for (x, y), z, w in zip(pts.tolist(), qz.tolist(), qw.tolist())]
    return path


def _pose_by_fields(header, x, y, qz, qw) -> PoseStamped:
    ps = PoseStamped()
    ps.header = header
    ps.pose.position.x, ps.pose.position.y = x, y
    ps.pose.orientation.z, ps.pose.orientation.w = qz, qw
    return ps


def _generated_slots(cls, fields) -> bool:
    return list(getattr(cls, "__slots__", ())) == ["_" + f for f in fields] + ["_check_fields"]


#: rosidl's generated classes keep each field ``f`` in the slot ``_f`` (and ``_check_fields``):
#: a long path's poses are then made without their constructors, which build default
#: sub-messages only to replace them (6x faster for 1200 poses: ~3 against ~20 ms, all of it
#: under the interpreter lock); any other layout takes the constructors
_SLOTS_AS_GENERATED = all(_generated_slots(c, f) for c, f in (
    (Point, ("x", "y", "z")), (Quaternion, ("x", "y", "z", "w")),
    (Pose, ("position", "orientation")), (PoseStamped, ("header", "pose"))))


def _new_pose(header, x, y, qz, qw) -> PoseStamped:
    new = object.__new__
    pt = new(Point)
    pt._check_fields, pt._x, pt._y, pt._z = False, x, y, 0.0
    q = new(Quaternion)
    q._check_fields, q._x, q._y, q._z, q._w = False, 0.0, 0.0, qz, qw
    p = new(Pose)
    p._check_fields, p._position, p._orientation = False, pt, q
    ps = new(PoseStamped)
    ps._check_fields, ps._header, ps._pose = False, header, p
    return ps


def path_from_msg(msg: Path, frame_id: str) -> np.ndarray:
    """``(K, 2)`` positions of a nav_msgs/Path in ``frame_id`` (validated)."""
    _check_frame("path", msg.header.frame_id, frame_id)
    pts = np.array(
        [(p.pose.position.x, p.pose.position.y) for p in msg.poses], dtype=float
    ).reshape(-1, 2)
    if not len(pts):
        raise InputError(Code.INVALID_INPUT, "path.poses=[]: a path needs at least one pose")
    if not np.all(np.isfinite(pts)):
        i = int(np.nonzero(~np.all(np.isfinite(pts), axis=1))[0][0])
        raise InputError(
            Code.INVALID_INPUT,
            f"path.poses[{i}].pose.position={pts[i].tolist()}: " "is not finite",
        )
    return pts


def status_msg(
    stamp, frame_id: str, code: int, message: str = "", result=None, algorithm: str = ""
) -> PlannerStatus:
    st = PlannerStatus()
    st.header.stamp = stamp
    st.header.frame_id = frame_id
    st.error_code = int(code)
    st.error_msg = message
    st.algorithm = algorithm
    if result is not None:
        st.success = code == PlannerStatus.NONE and bool(result.success)
        st.algorithm = result.algorithm
        if st.success:  # the figures of a path; a failed plan has none (its work is below)
            st.length = float(result.length)
            st.cost = float(result.cost) if math.isfinite(result.cost) else float("inf")
            st.min_clearance = float(result.min_clearance)
        st.iterations = int(result.iterations)
        st.evaluations = int(result.evaluations)
        st.planning_time = float(result.wall_time)
    return st


def _color(r, g, b, a):
    return ColorRGBA(r=float(r), g=float(g), b=float(b), a=float(a))


def markers_msg(obstacles, margin: float, middle_points, frame_id: str, stamp) -> MarkerArray:
    """Draw obstacles (red cylinders), margins (translucent), middle points (blue spheres)."""
    arr = MarkerArray()
    clear = Marker()
    clear.header.frame_id, clear.header.stamp = frame_id, stamp
    clear.action = Marker.DELETEALL
    arr.markers.append(clear)
    for i, ob in enumerate(obstacles):
        for ns, r, color, h in (
            ("obstacles", ob.r, _color(0.8, 0.1, 0.1, 0.9), 0.2),
            ("margins", ob.r + margin, _color(1.0, 0.6, 0.0, 0.3), 0.1),
        ):
            if ns == "margins" and margin <= 0.0:
                continue
            m = Marker()
            m.header.frame_id, m.header.stamp = frame_id, stamp
            m.ns, m.id, m.type, m.action = ns, i, Marker.CYLINDER, Marker.ADD
            m.pose.position.x, m.pose.position.y, m.pose.position.z = ob.x, ob.y, h / 2.0
            m.pose.orientation.w = 1.0
            m.scale.x = m.scale.y = 2.0 * r
            m.scale.z = h
            m.color = color
            arr.markers.append(m)
    if middle_points is not None and len(middle_points):
        m = Marker()
        m.header.frame_id, m.header.stamp = frame_id, stamp
        m.ns, m.id, m.type, m.action = "middle_points", 0, Marker.SPHERE_LIST, Marker.ADD
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = 0.15
        m.color = _color(0.1, 0.3, 1.0, 1.0)
        m.points = [Point(x=float(x), y=float(y), z=0.1) for x, y in np.asarray(middle_points)]
        arr.markers.append(m)
    return arr
