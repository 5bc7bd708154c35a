"""
Helpers for the node tests: an isolated DDS domain, the installed node as a process, a client node.

Imported by the node tests only (test/node); ``Background`` and ``run_until`` for the ones
that drive commands (``ros2``, the docs' shell lines) as a user's terminal would.
``require_ros()`` skips those tests when rclpy is missing, unless ``MPA_REQUIRE_ROS=1`` (set by
``make test``), where a missing ROS install is a failure.
"""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import threading
import time

import pytest

DOMAIN_ID = 10 + os.getpid() % 90  # one DDS domain per test run, so parallel runs do not cross


def require_ros():
    try:
        import rclpy  # noqa: F401
        # the folder alone imports as a namespace: import a message
        from mpa_planner_msgs.msg import PlannerStatus  # noqa: F401
    except ImportError as e:
        if os.environ.get("MPA_REQUIRE_ROS") == "1":
            raise
        pytest.skip(f"ROS 2 not available ({e}); run `make test`", allow_module_level=True)


def ros_env() -> dict:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(DOMAIN_ID)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def node_executable(name: str = "planner_node") -> str:
    """Return ``<prefix>/lib/mpa_planner/<name>`` (the ament index, as ``ros2 run``)."""
    from ament_index_python.packages import get_package_prefix

    return os.path.join(get_package_prefix("mpa_planner"), "lib", "mpa_planner", name)


def env_without_extras() -> dict:
    """Return :func:`ros_env` without ``.ros-extras`` (no nav2_msgs, tf2_ros, ros2 command)."""
    env = ros_env()
    for var in ("PYTHONPATH", "AMENT_PREFIX_PATH", "LD_LIBRARY_PATH", "PATH", "CMAKE_PREFIX_PATH"):
        if var in env:
            env[var] = os.pathsep.join(
                p for p in env[var].split(os.pathsep) if ".ros-extras" not in p
            )
    return env


class NodeProcess:
    """
    The installed planner_node in its own process group.

    ``params`` become ``-p name:=value`` (``scene`` is ``1a`` unless given: the node's own default
    is no scene).
    """

    def __init__(self, params: dict | None = None, executable: str = "planner_node", env=None,
                 namespace: str = ""):
        args = ["-r", f"__ns:={namespace}"] if namespace else []
        for k, v in {"scene": "1a", **(params or {})}.items():
            if isinstance(v, str) and v == "":
                v = "''"
            elif isinstance(v, bool):
                v = "true" if v else "false"
            elif isinstance(v, (list, tuple)) and all(isinstance(x, str) for x in v):
                v = "[" + ",".join(v) + "]"
            elif isinstance(v, (list, tuple)):
                v = "[" + ",".join(repr(float(x)) for x in v) + "]"
            args += ["-p", f"{k}:={v}"]
        self.proc = subprocess.Popen(
            [node_executable(executable), "--ros-args", *args],
            env=ros_env() if env is None else env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
        )
        self.output = ""

    def send(self, sig):
        """Send ``sig`` to the node's process group, as a terminal's Ctrl-C would."""
        os.killpg(self.proc.pid, sig)

    def stop(self, sig=signal.SIGINT, timeout=5.0) -> float:
        """Signal the group and wait; returns the seconds it took to exit."""
        t0 = time.monotonic()
        if self.proc.poll() is None:
            self.send(sig)
        try:
            out, _ = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            out, _ = self.proc.communicate()
        self.output += out or ""
        return time.monotonic() - t0


