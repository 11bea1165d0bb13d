#!/bin/bash
# Builds and installs the workspace's packages with catkin-tools' `catkin build` (each package
# in its own CMake project, as a lab's workspace would), in build/catkin_tools/, in an
# environment that sees only Debian's ROS: a package that uses another without finding it
# fails here although catkin_make (one CMake project for all) builds it. The install space,
# build/catkin_tools/install, extends nothing but /usr: tools/check_install.sh uses it. Tests
# are not built (make test builds and runs them with catkin_make); the lock keeps it from
# running beside another build.
# Usage: tools/check_catkin_build.sh
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
ws="$top/build/catkin_tools"
mkdir -p "$ws"
ln -sfn ../../src "$ws/src"
data=$("$top/tools/data_dir.sh")
clean_env=(env -i HOME="$HOME" PATH=/usr/bin:/bin:/usr/sbin:/sbin LANG=C.UTF-8 TERM=dumb)
cd "$ws"
"${clean_env[@]}" catkin config --workspace "$ws" --install --cmake-args -DCMAKE_BUILD_TYPE=Release \
  -DPYTHON_EXECUTABLE=/usr/bin/python3 -DCATKIN_ENABLE_TESTING=OFF -DMARVIS_SHARED_DATA="$data" >/dev/null
start=$(date +%s)
flock /tmp/marvis-build.lock "${clean_env[@]}" catkin build --workspace "$ws" --no-status --no-notify \
  --summarize -j2 -p1
echo "catkin build: $(ls -d "$ws"/build/*/ | wc -l) packages built in $(( $(date +%s) - start )) s"
