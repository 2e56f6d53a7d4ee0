#!/usr/bin/env python3
"""Phone web page benchmark: frames per second, capture-to-publish latency and receiver CPU of phone_receiver_node
fed by a phone's browser (headless Chromium with its fake camera, web/phone_camera.html over HTTPS + WebSocket) at
640x480 and 1280x720, and by the native protocol (uni_phone_sim streaming the sample recording over TCP), in one run
with one receiver; medians over --repeat rounds.

fps = frames published on camera/image_raw/compressed per second of the window (the node checks-decodes each JPEG at
1/8 size; nothing subscribes to camera/image_raw, so it does no full decode). Latency = the time a subscriber here
gets the message minus its header stamp, which is the capture time mapped to this machine's clock through the
protocol's clock-offset estimate: for the browser the camera's capture time (requestVideoFrameCallback captureTime:
canvas draw, JPEG encode, WebCrypto HMAC, TLS, WebSocket and the receiver included); for uni_phone_sim the time it
sends the frame (it has no camera). CPU = the receiver's user+system time over the window / wall time (100 % = one
core). The browser's own CPU is not counted. Numbers depend on the machine's load: compare rows of one run.

Usage: source scripts/env.sh && scripts/bench_phone_web.py [--seconds 8] [--repeat 3] [--fps 30] [--recording F]
       [--out results.json]
"""
import argparse
import json
import os
import secrets
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time

