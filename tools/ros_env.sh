# Sourced by the Makefile and tools/catkin.sh: Debian's ROS first on PATH, the workspace's
# devel space when built (unless MARVIS_ENV_ONLY is set), and addresses ROS can resolve: on machines whose own host name
# does not resolve (minimal roots, some containers, no /etc/hosts) roscore, roslaunch and
# rostest fail with "Name or service not known". Unless the user set them, fall back to
# localhost, or to 127.0.0.1 where even localhost does not resolve.
export PATH=/usr/bin:/bin:/usr/sbin:/sbin:$PATH
if [ -z "${ROS_HOSTNAME:-}" ] && [ -z "${ROS_IP:-}" ] && ! getent hosts "$(hostname)" >/dev/null 2>&1; then
  if getent hosts localhost >/dev/null 2>&1; then
    export ROS_HOSTNAME=localhost
  else
    export ROS_IP=127.0.0.1
    export ROS_MASTER_URI=${ROS_MASTER_URI:-http://127.0.0.1:11311}
  fi
fi
_marvis_top=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
# MARVIS_ENV_ONLY=1: the addresses only, no devel space (tools/check_install.sh uses the install space).
if [ -z "${MARVIS_ENV_ONLY:-}" ] && [ -f "$_marvis_top/catkin_ws/devel/setup.bash" ]; then
  source "$_marvis_top/catkin_ws/devel/setup.bash"
fi
# The shared data for the launch files' defaults ($(optenv MARVIS_DATA ...)).
if [ -z "${MARVIS_DATA:-}" ] && _marvis_data=$("$_marvis_top/tools/data_dir.sh" 2>/dev/null); then
  export MARVIS_DATA=$_marvis_data
fi
unset _marvis_top _marvis_data
