#!/usr/bin/env python3
"""Release-to-zero time of deadman_mux_node: from publishing the Joy that releases the enable button to receiving the
first zero cmd_vel, while the mux forwards a 20 Hz policy command.

Usage: bench_release_to_zero.py [--mux PATH]... [--trials N] [--rounds R] [--seed S]
Each --mux (default: the devel space's deadman_mux_node; give several, e.g. an older build, to compare them in one
run) runs against its own master on a free port, with config/deadman_mux.yaml's defaults; the binaries take turns
(--rounds) so that they see the same machine load. Per trial: release, press,
wait until cmd_vel moves, then wait a random 0-100 ms (so the release falls at a uniformly random phase of the mux's
50 ms cycle) and release. Both ends use TCP_NODELAY. Prints median, p90 and max per binary (uni_nav_stats.percentile,
the project's one percentile definition) and the ratio of medians to the first binary."""
import argparse
import os
import random
import signal
import socket
import subprocess
import sys
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from uni_nav_stats import percentile  # noqa: E402


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def default_mux():
    import roslib.packages
    found = roslib.packages.find_node("uni_nav", "deadman_mux_node")
    if not found:
        sys.exit("bench_release_to_zero: deadman_mux_node not found (source the devel space)")
    return found[0]


def run_one(mux, trials, rng):
    """Release-to-zero latencies (s) of one mux binary, on its own master."""
    port = free_port()
    env = dict(os.environ, ROS_MASTER_URI="http://localhost:%d" % port)
    core = subprocess.Popen(["roscore", "-p", str(port)], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    node = None
    try:
        import rosgraph
        os.environ["ROS_MASTER_URI"] = env["ROS_MASTER_URI"]
        master = rosgraph.Master("/bench_release_to_zero")
        deadline = time.monotonic() + 30
        while True:
            try:
                master.getPid()
                break
            except Exception:  # noqa: BLE001 (not up yet)
                if time.monotonic() > deadline:
                    raise RuntimeError("roscore did not start")
                time.sleep(0.1)
        # Its own build's libraries first (a binary of another build must not load this one's uni_nav libraries).
        lib = os.path.dirname(os.path.dirname(os.path.abspath(mux)))
        node_env = dict(env, LD_LIBRARY_PATH=lib + os.pathsep + env.get("LD_LIBRARY_PATH", ""))
        node = subprocess.Popen([mux, "__name:=deadman_mux"], env=node_env, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True)
        import rospy
        from geometry_msgs.msg import Twist
        from sensor_msgs.msg import Joy
        rospy.init_node("bench_release_to_zero", anonymous=True, disable_signals=True)
        lock = threading.Lock()
        cmds = []

        def on_cmd(m):
            with lock:
                cmds.append((time.monotonic(), m.linear.x != 0.0 or m.angular.z != 0.0))
        rospy.Subscriber("cmd_vel", Twist, on_cmd, queue_size=100, tcp_nodelay=True)
        joy_pub = rospy.Publisher("joy", Joy, queue_size=10, tcp_nodelay=True)
        pol_pub = rospy.Publisher("cmd_vel_policy", Twist, queue_size=1, tcp_nodelay=True)
        held = [False]
        stop = [False]

        def joy_msg():
            m = Joy(axes=[0.0] * 8, buttons=[0] * 11)
            m.header.stamp = rospy.Time.now()
            m.buttons[5] = 1 if held[0] else 0
            return m

        def feed():
            cmd = Twist()
            cmd.linear.x, cmd.angular.z = 0.2, 0.05
            while not stop[0]:
                pol_pub.publish(cmd)
                with lock:
                    joy_pub.publish(joy_msg())
                time.sleep(0.05)
        threading.Thread(target=feed, daemon=True).start()

        def wait(pred, timeout):
            end = time.monotonic() + timeout
            while time.monotonic() < end:
                if pred():
                    return True
                time.sleep(0.002)
            return False
        if not wait(lambda: len(cmds) > 10 and joy_pub.get_num_connections() > 0, 30.0):
            raise RuntimeError("the mux does not publish cmd_vel")
        out = []
        for _ in range(trials):
            with lock:
                held[0] = False
                joy_pub.publish(joy_msg())
            time.sleep(0.3)
            t = time.monotonic()
            with lock:
                held[0] = True
                joy_pub.publish(joy_msg())
            if not wait(lambda: any(w > t and mv for w, mv in list(cmds)), 3.0):
                raise RuntimeError("the mux did not arm")
            time.sleep(0.5 + rng.uniform(0.0, 0.1))
            with lock:
                held[0] = False
                t_rel = time.monotonic()
                joy_pub.publish(joy_msg())
            if not wait(lambda: any(w > t_rel and not mv for w, mv in list(cmds)), 2.0):
                raise RuntimeError("no zero after the release")
            z = next(w for w, mv in list(cmds) if w > t_rel and not mv)
            out.append(z - t_rel)
        stop[0] = True
        return out
    finally:
        for p in (node, core):
            if p and p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    os.killpg(p.pid, signal.SIGKILL)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mux", action="append", help="deadman_mux_node binary (repeatable)")
    ap.add_argument("--trials", type=int, default=40)
    ap.add_argument("--rounds", type=int, default=4,
                    help="the binaries take turns, trials/rounds each per round, so that they see the same load")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--one", help=argparse.SUPPRESS)  # internal: measure one binary, print the latencies
    a = ap.parse_args()
    if a.one:
        lat = run_one(a.one, a.trials, random.Random(a.seed))
        print(" ".join("%.6f" % x for x in lat))
        return 0
    muxes = a.mux or [default_mux()]
    results = [(m, []) for m in muxes]
    per_round = max(1, a.trials // max(1, a.rounds))
    for r in range(max(1, a.rounds)):
        for m, lat in results:  # one process each (rospy initialises once per process)
            p = subprocess.run([sys.executable, os.path.abspath(__file__), "--one", m, "--trials", str(per_round),
                                "--seed", str(a.seed + r)], capture_output=True, text=True)
            if p.returncode != 0:
                sys.exit("bench_release_to_zero: %s failed:\n%s" % (m, p.stderr[-2000:]))
            lat.extend(float(x) for x in p.stdout.split())
    base = percentile(results[0][1], 0.5)
    print("release -> first zero cmd_vel received, %d trials each in %d rounds (ms):" % (
        len(results[0][1]), max(1, a.rounds)))
    for m, lat in results:
        med = percentile(lat, 0.5)
        print("  %-60s median %6.2f  p90 %6.2f  max %6.2f  min %6.2f  (median x%.2f)" % (
            m, med * 1e3, percentile(lat, 0.9) * 1e3, max(lat) * 1e3, min(lat) * 1e3, med / base))
    return 0


if __name__ == "__main__":
    sys.exit(main())
