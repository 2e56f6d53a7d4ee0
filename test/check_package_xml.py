#!/usr/bin/env python3
"""package.xml declares what scripts/setup.sh installs: every Debian package of setup.sh's PACKAGES (and of its
--tests additions) maps to a rosdep key below, and that key is a dependency in package.xml; every key of package.xml
without a rosdep key of its own is in rosdep/uni_nav.yaml. A Debian package added to setup.sh without a key here (and
in package.xml) fails. The package.xml parses and validates with catkin_pkg, for the full and the chair-side build.
Usage: check_package_xml.py SOURCE_DIR"""
import os
import re
import sys

from catkin_pkg.package import parse_package
import yaml

# Debian package (setup.sh) -> rosdep key (package.xml), or None with the reason it is not a dependency.
KEYS = {
    "build-essential": None, "cmake": None, "pkg-config": None,  # what catkin itself needs
    "catkin": "catkin",
    "libroscpp-dev": "roscpp", "ros-message-generation": "message_generation",
    "ros-message-runtime": "message_runtime", "rosbash": "rosbash",
    "python3-rospy": "rospy", "python3-roslaunch": "roslaunch", "python3-rostopic": "rostopic",
    "python3-rosnode": "rosnode", "python3-rosservice": "rosservice", "python3-rosmsg": "rosmsg",
    "ros-std-msgs": "std_msgs", "libstd-msgs-dev": "std_msgs", "python3-std-msgs": "std_msgs",
    "ros-geometry-msgs": "geometry_msgs", "libgeometry-msgs-dev": "geometry_msgs",
    "python3-geometry-msgs": "geometry_msgs",
    "ros-sensor-msgs": "sensor_msgs", "libsensor-msgs-dev": "sensor_msgs", "python3-sensor-msgs": "sensor_msgs",
    "ros-diagnostic-msgs": "diagnostic_msgs", "libdiagnostic-msgs-dev": "diagnostic_msgs",
    "python3-diagnostic-msgs": "diagnostic_msgs", "libdiagnostic-updater-dev": "diagnostic_updater",
    "ros-nav-msgs": "nav_msgs", "libnav-msgs-dev": "nav_msgs", "python3-nav-msgs": "nav_msgs",
    "libtf2-ros-dev": "tf2_ros", "python3-tf2-ros": "tf2_ros", "libtf2-geometry-msgs-dev": "tf2_geometry_msgs",
    "ros-tf2-msgs": "tf2_msgs", "libtf2-msgs-dev": "tf2_msgs", "python3-tf2-msgs": "tf2_msgs",
    "librosbag-dev": "rosbag", "python3-rosbag": "rosbag", "libtopic-tools-dev": "topic_tools",
    "ros-std-srvs": "std_srvs", "libstd-srvs-dev": "std_srvs", "python3-std-srvs": "std_srvs",
    "libros-rosgraph-msgs-dev": "rosgraph_msgs", "ros-rosgraph-msgs": "rosgraph_msgs",
    "librostest-dev": "rostest", "python3-rostest": "rostest",
    "libeigen3-dev": "eigen", "libgtest-dev": "gtest",
    "libgmock-dev": None, "libbenchmark-dev": None,  # installed, but nothing in the build uses them
    "libzstd-dev": "libzstd-dev", "liblz4-dev": "liblz4-dev", "zlib1g-dev": "zlib",
    "libprotobuf-dev": "protobuf-dev", "nlohmann-json3-dev": "nlohmann-json-dev", "libyaml-cpp-dev": "yaml-cpp",
    "libopencv-dev": "libopencv-dev", "libssl-dev": "libssl-dev", "libjpeg-dev": "libjpeg",
    "libvisualization-msgs-dev": "visualization_msgs", "ros-visualization-msgs": "visualization_msgs",
    "python3-visualization-msgs": "visualization_msgs",
    "libtorch-dev": "libtorch-dev", "python3-torch": "python3-torch", "python3-numpy": "python3-numpy",
    "python3-pil": "python3-pil", "libopenblas0-pthread": "libopenblas-dev", "procps": "procps",
    "ros-robot-state-publisher": "robot_state_publisher", "python3-matplotlib": "python3-matplotlib",
    "libopencv-contrib-dev": "libopencv-contrib-dev",  # cv::rgbd (trajectory recovery)
    # --tests
    "opencv-data": "opencv-data",
    "nodejs": "nodejs", "npm": "npm", "liburdfdom-tools": "liburdfdom-tools", "python3-skimage": "python3-skimage",
    "python3-yaml": "python3-yaml",  # uni_corpus' manifests (also a test_depend)
    "slurm-wlm": "slurm-wlm", "munge": "munge",  # uni_corpus_slurm: a single-node Slurm on localhost
    "chromium": "chromium", "python3-websocket": "python3-websocket",  # phone_browser: headless Chromium, DevTools
    "qrencode": "qrencode",  # phone_receiver ~web_port: the page's URL as a QR code
    "zstd": None,  # the zstd CLI: no rosdep key for Debian (a comment in package.xml says so)
    # --rviz
    "rviz": None,  # optional (setup.sh --rviz, launch args rviz:=true)
}
NO_ROSDEP_KEY = {"libtorch-dev", "opencv-data", "libopencv-contrib-dev", "slurm-wlm", "munge", "chromium",
                 "python3-websocket", "qrencode"}  # keys in rosdep/uni_nav.yaml


