"""
The rclpy layer: wiring only, what is decided lives in :mod:`mpa_planner.app`.

The nodes (:mod:`.planner_node`, plain and lifecycle), Nav2's actions and IsPathValid
(:mod:`.nav2_server`, optional nav2_msgs), TF lookups (:mod:`.tf_poses`, optional tf2_ros), ROS
messages to and from core values (:mod:`.conversions`), parameter declarations
(:mod:`.node_parameters`) and ``make demo`` (:mod:`.demo`). Tested over DDS (``test/node``).
"""
