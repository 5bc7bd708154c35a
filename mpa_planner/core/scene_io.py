"""
Scene files (JSON or YAML): start, goal, obstacles and optional bounds.

    start: [0, 0]
    goal: [4, 6]
    bounds: [[-10, 10], [-10, 10]]          # optional, default [-10, 10]^2
    obstacles:
      - [1.2, 1.5, 0.8]                     # a circle: x, y, r
      - {x: 4, y: 3, r: 1}                  # the same, by name
      - [[5, 5], [6, 5], [6, 6]]            # a polygon: its minimum enclosing circle
      - {polygon: [[5, 5], [6, 5], [6, 6]]}

Errors name the file, the field and the value. YAML needs PyYAML (it comes
with rclpy); JSON needs nothing.
"""

from __future__ import annotations

import json
import os

from .scene import CircleObstacle, InvalidValueError, Scene, SceneError

__all__ = ["load_scene", "scene_from_dict"]


def _circle_or_polygon(i: int, ob) -> CircleObstacle:
    field = f"obstacles[{i}]"
    if isinstance(ob, dict):
        if "polygon" in ob:
            return _polygon(field + ".polygon", ob["polygon"])
        missing = [k for k in ("x", "y", "r") if k not in ob]
        if missing:
            raise InvalidValueError(
                field, ob, f"circle needs x, y, r (missing {', '.join(missing)})"
            )
        ob = [ob["x"], ob["y"], ob["r"]]
    if not isinstance(ob, (list, tuple)) or not ob:
        raise InvalidValueError(
            field, ob, "must be [x, y, r], {x, y, r}, a list of points or {polygon: ...}"
        )
    if all(isinstance(p, (list, tuple)) for p in ob):
        return _polygon(field, ob)
    if len(ob) != 3:
        raise InvalidValueError(field, ob, "a circle is [x, y, r]")
    for name, v in zip(("x", "y", "r"), ob):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InvalidValueError(f"{field}.{name}", v, "is not a number")
    try:
        return CircleObstacle(*ob)
    except SceneError as e:
        raise type(e)(f"{field}.{e.field.split('.')[-1]}", e.value, e.reason) from None


def _polygon(field, pts) -> CircleObstacle:
    if not isinstance(pts, (list, tuple)) or not all(
        isinstance(p, (list, tuple)) and len(p) == 2 for p in pts
    ):
        raise InvalidValueError(field, pts, "a polygon is a list of [x, y] points")
    try:
        return CircleObstacle.from_polygon(pts)
    except SceneError as e:
        raise InvalidValueError(field, pts, e.reason) from None


def scene_from_dict(data, name: str = "") -> Scene:
    """Return a :class:`Scene` from a mapping (the parsed file), or raise a SceneError."""
    if not isinstance(data, dict):
        raise InvalidValueError(
            "scene", type(data).__name__, "the file must hold a mapping with start and goal"
        )
    unknown = set(data) - {"start", "goal", "obstacles", "bounds", "name"}
    if unknown:
        raise InvalidValueError(
            "scene", sorted(unknown), "unknown keys (allowed: start, goal, obstacles, bounds)"
        )
    for key in ("start", "goal"):
        if key not in data:
            raise InvalidValueError(key, None, "is missing")
    obstacles = data.get("obstacles") or []
    if not isinstance(obstacles, list):
        raise InvalidValueError("obstacles", obstacles, "must be a list")
    kwargs = {}
    if "bounds" in data:
        kwargs["bounds"] = data["bounds"]
    return Scene(
        data["start"],
        data["goal"],
        tuple(_circle_or_polygon(i, o) for i, o in enumerate(obstacles)),
        name=str(data.get("name", name)),
        **kwargs,
    )


def load_scene(path: str) -> Scene:
    """Read a scene file (``.json``, ``.yaml`` or ``.yml``)."""
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except OSError as e:
        raise InvalidValueError("scene_file", path, f"cannot be read: {e.strerror}") from None
    ext = os.path.splitext(path)[1].lower()
    try:
        if ext in (".yaml", ".yml"):
            try:
                import yaml
            except ImportError:
                raise InvalidValueError(
                    "scene_file", path, "YAML needs PyYAML (pip install pyyaml)"
                ) from None
            data = yaml.safe_load(text)
        else:
            data = json.loads(text)
    except InvalidValueError:
        raise
    except Exception as e:  # a parse error: say where
        raise InvalidValueError(
            "scene_file",
            path,
            f"is not valid {'YAML' if ext != '.json' else 'JSON'}: " f"{str(e).splitlines()[0]}",
        ) from None
    try:
        return scene_from_dict(data, name=os.path.basename(path))
    except SceneError as e:
        raise type(e)(e.field, e.value, f"{e.reason} (in {path})") from None
