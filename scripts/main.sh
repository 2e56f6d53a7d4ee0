#!/usr/bin/env bash
# The main job on the embedded default: replay the recorded demo scenario (test/data/demo.bag: Joy + policy
# waypoints) through the real waypoint controller and deadman mux, and print what the chair would have received,
# once per second, then a summary. Needs a build (scripts/setup.sh). Extra arguments go to roslaunch
# (e.g. bag:=/path/to.bag rate:=2.0 controller_mode:=reference).
set -eo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
case "${1:-}" in -h|--help) sed -n '2,6p' "$0"; exit 0 ;; esac
# shellcheck source=scripts/env.sh
source "$here/scripts/env.sh"
[ -x "$UNI_NAV_BUILD/devel/lib/uni_nav/deadman_mux_node" ] || { echo "main.sh: not built; run scripts/setup.sh" >&2; exit 1; }
port=$(/usr/bin/python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
export ROS_MASTER_URI="http://localhost:$port"
echo "[main] replaying the recorded scenario through waypoint_controller_node and deadman_mux_node (master :$port)"
echo "[main] node logs: $ROS_HOME/log/latest/"
# Show the monitor's table and summary (and any error), not roslaunch's own start-up chatter.
roslaunch -p "$port" uni_nav replay_scenario.launch "$@" 2>&1 |
  awk '/t \[s\]/ { on = 1 } /ERROR|FATAL|died/ && !/REQUIRED process \[player/ { print; next }
       on && !/^\s*$|^\.\.\. |process has finished cleanly|log file:|killing on exit|shutting down processing|Initiating shutdown|^=+|\[player-[0-9]+\]|^done$|\x1b\[1mdone/ { print }'
