# The obstacles the planner avoids. header.frame_id must equal the node's
# frame_id parameter (empty is taken as frame_id).
std_msgs/Header header
CircleObstacle[] circles
# Each polygon stands for its circumscribed (minimum enclosing) circle, as in
# the paper's Fig. 1. z is ignored; at least one point; not all points equal.
geometry_msgs/Polygon[] polygons
