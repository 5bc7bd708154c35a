"""ament_python package mpa_planner: the planner node and its ROS-free core (mpa_planner.core)."""

from glob import glob

from setuptools import find_packages, setup

package_name = "mpa_planner"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*", "benchmarks"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools", "numpy", "scipy", "PyYAML"],
    extras_require={"plot": ["matplotlib"]},
    zip_safe=True,
    maintainer="mpa_planner developers",
    maintainer_email="dev@mpa-planner.invalid",
    description="Marine Predators Algorithm path planner for mobile robots (ROS 2 Jazzy)",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "planner_node = mpa_planner.entry_points:planner_node",
            "lifecycle_planner_node = mpa_planner.entry_points:lifecycle_planner_node",
            "mpa_planner_demo = mpa_planner.entry_points:demo",
            "mpa-planner = mpa_planner.core.cli:main",
        ],
    },
)
