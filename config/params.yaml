# Parameters of planner_node (ros2 run mpa_planner planner_node --ros-args --params-file <this file>).
# Every parameter but the read-only ones (marked) can be changed at runtime (ros2 param set); a bad
# value is rejected with the reason. A bad value here ends the node with one line naming it.
planner_node:
  ros__parameters:
    algorithm: mpa                 # mpa | pso
    num_agents: 0                  # search agents per population; 0: the planner's (20; on a map first 10)
    max_iterations: 0              # optimiser iterations; 0: the planner's (150; on a map first 80), then refinement
    num_middle_points: 0           # N, spline middle points (2N decision variables); 0: from the route
    num_interpolation_points: 0    # M, spline samples for length and violation; 0: from N (and the route)
    penalty: 100.0                 # rho in L (1 + rho V)
    robot_radius: 0.0              # m
    safety_distance: 0.0           # m; margin = robot_radius + safety_distance
    bounds: [-10.0, 10.0, -10.0, 10.0]   # m, [xmin, xmax, ymin, ymax]
    seed: -1                       # 0 .. 2^62; -1: a fresh seed every plan
    global_frame: map              # the frame planned in (Nav2's global_frame); poses in other frames go through TF
    robot_base_frame: base_link    # a Nav2 goal with use_start false starts at global_frame -> robot_base_frame
    transform_tolerance: 0.1       # s, how long a TF lookup may wait
    max_obstacles: 20000           # topic circles (map cells are not counted)
    map_occupied_threshold: 65     # percent; map cells >= this are obstacles
    map_unknown_is_occupied: true
    use_map_bounds: true           # a received map's extent replaces bounds
    max_map_cells: 4000000
    use_robot_pose: false          # read-only; start from robot_pose_topic when no start pose was given
    robot_pose_topic: odom         # read-only; in global_frame (or a frame TF knows)
    robot_pose_type: odometry      # read-only; odometry | pose_stamped | pose_with_covariance_stamped
    costmap_topic: global_costmap/costmap   # read-only; Nav2's costmap (OccupancyGrid); replaces the map; "" for none
    cost_threshold: 100            # costmap cells with cost >= this are obstacles (100 lethal), kept robot_radius away
    cost_weight: 2.0               # the costmap's cost in the path's cost: L + w * integral of (c/252)^2 ds (0: shortest)
    costs_on_maps: false           # without a costmap, cost the map and circles by Nav2's inflation formula
    inflation_radius: 0.70         # m, costs_on_maps: Nav2's inflation_radius
    cost_scaling_factor: 3.0       # 1/m, costs_on_maps: Nav2's cost_scaling_factor
    allow_unknown: true            # plan through unknown costmap cells, as Nav2 does
    planner_ids: [GridBased]       # planner_id values the Nav2 actions accept (and ""); others: INVALID_PLANNER
    compute_path_to_pose_action: compute_path_to_pose              # read-only
    compute_path_through_poses_action: compute_path_through_poses  # read-only
    is_path_valid_service: is_path_valid                           # read-only; mpa_planner_msgs/srv/IsPathValid; "" for none
    nav2_is_path_valid_service: nav2_is_path_valid                 # read-only; nav2_msgs/srv/IsPathValid (Nav2's trees call is_path_valid)
    path_spacing: 0.05             # m, between consecutive poses of a path (a costmap cell); 0: the planner's samples
    max_planning_time: 0.0         # s; a longer plan is stopped and answered TIMEOUT; 0: no limit
    costmap_update_timeout: 1.0    # s a request waits for the first costmap while it is prepared
    planning_process: false        # read-only; true: plans in a child process (callbacks never wait)
    scene: ""                      # a built-in paper scene for the initial start/obstacles (e.g. "1a"); "" for none
    replan_on_obstacles: true
    publish_markers: true
    feedback_every: 10             # action feedback period, iterations
    max_queued_queries: 4          # read-only; plan_path calls waiting besides the running one (more: BUSY)
    action_result_timeout: 30.0    # read-only; s a finished goal's result is kept (rclpy's default: 900)