here = os.path.dirname(os.path.abspath(__file__))
root = os.path.dirname(here)
sys.path.insert(0, here)
from bench_phone import cpu_seconds  # noqa: E402  (scripts/bench_phone.py)
from uni_nav_stats import percentile  # noqa: E402  (the project's one percentile)
bindir = os.path.join(os.environ.get("UNI_NAV_BUILD", os.path.join(root, "catkin_build")), "devel/lib/uni_nav")


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def pct(values, q):
    return percentile(values, q) if values else float("nan")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=8.0, help="measuring window per configuration")
    ap.add_argument("--warmup", type=float, default=3.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--fps", type=int, default=30, help="frame rate asked of the page")
    ap.add_argument("--quality", type=float, default=0.8)
    ap.add_argument("--recording", default=os.environ.get("UNI_NAV_SAMPLE_RECORDING", ""))
    ap.add_argument("--out", default="")
    a = ap.parse_args()

    work = tempfile.mkdtemp(prefix="uni_nav_bench_web_")
    master_port = free_port()
    env = dict(os.environ, ROS_MASTER_URI="http://127.0.0.1:%d" % master_port)
    os.environ["ROS_MASTER_URI"] = env["ROS_MASTER_URI"]
    roscore = subprocess.Popen(["roscore", "-p", str(master_port)], stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL, env=env)
    procs = [roscore]
    try:
        import rosgraph
        for _ in range(100):
            if rosgraph.is_master_online():
                break
            time.sleep(0.1)
        import rospy
        from sensor_msgs.msg import CompressedImage
        import phone_browser

        key_hex = secrets.token_hex(32)
        key_file = os.path.join(work, "phone.key")
        with open(key_file, "w") as f:
            f.write(key_hex + "\n")
        os.chmod(key_file, 0o600)
        port, web_port = free_port(), free_port()
        node = subprocess.Popen([os.path.join(bindir, "phone_receiver_node"), "_key_file:=" + key_file,
                                 "_bind_address:=127.0.0.1", "_port:=%d" % port, "_web_port:=%d" % web_port,
                                 "_tls_dir:=" + os.path.join(work, "tls"), "_web_qr:=false"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
        procs.append(node)
        rospy.init_node("bench_phone_web", anonymous=True, disable_signals=True)
        lock = threading.Lock()
        got = []  # (receive s, stamp s, width, height)

        def on_image(m):
            t = rospy.Time.now().to_sec()
            with lock:
                got.append((t, m.header.stamp.to_sec()))

        rospy.Subscriber("/camera/image_raw/compressed", CompressedImage, on_image, queue_size=100,
                         buff_size=1 << 24, tcp_nodelay=True)
        cert = os.path.join(work, "tls", "phone_web_cert.pem")
        for _ in range(100):
            if os.path.exists(cert):
                break
            time.sleep(0.1)
        time.sleep(0.5)

        def measure():
            with lock:
                got.clear()
            c0, w0 = cpu_seconds(node.pid), time.time()
            time.sleep(a.seconds)
            c1, w1 = cpu_seconds(node.pid), time.time()
            with lock:
                frames = list(got)
            lat = [(t - s) * 1000.0 for t, s in frames]
            return {"fps": len(frames) / (w1 - w0), "latency_p50_ms": pct(lat, 0.5), "latency_p99_ms": pct(lat, 0.99),
                    "cpu_pct": 100.0 * (c1 - c0) / (w1 - w0), "frames": len(frames)}

        configs = [("browser", "640x480"), ("browser", "1280x720")]
        if a.recording and os.path.exists(a.recording):
            configs.append(("native", "recording"))
        else:
            print("[bench] no sample recording (--recording / UNI_NAV_SAMPLE_RECORDING): no native row",
                  file=sys.stderr)
        results = {c: [] for c in configs}
        browser = phone_browser.HeadlessPhone(cert, extra_args=["--use-fake-device-for-media-stream=fps=%d" % a.fps])
        procs_extra = []
        try:
            for r in range(a.repeat):
                for kind, res in configs:
                    if kind == "browser":
                        browser.open(phone_browser.page_url(web_port, key_hex, autostart=1, fps=a.fps, resolution=res,
                                                            quality=a.quality))
                        time.sleep(a.warmup)
                        m = measure()
                        st = browser.status() or {}
                        m.update({"page_sent": st.get("sent"), "page_skipped": st.get("skipped"),
                                  "size": "%sx%s" % (st.get("width"), st.get("height")), "state": st.get("state")})
                        browser.open("about:blank")
                    else:
                        sim = subprocess.Popen([os.path.join(bindir, "uni_phone_sim"), a.recording, "--key-file",
                                                key_file, "--port", str(port), "--loop", "--quiet", "--start", "5"],
                                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                        procs_extra.append(sim)
                        time.sleep(a.warmup)
                        m = measure()
                        m["size"] = "recording"
                        sim.send_signal(signal.SIGINT)
                        try:
                            sim.wait(5)
                        except subprocess.TimeoutExpired:
                            sim.kill()
                            sim.wait()
                    time.sleep(1.5)  # the source goes away before the next one (no takeover wait)
                    results[(kind, res)].append(m)
                    print("[bench] round %d %s %s: %s" % (r + 1, kind, res, json.dumps(m)), file=sys.stderr)
        finally:
            browser.close()
            for p in procs_extra:
                if p.poll() is None:
                    p.kill()

        rows = []
        print("\n| source | size | fps | capture-to-publish p50 (ms) | p99 (ms) | receiver CPU (%) |")
        print("| --- | --- | --- | --- | --- | --- |")
        for (kind, res), ms in results.items():
            med = {k: statistics.median(m[k] for m in ms) for k in ("fps", "latency_p50_ms", "latency_p99_ms",
                                                                     "cpu_pct")}
            size = ms[-1].get("size", res)
            label = "browser (Chromium, WebSocket+TLS)" if kind == "browser" else "uni_phone_sim (TCP)"
            print("| %s | %s | %.1f | %.1f | %.1f | %.1f |" % (label, size, med["fps"], med["latency_p50_ms"],
                                                              med["latency_p99_ms"], med["cpu_pct"]))
            rows.append({"source": kind, "requested": res, "size": size, "median": med, "rounds": ms})
        if a.out:
            with open(a.out + ".partial", "w") as f:
                json.dump({"repeat": a.repeat, "seconds": a.seconds, "fps_asked": a.fps, "rows": rows}, f, indent=1)
            os.replace(a.out + ".partial", a.out)
        return 0
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()


if __name__ == "__main__":
    sys.exit(main())
