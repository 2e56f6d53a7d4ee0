#!/usr/bin/env python3
"""rostest: phone_receiver_node with ~source opencv reading an MJPEG-over-HTTP stream (multipart/x-mixed-replace,
the format of phone "IP camera" apps) served by this script from the sample recording's JPEGs: image_raw frames
arrive (decoded by OpenCV's FFmpeg backend, 1/~decode_scale size), compressed images too, camera_info is
uncalibrated (K all 0) without ~calibration_file and the file's K scaled to the image with one (a second receiver
started here); camera/stale goes true when the server stops and false again when it comes back (the receiver
reconnects by itself)."""
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
import unittest
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import rosbag
import roslib.packages
import rospy
from chain_recorder import wait_for
import rostest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import CameraInfo, CompressedImage, Image
from std_msgs.msg import Bool

RGB_TOPIC = "/camera/rgb/image_raw/compressed"


def tool(name):
    found = roslib.packages.find_node("uni_nav", name)
    if not found:
        raise RuntimeError("uni_nav/%s not found" % name)
    return found[0]


def recording_jpegs(recording, workdir, first_s=5.0, seconds=2.0):
    """The recording's RGB JPEGs from first_s for `seconds` (through mcap_to_bag and rosbag)."""
    out = subprocess.run([tool("uni_mcap"), "info", recording], capture_output=True, text=True, timeout=60).stdout
    start = float(next(line.split()[1] for line in out.splitlines() if line.startswith("start:")))
    bag = os.path.join(workdir, "rgb.bag")
    subprocess.run([tool("mcap_to_bag"), recording, bag, "--topics", "/camera/rgb/compressed", "--start",
                    "%.6f" % (start + first_s), "--end", "%.6f" % (start + first_s + seconds), "--quiet"],
                   check=True, timeout=120)
    with rosbag.Bag(bag) as b:
        return [bytes(m.data) for _, m, _ in b.read_messages(topics=[RGB_TOPIC])]


class MjpegServer:
    """multipart/x-mixed-replace JPEG stream on http://127.0.0.1:port/video.mjpg at `fps`, looping over `jpegs`."""

    def __init__(self, port, jpegs, fps=15.0):
        self.port, self.jpegs, self.fps = port, jpegs, fps
        self.httpd = None
        self.running = False
        self.served = 0
        self.clients = 0
        self.socks = set()
        self.lock = threading.Lock()

    def start(self):
        owner = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, fmt, *args):  # quiet
                pass

            def do_GET(self):
                if self.path.split("?")[0] != "/video.mjpg":
                    self.send_error(404)
                    return
                with owner.lock:
                    owner.clients += 1
                    owner.socks.add(self.connection)
                self.send_response(200)
                self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
                self.send_header("Cache-Control", "no-cache")
                self.send_header("Connection", "close")
                self.end_headers()
                i = 0
                try:
                    while owner.running:
                        j = owner.jpegs[i % len(owner.jpegs)]
                        self.wfile.write(b"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: %d\r\n\r\n" % len(j)
                                         + j + b"\r\n")
                        self.wfile.flush()
                        i += 1
                        with owner.lock:
                            owner.served += 1
                        time.sleep(1.0 / owner.fps)
                except (BrokenPipeError, ConnectionResetError, OSError):
                    pass
                finally:
                    with owner.lock:
                        owner.socks.discard(self.connection)

        class Server(ThreadingHTTPServer):
            allow_reuse_address = True
            daemon_threads = True

        self.running = True
        self.httpd = Server(("127.0.0.1", self.port), Handler)
        threading.Thread(target=self.httpd.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True).start()

    def stop(self):
        """Stops serving and drops every client (as a phone app that quits)."""
        self.running = False
        if self.httpd is not None:
            self.httpd.shutdown()
            self.httpd.server_close()
            self.httpd = None
        with self.lock:
            socks = list(self.socks)
        for s in socks:
            try:
                s.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass


