#!/usr/bin/env python3
"""rostest: phone_receiver_node fed over the phone protocol.

Phase 1, uni_phone_sim streams the sample recording (started by the .test): compressed images at ~30 Hz that are
the recording's own JPEG bytes, in order; image_raw 640x360 bgr8 and camera_info (the recording's intrinsics scaled
by 1/2 about pixel centres) with the same stamps; stamps increasing, at or before arrival and within 50 ms of it,
~33 ms apart; the clock offset in /diagnostics within 2 ms of the simulated 12.345 s. Meanwhile adversaries on the
same port (a correctly keyed second phone: BYE busy; a wrong key: BYE authentication failed, counted; garbage,
an oversized length, a bad version: BYE protocol error / too large; a stalled handshake and more unauthenticated
connections than slots: timeouts, the oldest evicted) must not disturb the source nor get a byte published. After the
stream: camera/stale within ~stale_timeout + 0.5 s, and deadman_mux_node (armed by this script's Joy and policy)
disarms naming /camera/stale.
Phase 2, this script is the phone (phone_clients.py, from the protocol document): frames flow again; an exact replay,
a reordered frame, a bad tag, a frame from another session, an oversized FRAME after AUTH, a PING reflected back
and a stall mid-frame each close the session with the documented BYE and get nothing published; a silent source is
replaced by a new phone; frames without intrinsics give an uncalibrated camera_info.
Phase 3, a second uni_phone_sim run: frames flow again, stale goes false, the clock offset is re-estimated, and the
mux needs a new press. The receiver never dies; its counters add up."""
import glob
import hashlib
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import unittest

import rosbag
import rosgraph
import roslib.packages
import rospkg
import rospy
from chain_recorder import record_measurement, wait_for
import rostest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, Joy
from std_msgs.msg import Bool
from uni_nav.msg import MuxState

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import phone_clients as pc  # noqa: E402

HOST = "127.0.0.1"
MARKER = b"UNI-NAV-ADVERSARY-"  # every adversarial JPEG carries it; no published image may
ENABLE_BUTTON = 5
RGB_TOPIC, INFO_TOPIC = "/camera/rgb/image_raw/compressed", "/camera/rgb/camera_info"  # mcap_to_bag's names


def tool(name):
    found = roslib.packages.find_node("uni_nav", name)
    if not found:
        raise RuntimeError("uni_nav/%s not found" % name)
    return found[0]


def recording_start(recording):
    out = subprocess.run([tool("uni_mcap"), "info", recording], capture_output=True, text=True, timeout=60).stdout
    m = re.search(r"^start:\s+([0-9.]+)", out, re.M)
    if not m:
        raise RuntimeError("no start time in `uni_mcap info`:\n" + out)
    return float(m.group(1))


def recording_frames(recording, t0, t1, workdir):
    """[(log time s, jpeg bytes)] and the first CameraInfo of the recording's RGB stream in [t0, t1) (recording
    clock), through mcap_to_bag and rosbag."""
    bag = os.path.join(workdir, "rgb_%d_%d.bag" % (int(t0 * 1000), int(t1 * 1000)))
    subprocess.run([tool("mcap_to_bag"), recording, bag, "--topics", "/camera/rgb/compressed,/camera/rgb/calibration",
                    "--start", "%.6f" % t0, "--end", "%.6f" % t1, "--quiet"], check=True, timeout=120)
    frames, info = [], None
    with rosbag.Bag(bag) as b:
        for topic, msg, t in b.read_messages(topics=[RGB_TOPIC, INFO_TOPIC]):
            if topic == RGB_TOPIC:
                frames.append((t.to_sec(), bytes(msg.data)))
            elif info is None:
                info = msg
    return frames, info


def sha1(b):
    return hashlib.sha1(b).hexdigest()


