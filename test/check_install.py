#!/usr/bin/env python3
"""`make install` into a fresh prefix gives a working install: nodes, tools, scripts, launch and config files, the
messages and the env hook, used from the install space alone (no devel space, no source folder in the environment).

Usage: check_install.py BUILD_DIR [chair]   (chair: a chair-side build, which has no tools: the node checks only)
Installs BUILD_DIR into a temporary folder D outside the source folder (rosrun would see one below the package) with
`DESTDIR=D cmake --install BUILD_DIR` (catkin installs setup.bash & co. to the configured CMAKE_INSTALL_PREFIX as an
absolute path, which --prefix does not move; DESTDIR does, and every file must land below D), so the install space is
P = D/CMAKE_INSTALL_PREFIX. Then in a clean environment that sources only P/setup.bash (relocatable: it finds itself):
  - rospack finds uni_nav in P/share, catkin_find its executables in P/lib/uni_nav;
  - the tools run: `rosrun uni_nav uni_mcap --help`, `uni_mcap info` of the installed sample recording (through the
    env hook's UNI_NAV_SAMPLE_RECORDING) when it was built, `uni_trial_report --help` (its module beside it);
  - a node runs: `roslaunch uni_nav safety_chain.launch use_joystick:=false` from the install (its launch file, its
    config files) against a master on a free port: deadman_mux/state and cmd_vel arrive, read by a Python node that
    imports the installed uni_nav.msg; scripted_joystick.py (its uni_nav_params module beside it) publishes joy;
  - catkin_package() exports every installed library; every installed ELF file resolves all its libraries (ldd: no
    "not found").
The prefix is removed afterwards."""
import os
import shutil
import socket
import subprocess
import sys
import tempfile

FAILURES = []


def check(cond, what):
    if not cond:
        FAILURES.append(what)
        print("FAIL:", what, flush=True)
    return cond


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def clean_env(prefix, port):
    env = {"PATH": "/usr/bin:/bin:/usr/sbin:/sbin", "HOME": os.environ.get("HOME", "/root"), "LANG": "C.UTF-8",
           "ROS_HOME": os.path.join(prefix, "ros_home"), "ROS_HOSTNAME": "localhost", "ROS_PYTHON_VERSION": "3",
           "ROS_MASTER_URI": "http://localhost:%d" % port}
    return env


def sh(prefix, env, script, timeout=120):
    """Runs a bash script after sourcing only the install space."""
    return subprocess.run(["bash", "-c", "source %s/setup.bash && %s" % (prefix, script)], env=env,
                          capture_output=True, text=True, timeout=timeout)


LISTENER = r'''
import sys, time, rospy
from geometry_msgs.msg import Twist
from sensor_msgs.msg import Joy
from uni_nav.msg import MuxState
import uni_nav.msg
got = {"state": 0, "cmd": 0, "joy": 0}
rospy.init_node("check_install_listener")
rospy.Subscriber("/deadman_mux/state", MuxState, lambda m: got.__setitem__("state", got["state"] + 1))
rospy.Subscriber("/cmd_vel", Twist, lambda m: got.__setitem__("cmd", got["cmd"] + 1))
rospy.Subscriber("/joy", Joy, lambda m: got.__setitem__("joy", got["joy"] + 1))
end = time.time() + 60
while time.time() < end and not (got["state"] > 10 and got["cmd"] > 10 and got["joy"] > 10):
    time.sleep(0.1)
print("received", got, "uni_nav.msg from", uni_nav.msg.__file__)
sys.exit(0 if got["state"] > 10 and got["cmd"] > 10 and got["joy"] > 10 else 1)
'''


