# Sourced by the Makefile and tools/catkin.sh: Debian's ROS first on PATH, the workspace's
# devel space when built (unless MARVIS_ENV_ONLY is set), and addresses on loopback.
# ROS 1 has no authentication: anyone who reaches a node's ports can read the patient's images
# or shut the node down. Unless the user gave ROS_IP, ROS_HOSTNAME or a master elsewhere, the
# master and the nodes therefore talk on 127.0.0.1 only (which also works on machines whose own
# host name does not resolve: minimal roots, some containers). README: two machines.
export PATH=/usr/bin:/bin:/usr/sbin:/sbin:$PATH
if [ -z "${ROS_HOSTNAME:-}" ] && [ -z "${ROS_IP:-}" ]; then
  case "${ROS_MASTER_URI:-}" in
    "" | http://localhost:* | http://127.*)
      export ROS_IP=127.0.0.1
      export ROS_MASTER_URI=${ROS_MASTER_URI:-http://127.0.0.1:11311}
      ;;
  esac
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