def setup_packages(text):
    """The Debian package names setup.sh may install: its PACKAGES array and every PACKAGES+=(...)."""
    names = []
    m = re.search(r"^PACKAGES=\((.*?)^\)", text, re.S | re.M)
    blocks = [m.group(1)] if m else []
    blocks += re.findall(r"PACKAGES\+=\(([^)]*)\)", text)
    for b in blocks:
        for line in b.splitlines():
            names += line.split("#")[0].split()
    return names


def main():
    src = sys.argv[1]
    problems = []
    names = setup_packages(open(os.path.join(src, "scripts", "setup.sh")).read())
    if len(names) < 40:
        problems.append("read only %d packages from setup.sh" % len(names))
    deps = {}
    for chair in ("", "1"):
        env = dict(os.environ, UNI_NAV_CHAIR_SIDE=chair)
        pkg = parse_package(os.path.join(src, "package.xml"))
        pkg.evaluate_conditions(env)
        pkg.validate()
        deps[chair] = {d.name for d in pkg.buildtool_depends + pkg.build_depends + pkg.exec_depends +
                       pkg.test_depends + pkg.build_export_depends if d.evaluated_condition}
    for n in names:
        if n not in KEYS:
            problems.append("setup.sh installs %s: which rosdep key? (add it here and to package.xml)" % n)
        elif KEYS[n] and KEYS[n] not in deps[""]:
            problems.append("setup.sh installs %s, but package.xml does not declare %s" % (n, KEYS[n]))
    for chair_only in ("roscpp", "diagnostic_updater", "tf2_ros", "message_runtime"):
        if chair_only not in deps["1"]:
            problems.append("the chair-side dependencies lack %s" % chair_only)
    for laptop in ("libtorch-dev", "libopencv-dev", "libssl-dev", "protobuf-dev"):
        if laptop in deps["1"]:
            problems.append("%s is a dependency of the chair-side build (UNI_NAV_CHAIR_SIDE=1)" % laptop)
    local = yaml.safe_load(open(os.path.join(src, "rosdep", "uni_nav.yaml")))
    for k in NO_ROSDEP_KEY:
        if k not in local or "debian" not in local[k]:
            problems.append("rosdep/uni_nav.yaml does not map %s" % k)
    print("check_package_xml: %d setup.sh packages, %d package.xml keys (%d chair-side)" % (
        len(names), len(deps[""]), len(deps["1"])))
    for p in problems:
        print("  " + p)
    sys.exit(1 if problems else 0)


if __name__ == "__main__":
    main()