class Topics:
    def __init__(self, ns=""):
        self.lock = threading.Lock()
        self.raw, self.comp, self.info, self.stale, self.diag = [], [], [], [], []
        rospy.Subscriber(ns + "/camera/image_raw", Image, self.add, ("raw", lambda m: (m.width, m.height, m.encoding,
                         m.header.stamp.to_nsec())), queue_size=5, buff_size=1 << 26)
        rospy.Subscriber(ns + "/camera/image_raw/compressed", CompressedImage, self.add,
                         ("comp", lambda m: (bytes(m.data[:2]), len(m.data), m.header.stamp.to_nsec())),
                         queue_size=20, buff_size=1 << 24)
        rospy.Subscriber(ns + "/camera/camera_info", CameraInfo, self.add,
                         ("info", lambda m: (m.width, m.height, tuple(m.K), tuple(m.P), m.header.stamp.to_nsec(),
                                             tuple(m.D), m.distortion_model)),
                         queue_size=50)
        rospy.Subscriber(ns + "/camera/stale", Bool, self.add, ("stale", lambda m: m.data), queue_size=50)

    def add(self, m, args):
        what, f = args
        t = time.time()
        v = f(m)
        with self.lock:
            getattr(self, what).append((t, v))

    def get(self, what, since=0.0):
        with self.lock:
            return [x for x in getattr(self, what) if x[0] >= since]

    def stale_now(self):
        s = self.get("stale")
        return s[-1][1] if s else None


