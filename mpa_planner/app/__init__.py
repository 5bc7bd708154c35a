"""
The node's application layer, ROS-free (numpy, scipy and :mod:`mpa_planner.core` only).

What the node knows and decides, as plain values: the world model and its policy
(:mod:`.session`), the parameter table (:mod:`.parameters`), the planning threads
(:mod:`.worker`) and the child process they may plan in (:mod:`.plan_process`), the input thread
(:mod:`.background`), error codes (:mod:`.status`), Nav2 costmaps as obstacles and costs
(:mod:`.costmap`), pose transforms (:mod:`.frames`) and log rate limits (:mod:`.throttle`).
Tested in process without ROS (``test/app``); the rclpy layer (:mod:`mpa_planner.ros`) wires
it to topics, services and actions.
"""
