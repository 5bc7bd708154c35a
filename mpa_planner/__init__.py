"""
mpa_planner: Marine Predators Algorithm path planning for mobile robots (ROS 2 Jazzy).

The planning maths live in :mod:`mpa_planner.core` (numpy + scipy only, no ROS).
"""

__version__ = "0.1.0"