class Client:
    """A test-side ROS node in its own context, with helpers to wait while spinning."""

    def __init__(self, name="mpa_test_client"):
        import rclpy
        from rclpy.node import Node

        self.rclpy = rclpy
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=DOMAIN_ID)
        self.node = Node(name, context=self.ctx)
        from rclpy.executors import SingleThreadedExecutor

        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)

    def listen_to_planner(self):
        """
        Record ``plan_status`` in ``statuses`` and the latched ``plan`` in ``paths``.

        ``goal`` publishes goal_pose.
        """
        from geometry_msgs.msg import PoseStamped
        from mpa_planner_msgs.msg import PlannerStatus
        from nav_msgs.msg import Path

        self.statuses, self.paths = [], []
        self.node.create_subscription(PlannerStatus, "plan_status", self.statuses.append, 10)
        self.node.create_subscription(Path, "plan", self.paths.append, latched_qos())
        self.goal = self.node.create_publisher(PoseStamped, "goal_pose", 10)

    def spin_until(self, predicate, timeout=10.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.02)
        return bool(predicate())

    def spin_for(self, seconds):
        self.spin_until(lambda: False, timeout=seconds)

    def wait_future(self, future, timeout=15.0):
        assert self.spin_until(future.done, timeout), "timed out waiting for a response"
        return future.result()

    def call(self, client, request, timeout=15.0, resend_after=3.0):
        """
        Call an idempotent service, sending the request again every ``resend_after`` s.

        Fast DDS may report a service as available before the response path is matched; a
        request sent in that window is never answered (ros2/rmw_fastrtps#238, ros2/rclcpp#661).
        """
        deadline = time.monotonic() + timeout
        while True:
            future = client.call_async(request)
            wait = min(resend_after, deadline - time.monotonic())
            if self.spin_until(future.done, max(wait, 0.0)):
                return future.result()
            client.remove_pending_request(future)
            assert time.monotonic() < deadline, "timed out waiting for a response"

    def send_goal(self, action, goal, timeout=15.0, resend_after=3.0):
        """
        Send ``goal`` through ``action`` (an ActionClient); return its goal handle.

        Sent again every ``resend_after`` s while unanswered: a goal request is a service call,
        and one sent just after the server was discovered may be lost as in :meth:`call` (only
        for a goal whose repeat does no harm: a fresh server's first one).
        """
        deadline = time.monotonic() + timeout
        while True:
            future = action.send_goal_async(goal)
            wait = min(resend_after, deadline - time.monotonic())
            if self.spin_until(future.done, max(wait, 0.0)):
                return future.result()
            assert time.monotonic() < deadline, "timed out waiting for a response"

    def close(self):
        self.node.destroy_node()
        self.executor.shutdown()
        self.rclpy.try_shutdown(context=self.ctx)


def pose(x, y, yaw=None, frame="map"):
    from geometry_msgs.msg import PoseStamped

    p = PoseStamped()
    p.header.frame_id = frame
    p.pose.position.x, p.pose.position.y = float(x), float(y)
    if yaw is None:
        p.pose.orientation.w = 1.0
    else:
        p.pose.orientation.z, p.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return p


def obstacle_array(circles=(), polygons=(), frame="map"):
    from geometry_msgs.msg import Point32, Polygon
    from mpa_planner_msgs.msg import CircleObstacle, ObstacleArray

    msg = ObstacleArray()
    msg.header.frame_id = frame
    for x, y, r in circles:
        c = CircleObstacle()
        c.center.x, c.center.y, c.radius = float(x), float(y), float(r)
        msg.circles.append(c)
    for pts in polygons:
        msg.polygons.append(
            Polygon(points=[Point32(x=float(a), y=float(b), z=0.0) for a, b in pts])
        )
    return msg


def latched_qos():
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )


