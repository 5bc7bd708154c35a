#!/usr/bin/env bash
# make setup: create .venv with the pinned ROS 2 Jazzy wheels and build tools, apply the
# wheels' CMake fix, and build both packages with colcon into install/. Idempotent; quick
# when nothing changed.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
VENV="$ROOT/.venv"
PY=${PYTHON:-python3}

for tool in cmake ninja c++ make; do
  if ! command -v "$tool" >/dev/null 2>&1; then
    echo "setup: installing build tools (cmake, ninja, g++) with apt-get"
    if command -v apt-get >/dev/null 2>&1; then
      (apt-get update -qq && apt-get install -y -qq cmake ninja-build g++ make >/dev/null) \
        || { echo "setup: apt-get failed; install cmake, ninja-build and g++ by hand" >&2; exit 1; }
    else
      echo "setup: $tool not found and no apt-get; install cmake, ninja and a C++ compiler" >&2; exit 1
    fi
    break
  fi
done

if [ ! -x "$VENV/bin/python" ]; then
  echo "setup: creating $VENV"
  "$PY" -m venv "$VENV"
fi
stamp="$VENV/.requirements.sha256"
want=$(sha256sum .ci/requirements.txt | cut -d' ' -f1)
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  echo "setup: installing pinned wheels into .venv (first time: a few minutes)"
  "$VENV/bin/python" -m pip install -q --upgrade pip
  "$VENV/bin/python" -m pip install -q -r .ci/requirements.txt
  echo "$want" > "$stamp"
fi

# Known defect of the wheels: their CMake exports name the wheel builder's Python and
# numpy include dirs. Point them at this interpreter's, and keep them pointed there when numpy
# changes later (numpy 1.x: numpy/core/include, 2.x: numpy/_core/include). A file is rewritten
# only when its text changes, so an unchanged setup does not make CMake reconfigure.
pyinc=$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')
npinc=$("$VENV/bin/python" -c 'import numpy; print(numpy.get_include())')
for f in "$VENV"/share/*/cmake/*rosidl_generator_pyExport.cmake; do
  [ -f "$f" ] || continue
  sed -E \
    -e "s#/opt/python/cp3[0-9]+-cp3[0-9]+/include/python3\.[0-9]+#${pyinc}#g" \
    -e "s#[^;\"]*/site-packages/numpy/_?core/include#${npinc}#g" \
    "$f" > "$f.new"
  if cmp -s "$f" "$f.new"; then rm -f "$f.new"; else mv "$f.new" "$f"; fi
done

export PATH="$VENV/bin:$PATH"
export CMAKE_PREFIX_PATH="$VENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
export AMENT_PREFIX_PATH="$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
mkdir -p log
echo "setup: colcon build (mpa_planner_msgs, mpa_planner)"
# colcon stops at the first package.xml, so name the nested interface package too.
colcon --log-base log build --base-paths . mpa_planner_msgs --merge-install \
  --build-base build --install-base install \
  --cmake-args -G Ninja -DBUILD_TESTING=OFF -DPython3_EXECUTABLE="$VENV/bin/python" \
  --event-handlers console_direct- > log/colcon-build.txt 2>&1 || {
    echo "setup: colcon build failed; see log/colcon-build.txt" >&2; tail -40 log/colcon-build.txt >&2; exit 1; }
# The command line tool on PATH (env.sh adds install/bin), beside ros2 run's lib/mpa_planner copy.
mkdir -p install/bin
ln -sfn ../lib/mpa_planner/mpa-planner install/bin/mpa-planner
# ros-extras (the ros2 command, nav2_msgs, tf2_ros, built from upstream sources; PyPI lacks them):
# built into .ros-extras/ when the shared folder is there (MPA_ROS_EXTRAS=0 skips it); env.sh
# then overlays it, and the tests that need it run instead of skipping
EXTRAS=${MPA_ROS_EXTRAS_DIR:-$ROOT/../shared/ros-extras}
if [ "${MPA_ROS_EXTRAS:-1}" != 0 ] && [ -f "$EXTRAS/build.sh" ]; then
  echo "setup: ros-extras from $EXTRAS (ros2, nav2_msgs, tf2_ros)"
  bash "$EXTRAS/build.sh" "$ROOT" > log/ros-extras.txt 2>&1 || {
    echo "setup: ros-extras build failed; see log/ros-extras.txt" >&2; tail -20 log/ros-extras.txt >&2; exit 1; }
fi
echo "setup: done (source .ci/env.sh to use the build in a shell)"
