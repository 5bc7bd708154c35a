# The outcome of one planning request (published on plan_status and returned
# by the plan_path service and the compute_path action).
uint16 NONE=0
uint16 INVALID_INPUT=1         # NaN/inf in a pose, a bad radius or polygon, a bad request
uint16 FRAME_MISMATCH=2        # header.frame_id is not global_frame and TF cannot transform it
uint16 START_OUTSIDE_BOUNDS=3
uint16 GOAL_OUTSIDE_BOUNDS=4
uint16 START_OCCUPIED=5        # start inside an obstacle inflated by robot_radius + safety_distance
uint16 GOAL_OCCUPIED=6
uint16 NO_VALID_PATH=7         # the optimiser found no certified collision-free path
uint16 PREEMPTED=8             # a newer goal replaced this one before it finished
uint16 CANCELED=9              # the action client canceled
uint16 TOO_MANY_OBSTACLES=10   # more obstacles than max_obstacles
uint16 NO_START=11             # no start pose known yet
uint16 UNKNOWN=12              # the plan failed unexpectedly (the node logs the traceback)
uint16 BUSY=13                 # plan_path: max_queued_queries calls already wait; try again later
uint16 TF_ERROR=14             # no transform global_frame -> robot_base_frame for the robot's pose
uint16 TIMEOUT=15              # the plan ran longer than max_planning_time

std_msgs/Header header
bool success
uint16 error_code
string error_msg
string algorithm               # mpa | pso
# length, cost and min_clearance describe the path of a success (0 when there is none)
float64 length                 # m, length of the planned spline's polyline (paper Eq. 8)
float64 cost                   # objective value L (1 + rho V) (+ the cost term on a costmap)
float64 min_clearance          # m, certified distance of the continuous path to the nearest obstacle edge
uint32 iterations
uint64 evaluations             # objective evaluations (agents x evaluations per iteration)
float64 planning_time          # s, wall time of the optimisation
