#!/bin/bash
# make check-install: MARVIS as a lab uses it from its own workspace.
#  1. the install space of tools/check_catkin_build.sh (catkin build, installed, in an
#     environment without this workspace): build/catkin_tools/install;
#  2. in an environment that sees only Debian's ROS and that install space (not the devel
#     space, not the sources), builds tests/downstream/marvis_downstream, a package that
#     depends on marvis_msgs and marvis_render, and runs its program on a shared volume;
#  3. launches MARVIS's demo.launch through the downstream package's launch file, i.e. from
#     the installed marvis_bringup, on the short test recording, and checks what it wrote.
# Usage: tools/check_install.sh   (after make build and make recordings-test)
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
data=$("$top/tools/data_dir.sh")
install="$top/build/catkin_tools/install"
work="$top/build/check_install"
bag="$top/bags/test/headsq_scan_live_8s.bag"
volume="$data/volumes/headsq_64x64x93_u16le.mhd"
[[ -f $bag ]] || { echo "check_install: $bag is missing (make recordings-test)" >&2; exit 1; }

echo "== 1. install space"
mkdir -p "$top/build/logs"
"$top/tools/check_catkin_build.sh" > "$top/build/logs/check_install_build.log" 2>&1 \
  || { tail -30 "$top/build/logs/check_install_build.log"; exit 1; }
echo "installed: $(find "$install" -type f | wc -l) files in $install"

rm -rf "$work"; mkdir -p "$work/ws/src"
cp -r "$top/tests/downstream/marvis_downstream" "$work/ws/src/"
# Debian's ROS, the install space, and nothing else of this checkout.
in_install_env() {
  env -i HOME="$HOME" PATH=/usr/bin:/bin:/usr/sbin:/sbin LANG=C.UTF-8 TERM=dumb MARVIS_ENV_ONLY=1 \
    ROS_LOG_DIR="$work/ros_log" bash -c "source '$top/tools/ros_env.sh' && source '$install/setup.bash' && \
    { [ ! -f '$work/ws/devel/setup.bash' ] || source '$work/ws/devel/setup.bash' --extend; } && $1"
}

echo "== 2. a downstream package built against the install space"
in_install_env "cd '$work/ws' && catkin_make -DPYTHON_EXECUTABLE=/usr/bin/python3 -DCMAKE_BUILD_TYPE=Release" \
  > "$work/downstream_build.log" 2>&1 || { tail -30 "$work/downstream_build.log"; exit 1; }
where=$(in_install_env "rospack find marvis_bringup")
[[ $where == "$install"/* ]] || { echo "check_install: marvis_bringup found at $where, not in $install" >&2; exit 1; }
case $(in_install_env "echo \$ROS_PACKAGE_PATH:\$CMAKE_PREFIX_PATH") in
  *"$top/src"*|*"$top/catkin_ws/devel"*) echo "check_install: the environment sees the sources or devel space" >&2; exit 1;;
esac
in_install_env "rosrun marvis_downstream volume_lighting '$volume'"

echo "== 3. demo.launch from the install space"
port=$((20000 + RANDOM % 20000))
in_install_env "export ROS_MASTER_URI=http://localhost:$port; timeout 180 roslaunch --skip-log-check -p $port \
  marvis_downstream demo.launch bag:='$bag' out:='$work/demo' volume:='$volume'" > "$work/demo.log" 2>&1 \
  || { tail -30 "$work/demo.log"; echo "check_install: demo.launch failed (log: $work/demo.log)" >&2; exit 1; }
for f in colour_first.png frame_0000.png recording.avi; do
  [[ -s $work/demo/$f ]] || { tail -30 "$work/demo.log"; echo "check_install: demo wrote no $f" >&2; exit 1; }
done
echo "check_install: ok: downstream built and ran, demo.launch from $install wrote $(ls "$work/demo" | wc -l) files"
