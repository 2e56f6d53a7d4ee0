#!/usr/bin/env python3
"""Every launch file parses with its defaults (roslaunch --nodes resolves $(find), $(optenv), $(eval), includes) and
starts the nodes its documentation promises; every arg has a doc or a default; the rviz configs are valid YAML
whose displays have a class. Usage: check_launch_files.py PACKAGE_DIR"""
import os
import subprocess
import sys
import xml.etree.ElementTree as ET

import yaml

EXPECTED = {  # launch file, extra args -> nodes that must be in it
    ("wheelchair.launch", ("model_file:=m.pt",)): {"/phone_receiver", "/policy", "/waypoint_controller",
                                                   "/deadman_mux", "/joystick", "/robot_state_publisher",
                                                   "/camera_mount"},
    ("wheelchair.launch", ("model_file:=m.pt", "rviz:=true", "use_joystick:=false")): {"/rviz", "/chain_viz"},
    ("demo.launch", ()): {"/sim_camera", "/phone_receiver", "/policy", "/waypoint_controller", "/deadman_mux",
                          "/scripted_joystick", "/sim_chair", "/chair_monitor", "/robot_state_publisher",
                          "/sim_trial_supervisor"},
    ("sim_trial.launch", ("record:=true",)): {"/sim_camera", "/phone_receiver", "/policy", "/waypoint_controller",
                                               "/deadman_mux", "/scripted_joystick", "/sim_chair", "/chair_monitor",
                                               "/camera_mount", "/sim_trial_supervisor", "/record_trial"},
    ("sim_trial.launch", ("waypoints:=scripted", "supervise:=false", "rviz:=true")): {"/scripted_waypoints",
                                                                                      "/rviz", "/chain_viz"},
    ("inspect_recording.launch", ()): {"/mcap_replay", "/rviz"},
    ("inspect_recording.launch", ("model_file:=m.pt", "bag:=x.bag", "rviz:=false")): {"/player", "/policy"},
    ("record_trial.launch", ()): {"/record_trial"},
    ("safety_chain.launch", ()): {"/joystick", "/waypoint_controller", "/deadman_mux"},
    ("phone_receiver.launch", ()): {"/phone_receiver"},
    ("replay_scenario.launch", ()): {"/player", "/deadman_mux", "/chair_monitor"},
}
UNEXPECTED = {("wheelchair.launch", ("model_file:=m.pt", "rviz:=true", "use_joystick:=false")): {"/joystick"},
              ("inspect_recording.launch", ("model_file:=m.pt", "bag:=x.bag", "rviz:=false")): {"/mcap_replay",
                                                                                              "/rviz"},
              ("demo.launch", ()): {"/joystick", "/rviz", "/phone_sim"},
              ("sim_trial.launch", ("waypoints:=scripted", "supervise:=false", "rviz:=true")): {
                  "/policy", "/sim_trial_supervisor", "/record_trial"}}


def main():
    pkg = sys.argv[1]
    failures = []
    launch_dir = os.path.join(pkg, "launch")
    covered = set()
    for (name, args), want in EXPECTED.items():
        covered.add(name)
        r = subprocess.run(["roslaunch", "--nodes", os.path.join(launch_dir, name), *args], capture_output=True,
                           text=True, timeout=60)
        nodes = set(r.stdout.split())
        if r.returncode != 0:
            failures.append("%s %s: roslaunch --nodes failed: %s" % (name, " ".join(args), r.stderr.strip()[-500:]))
            continue
        if not want <= nodes:
            failures.append("%s %s: missing nodes %s (got %s)" % (name, " ".join(args), sorted(want - nodes),
                                                                   sorted(nodes)))
        bad = UNEXPECTED.get((name, args), set()) & nodes
        if bad:
            failures.append("%s %s: nodes that must not start: %s" % (name, " ".join(args), sorted(bad)))
    for name in sorted(os.listdir(launch_dir)):
        if not name.endswith(".launch"):
            continue
        if name not in covered:
            failures.append("%s: not covered by this test" % name)
        root = ET.parse(os.path.join(launch_dir, name)).getroot()
        for arg in root.findall("arg"):
            if "value" not in arg.attrib and "doc" not in arg.attrib and "default" not in arg.attrib:
                failures.append("%s: arg %s has neither a default nor a doc" % (name, arg.get("name")))
    for name in sorted(os.listdir(os.path.join(pkg, "rviz"))):
        with open(os.path.join(pkg, "rviz", name)) as f:
            cfg = yaml.safe_load(f)
        displays = cfg["Visualization Manager"]["Displays"]
        if not displays or any(not str(d.get("Class", "")).startswith("rviz/") for d in displays):
            failures.append("rviz/%s: a display without an rviz/ class" % name)
        if not cfg["Visualization Manager"]["Global Options"].get("Fixed Frame"):
            failures.append("rviz/%s: no fixed frame" % name)
    for f in failures:
        print("FAIL:", f)
    print("%d launch configurations, %d rviz configs checked; %d failures" % (
        len(EXPECTED), len(os.listdir(os.path.join(pkg, "rviz"))), len(failures)))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
