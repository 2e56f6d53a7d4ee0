#!/usr/bin/env python3
"""`rosrun uni_nav NAME` finds exactly one executable, the devel space's, for every node, tool and script.

Usage: check_rosrun.py SOURCE_DIR DEVEL_LIB_DIR [chair]   (run through devel/env.sh: rosrun must see the devel space)
NAMEs: every executable file in DEVEL_LIB_DIR except the unit-test binaries, and every `pkg="uni_nav" type="..."`
of launch/*.launch and test/rostest/*.test (chair: a chair-side build, which does not build the laptop's nodes: only
those of them it built). rosrun runs with `--prefix echo` (it prints the path it would run) and
stdin closed (a non-unique name makes it print a numbered list and wait for a choice)."""
import concurrent.futures
import glob
import os
import re
import subprocess
import sys


def launch_types(source):
    types = set()
    for path in glob.glob(os.path.join(source, "launch", "*.launch")) + glob.glob(
            os.path.join(source, "test", "rostest", "*.test")):
        text = open(path).read()
        for node in re.finditer(r"<node\b[^>]*>", text, re.S):
            tag = node.group(0)
            pkg = re.search(r'\bpkg="([^"]+)"', tag)
            typ = re.search(r'\btype="([^"]+)"', tag)
            if pkg and typ and pkg.group(1) == "uni_nav":
                types.add(typ.group(1))
    return types


def main():
    source, devel_lib = os.path.realpath(sys.argv[1]), os.path.realpath(sys.argv[2])
    programs = {n for n in os.listdir(devel_lib)
                if os.path.isfile(os.path.join(devel_lib, n)) and os.access(os.path.join(devel_lib, n), os.X_OK)
                and not re.search(r"_test(_asan)?$", n)}
    chair = len(sys.argv) > 3 and sys.argv[3] == "chair"
    names = programs | (launch_types(source) & programs if chair else launch_types(source))
    # The names users start: if one of them is missing from the devel space, the listing above is wrong.
    for required in ("joystick_node", "deadman_mux_node", "waypoint_controller_node", "chair_monitor_node"):
        if required not in programs:
            sys.exit("check_rosrun: %s is not in %s" % (required, devel_lib))
    def lookup(name):
        p = subprocess.run(["rosrun", "--prefix", "echo", "uni_nav", name], stdin=subprocess.DEVNULL,
                           capture_output=True, text=True, timeout=120)
        out = p.stdout.strip().splitlines()
        expected = os.path.join(devel_lib, name)
        if p.returncode != 0 or len(out) != 1 or os.path.realpath(out[0]) != expected:
            return "rosrun uni_nav %s: exit %d, printed %r (expected exactly %s)%s" % (
                name, p.returncode, out, expected, ("; " + p.stderr.strip()) if p.stderr.strip() else "")
        return None

    # A few at a time: each rosrun mostly waits (rospack, catkin_find, find over the package folder).
    with concurrent.futures.ThreadPoolExecutor(max_workers=4) as pool:
        failures = [f for f in pool.map(lookup, sorted(names)) if f]
    print("check_rosrun: %d names, %d failures" % (len(names), len(failures)))
    for f in failures:
        print("  " + f)
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
