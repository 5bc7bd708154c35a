# The obstacles the planner avoids. header.frame_id must equal the node's
# global_frame parameter (empty is taken as global_frame).
std_msgs/Header header
CircleObstacle[] circles
# Each polygon stands for its circumscribed (minimum enclosing) circle, as in
# the paper's Fig. 1. z is ignored; at least one point; not all points equal.
geometry_msgs/Polygon[] polygons