class PhoneOpenCvTest(unittest.TestCase):
    def test_mjpeg_over_http(self):
        rospy.init_node("check_phone_opencv")
        port = int(rospy.get_param("~http_port"))
        scale = int(rospy.get_param("~decode_scale"))
        recording = rospy.get_param("~recording")
        work = tempfile.mkdtemp(prefix="phone_opencv_")
        cal_proc = None
        server = None
        try:
            jpegs = recording_jpegs(recording, work)
            self.assertGreater(len(jpegs), 10)
            topics = Topics()
            diags = []
            rospy.Subscriber("/diagnostics", DiagnosticArray, lambda m: diags.extend(
                (time.time(), {kv.key: kv.value for kv in s.values}) for s in m.status
                if s.name == "phone_receiver: camera receiver"))
            # A second receiver, with a calibration file (the recording is 1280x720; K made up for the test).
            cal = os.path.join(work, "calibration.yaml")
            with open(cal, "w") as f:
                f.write("image_width: 1280\nimage_height: 720\ncamera_name: test\n"
                        "camera_matrix: {rows: 3, cols: 3, data: [900.0, 0.0, 639.5, 0.0, 910.0, 359.5, 0, 0, 1]}\n"
                        "distortion_model: plumb_bob\n"
                        "distortion_coefficients: {rows: 1, cols: 5, data: [0.1, -0.05, 0.0, 0.0, 0.0]}\n")
            url = "http://127.0.0.1:%d/video.mjpg" % port
            cal_topics = Topics("/cal")
            cal_proc = subprocess.Popen([tool("phone_receiver_node"), "__name:=phone_receiver_cal", "__ns:=cal",
                                         "_source:=opencv", "_url:=" + url, "_decode_scale:=%d" % scale,
                                         "_calibration_file:=" + cal])
            # the receivers were started before the server: they retry with backoff
            time.sleep(1.0)
            server = MjpegServer(port, jpegs)
            server.start()
            t_start = time.time()
            self.assertTrue(wait_for(lambda: len(topics.get("raw")) >= 10, 30.0),
                            "image_raw: %d frames within 30 s of the server starting (OpenCV/FFmpeg cannot read "
                            "the MJPEG stream?)" % len(topics.get("raw")))
            w, h = 1280 // scale, 720 // scale
            raw = topics.get("raw")
            self.assertTrue(all(v[:3] == (w, h, "bgr8") for _, v in raw), raw[:3])
            stamps = [v[3] for _, v in raw]
            self.assertEqual(stamps, sorted(stamps))
            self.assertTrue(wait_for(lambda: topics.get("comp"), 3.0), "no compressed image")
            self.assertTrue(all(v[0] == b"\xff\xd8" for _, v in topics.get("comp")), "compressed is not JPEG")
            info = topics.get("info")
            self.assertTrue(info)
            self.assertTrue(all(v[0:2] == (w, h) for _, v in info))
            self.assertTrue(all(v[2] == (0.0,) * 9 and v[3] == (0.0,) * 12 for _, v in info),
                            "camera_info must be uncalibrated without ~calibration_file: %r" % (info[-1][1],))
            self.assertTrue(wait_for(lambda: topics.stale_now() is False, 2.0), "stale while frames flow")
            # with a calibration file: the file's K, scaled about pixel centres
            self.assertTrue(wait_for(lambda: cal_topics.get("info"), 20.0), "no camera_info from the calibrated one")
            s = 1.0 / scale
            K = (900.0 * s, 0.0, 640.0 * s - 0.5, 0.0, 910.0 * s, 360.0 * s - 0.5, 0.0, 0.0, 1.0)
            got = cal_topics.get("info")[-1][1]
            self.assertEqual(got[0:2], (w, h))
            self.assertTrue(all(abs(a - b) < 1e-9 for a, b in zip(got[2], K)), "K %r, expected %r" % (got[2], K))
            self.assertEqual(got[5:7], ((0.1, -0.05, 0.0, 0.0, 0.0), "plumb_bob"))
            # frames keep coming at about the server's rate
            t_rate = time.time()
            time.sleep(3.0)
            n = len(topics.get("raw", t_rate))
            rospy.loginfo("image_raw: %d frames in 3 s (server at %.0f fps)", n, server.fps)
            self.assertGreaterEqual(n, 3.0 * server.fps * 0.5, "image_raw at %.1f Hz, served at %.0f" % (n / 3.0,
                                                                                                         server.fps))
            stamps = [v[3] for _, v in topics.get("raw")]
            self.assertEqual(stamps, sorted(stamps))
            self.assertTrue(all(v[3] * 1e-9 <= t + 1e-3 for t, v in topics.get("raw")), "stamps after arrival")
            d = [x for t, x in diags if t > t_start]
            self.assertTrue(d and d[-1].get("source") == url, d[-1:] if d else "no diagnostics")

            # the server stops: stale, the receiver keeps retrying
            server.stop()
            t_stop = time.time()
            self.assertTrue(wait_for(lambda: topics.stale_now() is True, 10.0),
                            "camera/stale not true after the server stopped")
            rospy.loginfo("stale %.2f s after the server stopped", time.time() - t_stop)
            time.sleep(2.0)
            self.assertIs(topics.stale_now(), True)
            # it comes back on the same port: frames again, stale false
            server = MjpegServer(port, jpegs)
            server.start()
            t_back = time.time()
            self.assertTrue(wait_for(lambda: len(topics.get("raw", t_back)) >= 5, 30.0),
                            "no frame after the server came back (no reconnect)")
            self.assertTrue(wait_for(lambda: topics.stale_now() is False, 3.0), "stale still true after reconnect")
            rospy.loginfo("frames again %.2f s after the server came back",
                          topics.get("raw", t_back)[0][0] - t_back)
            d = [x for t, x in diags if t > t_back]
            self.assertTrue(d and int(d[-1].get("reconnects", "0")) >= 1, d[-1:] if d else "no diagnostics")
            self.assertIsNone(cal_proc.poll(), "the calibrated receiver died")
        finally:
            if server is not None:
                server.stop()
            if cal_proc is not None and cal_proc.poll() is None:
                cal_proc.terminate()
                try:
                    cal_proc.wait(10)
                except subprocess.TimeoutExpired:
                    cal_proc.kill()
                    cal_proc.wait()
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    rostest.rosrun("uni_nav", "check_phone_opencv", PhoneOpenCvTest, sys.argv)
