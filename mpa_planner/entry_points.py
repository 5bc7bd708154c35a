"""
The package's ROS console scripts: one line on stderr (exit 2), not a traceback, without ROS 2.

``pip install .`` puts them on PATH beside ``mpa-planner`` (the ROS-free command line), also
where rclpy is not installed.
"""

from __future__ import annotations

import ctypes
import logging
import os
import sys

__all__ = ["planner_node", "lifecycle_planner_node", "demo"]


def _need_ros(name: str) -> None:
    try:
        import rclpy  # noqa: F401
        from mpa_planner_msgs.msg import PlannerStatus  # noqa: F401
    except ImportError as e:
        sys.stderr.write(
            f"{name}: needs ROS 2 Jazzy (rclpy and mpa_planner_msgs: {e}); source "
            "/opt/ros/jazzy/setup.bash and your workspace, or this repo's .ci/env.sh after make "
            "setup. The ROS-free planner is `mpa-planner`.\n")
        sys.exit(2)


def _exit_now() -> None:
    """
    End the process at once, code 0, once the node has closed everything (see ``_run``).

    Its nodes are destroyed, the ROS context shut down and the planning processes ended by then;
    what is left is the interpreter's own teardown of its modules (0.3-0.4 s measured, more on a
    loaded machine), which a Ctrl-C need not wait for. Every log stream is flushed first.
    """
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    try:
        ctypes.CDLL(None).fflush(None)  # C stdio (rcutils' console output)
    except (OSError, AttributeError):
        pass
    os._exit(0)


def planner_node() -> None:
    """``planner_node``: the plain node."""
    _need_ros("planner_node")
    from .ros.planner_node import main

    main()
    _exit_now()


def lifecycle_planner_node() -> None:
    """``lifecycle_planner_node``: the managed node."""
    _need_ros("lifecycle_planner_node")
    from .ros.planner_node import lifecycle_main

    lifecycle_main()
    _exit_now()


def demo() -> None:
    """``mpa_planner_demo``: the node on scene 1a and one goal (``make demo``)."""
    _need_ros("mpa_planner_demo")
    from .ros.demo import main

    sys.exit(main())
