"""Ctrl-C or SIGTERM while planning ends the node within 1 s, without a traceback."""

import signal

import pytest
from ros_harness import Client, NodeProcess, pose, require_ros

require_ros()

from mpa_planner_msgs.action import ComputePath  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_while_planning(sig):
    node = NodeProcess({"max_iterations": 100000})  # a plan of many seconds
    c = Client(f"mpa_shutdown_{sig.name}")
    try:
        action = ActionClient(c.node, ComputePath, "compute_path")
        assert action.wait_for_server(timeout_sec=20), node.output
        feedback = []
        action.send_goal_async(
            ComputePath.Goal(goal=pose(4.0, 6.0)), feedback_callback=feedback.append
        )
        assert c.spin_until(lambda: len(feedback) > 2, 10)  # it is planning now
        elapsed = node.stop(sig)
    finally:
        c.close()
        node.stop()
    assert node.proc.returncode == 0, node.output
    assert elapsed < 1.0, f"took {elapsed:.2f} s"
    assert "Traceback" not in node.output, node.output


def test_sigint_when_idle():
    node = NodeProcess()
    c = Client("mpa_shutdown_idle")
    try:
        assert c.spin_until(lambda: c.node.count_subscribers("goal_pose") > 0, 20), node.output
    finally:
        c.close()
    elapsed = node.stop(signal.SIGINT)
    assert (
        node.proc.returncode == 0 and elapsed < 1.0 and "Traceback" not in node.output
    ), node.output
