# Source me (bash): the venv with the ROS 2 Jazzy wheels plus this repo's colcon install/.
# Used by the Makefile, the tests' helpers and interactive shells:  source .ci/env.sh
_mpa_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export PATH="$_mpa_root/.venv/bin:$PATH"
export AMENT_PREFIX_PATH="$_mpa_root/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export CMAKE_PREFIX_PATH="$_mpa_root/.venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
if [ -f "$_mpa_root/install/setup.bash" ]; then
  # shellcheck disable=SC1091
  COLCON_CURRENT_PREFIX="$_mpa_root/install" source "$_mpa_root/install/setup.bash"
fi
# mpa-planner (the core's command line) from the build; pip install . puts it in the venv's bin
if [ -d "$_mpa_root/install/bin" ]; then export PATH="$_mpa_root/install/bin:$PATH"; fi
# the ros-extras overlay (ros2, nav2_msgs, tf2_ros) when make setup built it
if [ -f "$_mpa_root/.ros-extras/install/local_setup.bash" ]; then
  # shellcheck disable=SC1091
  COLCON_CURRENT_PREFIX="$_mpa_root/.ros-extras/install" source "$_mpa_root/.ros-extras/install/local_setup.bash"
  for _mpa_sp in "$_mpa_root"/.ros-extras/install/lib/python3*/site-packages; do
    export PYTHONPATH="$_mpa_root/.ros-extras/pydeps:$_mpa_sp${PYTHONPATH:+:$PYTHONPATH}"
  done
  export PATH="$_mpa_root/.ros-extras/pydeps/bin:$_mpa_root/.ros-extras/install/bin:$PATH"
  export ROS_DISTRO=${ROS_DISTRO:-jazzy} ROS_VERSION=2 ROS_PYTHON_VERSION=3
  unset _mpa_sp
fi
unset _mpa_root
