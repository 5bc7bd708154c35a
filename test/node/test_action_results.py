"""
Finished goals are released after ``action_result_timeout`` (#21: rclpy's 900 s kept every path).

Over DDS from another process: a client asks for a finished goal's result within the timeout (the
result) and after it (the goal is unknown: the server holds nothing of it).
"""

import time

from ros_harness import Client, NodeProcess, pose, require_ros

require_ros()

from action_msgs.msg import GoalStatus  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402

from mpa_planner_msgs.action import ComputePath  # noqa: E402

KEEP = 1.0  # s, the node's action_result_timeout here


def test_a_finished_goal_is_released_after_the_result_timeout():
    node = NodeProcess({"scene": "1a", "action_result_timeout": KEEP})
    c = Client("mpa_results_client")
    try:
        action = ActionClient(c.node, ComputePath, "compute_path")
        assert action.wait_for_server(timeout_sec=15), node.output
        handle = c.wait_future(action.send_goal_async(ComputePath.Goal(goal=pose(4.0, 6.0))))
        assert handle.accepted
        res = c.wait_future(handle.get_result_async(), 30)
        assert res.status == GoalStatus.STATUS_SUCCEEDED and len(res.result.path.poses) > 1
        again = c.wait_future(handle.get_result_async(), 10)  # within the timeout: still there
        assert again.status == GoalStatus.STATUS_SUCCEEDED
        time.sleep(KEEP + 1.5)
        c.spin_for(0.2)
        late = c.wait_future(handle.get_result_async(), 10)
        assert late.status == GoalStatus.STATUS_UNKNOWN and not late.result.path.poses
    finally:
        c.close()
        node.stop()
    assert "Traceback" not in node.output
