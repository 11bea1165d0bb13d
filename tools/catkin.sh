#!/bin/bash
# Runs catkin_make in catkin_ws/ with the settings every build here needs: Debian's ROS in
# /usr first on PATH (the pyenv python3 lacks catkin_pkg), Release, two jobs. Builds are
# serialised with a lock so that two never run at once on this 2-core machine.
# Usage: tools/catkin.sh [catkin_make arguments, e.g. run_tests or --pkg marvis_sim]
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
set +u
source "$top/tools/ros_env.sh"
set -u
data=$("$top/tools/data_dir.sh") || exit 1
cd "$top/catkin_ws"
exec flock /tmp/marvis-build.lock catkin_make -j2 \
  -DCMAKE_BUILD_TYPE=Release -DPYTHON_EXECUTABLE=/usr/bin/python3 -DCATKIN_ENABLE_TESTING=ON \
  -DMARVIS_SHARED_DATA="$data" "$@"
