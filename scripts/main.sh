#!/usr/bin/env bash
# The main job on the embedded default: demo.launch headless for a fixed time -- the synthetic sample recording
# streamed by uni_phone_sim -> phone_receiver_node -> policy_node (a random-initialised ViNT on the recording's
# topological map) -> waypoint_controller_node -> deadman_mux_node (enable button held by a scripted joystick)
# -> sim_chair_node -- printing what the chair receives once per second, then the summary: frames received,
# policy steps and latency, commands forwarded and zeroed and why, camera-frame-to-cmd_vel latency by stage.
# Needs a build (scripts/setup.sh). Usage: scripts/main.sh [SECONDS (default 30)] [roslaunch args of demo.launch]
set -eo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
case "${1:-}" in -h|--help) sed -n '2,7p' "$0"; exit 0 ;; esac
duration=30
if [[ "${1:-}" =~ ^[0-9]+([.][0-9]+)?$ ]]; then duration="$1"; shift; fi
# shellcheck source=scripts/env.sh
source "$here/scripts/env.sh"
for f in "$UNI_NAV_BUILD/devel/lib/uni_nav/policy_node" "$UNI_NAV_MODELS/vint_random.pt" \
         "$UNI_NAV_SAMPLE_TOPOMAP/topomap.yaml"; do
  [ -e "$f" ] || { echo "main.sh: $f missing: not built; run scripts/setup.sh" >&2; exit 1; }
done
# Two free ports (the master's and the phone stream's), so the demo never collides with a running ROS system.
read -r port phone_port < <(/usr/bin/python3 -c '
import socket
socks = [socket.socket() for _ in range(2)]
for s in socks: s.bind(("127.0.0.1", 0))
print(*(s.getsockname()[1] for s in socks))')
export ROS_MASTER_URI="http://localhost:$port"
echo "[main] demo.launch for ${duration} s of cmd_vel: uni_phone_sim -> phone_receiver -> policy (random-initialised" \
     "ViNT) -> waypoint_controller -> deadman_mux (scripted enable button, pressed 1 s after the first waypoints) -> sim_chair"
echo "[main] master :$port, phone port :$phone_port; node logs: $ROS_HOME/log/latest/"
# Show the monitor's table and summary (and any error), not roslaunch's start-up chatter or the nodes' WARN lines
# (each zero's reason is in the table; the full logs are in the folder above).
roslaunch -p "$port" uni_nav demo.launch duration:="$duration" port:="$phone_port" "$@" 2>&1 |
  awk '/REQUIRED process \[chair_monitor/ { next }  # the monitor ends the demo after its summary: not an error
       /t \[s\]/ { on = 1 } /ERROR|FATAL|died/ { print; next }
       on && !/^\s*$|\[ WARN\]|^\.\.\. |process has finished cleanly|log file:|killing on exit|shutting down processing|Initiating shutdown|^=+|^done$|\x1b\[1mdone|uni_phone_sim: done/ { print }'
