#!/usr/bin/env python3
"""wheelchair.launch split across two machines, run on one: killing the laptop half zeros the chair.

Usage: check_wheelchair_split.py MODELS_DIR TOPOMAP_DIR RECORDING KEY_FILE
Starts its own master (a free port) and the two halves of launch/wheelchair.launch as two roslaunch processes in two
namespaces, as the two computers would run them (both <machine>s are localhost here):
  /chair   side:=chair: joystick_node on a FIFO (the checker's joystick), deadman_mux_node (Joy only from
           /chair/joystick, the laptop's topics under /laptop), sim_chair_node as the chair
  /laptop  side:=laptop: phone_receiver_node, policy_node (random-initialised ViNT on the sample topological map),
           waypoint_controller_node, robot model
and uni_phone_sim streaming the sample recording (the phone). Once the stop inputs clear, the checker presses the
enable button on the joystick and waits for the mux to forward the policy; then it kills the laptop half at once
(SIGKILL to its roslaunch and to every node under /laptop, in one loop: the laptop lost power). The chair half must
zero cmd_vel within ~policy_timeout (0.5 s) plus a cycle, say why (policy command timeout), keep publishing zeros at
20 Hz, and not move again. Prints the kill-to-zero time (and appends it to $UNI_NAV_MEASUREMENTS). An attempt in which
a stop input had reported stale (a policy starved of CPU) within 1 s before the kill and disarmed the mux for that
reason is inconclusive and repeated with a fresh laptop half, up to 3 times."""
import json
import os
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
import xmlrpc.client

POLICY_TIMEOUT = 0.5  # config/deadman_mux.yaml
CYCLE = 0.05          # the mux at 20 Hz
SLACK = 0.15          # s of scheduling slack on a loaded 2-core machine (torch runs beside the chain)
ENABLE = 5
ATTEMPTS = 3          # see attempt(): a policy that went stale on its own just before the kill


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def js_event(value, etype, number):
    return struct.pack("<IhBB", 0, value, etype, number)