class Recorder:
    """Everything the receiver and the mux publish, with arrival times (ROS time = wall time here)."""

    def __init__(self):
        self.lock = threading.Lock()
        self.comp, self.raw, self.info, self.stale, self.diag, self.mux = [], [], [], [], [], []
        rospy.Subscriber("/camera/image_raw/compressed", CompressedImage, self.on_comp, queue_size=200,
                         buff_size=1 << 25)
        self.raw_sub = rospy.Subscriber("/camera/image_raw", Image, self.on_raw, queue_size=20, buff_size=1 << 26)
        rospy.Subscriber("/camera/camera_info", CameraInfo, self.on_info, queue_size=200)
        rospy.Subscriber("/camera/stale", Bool, self.on_stale, queue_size=100)
        rospy.Subscriber("/diagnostics", DiagnosticArray, self.on_diag, queue_size=100)
        rospy.Subscriber("/deadman_mux/state", MuxState, self.on_mux, queue_size=100)

    @staticmethod
    def now():
        return rospy.get_rostime().to_sec()

    def on_comp(self, m):
        t = self.now()
        d = bytes(m.data)
        with self.lock:
            self.comp.append({"recv": t, "stamp": m.header.stamp.to_nsec(), "sha1": sha1(d), "marker": MARKER in d,
                              "format": m.format, "frame_id": m.header.frame_id, "size": len(d)})

    def on_raw(self, m):
        t = self.now()
        with self.lock:
            self.raw.append({"recv": t, "stamp": m.header.stamp.to_nsec(), "w": m.width, "h": m.height,
                             "enc": m.encoding, "step": m.step, "len": len(m.data)})

    def on_info(self, m):
        t = self.now()
        with self.lock:
            self.info.append({"recv": t, "stamp": m.header.stamp.to_nsec(), "w": m.width, "h": m.height,
                              "K": tuple(m.K), "P": tuple(m.P), "D": tuple(m.D), "model": m.distortion_model})

    def on_stale(self, m):
        t = self.now()
        with self.lock:
            self.stale.append((t, m.data))

    def on_diag(self, m):
        t = self.now()
        for s in m.status:
            if s.name.endswith("camera receiver"):
                with self.lock:
                    self.diag.append((t, {kv.key: kv.value for kv in s.values}, s.level, s.message))

    def on_mux(self, m):
        t = self.now()
        with self.lock:
            self.mux.append((t, m.source, m.reason, m.armed))

    def get(self, what, since=None):
        with self.lock:
            items = list(getattr(self, what))
        if since is None:
            return items
        return [x for x in items if (x["recv"] if isinstance(x, dict) else x[0]) >= since]

    def last_diag(self, since=0.0):
        d = [x for x in self.get("diag") if x[0] >= since]
        return d[-1][1] if d else None

    def stale_value(self):
        s = self.get("stale")
        return s[-1][1] if s else None


class MuxDriver:
    """Plays the joystick (enable button) and the policy at 20 Hz for deadman_mux_node."""

    def __init__(self):
        self.joy_pub = rospy.Publisher("/joy", Joy, queue_size=10)
        self.pol_pub = rospy.Publisher("/cmd_vel_policy", Twist, queue_size=10)
        self.held = False
        self.stop = False
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self):
        rate = rospy.Rate(20)
        while not self.stop and not rospy.is_shutdown():
            j = Joy()
            j.header.stamp = rospy.Time.now()
            j.axes = [0.0] * 8
            j.buttons = [0] * 11
            j.buttons[ENABLE_BUTTON] = 1 if self.held else 0
            self.joy_pub.publish(j)
            cmd = Twist()
            cmd.linear.x = 0.2
            self.pol_pub.publish(cmd)
            try:
                rate.sleep()
            except rospy.ROSInterruptException:
                return

    def press(self):
        """A release, then a press (the mux arms on a press seen after a release)."""
        self.held = False
        time.sleep(0.4)
        self.held = True


def sim_log_lines(name="phone_sim"):
    """The stderr of the uni_phone_sim started by the .test (output="log"), if it can be found."""
    run_id = rospy.get_param("/run_id", "")
    dirs = [os.path.join(rospkg.get_log_dir(), run_id), rospkg.get_log_dir()]
    for d in dirs:
        for f in sorted(glob.glob(os.path.join(d, name + "-*-std*.log"))):
            with open(f, errors="replace") as fh:
                yield from fh.read().splitlines()


class PhoneStreamTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("check_phone_stream")
        cls.port = int(rospy.get_param("~port"))
        cls.key = pc.load_key(rospy.get_param("~key_file"))
        cls.recording = rospy.get_param("~recording")
        cls.start = float(rospy.get_param("~start"))
        cls.duration = float(rospy.get_param("~duration"))
        cls.offset_ms = float(rospy.get_param("~clock_offset_ms"))
        cls.stale_timeout = float(rospy.get_param("~stale_timeout"))
        cls.scale = int(rospy.get_param("~decode_scale"))
        cls.rec = Recorder()
        cls.mux = MuxDriver()
        cls.workdir = tempfile.mkdtemp(prefix="phone_stream_")

    @classmethod
    def tearDownClass(cls):
        cls.mux.stop = True
        shutil.rmtree(cls.workdir, ignore_errors=True)

    def assertBye(self, bye, code, text=None, what=""):
        self.assertIsNotNone(bye, "%s: closed without a BYE" % what)
        self.assertEqual(bye[0], code, "%s: BYE %r, expected code %d (%s)" % (what, bye, code, pc.BYE_NAMES[code]))
        if text:
            self.assertIn(text, bye[1], "%s: BYE reason %r" % (what, bye[1]))

    def assertReceiverAlive(self):
        # still publishing its watchdog, still accepting phones (HELLO), still registered
        t = Recorder.now()
        self.assertTrue(wait_for(lambda: self.rec.get("stale") and self.rec.get("stale")[-1][0] > t, 3.0),
                        "phone_receiver stopped publishing camera/stale")
        s = pc.connect_socket(HOST, self.port)
        try:
            self.assertEqual(pc.Reader(s).read(3.0)[0], pc.HELLO, "no HELLO from the receiver")
        finally:
            s.close()
        master = rosgraph.Master("/check_phone_stream")
        self.assertIn("/phone_receiver", [n for _, nodes in master.getSystemState()[0] for n in nodes])

    # ------------------------------------------------------------------------------------------------------------
    def test_1_known_answer_vector(self):
        """phone_clients.py reproduces the document's example byte for byte (so the doc and it agree)."""
        for name, (got, expected) in pc.known_answer_vector().items():
            self.assertEqual(got, expected, "known-answer vector: " + name)

    def test_2_stream(self):
        rec, mux = self.rec, self.mux
        rec_start = recording_start(self.recording)
        # ---- phase 1: the sim streams ----
        self.assertTrue(wait_for(lambda: rec.get("comp"), 40.0), "no compressed image from the sim within 40 s")
        t_first = rec.get("comp")[0]["recv"]
        mux.press()
        self.assertTrue(wait_for(lambda: any(m[1] == "policy" for m in rec.get("mux", t_first)), 3.0),
                        "deadman_mux did not forward the policy while frames flow: %r" % rec.get("mux")[-3:])
        adversaries = self.run_adversaries()
        t_adv1 = Recorder.now()
        diag = rec.last_diag(t_adv1 - 1.0) or {}
        self.assertIn("uni_phone_sim", diag.get("source", ""),
                      "the sim must still be the source after the adversaries: %r" % diag.get("source"))
        self.assertLess(t_adv1 - t_first, self.duration - 1.0,
                        "adversaries took too long: the sim had stopped before they were done")
        stale_during = [s for s in rec.get("stale", t_first + 0.2) if s[0] <= t_adv1 and s[1]]
        self.assertEqual(stale_during, [], "camera/stale went true while the sim streamed under attack")

        # end of the stream: stale true, mux disarmed naming the stop input
        ended = lambda: rec.stale_value() is True and rec.get("comp")[-1]["recv"] < Recorder.now() - 0.3  # noqa: E731
        self.assertTrue(wait_for(ended, self.duration + 30.0), "camera/stale never became true after the sim ended")
        comp1 = rec.get("comp")
        t_last = comp1[-1]["recv"]
        t_stale = next(t for t, v in rec.get("stale") if t > t_last and v)
        stale_latency = t_stale - t_last
        record_measurement("phone_stale_after_last_frame", latency_ms=stale_latency * 1e3)
        self.assertLessEqual(stale_latency, self.stale_timeout + 0.5,
                             "camera/stale %.3f s after the last frame" % stale_latency)
        self.assertTrue(wait_for(lambda: [m for m in rec.get("mux", t_stale)
                                          if m[1] == "none" and "/camera/stale" in m[2]], 1.5),
                        "deadman_mux reason does not name the stale camera: %r" % rec.get("mux")[-3:])
        time.sleep(0.5)
        diag_end = rec.last_diag(Recorder.now() - 0.5)
        self.assertIsNotNone(diag_end, "no diagnostics from phone_receiver")

        # ---- phase 1 checks ----
        frames, rinfo = recording_frames(self.recording, rec_start + self.start - 0.5,
                                         rec_start + self.start + self.duration + 2.0, self.workdir)
        self.assertIsNotNone(rinfo, "no camera calibration in the recording")
        index = {sha1(j): i for i, (_, j) in enumerate(frames)}
        self.assertEqual(len(index), len(frames), "the recording's frames are not all distinct")
        in_range = {sha1(j) for t, j in frames if rec_start + self.start - 1e-6 <= t < rec_start + self.start +
                    self.duration}
        self.check_phase1(comp1, rec.get("raw", t_first - 1.0), rec.get("info", t_first - 1.0), index, in_range,
                          rinfo, diag_end, adversaries)

        # ---- phase 2: this script is the phone ----
        later = [j for t, j in frames if t >= rec_start + self.start + self.duration]
        self.assertGreaterEqual(len(later), 45)
        self.phase2(later, rinfo)
        self.assertReceiverAlive()

        # ---- phase 3: a second uni_phone_sim run ----
        self.phase3(rec_start)
        self.assertReceiverAlive()
        # nothing an adversary sent was ever published
        self.assertFalse([c for c in rec.get("comp") if c["marker"]], "an adversary's JPEG was published")

    # ------------------------------------------------------------------------------------------------------------
    def run_adversaries(self):
        """Attacks while the sim is the source. Returns what each got."""
        got = {}
        port = self.port
        # A correctly keyed second phone: BYE busy after AUTH. It pipelines correctly sealed frames right behind
        # its AUTH (it knows the session keys without AUTH_OK, which never comes): none may be published.
        c = pc.PhoneClient(HOST, port, self.key, b"busy-phone")
        t0 = time.monotonic()
        c.connect(wait_auth_ok=False)
        for i in range(3):
            c.send_raw(c.seal_frame(pc.fake_jpeg(MARKER + b"busy-%d" % i), width=64, height=48))
        with self.assertRaises(pc.Closed) as cm:
            c.await_auth_ok()
        got["busy"] = (cm.exception.bye, time.monotonic() - t0)
        self.assertBye(got["busy"][0], pc.BYE_BUSY, "another source is active", "second phone")
        self.assertIsNone(c.auth_ok_seq, "the busy phone got AUTH_OK")
        # Wrong key, with a frame sealed with what that key derives.
        bye, _ = pc.wrong_key_client(HOST, port, pipelined_jpeg=pc.fake_jpeg(MARKER + b"wrong-key"))
        self.assertBye(bye, pc.BYE_AUTH_FAILED, "wrong AUTH proof", "wrong key")
        # Garbage (an HTTP request), an oversized length (refused before the body: 256-byte handshake limit),
        # a bad version, reserved bits, a FRAME before AUTH.
        bye, _, _ = pc.send_garbage(HOST, port)
        self.assertBye(bye, pc.BYE_PROTOCOL, "bad magic", "garbage")
        bye, _, _ = pc.send_oversized(HOST, port)
        self.assertBye(bye, pc.BYE_TOO_LARGE, "limit 256", "oversized length")
        bye, _, _ = pc.send_oversized(HOST, port, msg_type=pc.AUTH, length=300)
        self.assertBye(bye, pc.BYE_TOO_LARGE, None, "oversized AUTH")
        bye, _, _ = pc.send_bad_header(HOST, port, version=2)
        self.assertBye(bye, pc.BYE_PROTOCOL, "version", "bad version")
        bye, _, _ = pc.send_bad_header(HOST, port, reserved=1)
        self.assertBye(bye, pc.BYE_PROTOCOL, "reserved", "reserved bits")
        small = pc.frame_payload(1, 1, pc.fake_jpeg(MARKER + b"pre-auth", 60))
        bye, _, _ = pc._hostile(HOST, port, pc.message(pc.FRAME, small, bytes(32)))
        self.assertBye(bye, pc.BYE_PROTOCOL, "expected AUTH", "FRAME before AUTH")
        # A stalled handshake (half an AUTH) plus idle connections up to the limit of 4 unauthenticated ones: a 5th
        # (from the same address) evicts the oldest, the stalled one (BYE timeout "evicted", at once), and is served
        # a HELLO; it and the other 3 time out with BYE timeout after ~3 s.
        results = {}

        def stall(i, data):
            results[i] = pc.stall_in_handshake(HOST, port, data, timeout=10.0)

        threads = [threading.Thread(target=stall, args=(0, pc.header(pc.AUTH, 64) + b"\0" * 20))]
        threads[0].start()
        time.sleep(0.1)
        for i in (1, 2, 3):
            threads.append(threading.Thread(target=stall, args=(i, b"")))
            threads[-1].start()
        time.sleep(0.3)
        extra = pc.connect_socket(HOST, port)
        try:
            bye, secs, seen = pc.read_until_close(extra, 6.0)
        finally:
            extra.close()
        self.assertEqual(seen[:1], [pc.HELLO], "the 5th unauthenticated connection was not served")
        self.assertBye(bye, pc.BYE_TIMEOUT, "no valid AUTH", "5th unauthenticated connection")
        for t in threads:
            t.join(15.0)
        bye, secs, _ = results[0]
        self.assertBye(bye, pc.BYE_TIMEOUT, "evicted", "the oldest unauthenticated connection")
        self.assertLess(secs, 2.0)
        for i in (1, 2, 3):
            bye, secs, _ = results[i]
            self.assertBye(bye, pc.BYE_TIMEOUT, "no valid AUTH", "stalled handshake %d" % i)
            self.assertGreater(secs, 2.0)
        got["stall"] = results[0][1]
        return got

    def check_phase1(self, comp, raw, info, index, in_range, rinfo, diag, adversaries):
        scale = self.scale
        n = len(comp)
        self.assertGreater(n, 0)
        # the recording's own bytes, in order, each once, from the streamed range
        self.assertEqual([c for c in comp if c["sha1"] not in index], [], "published JPEGs that are not the "
                         "recording's frames")
        order = [index[c["sha1"]] for c in comp]
        self.assertEqual(order, sorted(set(order)), "frames out of order or repeated")
        self.assertTrue({c["sha1"] for c in comp} <= in_range, "frames from outside --start/--duration")
        self.assertTrue(all(c["format"] == "jpeg" and c["frame_id"] == "camera_optical" for c in comp))
        # rate and stamps
        stamps = [c["stamp"] for c in comp]
        # Timing from 1 s into the stream on: when its first connect fails (the receiver not listening yet),
        # uni_phone_sim sends the frames that fell due meanwhile back to back, each with a capture time read at
        # send time plus independent jitter (src/tools/uni_phone_sim.cpp, the `due` wait and phone_clock()), so
        # that burst has capture times microseconds apart, sometimes out of order. Not the receiver's doing.
        k0 = next(i for i, c in enumerate(comp) if c["recv"] >= comp[0]["recv"] + 1.0)
        st, od, cs = stamps[k0:], order[k0:], comp[k0:]
        back = [(k0 + i, (st[i + 1] - st[i]) * 1e-6, od[i + 1] - od[i], (cs[i + 1]["recv"] - cs[i]["recv"]) * 1e3)
                for i in range(len(st) - 1) if st[i + 1] <= st[i]]
        self.assertEqual(back, [], "stamps do not increase: (index, ms, frames apart, ms between arrivals)")
        gaps = [(b - a) * 1e-6 for a, b in zip(st, st[1:])]
        ideal = [(b - a) * 1000.0 / 30.0 for a, b in zip(od, od[1:])]
        self.assertLess(abs(statistics.median(gaps) - 1000.0 / 30.0), 3.0, "median stamp interval %.2f ms" %
                        statistics.median(gaps))
        span = (st[-1] - st[0]) * 1e-9
        rate = (od[-1] - od[0]) / span
        self.assertLess(abs(rate - 30.0), 3.0, "%.2f Hz over %.1f s" % (rate, span))
        worst = max(abs(g - i) for g, i in zip(gaps, ideal))
        self.assertLess(worst, 40.0, "stamp intervals vs. the recording's: off by up to %.1f ms" % worst)
        early = [(b - a) * 1e-6 for a, b in zip(stamps[:k0], stamps[1:k0 + 1])]
        if early and min(early) < 10.0:
            rospy.logwarn("uni_phone_sim burst at the start: stamp intervals %s ms", ["%.2f" % g for g in early[:20]])
        arrival_rate = (n - 1) / (comp[-1]["recv"] - comp[0]["recv"])
        self.assertGreater(arrival_rate, 27.0, "compressed images arrive at %.2f Hz" % arrival_rate)
        ages = [c["recv"] * 1e3 - c["stamp"] * 1e-6 for c in comp]
        self.assertGreaterEqual(min(ages), 0.0, "a stamp after its arrival (%.3f ms)" % min(ages))
        within = sum(1 for a in ages if a <= 50.0) / len(ages)
        record_measurement("phone_frame_age", latency_ms=statistics.median(ages), max_ms=max(ages),
                           within_50ms=within)
        self.assertGreaterEqual(within, 0.95, "only %.1f %% of frames within 50 ms of arrival (median %.1f ms, max "
                                "%.1f ms)" % (100 * within, statistics.median(ages), max(ages)))
        self.assertLess(max(ages), 500.0)
        # image_raw: decoded at 1/2, same stamps
        comp_stamps = set(stamps)
        missed = (order[-1] - order[0] + 1) - n  # frames the compressed subscriber did not see (or the node dropped)

        def same_stamps(items, what):
            # Each subscription connects on its own and may lose a frame: compare within the compressed range, where
            # a stamp without a compressed twin can only be a frame the compressed subscriber missed.
            inside = [x["stamp"] for x in items if stamps[0] <= x["stamp"] <= stamps[-1]]
            odd = [x for x in inside if x not in comp_stamps]
            self.assertGreater(len(inside), 0, what)
            self.assertLessEqual(len(odd), missed, "%s: %d of %d stamps are not compressed stamps (the compressed "
                                 "subscriber missed %d frames)" % (what, len(odd), len(inside), missed))
        w, h = 1280 // scale, 720 // scale
        self.assertGreater(len(raw), n // 3, "image_raw: %d of %d frames" % (len(raw), n))
        bad = [r for r in raw if (r["w"], r["h"], r["enc"], r["step"], r["len"]) != (w, h, "bgr8", 3 * w, 3 * w * h)]
        self.assertEqual(bad[:3], [], "image_raw not %dx%d bgr8" % (w, h))
        raw_p1 = [r for r in raw if r["recv"] <= comp[-1]["recv"] + 1.0]
        same_stamps(raw_p1, "image_raw")
        # camera_info: the recording's K scaled about pixel centres
        self.assertEqual((rinfo.width, rinfo.height), (1280, 720))
        fx, fy, cx, cy = rinfo.K[0], rinfo.K[4], rinfo.K[2], rinfo.K[5]
        s = 1.0 / scale
        K = (fx * s, 0.0, (cx + 0.5) * s - 0.5, 0.0, fy * s, (cy + 0.5) * s - 0.5, 0.0, 0.0, 1.0)
        info_p1 = [i for i in info if i["recv"] <= comp[-1]["recv"] + 1.0]
        self.assertGreater(len(info_p1), n // 2)
        for i in info_p1:
            self.assertEqual((i["w"], i["h"]), (w, h))
            self.assertTrue(all(abs(a - b) < 1e-6 for a, b in zip(i["K"], K)), "camera_info K %r, expected %r" %
                            (i["K"], K))
            self.assertTrue(all(abs(a - b) < 1e-6 for a, b in zip(i["P"], (K[0], 0, K[2], 0, 0, K[4], K[5], 0, 0, 0,
                                                                        1, 0))), "P %r" % (i["P"],))
        same_stamps(info_p1, "camera_info")
        # diagnostics: clock offset while the sim was the source
        synced = [d for t, d, _, _ in self.rec.get("diag") if d.get("clock synced") == "True" and
                  "uni_phone_sim" in d.get("source", "") and comp[0]["recv"] + 2.0 <= t <= comp[-1]["recv"]]
        self.assertTrue(synced, "no synced clock in /diagnostics while the sim streamed")
        offset = float(synced[-1]["clock offset (ms)"])
        unc = float(synced[-1]["clock uncertainty (ms)"])
        err = abs(offset - self.offset_ms)
        record_measurement("phone_clock_offset_error", error_ms=err, uncertainty_ms=unc,
                           samples=int(synced[-1]["clock samples"]))
        self.assertLess(err, 2.0, "clock offset %.3f ms, simulated %.3f ms (uncertainty %.3f ms)" %
                        (offset, self.offset_ms, unc))
        # counters: the attacks are counted, every frame accounted for
        num = lambda k: int(diag[k])  # noqa: E731
        self.assertGreaterEqual(num("authentication failures"), 1)
        self.assertGreaterEqual(num("busy rejections"), 1)
        self.assertGreaterEqual(num("protocol errors"), 6)
        self.assertGreaterEqual(num("timeouts"), 4)
        self.assertEqual(num("decode errors"), 0)
        received, published = num("frames received"), num("frames published")
        dropped = num("frames dropped (latest only)")
        self.assertEqual(received, published + dropped, "frames received %d != published %d + dropped %d" %
                         (received, published, dropped))
        span_frames = order[-1] - order[0] + 1
        self.assertGreaterEqual(n, 0.9 * span_frames, "%d of the %d frames between the first and the last one "
                                "received" % (n, span_frames))
        sent = [int(m.group(1)) for line in sim_log_lines() for m in [re.search(r"done: (\d+) frames sent", line)] if m]
        if sent:
            self.assertLessEqual(abs(sent[-1] - received), 1, "the sim sent %d frames, the receiver got %d" %
                                 (sent[-1], received))
            self.assertGreater(sent[-1], 0.8 * 30 * self.duration)
        else:
            rospy.logwarn("uni_phone_sim's log not found: its frame count is not compared")
        self.assertGreater(received, 0.7 * 30 * self.duration)

    # ------------------------------------------------------------------------------------------------------------
    def phase2(self, jpegs, rinfo):
        rec = self.rec
        K = (rinfo.K[0], rinfo.K[4], rinfo.K[2], rinfo.K[5])
        full = dict(width=1280, height=720, intrinsics=K)
        # a legitimate phone: frames flow again, with gaps in seq (allowed), PINGs answered
        t0 = Recorder.now()
        c = pc.PhoneClient(HOST, self.port, self.key, b"py-phone")
        c.connect()
        self.assertEqual(c.auth_ok_seq, 1)
        self.assertEqual((c.hello["max_payload"], c.hello["ping_interval_ms"]), (8 << 20, 250))
        sent = c.stream(jpegs[:20], **full)
        c.send_seq += 5  # a gap
        sent += c.stream(jpegs[20:30], **full)
        c.service(0.3)
        self.assertGreaterEqual(c.pings, 2, "no PINGs in 1.3 s")
        self.assertEqual(c.ping_seqs[0], 2, "the first PING shares the laptop's counter with AUTH_OK")
        wait_for(lambda: rec.get("comp", t0), 2.0)
        want = {sha1(j) for j in jpegs[:30]}
        published = [x["sha1"] for x in rec.get("comp", t0)]
        self.assertTrue(set(published) <= want)
        self.assertGreaterEqual(len(published), 20, "only %d of 30 frames published" % len(published))
        self.assertTrue(wait_for(lambda: [s for s in rec.get("stale", t0) if s[1] is False], 2.0),
                        "stale did not go false for the Python phone")
        # an exact replay of the last FRAME: closed (BYE protocol error, "replay"), not published again
        last = sent[-1]
        c.send_raw(last)
        bye, _ = c.wait_close(3.0, answer=True)
        self.assertBye(bye, pc.BYE_PROTOCOL, "replay", "exact replay")
        time.sleep(0.3)
        self.assertLessEqual([x["sha1"] for x in rec.get("comp", t0)].count(sha1(jpegs[29])), 1, "replay published")

        # a reordered (older seq, correctly sealed) frame
        c = pc.PhoneClient(HOST, self.port, self.key, b"py-reorder").connect()
        c.stream(jpegs[30:33], **full)
        c.send_raw(c.seal_frame(pc.mark_jpeg(jpegs[33], MARKER + b"reorder"), seq=1, **full))
        bye, _ = c.wait_close(3.0, answer=True)
        self.assertBye(bye, pc.BYE_PROTOCOL, "replay", "reordered frame")

        # a bad tag (one bit flipped)
        c = pc.PhoneClient(HOST, self.port, self.key, b"py-badtag").connect()
        c.stream(jpegs[33:35], **full)
        data = bytearray(c.seal_frame(pc.mark_jpeg(jpegs[35], MARKER + b"badtag"), **full))
        data[-1] ^= 1
        c.send_raw(bytes(data))
        bye, _ = c.wait_close(3.0, answer=True)
        self.assertBye(bye, pc.BYE_PROTOCOL, "bad tag", "bad tag")

        # a payload byte changed after sealing (tampering): bad tag too
        c = pc.PhoneClient(HOST, self.port, self.key, b"py-tamper").connect()
        data = bytearray(c.seal_frame(pc.mark_jpeg(jpegs[36], MARKER + b"tamper"), **full))
        data[pc.HEADER_SIZE + 8] ^= 0x40  # capture_time_ns
        c.send_raw(bytes(data))
        bye, _ = c.wait_close(3.0, answer=True)
        self.assertBye(bye, pc.BYE_PROTOCOL, "bad tag", "tampered frame")

        # a frame sealed in one session, sent in another
        a = pc.PhoneClient(HOST, self.port, self.key, b"py-session-a").connect()
        recorded = a.seal_frame(pc.mark_jpeg(jpegs[37], MARKER + b"other-session"), **full)
        a.close()
        time.sleep(0.1)
        b = pc.PhoneClient(HOST, self.port, self.key, b"py-session-b").connect()
        b.send_raw(recorded)
        bye, _ = b.wait_close(3.0, answer=True)
        self.assertBye(bye, pc.BYE_PROTOCOL, "bad tag", "frame from another session")

        # an oversized FRAME after AUTH (over HELLO's max_payload): BYE too large before the body is read
        c = pc.PhoneClient(HOST, self.port, self.key, b"py-oversized").connect()
        c.send_raw(pc.header(pc.FRAME, c.hello["max_payload"] + 1) + MARKER + b"oversized")
        bye, _ = c.wait_close(3.0, answer=True)
        self.assertBye(bye, pc.BYE_TOO_LARGE, None, "oversized FRAME")

        # a PING reflected back to the laptop: refused (direction)
        c = pc.PhoneClient(HOST, self.port, self.key, b"py-reflect").connect()
        t, hdr, payload, tag, _ = c.reader.read(2.0)
        self.assertEqual(t, pc.PING)
        c.send_raw(hdr + payload + tag)
        bye, _ = c.wait_close(3.0, answer=True)
        self.assertBye(bye, pc.BYE_PROTOCOL, None, "reflected PING")

        # a source stalled mid-frame for > 1 s is replaced by a new phone (BYE replaced)
        a = pc.PhoneClient(HOST, self.port, self.key, b"py-stalled").connect()
        a.stream(jpegs[38:40], **full)
        half = a.seal_frame(pc.mark_jpeg(jpegs[40], MARKER + b"stalled"), **full)
        a.send_raw(half[:len(half) // 2])
        time.sleep(1.4)
        b = pc.PhoneClient(HOST, self.port, self.key, b"py-newcomer").connect()
        bye, _ = a.wait_close(3.0)
        self.assertBye(bye, pc.BYE_REPLACED, None, "silent source")
        t_b = Recorder.now()
        b.stream(jpegs[41:45], **full)
        self.assertTrue(wait_for(lambda: {x["sha1"] for x in rec.get("comp", t_b)} & {sha1(j) for j in jpegs[41:45]},
                                 2.0), "the newcomer's frames are not published")
        # frames without size and intrinsics: size from the JPEG, camera_info uncalibrated (K = 0)
        t_n = Recorder.now()
        b.stream(jpegs[:8])
        time.sleep(0.3)
        infos = rec.get("info", t_n)
        self.assertTrue(infos, "no camera_info for frames without intrinsics")
        w, h = 1280 // self.scale, 720 // self.scale
        self.assertEqual((infos[-1]["w"], infos[-1]["h"]), (w, h))
        self.assertEqual(infos[-1]["K"], (0.0,) * 9, "camera_info K must be 0 without intrinsics or calibration")
        raws = rec.get("raw", t_n)
        self.assertTrue(raws and (raws[-1]["w"], raws[-1]["h"]) == (w, h))
        # a source stalled mid-frame with nobody to replace it: BYE timeout after ~idle_timeout
        b.send_raw(b.seal_frame(jpegs[8])[:1000])
        bye, secs = b.wait_close(8.0)
        self.assertBye(bye, pc.BYE_TIMEOUT, "stalled", "stalled mid-frame")
        record_measurement("phone_stall_detect", latency_ms=secs * 1e3)
        self.assertGreater(secs, 1.0)
        self.assertLess(secs, 5.0)
        time.sleep(0.3)
        diag = rec.last_diag(Recorder.now() - 0.3)
        self.assertGreaterEqual(int(diag["protocol errors"]), 12)
        self.assertEqual(int(diag["frames received"]), int(diag["frames published"]) +
                         int(diag["frames dropped (latest only)"]))
        self.assertEqual(int(diag["decode errors"]), 0)

    # ------------------------------------------------------------------------------------------------------------
    def phase3(self, rec_start):
        rec, mux = self.rec, self.mux
        self.assertTrue(wait_for(lambda: rec.stale_value() is True, 3.0), "stale before the second run")
        t0 = Recorder.now()
        p = subprocess.Popen([tool("uni_phone_sim"), self.recording, "--key-file", rospy.get_param("~key_file"),
                              "--port", str(self.port), "--start", "40", "--duration", "4", "--clock-offset", "-5.5",
                              "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            self.assertTrue(wait_for(lambda: rec.get("comp", t0), 15.0), "no frame from the second sim run")
            self.assertTrue(wait_for(lambda: [s for s in rec.get("stale", t0) if s[1] is False], 2.0),
                            "stale did not go false again")
            # the mux stays disarmed with the button still held: re-arming needs a new press
            time.sleep(0.5)
            self.assertFalse([m for m in rec.get("mux", t0) if m[1] == "policy"], "re-armed without a new press")
            t_press = Recorder.now()
            mux.press()
            self.assertTrue(wait_for(lambda: [m for m in rec.get("mux", t_press) if m[1] == "policy"], 2.0),
                            "a new press did not arm while frames flow")
            out, _ = p.communicate(timeout=30)
        finally:
            if p.poll() is None:
                p.kill()
                p.wait()
        self.assertEqual(p.returncode, 0, out)
        m = re.search(r"done: (\d+) frames sent", out)
        self.assertTrue(m, out)
        comp = rec.get("comp", t0)
        self.assertGreaterEqual(len(comp), int(m.group(1)) * 0.8, out)
        synced = [d for t, d, _, _ in rec.get("diag", t0) if d.get("clock synced") == "True"]
        self.assertTrue(synced)
        self.assertLess(abs(float(synced[-1]["clock offset (ms)"]) + 5500.0), 2.0,
                        "the clock offset is not re-estimated for a new session")

    # ------------------------------------------------------------------------------------------------------------
    def test_3_undecodable_frames_not_published(self):
        """docs/phone-protocol.md, FRAME: "a JPEG that does not decode is counted as a decode error and not
        published": nothing of such a frame is published, and camera/stale stays true on a stream of them."""
        rec = self.rec
        self.assertTrue(wait_for(lambda: rec.stale_value() is True, 15.0))
        t0 = Recorder.now()
        c = pc.PhoneClient(HOST, self.port, self.key, b"py-undecodable").connect()
        c.stream([pc.fake_jpeg(b"not an image %d" % i) for i in range(30)])
        c.close()
        time.sleep(0.5)
        diag = rec.last_diag(Recorder.now() - 0.3)
        self.assertGreater(int(diag["decode errors"]), 0)
        self.assertEqual(rec.get("raw", t0), [])
        self.assertFalse([s for s in rec.get("stale", t0) if s[1] is False], "camera/stale false without an image")
        self.assertEqual(rec.get("comp", t0), [], "undecodable frames published on image_raw/compressed")

    def test_4_corrupt_body_without_raw_subscribers(self):
        """With nobody on camera/image_raw, a frame whose JPEG headers are fine but whose body is not still has to
        decode (at 1/8 scale) before it is published: nothing on image_raw/compressed, camera/stale stays true."""
        rec = self.rec
        rec.raw_sub.unregister()
        self.assertTrue(wait_for(lambda: rec.stale_value() is True, 15.0))
        time.sleep(1.0)  # the receiver sees the subscriber gone
        diag = rec.last_diag(Recorder.now() - 1.0) or {}
        errors_before = int(diag.get("decode errors", "0"))
        t0 = Recorder.now()
        c = pc.PhoneClient(HOST, self.port, self.key, b"py-corrupt-body").connect()
        c.stream([pc.corrupt_body_jpeg(MARKER + b"corrupt-%d" % i, i) for i in range(30)])
        c.close()
        time.sleep(0.5)
        diag = rec.last_diag(Recorder.now() - 0.3)
        self.assertGreaterEqual(int(diag["decode errors"]) - errors_before, 10, diag)
        self.assertEqual(rec.get("comp", t0), [], "frames with a corrupt body published on image_raw/compressed")
        self.assertFalse([s for s in rec.get("stale", t0) if s[1] is False], "camera/stale false on corrupt frames")


if __name__ == "__main__":
    rostest.rosrun("uni_nav", "check_phone_stream", PhoneStreamTest, sys.argv)
