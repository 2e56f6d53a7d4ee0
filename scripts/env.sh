# Environment for building and running uni_nav from the repo root. Source it (bash): `source scripts/env.sh`.
# - Debian's ROS 1 lives in /usr; the image's pyenv python3 must not come first on PATH.
# - ROS_HOME must be writable (logs, rospack cache, cwd of launched nodes).
UNI_NAV_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export UNI_NAV_ROOT
# Not "build/": rosrun ignores executables below <package>/build/.
export UNI_NAV_BUILD="${UNI_NAV_BUILD:-$UNI_NAV_ROOT/catkin_build}"
export PATH="/usr/bin:/bin:/usr/sbin:/sbin:$PATH"
export ROS_HOME="${ROS_HOME:-$UNI_NAV_BUILD/ros_home}"
mkdir -p "$ROS_HOME"
export ROS_PYTHON_VERSION=3
# Nodes advertise this name to each other; the machine's hostname need not resolve (fresh machines, containers).
# On a multi-machine setup (laptop + the chair's computer) set ROS_HOSTNAME or ROS_IP before sourcing.
if [ -z "${ROS_HOSTNAME:-}" ] && [ -z "${ROS_IP:-}" ]; then export ROS_HOSTNAME=localhost; fi
if [ -f "$UNI_NAV_BUILD/devel/setup.bash" ]; then
  # devel/setup.bash is not `set -u` safe.
  _uni_nav_u=$(set +o | grep nounset); set +u
  # shellcheck disable=SC1091
  source "$UNI_NAV_BUILD/devel/setup.bash"
  eval "$_uni_nav_u"; unset _uni_nav_u
fi
