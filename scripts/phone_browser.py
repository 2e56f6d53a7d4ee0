"""A phone's browser, headless: Debian's Chromium with its fake camera (a moving test pattern) and fake media UI
(the camera permission granted), driven over the DevTools protocol (python3-websocket). Used by the browser rostest
(test/rostest/check_phone_browser.py) and the web benchmark (scripts/bench_phone_web.py).

The receiver's certificate is trusted by its public key alone (--ignore-certificate-errors-spki-list with the
SHA-256 of the certificate's SubjectPublicKeyInfo), not by switching certificate checks off."""
import base64
import hashlib
import json
import os
import shutil
import subprocess
import tempfile
import time
import urllib.request

import websocket  # python3-websocket (websocket-client)


def chromium_binary():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def spki_sha256_base64(cert_file):
    """base64(SHA-256(SubjectPublicKeyInfo DER)) of a PEM certificate (openssl x509 + pkey), Chromium's pin format."""
    pub = subprocess.run(["openssl", "x509", "-in", cert_file, "-noout", "-pubkey"], check=True,
                         capture_output=True).stdout
    der = subprocess.run(["openssl", "pkey", "-pubin", "-outform", "der"], input=pub, check=True,
                         capture_output=True).stdout
    return base64.b64encode(hashlib.sha256(der).digest()).decode()


def cert_sha256_fingerprint(cert_file):
    """AB:CD:... SHA-256 of the certificate's DER, as the receiver prints it (computed here by openssl)."""
    out = subprocess.run(["openssl", "x509", "-in", cert_file, "-noout", "-fingerprint", "-sha256"], check=True,
                         capture_output=True, text=True).stdout
    return out.strip().split("=", 1)[1]


class HeadlessPhone:
    """One headless Chromium; page() opens URLs in its first tab and evaluates JavaScript there."""

    def __init__(self, cert_file, width=640, height=480, extra_args=()):
        self.profile = tempfile.mkdtemp(prefix="uni_nav_chromium_")
        binary = chromium_binary()
        if not binary:
            raise RuntimeError("chromium is not installed (apt-get install chromium)")
        args = [binary, "--headless=new", "--use-fake-device-for-media-stream", "--use-fake-ui-for-media-stream",
                "--ignore-certificate-errors-spki-list=" + spki_sha256_base64(cert_file),
                "--user-data-dir=" + self.profile, "--remote-debugging-port=0", "--remote-allow-origins=*",
                "--no-first-run", "--no-default-browser-check", "--disable-gpu", "--disable-extensions",
                "--disable-background-networking", "--disable-component-update", "--mute-audio",
                "--autoplay-policy=no-user-gesture-required", "--window-size=%d,%d" % (width, height + 200)]
        if os.geteuid() == 0:
            args.append("--no-sandbox")  # Chromium refuses to run as root with its sandbox
        args += list(extra_args)
        args.append("about:blank")
        self.log = open(os.path.join(self.profile, "chromium.log"), "w")
        self.proc = subprocess.Popen(args, stdout=self.log, stderr=subprocess.STDOUT)
        self.port = self._devtools_port()
        self.ws = None
        self.msg_id = 0
        self._attach()

    def _devtools_port(self, timeout=30.0):
        path = os.path.join(self.profile, "DevToolsActivePort")
        end = time.time() + timeout
        while time.time() < end:
            if self.proc.poll() is not None:
                raise RuntimeError("chromium exited (%s); log: %s" % (self.proc.returncode, self.log.name))
            try:
                with open(path) as f:
                    return int(f.readline().strip())
            except (OSError, ValueError):
                time.sleep(0.1)
        raise RuntimeError("chromium did not open its DevTools port within %.0f s" % timeout)

    def _attach(self):
        with urllib.request.urlopen("http://127.0.0.1:%d/json/list" % self.port, timeout=10) as r:
            targets = json.load(r)
        page = next(t for t in targets if t.get("type") == "page")
        self.ws = websocket.create_connection(page["webSocketDebuggerUrl"], timeout=10, suppress_origin=True)

    def call(self, method, **params):
        self.msg_id += 1
        my_id = self.msg_id
        self.ws.send(json.dumps({"id": my_id, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv())
            if msg.get("id") == my_id:
                if "error" in msg:
                    raise RuntimeError("%s: %s" % (method, msg["error"]))
                return msg.get("result", {})

    def open(self, url):
        self.call("Page.navigate", url=url)

    def evaluate(self, expression):
        r = self.call("Runtime.evaluate", expression=expression, returnByValue=True)
        if "exceptionDetails" in r:
            return None
        return r.get("result", {}).get("value")

    def status(self):
        """The page's window.uniNavStatus() (state text, frames sent, round trip, ...) or None."""
        text = self.evaluate("window.uniNavStatus ? window.uniNavStatus() : null")
        return json.loads(text) if text else None

    def state_text(self):
        return self.evaluate("document.getElementById('state') ? document.getElementById('state').textContent : ''")

    def close(self):
        try:
            if self.ws:
                self.ws.close()
        except Exception:  # noqa: BLE001 (best effort at teardown)
            pass
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.log.close()
        shutil.rmtree(self.profile, ignore_errors=True)


def page_url(web_port, key_hex, **options):
    """https://127.0.0.1:port/#key=...&autostart=1&... (the page's own fragment options)."""
    frag = "key=" + key_hex + "".join("&%s=%s" % kv for kv in sorted(options.items()))
    return "https://127.0.0.1:%d/#%s" % (web_port, frag)
