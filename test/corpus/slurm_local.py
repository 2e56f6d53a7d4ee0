"""A single-node Slurm cluster on localhost for tests and benchmarks (/work/shared/docs/slurm-single-node.md): munged,
slurmctld and slurmd from Debian's munge and slurm-wlm, run in the foreground as children of this process, configured
in a temporary directory (free ports, the state and spool there). Every process it starts -- and every job process,
which inherits the marker variable UNI_CORPUS_SLURM_MARK -- is stopped by its id in stop(), which runs on every exit
path (context manager, atexit, SIGTERM / SIGINT / SIGHUP).

    with SlurmCluster() as c:          # raises SlurmError (with the daemons' logs) if the node does not come up
        subprocess.run(["sbatch", ...], env=c.env)
"""
import atexit
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import time

MARK = "UNI_CORPUS_SLURM_MARK"


class SlurmError(Exception):
    pass


def free_port():
    s = socket.socket()
    s.bind(("", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def machine_memory_mb():
    with open("/proc/meminfo") as f:
        for line in f:
            if line.startswith("MemTotal:"):
                return int(line.split()[1]) // 1024
    return 2048


class SlurmCluster:
    def __init__(self, cpus=2, base_dir=None, keep=False):
        self.cpus = cpus
        self.dir = tempfile.mkdtemp(prefix="uc_slurm_", dir=base_dir or "/tmp")
        os.chmod(self.dir, 0o755)  # munged wants its socket's folder searchable by all
        self.keep = keep
        self.procs = []
        self.stopped = False
        self.env = None
        self._old_handlers = {}

    # --- configuration ---
    def _write_config(self):
        d = self.dir
        for sub in ("state", "spool", "logs"):
            os.makedirs(os.path.join(d, sub))
        key = os.path.join(d, "munge.key")
        with open(key, "wb") as f:
            f.write(os.urandom(1024))
        os.chmod(key, 0o400)
        host = socket.gethostname().split(".")[0]
        self.host = host
        conf = os.path.join(d, "slurm.conf")
        mem = max(512, machine_memory_mb() - 2048)
        lines = [
            "ClusterName=uc%d" % (os.getpid() % 100000),
            "SlurmctldHost=%s" % host,
            "SlurmctldPort=%d" % free_port(),
            "SlurmdPort=%d" % free_port(),
            "SlurmUser=root",
            "AuthType=auth/munge",
            "CredType=cred/munge",
            "AuthInfo=socket=%s" % os.path.join(d, "munge.socket"),
            "StateSaveLocation=%s" % os.path.join(d, "state"),
            "SlurmdSpoolDir=%s" % os.path.join(d, "spool"),
            "SlurmctldPidFile=%s" % os.path.join(d, "slurmctld.pid"),
            "SlurmdPidFile=%s" % os.path.join(d, "slurmd.pid"),
            "SlurmctldLogFile=%s" % os.path.join(d, "logs", "slurmctld.log"),
            "SlurmdLogFile=%s" % os.path.join(d, "logs", "slurmd.log"),
            "ProctrackType=proctrack/linuxproc",
            "TaskPlugin=task/none",
            "JobAcctGatherType=jobacct_gather/none",
            "SelectType=select/cons_tres",
            "SelectTypeParameters=CR_Core",
            "ReturnToService=2",
            "MpiDefault=none",
            "SchedulerParameters=sched_interval=1",
            "NodeName=%s CPUs=%d RealMemory=%d State=UNKNOWN" % (host, self.cpus, mem),
            "PartitionName=local Nodes=%s Default=YES State=UP MaxTime=INFINITE" % host,
        ]
        with open(conf, "w") as f:
            f.write("\n".join(lines) + "\n")
        self.conf = conf
        env = dict(os.environ)
        env["SLURM_CONF"] = conf
        env[MARK] = self.dir
        self.env = env

    def _spawn(self, argv, name):
        missing = shutil.which(argv[0], path="/usr/sbin:/usr/bin:/sbin:/bin:" + os.environ.get("PATH", ""))
        if not missing:
            raise SlurmError("%s not found: install Debian's munge and slurm-wlm (scripts/setup.sh --tests)" % argv[0])
        out = open(os.path.join(self.dir, "logs", name + ".stdout"), "w")
        p = subprocess.Popen([missing] + argv[1:], stdout=out, stderr=subprocess.STDOUT, env=self.env,
                             stdin=subprocess.DEVNULL, start_new_session=True)
        self.procs.append((name, p))
        return p

    def logs(self):
        text = []
        for root, _dirs, files in os.walk(os.path.join(self.dir, "logs")):
            for f in sorted(files):
                try:
                    with open(os.path.join(root, f), errors="replace") as fh:
                        body = fh.read()[-3000:]
                except OSError:
                    continue
                text.append("--- %s ---\n%s" % (f, body))
        return "\n".join(text)

    def start(self, timeout=60):
        self._install_handlers()
        atexit.register(self.stop)
        self._write_config()
        d = self.dir
        self._spawn(["munged", "-F", "--key-file=%s" % os.path.join(d, "munge.key"),
                     "--socket=%s" % os.path.join(d, "munge.socket"),
                     "--pid-file=%s" % os.path.join(d, "munged.pid"),
                     "--log-file=%s" % os.path.join(d, "logs", "munged.log"),
                     "--seed-file=%s" % os.path.join(d, "munge.seed")], "munged")
        deadline = time.monotonic() + timeout
        while not os.path.exists(os.path.join(d, "munge.socket")):
            self._check_alive()
            if time.monotonic() > deadline:
                raise SlurmError("munged did not create its socket in %d s\n%s" % (timeout, self.logs()))
            time.sleep(0.1)
        self._spawn(["slurmctld", "-D", "-f", self.conf], "slurmctld")
        time.sleep(0.5)
        self._spawn(["slurmd", "-D", "-f", self.conf], "slurmd")
        last = ""
        while True:
            self._check_alive()
            p = subprocess.run(["sinfo", "-h", "-o", "%t"], capture_output=True, text=True, env=self.env)
            last = (p.stdout + p.stderr).strip()
            if p.returncode == 0 and last in ("idle", "mix", "alloc"):
                return self
            if time.monotonic() > deadline:
                raise SlurmError("the Slurm node is not idle after %d s (sinfo: %r)\n%s" % (timeout, last,
                                                                                          self.logs()))
            time.sleep(0.5)

    def _check_alive(self):
        for name, p in self.procs:
            if p.poll() is not None:
                raise SlurmError("%s exited with status %d\n%s" % (name, p.returncode, self.logs()))

    # --- clean up ---
    def _marked_pids(self):
        """Processes whose environment carries this cluster's marker: the daemons, slurmstepd and the jobs."""
        pids = []
        me = os.getpid()
        needle = ("%s=%s" % (MARK, self.dir)).encode()
        for entry in os.listdir("/proc"):
            if not entry.isdigit() or int(entry) == me:
                continue
            try:
                with open("/proc/%s/environ" % entry, "rb") as f:
                    if needle in f.read().split(b"\0"):
                        pids.append(int(entry))
            except OSError:
                continue
        return pids

    def stop(self):
        if self.stopped or self.env is None:
            self.stopped = True
            return
        self.stopped = True
        try:
            subprocess.run(["scancel", "--full", "--quiet", "-u", "root"], env=self.env, capture_output=True,
                           timeout=10)
        except (OSError, subprocess.TimeoutExpired):
            pass
        for name, p in reversed(self.procs):
            if p.poll() is None:
                p.terminate()
        deadline = time.monotonic() + 10
        for name, p in self.procs:
            try:
                p.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        # Job processes and step daemons that outlived slurmd, one by one by their id.
        for _round in range(3):
            left = self._marked_pids()
            if not left:
                break
            for pid in left:
                try:
                    os.kill(pid, signal.SIGKILL if _round else signal.SIGTERM)
                except OSError:
                    pass
            time.sleep(0.5)
        self._restore_handlers()
        if not self.keep:
            shutil.rmtree(self.dir, ignore_errors=True)

    def leftover(self):
        """After stop(): processes of this cluster still alive (should be none)."""
        alive = [name for name, p in self.procs if p.poll() is None]
        return alive + ["pid %d" % p for p in self._marked_pids()]

    def _install_handlers(self):
        def handler(signum, _frame):
            self.stop()
            raise SystemExit(128 + signum)
        for s in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
            try:
                self._old_handlers[s] = signal.signal(s, handler)
            except ValueError:  # not the main thread
                pass

    def _restore_handlers(self):
        for s, h in self._old_handlers.items():
            try:
                signal.signal(s, h)
            except (ValueError, TypeError):
                pass
        self._old_handlers = {}

    def __enter__(self):
        try:
            return self.start()
        except BaseException:
            self.stop()
            raise

    def __exit__(self, *exc):
        self.stop()
        return False
