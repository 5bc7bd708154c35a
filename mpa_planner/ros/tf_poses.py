"""
The robot's pose and foreign frames from TF (tf2_ros, optional): lookups with a tolerance.

:class:`TfPoses` listens to ``/tf`` and ``/tf_static`` on a node of its own, spun on its own
thread, so that a busy TF tree never delays the planner's callbacks. Without tf2_ros
(:data:`HAVE_TF` false) the node takes the robot pose from its topic and refuses poses in other
frames (FRAME_MISMATCH), as before.
"""

from __future__ import annotations

import threading

from rclpy.duration import Duration
from rclpy.time import Time

from ..app.frames import transform_pose, yaw_of
from ..app.status import Code, InputError

try:
    from tf2_ros import Buffer, TransformException, TransformListener

    HAVE_TF = True
except ImportError:  # tf2_ros is not on PyPI: a ROS install, or ../shared/ros-extras, has it
    HAVE_TF = False

__all__ = ["HAVE_TF", "TfPoses"]

#: s, how often the listener's thread looks whether it should stop
SPIN_PERIOD = 0.05


class TfPoses:
    """
    TF lookups into ``global_frame`` for a node (``settings()`` gives the current frames).

    ``transform`` has the signature :func:`~mpa_planner.ros.conversions.pose_from_msg` wants;
    ``robot_pose`` is ``global_frame -> robot_base_frame``.
    """

    def __init__(self, node, settings):
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        self._settings = settings
        # not the process's global arguments (a ``__node:=`` remap would give it the planner's
        # name), but the planner's own remaps of /tf and /tf_static (a namespaced robot's)
        remaps = [
            a for t in ("/tf", "/tf_static") for a in ("-r", f"{t}:={node.resolve_topic_name(t)}")
        ]
        self._node = Node(
            f"{node.get_name()}_tf_listener", namespace=node.get_namespace(),
            context=node.context, start_parameter_services=False, use_global_arguments=False,
            cli_args=["--ros-args", *remaps],
            parameter_overrides=[node.get_parameter("use_sim_time")],
        )
        self.buffer = Buffer(node=self._node)
        self._listener = TransformListener(self.buffer, self._node)
        self._executor = SingleThreadedExecutor(context=node.context)
        self._executor.add_node(self._node)
        self._stop = threading.Event()
        self._thread = threading.Thread(
            target=self._spin, name="mpa_planner_tf", daemon=True
        )
        self._thread.start()

    def _spin(self) -> None:
        """Take TF messages until :meth:`destroy` (checked every SPIN_PERIOD)."""
        try:
            while not self._stop.is_set() and self._node.context.ok():
                self._executor.spin_once(timeout_sec=SPIN_PERIOD)
        except Exception:  # the context went down first: nothing left to listen to
            pass

    def _lookup(self, target: str, source: str):
        s = self._settings()
        return self.buffer.lookup_transform(
            target, source, Time(), timeout=Duration(seconds=s.transform_tolerance)
        )

    def transform(self, field: str, frame: str, position, orientation):
        """Return ``(position, orientation)`` of a pose in ``frame`` in ``global_frame``."""
        target = self._settings().global_frame
        try:
            tf = self._lookup(target, frame).transform
        except TransformException as e:
            raise InputError(
                Code.FRAME_MISMATCH,
                f"{field}.header.frame_id={frame!r}: no transform to {target!r} ({e})",
            ) from None
        t, r = tf.translation, tf.rotation
        return transform_pose((t.x, t.y, t.z), (r.x, r.y, r.z, r.w), position, orientation)

    def robot_pose(self):
        """``(x, y, yaw)`` of ``robot_base_frame`` in ``global_frame``; InputError TF_ERROR."""
        s = self._settings()
        try:
            tf = self._lookup(s.global_frame, s.robot_base_frame).transform
        except TransformException as e:
            raise InputError(
                Code.TF_ERROR,
                f"robot pose: no transform {s.global_frame!r} -> {s.robot_base_frame!r} within "
                f"transform_tolerance={s.transform_tolerance:g} s ({e})",
            ) from None
        t, r = tf.translation, tf.rotation
        return float(t.x), float(t.y), yaw_of((r.x, r.y, r.z, r.w))

    def destroy(self) -> None:
        """Stop listening: the listener's thread ends and its node is destroyed."""
        self._stop.set()
        self._thread.join(10 * SPIN_PERIOD)
        if self._thread.is_alive():  # still inside a callback: leave it to the process's end
            return
        self._executor.shutdown(timeout_sec=0.0)
        self._listener.unregister()
        self._node.destroy_node()
