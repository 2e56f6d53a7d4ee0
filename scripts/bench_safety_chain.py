#!/usr/bin/env python3
"""Benchmark: CPU use of each node of the motion-safety chain at its default 20 Hz.

Starts its own master and launch/safety_chain.launch with the real joystick_node reading a FIFO (the bench holds the
enable button through it), waypoints at 4 Hz from this script (5 poses, as a policy would), and samples each node's
CPU time (utime + stime from /proc/<pid>/stat) over the run. Reports CPU in % of one core and the cmd_vel rate.

Usage: bench_safety_chain.py [--seconds N] [--repeat K]   (source scripts/env.sh first)
"""
import argparse
import json
import os
import signal
import socket
import statistics
import struct
import subprocess
import sys
import tempfile
import time
import xmlrpc.client

NODES = ["/joystick", "/deadman_mux", "/waypoint_controller"]


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def cpu_seconds(pid):
    with open("/proc/%d/stat" % pid) as f:
        fields = f.read().rsplit(")", 1)[1].split()
    tick = os.sysconf("SC_CLK_TCK")
    return (int(fields[11]) + int(fields[12])) / tick  # utime, stime


def js_event(value, etype, number):
    return struct.pack("<IhBB", 0, value, etype, number)


def run_once(seconds):
    port = free_port()
    os.environ["ROS_MASTER_URI"] = "http://localhost:%d" % port
    tmp = tempfile.mkdtemp(prefix="uni_nav_bench_")
    fifo = os.path.join(tmp, "js0")
    os.mkfifo(fifo)
    launch = subprocess.Popen(["roslaunch", "-p", str(port), "uni_nav", "safety_chain.launch", "joy_device:=" + fifo],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        import rosgraph
        import rosnode
        import rospy
        from geometry_msgs.msg import Pose, Twist
        from uni_nav.msg import Waypoints

        deadline = time.time() + 30
        while True:
            try:
                fd = os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)
                break
            except OSError:
                if time.time() > deadline:
                    raise RuntimeError("joystick_node did not open the FIFO")
                time.sleep(0.05)
        # Init state (11 buttons, 8 axes), then a press of the enable button.
        os.write(fd, b"".join(js_event(0, 0x81, b) for b in range(11)) +
                 b"".join(js_event(0, 0x82, a) for a in range(8)))
        rospy.init_node("bench_safety_chain", anonymous=True, disable_signals=True)
        pub = rospy.Publisher("waypoints", Waypoints, queue_size=1)
        cmds = []
        rospy.Subscriber("cmd_vel", Twist, lambda m: cmds.append((time.monotonic(), m.linear.x)))
        master = rosgraph.Master("/bench")
        pids = {}
        while len(pids) < len(NODES):
            for n in NODES:
                try:
                    api = rosnode.get_api_uri(master, n)
                    if api:
                        pids[n] = xmlrpc.client.ServerProxy(api).getPid("/bench")[2]
                except Exception:  # not up yet
                    pass
            if time.time() > deadline:
                raise RuntimeError("nodes did not come up: have %s" % sorted(pids))
            time.sleep(0.1)

        def waypoints():
            m = Waypoints()
            m.header.stamp = rospy.Time.now()
            m.header.frame_id = "base_link"
            for k in range(1, 6):
                p = Pose()
                p.position.x = 0.28 * 0.25 * k
                p.orientation.w = 1.0
                m.poses.append(p)
            m.track_index, m.distance, m.model = 2, 10.0, "bench"
            return m

        for _ in range(8):  # warm up: the controller must publish before the press can arm the mux
            pub.publish(waypoints())
            time.sleep(0.25)
        os.write(fd, js_event(1, 0x01, 5))
        time.sleep(0.5)
        start_cpu = {n: cpu_seconds(p) for n, p in pids.items()}
        t0 = time.monotonic()
        next_wp = t0
        while time.monotonic() - t0 < seconds:
            pub.publish(waypoints())
            next_wp += 0.25
            time.sleep(max(0.0, next_wp - time.monotonic()))
        wall = time.monotonic() - t0
        usage = {n: 100.0 * (cpu_seconds(p) - start_cpu[n]) / wall for n, p in pids.items()}
        in_window = [v for w, v in cmds if t0 <= w <= t0 + wall]
        moving = sum(1 for v in in_window if v > 0)
        os.close(fd)
        return usage, len(in_window) / wall, moving / max(1, len(in_window))
    finally:
        launch.send_signal(signal.SIGINT)
        try:
            launch.wait(15)
        except subprocess.TimeoutExpired:
            launch.kill()


def main():
    ap = argparse.ArgumentParser(description="CPU use of joystick_node, deadman_mux_node and "
                                             "waypoint_controller_node at 20 Hz")
    ap.add_argument("--seconds", type=float, default=30.0, help="measurement window per run (default 30)")
    ap.add_argument("--repeat", type=int, default=3, help="runs (default 3); the median is reported")
    ap.add_argument("--one", action="store_true", help=argparse.SUPPRESS)  # one run, JSON out (rospy inits once)
    args = ap.parse_args()
    if args.one:
        print(json.dumps(run_once(args.seconds)))
        return 0
    runs = []
    for i in range(args.repeat):
        out = subprocess.run([sys.executable, os.path.abspath(__file__), "--one", "--seconds", str(args.seconds)],
                             check=True, capture_output=True, text=True).stdout
        usage, rate, moving = json.loads(out.strip().splitlines()[-1])
        runs.append(usage)
        print("run %d: %s  cmd_vel %.1f Hz, %.0f%% moving" % (
            i + 1, "  ".join("%s %.2f%%" % (n, u) for n, u in sorted(usage.items())), rate, 100 * moving))
        sys.stdout.flush()
    print("median CPU over %d runs of %.0f s (%% of one core):" % (args.repeat, args.seconds))
    for n in NODES:
        vals = [r[n] for r in runs]
        print("  %-22s median %.2f%%  min %.2f%%  max %.2f%%" % (n, statistics.median(vals), min(vals), max(vals)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
