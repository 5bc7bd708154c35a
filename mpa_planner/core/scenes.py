"""
The paper's six scenes (section 4, Tables 1 and 5), built in.

Each scene starts at (0, 0) with bounds [-10, 10]^2. ``PAPER_RESULTS`` holds
the middle points and path length the paper reports for it.
"""

from __future__ import annotations

from .scene import CircleObstacle, Scene

__all__ = ["names", "get", "PAPER_RESULTS", "paper_middle_points", "paper_length"]

_BOUNDS = ((-10.0, 10.0), (-10.0, 10.0))

# name: (goal, obstacles (x, y, r), paper middle points, paper Result)
_TABLE = {
    "1a": (
        (4, 6),
        [(-0.5, 2.5, 0.5), (1.2, 1.5, 0.8), (1.5, 4.5, 1.5), (4, 3, 1)],
        [(0.227340, 0.112805), (0.510527, 0.251189), (1.524739, 0.763690), (2.151584, 1.645890)],
        7.546620,
    ),
    "1b": (
        (8, 8),
        [(-1, 5, 2), (2.5, 3.5, 1.5), (3.5, 1, 0.5), (5, 2, 1.2), (7, 7, 0.5)],
        [(0.321401, 0.190319), (0.441454, 0.264442), (1.197911, 0.745012), (4.572792, 3.300611)],
        11.516975,
    ),
    "1c": (
        (9, 8),
        [
            (1, 5.5, 1.5),
            (3, 2, 0.8),
            (4.5, 2.5, 0.7),
            (4.5, 6, 1.5),
            (6, 3.5, 0.5),
            (7, 8, 0.5),
            (7.5, 5, 0.5),
            (8.2, 6.3, 0.5),
        ],
        [(0.723644, 0.764604), (1.547514, 1.646202), (2.590836, 2.699956), (4.403291, 4.012246)],
        12.069715,
    ),
    "4a": (
        (4, 6),
        [(-0.5, 2.5, 0.5), (1.2, 1.5, 0.8), (2.8, 2, 1.2), (4, 3, 1)],
        [(0.306584, 0.462852), (0.697968, 1.060690), (1.908223, 2.804900), (2.621655, 3.500493)],
        7.250949,
    ),
    "4b": (
        (8, 8),
        [(-1, 5, 2), (2.5, 3.5, 1.5), (3.5, 1, 0.5), (5, 2, 1.5), (5, 6, 1)],
        [(0.015088, 0.047861), (0.071338, 0.260807), (0.298513, 1.485034), (1.515279, 4.681381)],
        12.400865,
    ),
    "4c": (
        (9, 8),
        [
            (1, 5.5, 1.5),
            (3, 2, 0.8),
            (4.5, 2.5, 0.7),
            (4.5, 6, 1.5),
            (6, 3.5, 1.5),
            (7, 8, 0.5),
            (7.5, 5, 1),
            (8.2, 6.3, 1),
        ],
        [(1.363796, 0.386311), (2.672261, 0.752883), (3.290054, 0.900366), (7.175943, 2.495619)],
        13.826446,
    ),
}

PAPER_RESULTS = {k: {"middle_points": v[2], "length": v[3]} for k, v in _TABLE.items()}


def names() -> list[str]:
    """Names of the built-in scenes: ``['1a', '1b', '1c', '4a', '4b', '4c']``."""
    return list(_TABLE)


def get(name: str) -> Scene:
    """Return the built-in scene ``name`` (see :func:`names`)."""
    try:
        goal, obstacles, _, _ = _TABLE[str(name)]
    except KeyError:
        from .scene import InvalidValueError

        raise InvalidValueError(
            "scene", name, f"unknown scene; built-in scenes are {names()}"
        ) from None
    return Scene(
        (0.0, 0.0), goal, tuple(CircleObstacle(*o) for o in obstacles), _BOUNDS, name=str(name)
    )


def paper_middle_points(name: str) -> list[tuple[float, float]]:
    """Return the middle points the paper reports for scene ``name`` (Tables 1 and 5)."""
    get(name)
    return list(_TABLE[name][2])


def paper_length(name: str) -> float:
    """Return the path length (Result column) the paper reports for scene ``name``."""
    get(name)
    return _TABLE[name][3]
