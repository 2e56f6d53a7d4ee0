#!/usr/bin/env bash
# The chair-side build (-DUNI_NAV_CHAIR_SIDE=ON: the safety chain only, no LibTorch/OpenCV/OpenSSL/protobuf;
# docs/chair-side.md) from a clean ROS environment (no other devel space as an underlay), in BUILD_DIR (default
# $UNI_NAV_CHAIR_BUILD or /tmp/uni_nav_chair_build): outside the source folder, since rosrun skips everything below
# <package>/build/ and would find a second copy of every node anywhere else in the folder.
# Usage: scripts/chair_side.sh [--tests] [BUILD_DIR] [-- CTEST_ARGS...]   --tests: also build and run its tests
#   (ctest -j2 CTEST_ARGS, e.g. -- -R mux)
set -eo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
tests=0; build="${UNI_NAV_CHAIR_BUILD:-/tmp/uni_nav_chair_build}"; ctest_args=()
while [ $# -gt 0 ]; do
  a="$1"; shift
  case "$a" in
    --) ctest_args=("$@"); break ;;
    --tests) tests=1 ;;
    -h|--help) sed -n '2,7p' "$0"; exit 0 ;;
    -*) echo "chair_side.sh: unknown option '$a'" >&2; exit 64 ;;
    *) build="$a" ;;
  esac
done
# Nothing from another workspace: the chair computer has only Debian's ROS in /usr.
unset CMAKE_PREFIX_PATH ROS_PACKAGE_PATH LD_LIBRARY_PATH PYTHONPATH PKG_CONFIG_PATH ROS_MASTER_URI UNI_NAV_BUILD
export PATH="/usr/bin:/bin:/usr/sbin:/sbin:$PATH" ROS_PYTHON_VERSION=3 ROS_HOME="$build/ros_home"
[ -n "${ROS_HOSTNAME:-}${ROS_IP:-}" ] || export ROS_HOSTNAME=localhost
mkdir -p "$build/devel/lib/python3/dist-packages" "$build/devel/lib/pkgconfig" "$ROS_HOME"
cmake -S "$here" -B "$build" -DUNI_NAV_CHAIR_SIDE=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DPYTHON_EXECUTABLE=/usr/bin/python3 -DCATKIN_ENABLE_TESTING=$([ $tests = 1 ] && echo ON || echo OFF) >/dev/null
cmake --build "$build" -j2
if [ $tests = 1 ]; then
  cmake --build "$build" -j2 --target tests
  # shellcheck disable=SC1091
  source "$build/devel/setup.bash"
  cd "$build" && ctest -j2 --output-on-failure "${ctest_args[@]}"
fi