def main():
    build = os.path.abspath(sys.argv[1])
    chair = len(sys.argv) > 2 and sys.argv[2] == "chair"
    destdir = tempfile.mkdtemp(prefix="uni_nav_install_")
    procs = []
    try:
        cache = open(os.path.join(build, "CMakeCache.txt")).read()
        configured = next(line.split("=", 1)[1] for line in cache.splitlines()
                          if line.startswith("CMAKE_INSTALL_PREFIX:"))
        prefix = os.path.join(destdir, configured.lstrip("/"))
        r = subprocess.run(["cmake", "--install", build], env=dict(os.environ, DESTDIR=destdir), capture_output=True,
                           text=True, timeout=600)
        if not check(r.returncode == 0, "cmake --install failed:\n" + r.stderr[-3000:]):
            return 1
        # The manifest names catkin's absolute destinations without DESTDIR: each file must be below D all the same.
        outside = [f for f in open(os.path.join(build, "install_manifest.txt")).read().split()
                   if not f.startswith(destdir + "/") and not os.path.lexists(destdir + f)]
        check(not outside, "installed outside DESTDIR: %s" % outside[:5])
        port = free_port()
        env = clean_env(prefix, port)
        r = sh(prefix, env, "rospack find uni_nav && catkin_find --libexec uni_nav && echo $UNI_NAV_SAMPLE_RECORDING")
        lines = r.stdout.split()
        check(r.returncode == 0 and lines[:2] == [os.path.join(prefix, "share", "uni_nav"),
                                                  os.path.join(prefix, "lib", "uni_nav")],
              "the install space is not what rospack / catkin_find see: %r %s" % (lines, r.stderr[-500:]))
        if not chair:
            r = sh(prefix, env, "rosrun --prefix echo uni_nav uni_mcap </dev/null; rosrun uni_nav uni_mcap --help")
            check(r.returncode == 0 and r.stdout.startswith(os.path.join(prefix, "lib", "uni_nav", "uni_mcap")) and
                  "usage" in r.stdout, "uni_mcap from the install: %s%s" % (r.stdout[-500:], r.stderr[-500:]))
            sample = os.path.join(prefix, "share", "uni_nav", "recordings", "sample.mcap")
            if os.path.exists(sample):
                r = sh(prefix, env, 'rosrun uni_nav uni_mcap info "$UNI_NAV_SAMPLE_RECORDING"')
                check(r.returncode == 0 and "/camera/rgb/compressed" in r.stdout,
                      "uni_mcap info of the installed sample: %s%s" % (r.stdout[-500:], r.stderr[-500:]))
            r = sh(prefix, env, "rosrun uni_nav uni_trial_report --help")
            check(r.returncode == 0 and "usage" in r.stdout.lower(),
                  "uni_trial_report --help from the install: %s" % r.stderr[-800:])

        # A node (and a Python node) from the install, with the installed launch and config files.
        log = open(os.path.join(prefix, "launch.log"), "w")
        procs.append(subprocess.Popen(["bash", "-c", "source %s/setup.bash && exec roslaunch -p %d uni_nav "
                                       "safety_chain.launch use_joystick:=false" % (prefix, port)],
                                      env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True))
        procs.append(subprocess.Popen(["bash", "-c", "source %s/setup.bash && sleep 3 && exec rosrun uni_nav "
                                       "scripted_joystick.py" % prefix], env=env, stdout=log,
                                      stderr=subprocess.STDOUT, start_new_session=True))
        r = sh(prefix, env, "sleep 2 && exec /usr/bin/python3 -c '%s'" % LISTENER.replace("'", "'\"'\"'"), timeout=120)
        check(r.returncode == 0 and prefix in r.stdout,
              "safety_chain.launch from the install: %s%s\n%s" % (r.stdout[-800:], r.stderr[-800:],
                                                                 open(log.name).read()[-2000:]))
        # catkin_package() exports every installed library (uni_navConfig.cmake's `libraries`).
        import re
        config = open(os.path.join(prefix, "share", "uni_nav", "cmake", "uni_navConfig.cmake")).read()
        m = re.search(r'set\(libraries "([^"]*)"\)', config)
        exported = set(m.group(1).split(";")) if m else set()
        installed = {f[3:-3] for f in os.listdir(os.path.join(prefix, "lib")) if f.startswith("libuni_nav")
                     and f.endswith(".so")}
        check(installed and installed <= exported, "installed libraries not exported by catkin_package(): %s" % sorted(
            installed - exported))
        # Every installed ELF resolves its libraries with the install space's environment.
        missing = []
        for root, _, files in os.walk(prefix):
            for f in files:
                p = os.path.join(root, f)
                with open(p, "rb") as fh:
                    if fh.read(4) != b"\x7fELF":
                        continue
                r = sh(prefix, env, "ldd %s" % p)
                if "not found" in r.stdout:
                    missing.append("%s: %s" % (os.path.relpath(p, prefix), [line.strip() for line in r.stdout.splitlines()
                                                                           if "not found" in line]))
        check(not missing, "unresolved libraries: %s" % missing)
        print("check_install: installed into %s; %d failures" % (prefix, len(FAILURES)))
        return 1 if FAILURES else 0
    finally:
        for p in procs:
            if p.poll() is None:
                try:
                    os.killpg(p.pid, 2)
                    p.wait(15)
                except Exception:  # noqa: BLE001
                    os.killpg(p.pid, 9)
        shutil.rmtree(destdir, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
