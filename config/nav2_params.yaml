# mpa_planner as Nav2's global planner: parameters of lifecycle_planner_node (see docs/nav2.md).
# Launched by launch/nav2_planner.launch.py beside Nav2 (namespace "mpa": its actions are
# /mpa/compute_path_to_pose and /mpa/compute_path_through_poses).
/**/planner_server:
  ros__parameters:
    global_frame: map                        # Nav2's global frame (the global costmap's)
    robot_base_frame: base_link              # the start of a goal with use_start false (from TF)
    transform_tolerance: 0.1                 # s
    costmap_topic: /global_costmap/costmap   # Nav2's global costmap, and its _updates (map_msgs)
    cost_threshold: 100                      # lethal cells are the obstacles, kept robot_radius away
    cost_weight: 2.0                         # the costmap's cost in the path's cost (0: shortest path)
    allow_unknown: true                      # as Nav2's planners by default
    planner_ids: [GridBased]                 # what Nav2's default behaviour trees send
    robot_radius: 0.22                       # m, as nav2_bringup (a footprint: its inscribed radius)
    safety_distance: 0.0                     # m; extra clearance beyond the robot's radius
    path_spacing: 0.05                       # m, a costmap cell between path poses
    max_planning_time: 5.0                   # s; longer plans answer TIMEOUT
    is_path_valid_service: mpa_is_path_valid       # our own IsPathValid (mpa_planner_msgs)
    nav2_is_path_valid_service: is_path_valid      # nav2_msgs IsPathValid, where Nav2's trees call it
    scene: ""                                # no built-in scene: only the costmap

/**/lifecycle_manager_mpa:
  ros__parameters:
    autostart: true
    node_names: [planner_server]
    bond_timeout: 0.0                        # the rclpy node has no bond (bondpy); 0 turns bonds off
