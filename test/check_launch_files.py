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
    ("wheelchair.launch", ("side:=chair", "sim_chair:=true")): {"/joystick", "/deadman_mux", "/sim_chair"},
    ("wheelchair.launch", ("side:=chair", "joy_direct:=true")): {"/deadman_mux"},
    ("wheelchair.launch", ("side:=laptop", "model_file:=m.pt")): {"/phone_receiver", "/policy", "/waypoint_controller",
                                                                  "/robot_state_publisher", "/camera_mount"},
    ("safety_chain.launch", ()): {"/joystick", "/waypoint_controller", "/deadman_mux"},
    ("phone_receiver.launch", ()): {"/phone_receiver"},
    ("replay_scenario.launch", ()): {"/player", "/deadman_mux", "/chair_monitor"},
}
UNEXPECTED = {("wheelchair.launch", ("model_file:=m.pt", "rviz:=true", "use_joystick:=false")): {"/joystick"},
              ("inspect_recording.launch", ("model_file:=m.pt", "bag:=x.bag", "rviz:=false")): {"/mcap_replay",
                                                                                              "/rviz"},
              ("demo.launch", ()): {"/joystick", "/rviz", "/phone_sim"},
              ("sim_trial.launch", ("waypoints:=scripted", "supervise:=false", "rviz:=true")): {
                  "/policy", "/sim_trial_supervisor", "/record_trial"},
              ("wheelchair.launch", ("side:=chair", "sim_chair:=true")): {"/policy", "/phone_receiver",
                                                                           "/waypoint_controller", "/camera_mount"},
              ("wheelchair.launch", ("side:=chair", "joy_direct:=true")): {"/joystick"},
              ("wheelchair.launch", ("side:=laptop", "model_file:=m.pt")): {"/deadman_mux", "/joystick"}}

# wheelchair.launch across two computers: args -> {node: (machine, {param: value})} (docs/chair-side.md).
MACHINES = {
    ("chair:=chair.local", "laptop_ns:=/laptop"): {
        "/phone_receiver": ("laptop", {}), "/policy": ("laptop", {}), "/waypoint_controller": ("laptop", {}),
        "/joystick": ("chair", {}),
        "/deadman_mux": ("chair", {"joy_publishers": ["joystick"], "joy_device": "",
                                   "inhibit_topics": ["/laptop/camera/stale", "/laptop/waypoint_controller/stale"]}),
    },
    ("joy_direct:=true", "joy_device:=/dev/input/js1"): {
        "/deadman_mux": ("chair", {"joy_publishers": [], "joy_device": "/dev/input/js1",
                                   "inhibit_topics": ["camera/stale", "waypoint_controller/stale"]}),
    },
    ("use_joystick:=false",): {"/deadman_mux": ("chair", {"joy_publishers": [], "joy_device": ""})},
}


def check_machines(launch_dir, failures):
    """The <machine> of every node of wheelchair.launch's halves, and the mux's Joy trust, as roslaunch resolves them."""
    import roslaunch.config
    import roslaunch.xmlloader
    for args, want in MACHINES.items():
        cfg = roslaunch.config.ROSLaunchConfig()
        roslaunch.xmlloader.XmlLoader().load(os.path.join(launch_dir, "wheelchair.launch"), cfg,
                                             argv=["check"] + ["model_file:=m.pt"] + list(args), verbose=False)
        nodes = {n.namespace + n.name: n for n in cfg.nodes}
        for node, (machine, params) in want.items():
            if node not in nodes:
                failures.append("wheelchair.launch %s: no %s" % (" ".join(args), node))
                continue
            if nodes[node].machine_name != machine:
                failures.append("wheelchair.launch %s: %s runs on %r, not %r" % (" ".join(args), node,
                                                                                nodes[node].machine_name, machine))
            for key, value in params.items():
                got = cfg.params.get(node + "/" + key)
                if got is None or got.value != value:
                    failures.append("wheelchair.launch %s: %s/%s is %r, not %r" % (
                        " ".join(args), node, key, got.value if got else None, value))
        if "chair:=chair.local" in args and cfg.machines.get("chair") is not None and \
                cfg.machines["chair"].address != "chair.local":
            failures.append("wheelchair.launch: the chair machine's address is %r" % cfg.machines["chair"].address)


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
    check_machines(launch_dir, failures)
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
