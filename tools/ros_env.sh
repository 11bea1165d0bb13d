# Sourced by the Makefile and tools/catkin.sh: Debian's ROS first on PATH, the workspace's
# devel space when built, and a resolvable ROS_HOSTNAME: on machines whose own host name
# does not resolve (minimal roots, some containers) roscore and rostest fail with
# "Name or service not known", so fall back to localhost there unless the user set one.
export PATH=/usr/bin:/bin:/usr/sbin:/sbin:$PATH
if [ -z "${ROS_HOSTNAME:-}" ] && [ -z "${ROS_IP:-}" ] && ! getent hosts "$(hostname)" >/dev/null 2>&1; then
  export ROS_HOSTNAME=localhost
fi
_marvis_top=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
if [ -f "$_marvis_top/catkin_ws/devel/setup.bash" ]; then
  source "$_marvis_top/catkin_ws/devel/setup.bash"
fi
unset _marvis_top
