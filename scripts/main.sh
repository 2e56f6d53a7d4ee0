#!/usr/bin/env bash
# The main job on the embedded default: one closed-loop scenario in simulation (config/scenarios/curb_cut.yaml: the
# wheelchair drives down a curb cut into a crossing), headless, nothing external: sim_chair_node on the synthetic
# street -> sim_camera_node renders what the chair's camera sees and streams it over the phone protocol ->
# phone_receiver_node -> policy_node (a random-initialised ViNT on the rollator's topological map of the route) ->
# waypoint_controller_node -> deadman_mux_node (enable button held by a scripted joystick) -> sim_chair_node.
# Prints what the chair receives once per second, then the summary (frames, policy steps, cycles that moved the
# chair, zeros and why, latency by stage from the camera frame to the chair's pose, where the chair went, terrain
# events) and the trial's outcome in the layout of the paper's Table VI (uni_trial_report on the recorded trial bag).
# Needs a build (scripts/setup.sh). Usage: scripts/main.sh [TIME_LIMIT_S (default 30)] [uni_sim_trials options]
set -eo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
case "${1:-}" in -h|--help) sed -n '2,10p' "$0"; exit 0 ;; esac
limit=30
if [[ "${1:-}" =~ ^[0-9]+([.][0-9]+)?$ ]]; then limit="$1"; shift; fi
# shellcheck source=scripts/env.sh
source "$here/scripts/env.sh"
for f in "$UNI_NAV_BUILD/devel/lib/uni_nav/policy_node" "$UNI_NAV_BUILD/devel/lib/uni_nav/sim_camera_node" \
         "$UNI_NAV_MODELS/vint_random.pt" "${UNI_NAV_SCENARIOS:-/nonexistent}/prepared.yaml"; do
  [ -e "$f" ] || { echo "main.sh: $f missing: not built; run scripts/setup.sh" >&2; exit 1; }
done
out="$ROS_HOME/main_job"
rm -rf "$out"
echo "[main] closed loop in simulation, scenario 'Curb cut (traverse)', time limit ${limit} s after the trial start:"
echo "[main]   sim_chair (street seed 1) -> sim_camera (renders the chair's view, phone protocol) -> phone_receiver ->"
echo "[main]   policy (random-initialised ViNT, rollator topological map) -> waypoint_controller -> deadman_mux"
echo "[main]   (scripted enable button, pressed 1 s after the first waypoints) -> sim_chair"
echo "[main] outputs: $out (trial bag, logs, report/); node logs: $ROS_HOME/log/"
status=0
/usr/bin/python3 "$here/scripts/uni_sim_trials" --scenario curb_cut --trials 1 --time-limit "$limit" --show-monitor --out "$out" \
  "$@" || status=$?
echo
echo "[main] what this shows: the loop closed through the real chain (frames rendered from the chair's pose, policy"
echo "[main] steps, commands, the chair moving and its camera following). The model is random-initialised, so the"
echo "[main] outcome says nothing about driving: following the street, stopping before an uncut curb or a staircase"
echo "[main] and going down this curb cut need a trained model (scripts/export_policy.py --checkpoint vint.pth; then"
echo "[main] scripts/main.sh $limit --model 'ViNT=/path/vint.pt', or uni_sim_trials --trials 4 for the whole Table VI)."
exit "$status"
