# A circular obstacle in the planner's frame. An arbitrary obstacle is
# represented by its circumscribed circle (see ObstacleArray.polygons).
geometry_msgs/Point center   # m; z is ignored
float64 radius               # m, > 0
