#!/usr/bin/env python3
"""rostest: a phone's browser as the camera. phone_receiver_node with ~web_port (started here on free ports, its
self-signed certificate made in a fresh ~tls_dir) serves web/phone_camera.html over HTTPS; headless Chromium with
its fake camera opens https://127.0.0.1:PORT/#key=... (the certificate trusted by its public key), streams for a few
seconds over the WebSocket, and the frames are published on camera/image_raw/compressed with strictly increasing
capture stamps close to now. The receiver printed the URL with the key and the certificate's SHA-256 fingerprint
(checked against openssl's). Then the same browser opens the page with a wrong key: refused (authentication
failure counted), nothing published, and the page's state text says why (read over the DevTools protocol)."""
import os
import secrets
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
import unittest

import roslib.packages
import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import CompressedImage

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scripts"))
import phone_browser  # noqa: E402  (scripts/phone_browser.py)

STREAM_S = 4.0


def tool(name):
    found = roslib.packages.find_node("uni_nav", name)
    if not found:
        raise RuntimeError("uni_nav/%s not found" % name)
    return found[0]


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(pred, timeout):
    end = time.time() + timeout
    while time.time() < end:
        if pred():
            return True
        time.sleep(0.05)
    return pred()


class Received:
    def __init__(self, ns):
        self.lock = threading.Lock()
        self.frames = []  # (header stamp s, receive wall s, first bytes)
        self.diag = {}
        rospy.Subscriber(ns + "/camera/image_raw/compressed", CompressedImage, self.on_image, queue_size=50)
        rospy.Subscriber("/diagnostics", DiagnosticArray, self.on_diag, queue_size=10)

    def on_image(self, m):
        with self.lock:
            self.frames.append((m.header.stamp.to_sec(), rospy.Time.now().to_sec(), bytes(m.data[:2])))

    def on_diag(self, m):
        for s in m.status:
            if "camera receiver" in s.name:
                with self.lock:
                    self.diag = {kv.key: kv.value for kv in s.values}

    def count(self):
        with self.lock:
            return len(self.frames)


class PhoneBrowser(unittest.TestCase):
    def test_browser_streams_and_wrong_key_is_refused(self):
        self.assertTrue(phone_browser.chromium_binary(), "chromium is not installed (scripts/setup.sh --tests)")
        work = tempfile.mkdtemp(prefix="uni_nav_browser_")
        key_hex = secrets.token_hex(32)
        key_file = os.path.join(work, "phone.key")
        with open(key_file, "w") as f:
            f.write(key_hex + "\n")
        os.chmod(key_file, 0o600)
        tls_dir = os.path.join(work, "tls")
        port, web_port = free_port(), free_port()
        ns = "/browser"
        log = open(os.path.join(work, "receiver.log"), "w+")
        node = subprocess.Popen([tool("phone_receiver_node"), "__name:=phone_receiver", "__ns:=" + ns,
                                 "_key_file:=" + key_file, "_bind_address:=127.0.0.1", "_port:=%d" % port,
                                 "_web_port:=%d" % web_port, "_tls_dir:=" + tls_dir],
                                stdout=log, stderr=subprocess.STDOUT)
        browser = None
        try:
            rx = Received(ns)
            cert = os.path.join(tls_dir, "phone_web_cert.pem")
            self.assertTrue(wait_for(lambda: os.path.exists(cert), 15.0), "no self-signed certificate in " + tls_dir)
            key_pem = os.path.join(tls_dir, "phone_web_key.pem")
            self.assertTrue(wait_for(lambda: os.path.exists(key_pem), 5.0))
            self.assertEqual(os.stat(key_pem).st_mode & 0o077, 0, "the TLS key is readable by others")
            url_line = "https://127.0.0.1:%d/#key=%s" % (web_port, key_hex)
            self.assertTrue(wait_for(lambda: url_line in open(log.name).read(), 10.0),
                            "the receiver did not print the page URL with the key:\n" + open(log.name).read())
            printed = open(log.name).read()
            self.assertIn(phone_browser.cert_sha256_fingerprint(cert), printed, "fingerprint not printed")
            if shutil.which("qrencode"):
                self.assertTrue(wait_for(lambda: "\u2588\u2588" in open(log.name).read(), 5.0), "no QR code printed")

            browser = phone_browser.HeadlessPhone(cert)
            t0 = time.time()
            browser.open(phone_browser.page_url(web_port, key_hex, autostart=1, fps=15, resolution="640x480"))
            self.assertTrue(wait_for(lambda: rx.count() >= 1, 20.0),
                            "no frame published within 20 s; page state: %r" % browser.state_text())
            first = time.time()
            time.sleep(STREAM_S)
            status = browser.status()
            n = rx.count()
            with rx.lock:
                frames = list(rx.frames)
            self.assertTrue(status and status["state"].startswith("streaming"), status)
            self.assertGreaterEqual(n, STREAM_S * 3, "only %d frames in %.0f s (page: %s)" % (n, STREAM_S, status))
            self.assertGreaterEqual(status["sent"], n - 1)
            stamps = [f[0] for f in frames]
            self.assertTrue(all(b > a for a, b in zip(stamps, stamps[1:])), "capture stamps not increasing")
            latencies = [r - s for s, r, _ in frames[len(frames) // 3:]]  # after the clock has synced
            self.assertTrue(all(-0.05 < lat < 1.0 for lat in latencies),
                            "capture-to-receive %.3f .. %.3f s" % (min(latencies), max(latencies)))
            self.assertTrue(all(f[2] == b"\xff\xd8" for f in frames), "not JPEG")
            self.assertTrue(status["rttMs"] is not None and status["offsetMs"] is not None, status)
            self.assertTrue(wait_for(lambda: rx.diag.get("clock synced") == "True", 3.0), rx.diag)
            print("browser: %d frames in %.1f s after the first (%.1f s to the first), page %s" %
                  (n, time.time() - first, first - t0, status), file=sys.stderr)

            # Stop that page; then a wrong key: refused with the reason, nothing published.
            browser.open("about:blank")
            self.assertTrue(wait_for(lambda: rx.diag.get("source") == "none", 5.0), rx.diag)
            before = rx.count()
            failures = int(rx.diag.get("authentication failures", "0"))
            browser.open(phone_browser.page_url(web_port, secrets.token_hex(32), autostart=1))
            self.assertTrue(wait_for(lambda: "refused" in (browser.state_text() or ""), 15.0),
                            "page state: %r" % browser.state_text())
            state = browser.state_text()
            self.assertIn("authentication failed", state)
            self.assertIn("wrong key", state)
            time.sleep(1.0)
            self.assertEqual(rx.count(), before, "frames published after the wrong-key page opened")
            self.assertTrue(wait_for(lambda: int(rx.diag.get("authentication failures", "0")) == failures + 1, 3.0),
                            rx.diag)
            self.assertEqual(browser.status()["sent"], 0)
        finally:
            if browser:
                browser.close()
            node.terminate()
            node.wait(10)
            log.close()


if __name__ == "__main__":
    rospy.init_node("check_phone_browser")
    rostest.rosrun("uni_nav", "phone_browser", PhoneBrowser, sys.argv)
