# Parameters of planner_node (ros2 run mpa_planner planner_node --ros-args --params-file <this file>).
# Every parameter can also be changed at runtime (ros2 param set); a bad value is rejected with the reason.
planner_node:
  ros__parameters:
    algorithm: mpa                 # mpa | pso
    num_agents: 20                 # search agents per population (the node runs 2 populations)
    max_iterations: 150            # optimiser iterations (then 100 refinement iterations)
    num_middle_points: 4           # N, spline middle points (2N decision variables)
    num_interpolation_points: 100  # M, spline samples for length and violation
    penalty: 100.0                 # rho in L (1 + rho V)
    robot_radius: 0.0              # m
    safety_distance: 0.0           # m; margin = robot_radius + safety_distance
    bounds: [-10.0, 10.0, -10.0, 10.0]   # m, [xmin, xmax, ymin, ymax]
    seed: -1                       # negative: a fresh seed every plan
    frame_id: map
    max_obstacles: 5000
    scene: "1a"                    # built-in paper scene for the initial start/obstacles; "" for none
    replan_on_obstacles: true
    publish_markers: true
    feedback_every: 10             # action feedback period, iterations