class Checker:
    def __init__(self, models, topomap, recording, key_file):
        self.models, self.topomap, self.recording, self.key_file = models, topomap, recording, key_file
        self.procs = {}
        self.failures = []
        self.lock = threading.Lock()
        self.cmd, self.state, self.stale = [], [], {}

    # --- processes -------------------------------------------------------------------------------------------------
    def start(self, name, args, ns=None, log=None):
        env = dict(os.environ)
        if ns:
            env["ROS_NAMESPACE"] = ns
        out = open(os.path.join(self.tmp, name + ".log"), "w")
        self.procs[name] = subprocess.Popen(args, env=env, stdout=out, stderr=subprocess.STDOUT,
                                            start_new_session=True)

    def stop_all(self):
        for name, p in reversed(list(self.procs.items())):
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGINT)
                    p.wait(15)
                except (subprocess.TimeoutExpired, ProcessLookupError):
                    try:
                        os.killpg(p.pid, signal.SIGKILL)
                    except ProcessLookupError:
                        pass

    # --- checks ----------------------------------------------------------------------------------------------------
    def check(self, ok, what):
        if not ok:
            self.failures.append(what)
            print("FAIL:", what, flush=True)
        return ok

    def wait_for(self, pred, timeout, poll=0.01):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if pred():
                return True
            time.sleep(poll)
        return False

    def since(self, store, t):
        with self.lock:
            return [(w, m) for w, m in store if w >= t]

    def run(self):
        self.tmp = tempfile.mkdtemp(prefix="uni_nav_split_")
        port, phone_port = free_port(), free_port()
        os.environ["ROS_MASTER_URI"] = "http://localhost:%d" % port
        fifo = os.path.join(self.tmp, "js0")
        os.mkfifo(fifo)
        self.start("roscore", ["roscore", "-p", str(port)])
        import rosgraph
        master = rosgraph.Master("/check_wheelchair_split")
        if not self.wait_for(lambda: self.master_up(master), 30.0, poll=0.2):
            return self.check(False, "roscore did not come up")
        self.start("chair", ["roslaunch", "uni_nav", "wheelchair.launch", "side:=chair", "laptop_ns:=/laptop",
                             "sim_chair:=true", "joy_device:=" + fifo, "output:=log"], ns="/chair")
        self.phone_port = phone_port
        self.start_laptop()
        self.start("phone", ["rosrun", "uni_nav", "uni_phone_sim", self.recording, "--key-file", self.key_file,
                             "--port", str(phone_port), "--loop", "--quiet"])

        import rospy
        from geometry_msgs.msg import Twist
        from std_msgs.msg import Bool
        from uni_nav.msg import MuxState
        rospy.init_node("check_wheelchair_split", disable_signals=True)

        def store(s):
            def cb(msg):
                with self.lock:
                    s.append((time.monotonic(), msg))
            return cb
        rospy.Subscriber("/chair/cmd_vel", Twist, store(self.cmd), queue_size=100, tcp_nodelay=True)
        rospy.Subscriber("/chair/deadman_mux/state", MuxState, store(self.state), queue_size=100, tcp_nodelay=True)
        self.stale_log = []  # (receive time, topic, value)

        def on_stale(m, topic):
            self.stale[topic] = m.data
            with self.lock:
                self.stale_log.append((time.monotonic(), topic, m.data))
        for topic in ("/laptop/camera/stale", "/laptop/waypoint_controller/stale"):
            rospy.Subscriber(topic, Bool, on_stale, topic, queue_size=10)

        # The chair's joystick: joystick_node opens the FIFO; every button and axis released.
        fd = None
        deadline = time.monotonic() + 60
        while fd is None and time.monotonic() < deadline:
            try:
                fd = os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)
            except OSError:
                time.sleep(0.05)
        if not self.check(fd is not None, "joystick_node never opened its device"):
            return False
        os.write(fd, b"".join(js_event(0, 0x81, b) for b in range(11)) +
                 b"".join(js_event(0, 0x82, a) for a in range(8)))

        # A policy starved of CPU (a loaded CI machine) may let its waypoints go stale on its own just before the
        # kill; the mux then stops for that reason, not for the laptop's death: such an attempt is inconclusive and
        # is repeated with a fresh laptop half (at most ATTEMPTS times).
        for attempt in range(1, ATTEMPTS + 1):
            verdict = self.attempt(master, fd, attempt)
            if verdict != "inconclusive":
                break
            self.start_laptop()
        os.close(fd)
        self.check(verdict != "inconclusive", "%d attempts, each disarmed by a stale input before the kill" % ATTEMPTS)
        return not self.failures

    def start_laptop(self):
        self.stale.clear()
        self.start("laptop", ["roslaunch", "uni_nav", "wheelchair.launch", "side:=laptop",
                              "model_file:=" + os.path.join(self.models, "gnm_random.pt"),
                              "topomap_dir:=" + self.topomap, "key_file:=" + self.key_file,
                              "bind_address:=127.0.0.1", "port:=%d" % self.phone_port, "output:=log"], ns="/laptop")

    def attempt(self, master, fd, attempt):
        """One press and one death of the laptop half: "ok", "failed" or "inconclusive"."""
        # Start-up: the policy loads and waypoints flow (on a loaded machine this takes a while).
        clear = self.wait_for(lambda: self.stale.get("/laptop/camera/stale") is False and
                              self.stale.get("/laptop/waypoint_controller/stale") is False, 240.0, poll=0.1)
        if not self.check(clear, "the laptop's stop inputs did not clear (camera %r, controller %r)" % (
                self.stale.get("/laptop/camera/stale"), self.stale.get("/laptop/waypoint_controller/stale"))):
            return "failed"
        # Press (released first, as the mux requires; again if a stop input refused the press).
        armed = False
        for _ in range(5):
            t = time.monotonic()
            os.write(fd, js_event(0, 0x01, ENABLE))
            time.sleep(0.3)
            os.write(fd, js_event(1, 0x01, ENABLE))
            armed = self.wait_for(lambda: any(m.armed and m.source == "policy" for _, m in self.since(self.state, t)),
                                  3.0)
            if armed:
                break
        if not self.check(armed, "the mux did not arm on the joystick's press (reasons %r)" % [
                m.reason for _, m in self.since(self.state, 0)][-3:]):
            return "failed"
        time.sleep(2.0)
        t = time.monotonic()
        moving = any(m.linear.x != 0.0 or m.angular.z != 0.0 for _, m in self.since(self.cmd, t - 2.0))

        # The laptop dies: its roslaunch and every node under /laptop, SIGKILL, in one loop.
        pids = self.laptop_pids(master)
        self.check(len(pids) >= 4, "found only %d laptop nodes: %s" % (len(pids), pids))
        t_kill = time.monotonic()
        os.kill(self.procs["laptop"].pid, signal.SIGKILL)
        for pid in pids.values():
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        kill_span = time.monotonic() - t_kill
        ok = self.wait_for(lambda: any(not m.armed for _, m in self.since(self.state, t_kill)), 3.0)
        if not self.check(ok, "the mux did not disarm within 3 s of the laptop's death"):
            return "failed"
        w_state, st = next((w, m) for w, m in self.since(self.state, t_kill) if not m.armed)

        def zeros():
            return [w for w, m in self.since(self.cmd, t_kill) if m.linear.x == 0.0 and m.angular.z == 0.0]
        self.wait_for(lambda: zeros(), 1.0)  # the state and the command of a cycle arrive on two connections
        z = zeros()
        lat = (z[0] if z else w_state) - t_kill
        print("check_wheelchair_split: attempt %d: %d laptop nodes killed in %.1f ms; moving before: %s; the chair's "
              "first zero %.1f ms after the kill (policy_timeout %.0f ms); reason: %s" % (
                  attempt, len(pids), kill_span * 1e3, moving, lat * 1e3, POLICY_TIMEOUT * 1e3, st.reason), flush=True)
        with self.lock:
            stale_before = [(w - t_kill, topic) for w, topic, v in self.stale_log if v and t_kill - 1.0 <= w <= t_kill]
        if "policy command timeout" not in st.reason and "stale true" in st.reason and stale_before:
            print("check_wheelchair_split: attempt %d inconclusive: %s reported stale %.3f s before the kill" % (
                attempt, stale_before[-1][1], -stale_before[-1][0]), flush=True)
            return "inconclusive"
        self.check(z, "no zero cmd_vel after the kill")
        record = os.environ.get("UNI_NAV_MEASUREMENTS")
        if record:
            with open(record, "a") as f:
                f.write(json.dumps({"kind": "split_laptop_kill_to_zero", "latency_ms": round(lat * 1e3, 2),
                                    "moving_before": moving}) + "\n")
        self.check("policy command timeout" in st.reason, "reason %r: not the policy timeout" % st.reason)
        self.check(lat <= POLICY_TIMEOUT + CYCLE + SLACK,
                   "zero %.3f s after the laptop died: more than the policy timeout + a cycle" % lat)
        self.check(lat >= POLICY_TIMEOUT - 2 * CYCLE, "zero %.3f s after the kill: before the policy timeout?" % lat)
        # The chair half lives on: zeros at 20 Hz, never armed again.
        time.sleep(2.0)
        after = self.since(self.cmd, z[0] if z else t_kill)
        self.check(len(after) >= 30, "the chair half stopped publishing cmd_vel (%d in 2 s)" % len(after))
        self.check(all(m.linear.x == 0.0 and m.angular.z == 0.0 for _, m in after), "moved after the laptop died")
        self.check(not any(m.armed for _, m in self.since(self.state, w_state)), "re-armed after the laptop died")
        self.check(self.procs["chair"].poll() is None, "the chair's roslaunch died with the laptop")
        return "ok" if not self.failures else "failed"

    @staticmethod
    def master_up(master):
        try:
            master.getPid()
            return True
        except Exception:  # noqa: BLE001 (not up yet)
            return False

    @staticmethod
    def laptop_pids(master):
        pubs, subs, srvs = master.getSystemState()
        nodes = {n for _, ns in pubs + subs + srvs for n in ns if n.startswith("/laptop/")}
        pids = {}
        for n in sorted(nodes):
            try:
                code, _, pid = xmlrpc.client.ServerProxy(master.lookupNode(n)).getPid("/check_wheelchair_split")
                if code == 1:
                    pids[n] = pid
            except Exception:  # noqa: BLE001 (a node going away)
                pass
        return pids


def main():
    c = Checker(*sys.argv[1:5])
    try:
        ok = c.run()
    finally:
        c.stop_all()
    if not ok:
        print("check_wheelchair_split: FAILED (%d); logs in %s" % (len(c.failures), c.tmp))
        for name in ("chair", "laptop"):
            path = os.path.join(c.tmp, name + ".log")
            if os.path.exists(path):
                print("--- %s.log (tail)" % name)
                print("".join(open(path).readlines()[-25:]))
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
