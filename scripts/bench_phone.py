#!/usr/bin/env python3
"""Phone receiver benchmark: receive-to-publish latency (p50/p99) and CPU use of phone_receiver_node at 30 fps
1280x720 (the sample recording streamed by uni_phone_sim over the real protocol on localhost), full-size decode
against DCT-scaled decodes (1/2, 1/4, 1/8), all in one run; medians over --repeat runs; ratios against full size.

A C++ subscriber (topic_tools relay) takes camera/image_raw, so the node decodes every frame (it decodes only what
someone subscribes to). Latency = the node's own measurement from the frame's last byte read to its publish call
returning (diagnostics "receive to publish"); frame age = from the capture time (mapped through the clock offset).
CPU = the receiver process's user+system time over the streaming window / wall time (100 % = one core).

Usage: source scripts/env.sh && scripts/bench_phone.py [--seconds 15] [--repeat 3] [--scales 1,2,4,8] [--recording F]
"""
import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time

import rosgraph
import rospy
from diagnostic_msgs.msg import DiagnosticArray

here = os.path.dirname(os.path.abspath(__file__))
root = os.path.dirname(here)
bindir = os.path.join(os.environ.get("UNI_NAV_BUILD", os.path.join(root, "catkin_build")), "devel/lib/uni_nav")


def cpu_seconds(pid):
    with open("/proc/%d/stat" % pid) as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--scales", default="1,2,4,8")
    ap.add_argument("--recording", default=os.environ.get("UNI_NAV_SAMPLE_RECORDING", ""))
    ap.add_argument("--port", type=int, default=5690)
    a = ap.parse_args()
    if not os.path.exists(a.recording):
        sys.exit("bench_phone: no recording (--recording, or UNI_NAV_SAMPLE_RECORDING from a build)")
    tmp = tempfile.mkdtemp(prefix="uni_nav_bench_phone_")
    key = os.path.join(tmp, "key")
    with open(key, "w") as f:
        f.write(os.urandom(32).hex() + "\n")
    os.chmod(key, 0o600)
    env = dict(os.environ, ROS_MASTER_URI="http://localhost:11391")
    os.environ["ROS_MASTER_URI"] = env["ROS_MASTER_URI"]
    master = subprocess.Popen(["roscore", "-p", "11391"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    procs = [master]
    try:
        for _ in range(100):
            if rosgraph.is_master_online():
                break
            time.sleep(0.1)
        rospy.init_node("bench_phone", anonymous=True, disable_signals=True)
        diag = {}

        def on_diag(msg):
            for st in msg.status:
                if "camera receiver" in st.name:
                    diag.clear()
                    diag.update({kv.key: kv.value for kv in st.values})

        rospy.Subscriber("/diagnostics", DiagnosticArray, on_diag)
        rows = {}
        for rep in range(a.repeat):
            for scale in [int(x) for x in a.scales.split(",")]:
                recv = subprocess.Popen([os.path.join(bindir, "phone_receiver_node"), "_key_file:=" + key,
                                         "_port:=%d" % a.port, "_decode_scale:=%d" % scale,
                                         "_bind_address:=127.0.0.1"], env=env,
                                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                sink = subprocess.Popen(["rosrun", "topic_tools", "relay", "/camera/image_raw", "/bench/sink"],
                                        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                procs += [recv, sink]
                time.sleep(2.0)
                sim = subprocess.Popen([os.path.join(bindir, "uni_phone_sim"), a.recording, "--key-file", key,
                                        "--port", str(a.port), "--start", "5", "--duration", str(a.seconds + 3),
                                        "--quiet"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                time.sleep(3.0)  # connected, clock synced, the subscriber's connection up
                c0, t0 = cpu_seconds(recv.pid), time.time()
                time.sleep(a.seconds)
                c1, t1 = cpu_seconds(recv.pid), time.time()
                time.sleep(1.2)  # a diagnostics message from inside the window
                d = dict(diag)
                sim.wait(timeout=30)
                for p in (recv, sink):
                    p.send_signal(signal.SIGINT)
                for p in (recv, sink):
                    p.wait(timeout=10)
                r = {"cpu": 100.0 * (c1 - c0) / (t1 - t0)}
                for k, name in (("p50", "receive to publish p50 (ms)"), ("p99", "receive to publish p99 (ms)"),
                                ("age50", "frame age p50 (ms)"), ("age99", "frame age p99 (ms)"), ("fps", "fps")):
                    r[k] = float(d.get(name, "nan"))
                r["size"] = d.get("image size", "?")
                r["drops"] = d.get("frames dropped (latest only)", "?")
                rows.setdefault(scale, []).append(r)
                print("[bench] run %d, decode 1/%d: %s" % (rep + 1, scale, r), flush=True)
        print("\n%-10s %-10s %6s %14s %14s %12s %12s %8s %9s %8s" % (
            "decode", "image", "fps", "recv->pub p50", "recv->pub p99", "age p50", "age p99", "CPU %",
            "p50 ratio", "drops"))
        base = statistics.median(x["p50"] for x in rows[min(rows)])
        for scale, rs in sorted(rows.items()):
            med = {k: statistics.median(x[k] for x in rs) for k in ("p50", "p99", "age50", "age99", "cpu", "fps")}
            print("%-10s %-10s %6.1f %11.2f ms %11.2f ms %9.2f ms %9.2f ms %8.1f %8.2fx %8s" % (
                "1/%d" % scale, rs[-1]["size"], med["fps"], med["p50"], med["p99"], med["age50"], med["age99"],
                med["cpu"], med["p50"] / base, rs[-1]["drops"]))
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        time.sleep(1.0)
        for p in procs:
            if p.poll() is None:
                p.kill()


if __name__ == "__main__":
    main()
