"""
mpa_planner: Marine Predators Algorithm path planning for mobile robots (ROS 2 Jazzy).

Three layers, each importing only the ones below it:

- :mod:`mpa_planner.core`: the planning maths (numpy + scipy only, no ROS);
- :mod:`mpa_planner.app`: the node's application layer, ROS-free (world model, parameters,
  planning threads, error codes, costmaps as values);
- :mod:`mpa_planner.ros`: the rclpy layer (nodes, Nav2's interfaces, TF, message conversions).
"""

__version__ = "0.1.0"