def yaw_of(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def polyline_clearance(points, circles) -> float:
    """Exact clearance of a polyline to circles (independent of the package's geometry module)."""
    best = math.inf
    for (ax, ay), (bx, by) in zip(points[:-1], points[1:]):
        ex, ey = bx - ax, by - ay
        ee = ex * ex + ey * ey
        for cx, cy, r in circles:
            t = 0.0 if ee == 0 else max(0.0, min(1.0, ((cx - ax) * ex + (cy - ay) * ey) / ee))
            best = min(best, math.hypot(ax + t * ex - cx, ay + t * ey - cy) - r)
    return best


def parameter_value(v):
    """Return the rcl_interfaces ParameterValue of a Python value (bool, int, float, str, list)."""
    from rcl_interfaces.msg import ParameterType, ParameterValue
    pv = ParameterValue()
    if isinstance(v, bool):
        pv.type, pv.bool_value = ParameterType.PARAMETER_BOOL, v
    elif isinstance(v, int):
        pv.type, pv.integer_value = ParameterType.PARAMETER_INTEGER, v
    elif isinstance(v, float):
        pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, v
    elif isinstance(v, str):
        pv.type, pv.string_value = ParameterType.PARAMETER_STRING, v
    elif all(isinstance(x, str) for x in v):
        pv.type, pv.string_array_value = ParameterType.PARAMETER_STRING_ARRAY, list(v)
    else:
        pv.type, pv.double_array_value = ParameterType.PARAMETER_DOUBLE_ARRAY, list(v)
    return pv


def set_parameters(c, **values):
    """Set the node's parameters through ``c.set_params``; return the SetParametersResults."""
    from rcl_interfaces.msg import Parameter
    from rcl_interfaces.srv import SetParameters
    params = [Parameter(name=k, value=parameter_value(v)) for k, v in values.items()]
    return c.wait_future(c.set_params.call_async(SetParameters.Request(parameters=params))).results


def get_parameter(c, name):
    """Return the node's ParameterValue of ``name`` through ``c.get_params``."""
    from rcl_interfaces.srv import GetParameters
    return c.call(c.get_params, GetParameters.Request(names=[name])).values[0]


def running_action(c, goal, min_feedback=1):
    """
    Send a compute_path ``goal`` through ``c.action``; return ``(handle, feedback)``.

    It returns once ``min_feedback`` feedback messages have come (the node is planning then).
    """
    feedback = []
    gh = c.wait_future(c.action.send_goal_async(goal, feedback_callback=feedback.append))
    assert gh.accepted and c.spin_until(lambda: len(feedback) >= min_feedback, 10)
    return gh, feedback


class Background:
    """
    A long-running command (``argv``) in its own process group, its output read as it comes.

    ``env``: the tests' DDS domain (:func:`ros_env`) unless given. ``stop()`` is a terminal's
    Ctrl-C; ``interrupt()`` the same timed by the planner_node process under it.
    """

    def __init__(self, argv, env=None, cwd=None):
        self.proc = subprocess.Popen(
            list(argv), cwd=cwd, text=True,
            env=dict(ros_env() if env is None else env, PYTHONUNBUFFERED="1"),
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
        self.lines = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append(line)

    @property
    def output(self) -> str:
        return "".join(self.lines)

    def wait_for(self, words: str, timeout: float) -> bool:
        """Wait until the output holds ``words`` (a regular expression)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if re.search(words, self.output):
                return True
            time.sleep(0.1)
        return False

    def node_pid(self, timeout=20.0) -> int:
        """Return the PID of the planner_node process in the group (``ros2`` starts a child)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            cmd = ["pgrep", "-g", str(self.proc.pid), "-f",
                   "lib/mpa_planner/(lifecycle_)?planner_node"]
            out = subprocess.run(cmd, capture_output=True, text=True).stdout.split()
            if out:
                return int(out[0])
            time.sleep(0.05)
        raise AssertionError("planner_node never started:\n" + self.output)

    def _end(self):
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
        self._reader.join(timeout=5)

    def stop(self) -> tuple[float, int, str]:
        """SIGINT to the group (Ctrl-C); return (s until the command ended, exit code, output)."""
        t0 = time.monotonic()
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGINT)
        self._end()
        return time.monotonic() - t0, self.proc.returncode, self.output

    def interrupt(self) -> float:
        """
        SIGINT to the group; return the seconds the planner_node process under it took.

        ``command_took`` is then the seconds until the command itself (``ros2 run``, ``ros2
        launch``) ended.
        """
        pid = self.node_pid()
        t0 = time.monotonic()
        os.killpg(self.proc.pid, signal.SIGINT)
        while _alive(pid) and time.monotonic() - t0 < 10:
            time.sleep(0.01)
        took = time.monotonic() - t0
        self._end()
        self.command_took = time.monotonic() - t0
        return took


def _alive(pid) -> bool:
    """Whether process ``pid`` exists and is not a zombie."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except OSError:
        return False


def run_until(argv, words: str, env=None, tries=10, timeout=30.0, cwd=None) -> str:
    """
    Run ``argv`` until its output holds ``words`` (a regular expression); return that output.

    Discovery takes a moment: a fresh ``--no-daemon`` command may not see the planner yet ("Node
    not found"; on a loaded machine more than five tries half a second apart). Raises
    AssertionError with the last output after ``tries``.
    """
    out = ""
    for k in range(tries):
        p = subprocess.run(list(argv), env=ros_env() if env is None else env, cwd=cwd,
                           capture_output=True, text=True, timeout=timeout)
        out = p.stdout + p.stderr
        if re.search(words, out):
            return out
        time.sleep(0.5 + 0.25 * k)
    raise AssertionError(f"{' '.join(argv)!r} never printed {words!r}:\n{out}")
