#!/usr/bin/env bash
# The whole test suite: unit tests (GoogleTest, incl. the 10^5-sequence property test of the mux), the bag
# reproducibility check and the rostests (real nodes, bags replayed with rosbag play, the joystick driver on a FIFO).
# Needs a build with tests (scripts/setup.sh --tests). Measured latencies go to $UNI_NAV_MEASUREMENTS
# (default: catkin_build/measurements.jsonl) and are summarised before ctest's final summary line.
set -eo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
case "${1:-}" in -h|--help) sed -n '2,5p' "$0"; exit 0 ;; esac
# shellcheck source=scripts/env.sh
source "$here/scripts/env.sh"
export UNI_NAV_MEASUREMENTS="${UNI_NAV_MEASUREMENTS:-$UNI_NAV_BUILD/measurements.jsonl}"
rm -f "$UNI_NAV_MEASUREMENTS"
cd "$UNI_NAV_BUILD"
set +e
ctest --output-on-failure -j2 "$@" > ctest.log 2>&1
rc=$?
set -e
# ctest's own output, with the measurement summary inserted before its final summary block.
sed -n '/tests passed, /q;p' ctest.log
/usr/bin/python3 "$here/scripts/summarize_measurements.py" "$UNI_NAV_MEASUREMENTS" || true
sed -n '/tests passed, /,$p' ctest.log
exit $rc
