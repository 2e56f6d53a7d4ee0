#!/usr/bin/env bash
# uni_nav setup: installs every Debian 12 package the project needs (idempotent) and builds the package.
# Usage: scripts/setup.sh [--no-build] [--tests] [--rviz]   (run as root on Debian 12; see README.md)
#   --tests: also what the test suite needs (Node.js + @mcap/core, zstd, check_urdf); --rviz: also rviz
set -eo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build_tests=0; do_build=1; with_rviz=0
for a in "$@"; do
  case "$a" in
    --tests) build_tests=1 ;;
    --no-build) do_build=0 ;;
    --rviz) with_rviz=1 ;;
    -h|--help) sed -n '2,4p' "$0"; exit 0 ;;
    *) echo "setup.sh: unknown option '$a'" >&2; exit 2 ;;
  esac
done

PACKAGES=(
  build-essential cmake pkg-config catkin
  libroscpp-dev ros-message-generation ros-message-runtime rosbash
  python3-rospy python3-roslaunch python3-rostopic python3-rosnode python3-rosservice python3-rosmsg
  ros-std-msgs libstd-msgs-dev python3-std-msgs
  ros-geometry-msgs libgeometry-msgs-dev python3-geometry-msgs
  ros-sensor-msgs libsensor-msgs-dev python3-sensor-msgs
  ros-diagnostic-msgs libdiagnostic-msgs-dev python3-diagnostic-msgs libdiagnostic-updater-dev
  ros-nav-msgs libnav-msgs-dev python3-nav-msgs
  libtf2-ros-dev libtf2-geometry-msgs-dev ros-tf2-msgs libtf2-msgs-dev python3-tf2-msgs python3-tf2-ros
  librosbag-dev python3-rosbag libtopic-tools-dev
  ros-std-srvs libstd-srvs-dev python3-std-srvs libros-rosgraph-msgs-dev ros-rosgraph-msgs
  librostest-dev python3-rostest
  libeigen3-dev libgtest-dev libgmock-dev libbenchmark-dev
  libzstd-dev liblz4-dev zlib1g-dev libprotobuf-dev nlohmann-json3-dev libyaml-cpp-dev libopencv-dev
  libssl-dev libjpeg-dev
  libvisualization-msgs-dev ros-visualization-msgs python3-visualization-msgs
  libtorch-dev python3-torch python3-numpy python3-pil libopenblas0-pthread
  procps
  ros-robot-state-publisher  # the robot model's tf (wheelchair.launch, demo.launch)
  python3-matplotlib         # uni_trial_report's PNG plots
  opencv-data                # uni_anonymize's fallback detectors (Haar cascades in /usr/share/opencv4)
  python3-yaml               # uni_corpus' manifests (also pulled in by rospy)
  libopencv-contrib-dev      # cv::rgbd odometry (trajectory recovery's rgbd backend)
  qrencode                   # phone_receiver prints a QR code of the phone page's URL (~web_port)
)
# rviz (wheelchair.launch / demo.launch / inspect_recording.launch rviz:=true) pulls in Qt and OGRE: on request only.
if [ "$with_rviz" = 1 ]; then PACKAGES+=(rviz); fi

# The MCAP tests compare against an independent implementation (npm @mcap/core): Node.js and npm for the tests.
if [ "$build_tests" = 1 ]; then
  command -v node >/dev/null 2>&1 || PACKAGES+=(nodejs)
  command -v npm >/dev/null 2>&1 || PACKAGES+=(npm)
  PACKAGES+=(zstd)  # the recording round-trip test decompresses chunks itself
  PACKAGES+=(liburdfdom-tools)  # check_urdf, for the robot model test
  PACKAGES+=(python3-skimage)  # a real photograph with a face (skimage/data/astronaut.png) for the anonymizer tests
  PACKAGES+=(slurm-wlm munge)  # uni_corpus_slurm: a real single-node Slurm (slurmctld, slurmd, munged) on localhost
  PACKAGES+=(chromium python3-websocket)  # phone web page test: headless Chromium (fake camera), read via DevTools
fi

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  echo "[setup] installing ${#missing[@]} Debian packages: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  log=/tmp/uni_nav_apt.log
  if ! { apt-get update && apt-get install -y --no-install-recommends "${missing[@]}"; } >"$log" 2>&1; then
    tail -40 "$log" >&2
    echo "[setup] apt-get failed; full log: $log" >&2
    exit 1
  fi
  echo "[setup] installed (log: $log)"
else
  echo "[setup] all ${#PACKAGES[@]} Debian packages present"
fi

if [ "$build_tests" = 1 ]; then
  # Pinned by test/mcap/js/package-lock.json; reinstalled only when the lock file changed.
  js="$here/test/mcap/js"
  if ! cmp -s "$js/package-lock.json" "$js/node_modules/.uni_nav_lock" 2>/dev/null; then
    echo "[setup] npm ci in test/mcap/js (@mcap/core and friends, versions pinned by package-lock.json)"
    if ! (cd "$js" && npm ci --no-audit --no-fund --loglevel=error >/tmp/uni_nav_npm.log 2>&1); then
      tail -30 /tmp/uni_nav_npm.log >&2
      echo "[setup] npm ci failed; full log: /tmp/uni_nav_npm.log" >&2
      exit 1
    fi
    cp "$js/package-lock.json" "$js/node_modules/.uni_nav_lock"
  fi
fi

[ "$do_build" = 1 ] || exit 0
# shellcheck source=scripts/env.sh
source "$here/scripts/env.sh"
# catkin caches the environment of its devel space at configure time (catkin_generated/setup_cached.sh, applied to
# every test): folders that do not exist yet are cached as empty PYTHONPATH / LD_LIBRARY_PATH. Create them first.
mkdir -p "$UNI_NAV_BUILD/devel/lib/python3/dist-packages" "$UNI_NAV_BUILD/devel/lib/pkgconfig"
log="$UNI_NAV_BUILD/build.log"
build() {
  cmake -S "$here" -B "$UNI_NAV_BUILD" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DPYTHON_EXECUTABLE=/usr/bin/python3 -DPython3_EXECUTABLE=/usr/bin/python3 -DCATKIN_ENABLE_TESTING=ON &&
  cmake --build "$UNI_NAV_BUILD" -j2 &&
  if [ "$build_tests" = 1 ]; then cmake --build "$UNI_NAV_BUILD" -j2 --target tests; fi
}
echo "[setup] building in $UNI_NAV_BUILD (-j2; log: $log)"
if ! build >"$log" 2>&1; then
  grep -E "error|Error" -A3 "$log" | head -60 >&2
  echo "[setup] build failed; full log: $log" >&2
  exit 1
fi
grep -E "warning:" "$log" | sort -u | head -20 >&2 || true
echo "[setup] built"
