"""The logic of uni_corpus (docs/corpus.md): a corpus of phone recordings (a manifest or a folder) through the project's
tools, per recording and step, into one output tree; resumable, idempotent, locally in parallel or as a Slurm array.

Pieces: the manifest (load_manifest), the options (Options.validate), file fingerprints (fingerprint), the steps of a
recording and their keys (plan_recording, process_recording), the corpus-level steps and the summary (collect), the
local process pool (run_local) and the Slurm job scripts (slurm_scripts, submit_slurm). The tools themselves are run
as subprocesses; nothing here re-implements them. Python 3 standard library + python3-yaml.
"""
import concurrent.futures
import csv
import errno
import fcntl
import hashlib
import json
import os
import re
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.realpath(__file__)))
import training_data as ut  # noqa: E402  (find_tool, ArgumentParser, InputError: shared with uni_export)

EXIT_OK, EXIT_FAILURE, EXIT_INPUT, EXIT_USAGE = 0, 1, 2, 64
KEY_FORMAT = "uni_corpus key 1"
STATUS_FORMAT = "uni_corpus status 1"
CONFIG_FORMAT = "uni_corpus config 1"

# Per-recording steps in the order they run; what each needs (steps that must run before it in the same plan).
STEPS = ("validate", "recover", "anonymize", "export", "report", "audit")
DEFAULT_STEPS = ("validate", "recover", "anonymize", "export", "report")
NEEDS = {"export": ("recover",), "report": ("recover",)}
# Corpus-level steps, after the recordings (collect): over the recordings that are done.
CORPUS_STEPS = ("dataset", "corpus_report")
TOOLS = {"validate": ("uni_mcap",), "recover": ("uni_recover",), "anonymize": ("uni_anonymize",),
         "export": ("mcap_to_bag",), "report": ("uni_dataset_report", "uni_mcap"), "audit": ("uni_audit",),
         "dataset": ("uni_export", "mcap_to_bag"), "corpus_report": ("uni_dataset_report", "uni_mcap")}
TRAJECTORY_SOURCES = ("recover", "ground-truth")
MANIFEST_FIELDS = ("path", "name", "outing", "operator", "city", "rig", "split")
SPLITS = ("", "train", "test")
# Quick fingerprints read the first and last MiB; files up to twice that are hashed whole.
HEAD_TAIL = 1 << 20
SMALL_FILE = 2 * HEAD_TAIL
# Tool exit status 2 / 64 (bad input, usage): the step is not retried while its key is unchanged (--retry-failed).
DETERMINISTIC_RC = (2, 64)


class UsageError(Exception):
    """Bad options (exit status 64)."""


def log(text):
    sys.stderr.write("uni_corpus: %s\n" % text)
    sys.stderr.flush()


# --- Small file helpers -------------------------------------------------------------------------------------------

def write_json(path, obj):
    """Atomically: path.partial, fsync, rename."""
    tmp = path + ".partial"
    with open(tmp, "w") as f:
        json.dump(obj, f, indent=1, sort_keys=True)
        f.write("\n")
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def write_text(path, text):
    tmp = path + ".partial"
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def read_json(path, default=None):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return default


def remove_tree(path):
    if os.path.isdir(path) and not os.path.islink(path):
        shutil.rmtree(path, ignore_errors=True)
    elif os.path.lexists(path):
        os.remove(path)


def sha256_json(obj):
    return hashlib.sha256(json.dumps(obj, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


# --- Fingerprints -------------------------------------------------------------------------------------------------

def fingerprint(path, mode="quick", cache=None):
    """What a step's key knows about an input file. Small files (<= 2 MiB): size + SHA-256 of the content. Bigger:
    mode 'quick' = size + mtime_ns + SHA-256 of the first and last MiB (a multi-GB recording costs two reads of 1 MiB;
    touching or copying it without -p changes the key); mode 'full' = size + SHA-256 of the content, computed once
    per (path, size, mtime_ns, inode) and kept in `cache` (a dict stored in the recording's status file)."""
    st = os.stat(path)
    if st.st_size <= SMALL_FILE:
        h = hashlib.sha256()
        with open(path, "rb") as f:
            h.update(f.read())
        return {"size": st.st_size, "sha256": h.hexdigest()}
    if mode == "full":
        ident = "%s|%d|%d|%d" % (os.path.realpath(path), st.st_size, st.st_mtime_ns, st.st_ino)
        if cache is not None and ident in cache:
            return {"size": st.st_size, "sha256": cache[ident]}
        h = hashlib.sha256()
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(8 << 20), b""):
                h.update(block)
        if cache is not None:
            cache.clear()  # one version per recording is enough
            cache[ident] = h.hexdigest()
        return {"size": st.st_size, "sha256": h.hexdigest()}
    h = hashlib.sha256()
    with open(path, "rb") as f:
        h.update(f.read(HEAD_TAIL))
        f.seek(max(0, st.st_size - HEAD_TAIL))
        h.update(f.read(HEAD_TAIL))
    return {"size": st.st_size, "mtime_ns": st.st_mtime_ns, "head_tail_sha256": h.hexdigest()}


_TOOL_IDS = {}


def tool_identity(path):
    """A tool's part of a key: SHA-256 of the executable (for a catkin devel-space relay, of the script it runs), so
    that a rebuilt or updated tool re-runs its steps. Cached per (path, size, mtime) within a process."""
    real = os.path.realpath(path)
    st = os.stat(real)
    ident = (real, st.st_size, st.st_mtime_ns)
    if ident not in _TOOL_IDS:
        _TOOL_IDS[ident] = _tool_hash(real)
    return _TOOL_IDS[ident]


def _tool_hash(real):
    h = hashlib.sha256()
    with open(real, "rb") as f:
        data = f.read()
    h.update(data)
    script, text = real, data
    target = relay_target(data)
    if target and os.path.isfile(target):
        script = os.path.realpath(target)
        with open(script, "rb") as f:
            text = f.read()
        h.update(text)
    if text.startswith(b"#!") and b"python" in text.split(b"\n", 1)[0]:
        # A Python tool's own modules beside it (uni_export and uni_dataset_report import training_data.py).
        for mod in sorted(set(re.findall(rb"^(?:import|from) +([A-Za-z_][A-Za-z0-9_]*)", text, re.M))):
            side = os.path.join(os.path.dirname(script), mod.decode() + ".py")
            if os.path.isfile(side):
                with open(side, "rb") as f:
                    h.update(f.read())
    return h.hexdigest()


def relay_target(data):
    """The script a catkin devel-space relay execs (python_script = '...'), else None."""
    if len(data) > 4096 or not data.startswith(b"#!"):
        return None
    for line in data.decode("utf-8", "replace").splitlines():
        line = line.strip()
        if line.startswith("python_script = "):
            return line.split("=", 1)[1].strip().strip("'\"")
    return None


# --- Manifest -----------------------------------------------------------------------------------------------------

def load_manifest(source):
    """A manifest (.yaml/.yml: a list of mappings or {recordings: [...]}; .csv with a header row) or a folder
    (searched recursively for *.mcap) -> list of recording dicts with the MANIFEST_FIELDS (path absolute, relative
    paths against the manifest's folder). Raises ut.InputError listing every problem."""
    problems = []
    rows = []
    if os.path.isdir(source):
        for root, dirs, files in os.walk(source):
            dirs.sort()
            for f in sorted(files):
                if f.endswith(".mcap"):
                    rows.append({"path": os.path.join(root, f)})
        if not rows:
            raise ut.InputError("%s: no recording (*.mcap) in the folder" % source)
        base = ""
    elif source.endswith((".yaml", ".yml", ".csv")):
        base = os.path.dirname(os.path.abspath(source))
        try:
            with open(source, newline="") as f:
                if source.endswith(".csv"):
                    lines = [ln for ln in f if ln.strip() and not ln.lstrip().startswith("#")]
                    reader = csv.DictReader(lines)
                    if not reader.fieldnames or "path" not in [k.strip() for k in reader.fieldnames]:
                        raise ut.InputError("%s: the header row needs a 'path' column (columns: %s)"
                                            % (source, ", ".join(MANIFEST_FIELDS)))
                    for r in reader:
                        rows.append({(k or "").strip(): (v or "").strip() for k, v in r.items()
                                     if k is not None})
                else:
                    import yaml  # python3-yaml
                    try:
                        doc = yaml.safe_load(f)
                    except yaml.YAMLError as e:
                        raise ut.InputError("%s: not YAML: %s" % (source, e))
                    if isinstance(doc, dict) and "recordings" in doc:
                        doc = doc["recordings"]
                    if not isinstance(doc, list):
                        raise ut.InputError("%s: expected a list of recordings (or 'recordings:' with one)" % source)
                    for n, r in enumerate(doc):
                        if isinstance(r, str):
                            r = {"path": r}
                        if not isinstance(r, dict):
                            problems.append("%s: entry %d is not a mapping" % (source, n + 1))
                            continue
                        rows.append({str(k): "" if v is None else str(v) for k, v in r.items()})
        except OSError as e:
            raise ut.InputError("%s: %s" % (source, e.strerror))
    elif os.path.exists(source):
        raise ut.InputError("%s: a manifest must be .yaml, .yml or .csv, or give a folder" % source)
    else:
        raise ut.InputError("%s: no such file or folder" % source)

    recordings = []
    names, outing_split = {}, {}
    for n, r in enumerate(rows, 1):
        where = "%s: entry %d" % (source, n)
        unknown = sorted(k for k in r if k not in MANIFEST_FIELDS and k)
        if unknown:
            problems.append("%s: unknown field%s %s (known: %s)" % (where, "s" if len(unknown) > 1 else "",
                                                                    ", ".join(unknown), ", ".join(MANIFEST_FIELDS)))
        path = r.get("path", "")
        if not path:
            problems.append("%s: no path" % where)
            continue
        if base and not os.path.isabs(path):
            path = os.path.join(base, path)
        path = os.path.abspath(path)
        stem = os.path.basename(path)[:-5] if path.endswith(".mcap") else os.path.basename(path)
        rec = {k: r.get(k, "") for k in MANIFEST_FIELDS}
        rec["path"] = path
        rec["name"] = rec["name"] or stem
        rec["outing"] = rec["outing"] or rec["name"]
        rec["split"] = rec["split"].lower()
        for key in ("name", "outing"):
            if not rec[key] or "/" in rec[key] or any(c.isspace() for c in rec[key]) or rec[key].startswith("."):
                problems.append("%s: %s %r must be a non-empty name without '/', spaces or a leading '.'"
                                % (where, key, rec[key]))
        if any(c.isspace() for c in path):
            problems.append("%s: %s: paths with white space cannot be passed to uni_export / uni_dataset_report"
                            % (where, path))
        if rec["split"] not in SPLITS:
            problems.append("%s: split %r must be train, test or empty" % (where, rec["split"]))
        if rec["name"] in names:
            problems.append("%s: name %r is also entry %d's (give a 'name' column)" % (where, rec["name"],
                                                                                     names[rec["name"]]))
        names.setdefault(rec["name"], n)
        if rec["split"]:
            other = outing_split.setdefault(rec["outing"], rec["split"])
            if other != rec["split"]:
                problems.append("%s: outing %r has both train and test recordings (a split is by outing)"
                                % (where, rec["outing"]))
        recordings.append(rec)
    if problems:
        raise ut.InputError("; ".join(problems))
    if not recordings:
        raise ut.InputError("%s: no recording" % source)
    return recordings


# --- Options ------------------------------------------------------------------------------------------------------

class Options:
    """Everything that decides what a run does (stored in OUT/corpus.json so that Slurm tasks use the same)."""

    FIELDS = {
        "steps": list(DEFAULT_STEPS), "corpus_steps": list(CORPUS_STEPS), "trajectory_source": "recover",
        "backend": "da3", "fingerprint": "quick", "export_from": "auto", "accept_damaged": False,
        "retry_failed": False, "jobs": 1, "name": "uni",
        "args": {s: [] for s in STEPS + CORPUS_STEPS}, "tools": {},
        "slurm": {"partition": "", "cpus_per_task": 2, "mem": "8G", "time": "04:00:00", "max_running": 0,
                  "account": "", "job_name": "uni_corpus", "extra": [], "setup": []},
    }

    def __init__(self, **kw):
        for k, v in self.FIELDS.items():
            setattr(self, k, json.loads(json.dumps(v)))
        for k, v in kw.items():
            if k not in self.FIELDS:
                raise KeyError(k)
            setattr(self, k, v)

    def to_json(self):
        return {k: getattr(self, k) for k in self.FIELDS}

    @classmethod
    def from_json(cls, d):
        o = cls()
        for k in cls.FIELDS:
            if k in d:
                setattr(o, k, d[k])
        return o

    def validate(self):
        """-> list of problems (empty when valid)."""
        p = []
        unknown = [s for s in self.steps if s not in STEPS]
        if unknown:
            p.append("--steps: unknown step%s %s (steps: %s)" % ("s" if len(unknown) > 1 else "", ", ".join(unknown),
                                                                 ", ".join(STEPS)))
        unknown = [s for s in self.corpus_steps if s not in CORPUS_STEPS]
        if unknown:
            p.append("--corpus-steps: unknown %s (corpus steps: %s)" % (", ".join(unknown), ", ".join(CORPUS_STEPS)))
        for s in self.steps:
            for need in NEEDS.get(s, ()):
                if need not in self.steps:
                    p.append("--steps: %s needs %s (its trajectory)" % (s, need))
        if "dataset" in self.corpus_steps and "export" not in self.steps:
            p.append("--corpus-steps: dataset needs the export step (its training bags)")
        if "corpus_report" in self.corpus_steps and "recover" not in self.steps:
            p.append("--corpus-steps: corpus_report needs the recover step (the trajectories)")
        if self.trajectory_source not in TRAJECTORY_SOURCES:
            p.append("--trajectory-source must be one of %s" % ", ".join(TRAJECTORY_SOURCES))
        if self.fingerprint not in ("quick", "full"):
            p.append("--fingerprint must be quick or full")
        if self.export_from not in ("auto", "original", "anonymized"):
            p.append("--export-from must be auto, original or anonymized")
        if self.export_from == "anonymized" and "anonymize" not in self.steps and "export" in self.steps:
            p.append("--export-from anonymized needs the anonymize step")
        if not isinstance(self.jobs, int) or self.jobs < 1:
            p.append("-j must be a positive number of parallel recordings")
        if not self.backend or any(c.isspace() for c in self.backend):
            p.append("--backend must be a name")
        if not self.name or "/" in self.name:
            p.append("--name must be a non-empty name without '/'")
        for s, a in self.args.items():
            for word in a:
                if s == "dataset" and word.split("=")[0] in ("--test-outings", "--overwrite", "--quiet"):
                    p.append("--dataset-args: %s is set by uni_corpus (split hints of the manifest)" % word)
                if s in ("export", "anonymize", "audit") and word in ("--out", "--trajectory", "--outing",
                                                                      "--report", "--preview"):
                    p.append("--%s-args: %s is set by uni_corpus" % (s, word))
        sl = self.slurm
        if not isinstance(sl.get("cpus_per_task"), int) or sl["cpus_per_task"] < 1:
            p.append("--slurm-cpus-per-task must be a positive integer")
        if not isinstance(sl.get("max_running"), int) or sl["max_running"] < 0:
            p.append("--slurm-max-running must be >= 0 (0: no limit)")
        for key in ("mem", "time", "partition", "account", "job_name"):
            if any(c.isspace() for c in str(sl.get(key, ""))):
                p.append("--slurm-%s must not contain white space" % key.replace("_", "-"))
        for e in sl.get("extra", []):
            if not e.startswith("--"):
                p.append("--slurm-option %r: give sbatch options as --name=value" % e)
        return p

    def wanted_tools(self):
        names = set()
        for s in self.steps:
            if s == "recover" and self.trajectory_source != "recover":
                continue
            names.update(TOOLS[s])
        for s in self.corpus_steps:
            names.update(TOOLS[s])
        return sorted(names)

    def export_source(self):
        if self.export_from == "auto":
            return "anonymized" if "anonymize" in self.steps else "original"
        return self.export_from


def resolve_tools(options):
    """Absolute paths of the tools the steps need: --tool NAME=PATH, else beside uni_corpus, else PATH. Raises
    ut.InputError naming every missing tool (uni_recover: with what to do without it)."""
    found, missing = {}, []
    for name in options.wanted_tools():
        given = options.tools.get(name)
        path = ut.find_tool(name, given)
        if path and given and not (os.path.isfile(path) and os.access(path, os.X_OK)):
            path = None
        if not path:
            hint = ""
            if name == "uni_recover":
                hint = (" (trajectory recovery, issue 11, is not installed here; for uni_synth recordings use "
                        "--trajectory-source ground-truth, their exact REC.tum)")
            missing.append("%s not found%s%s" % (name, (": " + given) if given else " beside uni_corpus nor on PATH",
                                                 hint))
        else:
            found[name] = os.path.abspath(path)
    if missing:
        raise ut.InputError("; ".join(missing))
    return found


# --- The output tree ----------------------------------------------------------------------------------------------

class Tree:
    """OUT/corpus.json (config), OUT/recordings/<name>/{status.json, <step>/, logs/}, OUT/dataset, OUT/report,
    OUT/summary.{json,md}, OUT/slurm/."""

    def __init__(self, out):
        self.out = os.path.abspath(out)

    def config(self):
        return os.path.join(self.out, "corpus.json")

    def rec_dir(self, name):
        return os.path.join(self.out, "recordings", name)

    def status(self, name):
        return os.path.join(self.rec_dir(name), "status.json")

    def step_dir(self, name, step):
        return os.path.join(self.rec_dir(name), step)

    def log(self, name, step):
        return os.path.join(self.rec_dir(name), "logs", step + ".log")

    def corpus_status(self):
        return os.path.join(self.out, "corpus_status.json")


def load_config(tree):
    cfg = read_json(tree.config())
    if not cfg or cfg.get("format") != CONFIG_FORMAT:
        raise ut.InputError("%s: not a uni_corpus output tree (no corpus.json); run 'uni_corpus run' first"
                            % tree.out)
    return cfg


def write_config(tree, recordings, options, tools, run_id, source):
    os.makedirs(tree.out, exist_ok=True)
    cfg = {"format": CONFIG_FORMAT, "source": os.path.abspath(source), "run_id": run_id,
           "uni_corpus": os.path.abspath(sys.argv[0]), "python": sys.executable,
           "options": options.to_json(), "tools": tools, "recordings": recordings}
    write_json(tree.config(), cfg)
    return cfg


# --- One recording ------------------------------------------------------------------------------------------------

def trajectory_ref(step_dir, name):
    """The trajectory a finished recover step left: the PREFIX (PREFIX.report.json + PREFIX.seg<N>.tum) or the TUM."""
    prefix = os.path.join(step_dir, name)
    if os.path.exists(prefix + ".report.json"):
        return prefix
    return prefix + ".tum"


def arg_files(args):
    """Fingerprints of the files named in a step's extra arguments (model files, profiles): part of its key."""
    out = {}
    for w in args:
        v = w.split("=", 1)[1] if w.startswith("--") and "=" in w else w
        if os.path.isfile(v):
            out[v] = fingerprint(v, "quick")
    return out


def reads(step, options):
    """The earlier steps whose outputs `step` reads (their keys are part of its key; if one re-ran, it re-runs)."""
    if step == "export":
        return ("recover", "anonymize") if options.export_source() == "anonymized" else ("recover",)
    if step == "report":
        return ("recover",)
    if step == "audit" and "recover" in options.steps:
        return ("recover",)
    return ()


def plan_recording(rec, cfg, status):
    """-> list of (step, key) for the requested steps, in order. Keys are computed from inputs and options only, so
    a plan is known before anything runs (the Slurm submitter uses it to leave up-to-date recordings out)."""
    options = Options.from_json(cfg["options"])
    tools = cfg["tools"]
    cache = status.setdefault("fingerprint_cache", {})
    rec_fp = fingerprint(rec["path"], options.fingerprint, cache)
    keys = {}
    plan = []
    for step in STEPS:
        if step not in options.steps:
            continue
        k = {"format": KEY_FORMAT, "step": step, "args": options.args.get(step, []),
             "arg_files": arg_files(options.args.get(step, [])), "recording": rec_fp}
        tool_names = TOOLS[step]
        if step == "recover":
            k["source"] = options.trajectory_source
            if options.trajectory_source == "recover":
                k["backend"] = options.backend
            else:
                tool_names = ()
                gt = rec["path"][:-5] + ".tum" if rec["path"].endswith(".mcap") else rec["path"] + ".tum"
                k["ground_truth"] = fingerprint(gt) if os.path.isfile(gt) else None
        if step == "validate":
            k["accept_damaged"] = options.accept_damaged
        if step == "export":
            k["from"] = options.export_source()
        if step in ("export", "report"):
            k["outing"] = rec["outing"]
        k["reads"] = {d: keys[d] for d in reads(step, options)}
        k["tools"] = {t: tool_identity(tools[t]) for t in tool_names}
        keys[step] = sha256_json(k)
        plan.append((step, keys[step]))
    return plan


def outputs_of(folder):
    """{relative path: {size, mtime_ns}} of every file under folder."""
    out = {}
    for root, _dirs, files in os.walk(folder):
        for f in files:
            p = os.path.join(root, f)
            st = os.stat(p)
            out[os.path.relpath(p, folder)] = {"size": st.st_size, "mtime_ns": st.st_mtime_ns}
    return out


def outputs_intact(folder, recorded):
    if not os.path.isdir(folder) or recorded is None:
        return False
    for rel, meta in recorded.items():
        try:
            st = os.stat(os.path.join(folder, rel))
        except OSError:
            return False
        if st.st_size != meta["size"] or st.st_mtime_ns != meta["mtime_ns"]:
            return False
    return True


def step_up_to_date(entry, key, folder):
    return bool(entry) and entry.get("state") == "done" and entry.get("key") == key and \
        outputs_intact(folder, entry.get("outputs"))


def tool_argv(argv):
    """A Python tool runs with this interpreter (Debian's python3 with numpy, rosbag, ...), not whatever 'python3'
    PATH finds first for its '#!/usr/bin/env python3' line."""
    try:
        with open(argv[0], "rb") as f:
            first = f.readline(200)
    except OSError:
        return argv
    if first.startswith(b"#!") and b"python" in first:
        return [sys.executable] + list(argv)
    return argv


class Runner:
    """Runs tool commands for the steps: stdout/stderr into the step's log, wall / CPU time and peak memory of each
    child from wait4(); terminate() stops every running child (SIGTERM / SIGINT of uni_corpus)."""

    def __init__(self):
        self.lock = threading.Lock()
        self.children = set()
        self.stopping = False

    def run(self, argv, logf, stdout_path=None, cwd=None):
        t0 = time.monotonic()
        logf.write("$ %s%s\n" % ("cd %s && " % shlex.quote(cwd) if cwd else "",
                                 " ".join(shlex.quote(a) for a in argv)))
        logf.flush()
        out = open(stdout_path, "w") if stdout_path else logf
        try:
            with self.lock:
                if self.stopping:
                    raise KeyboardInterrupt
                p = subprocess.Popen(tool_argv(argv), stdout=out, stderr=logf, stdin=subprocess.DEVNULL,
                                     cwd=cwd)
                self.children.add(p)
            try:
                _pid, st, ru = os.wait4(p.pid, 0)
                p.returncode = os.waitstatus_to_exitcode(st)
            finally:
                with self.lock:
                    self.children.discard(p)
        finally:
            if stdout_path:
                out.close()
        wall = time.monotonic() - t0
        logf.write("# exit %d, %.2f s wall, %.2f s CPU, %.0f MiB peak\n" % (p.returncode, wall,
                                                                          ru.ru_utime + ru.ru_stime,
                                                                          ru.ru_maxrss / 1024.0))
        logf.flush()
        return {"rc": p.returncode, "wall_s": wall, "cpu_s": ru.ru_utime + ru.ru_stime,
                "max_rss_mib": ru.ru_maxrss / 1024.0}

    def terminate(self):
        with self.lock:
            self.stopping = True
            for p in list(self.children):
                try:
                    p.terminate()
                except OSError:
                    pass


class StepFailed(Exception):
    def __init__(self, reason, rc=1):
        Exception.__init__(self, reason)
        self.reason = reason
        self.rc = rc


def last_lines(path, n=3, limit=400):
    try:
        with open(path, errors="replace") as f:
            lines = [ln.rstrip() for ln in f if ln.strip() and not ln.startswith(("$ ", "# exit"))]
    except OSError:
        return ""
    text = " | ".join(lines[-n:])
    return text[-limit:]


def run_step_commands(step, rec, cfg, work, final_dirs, runner, logf, log_path):
    """Runs one step into `work` (the step's .partial folder). final_dirs: the finished folders of earlier steps.
    Returns the list of command results; raises StepFailed with the reason."""
    options = Options.from_json(cfg["options"])
    tools = cfg["tools"]
    name, path = rec["name"], rec["path"]
    extra = options.args.get(step, [])
    results = []

    def run(argv, ok=(0,), stdout_path=None, what=None):
        # In the step's folder, outputs named relative to it: what the tools write into their reports stays true
        # after <step>.partial is renamed.
        r = runner.run(argv, logf, stdout_path and os.path.join(work, stdout_path), cwd=work)
        results.append(r)
        if r["rc"] not in ok:
            detail = (stdout_path and last_lines(os.path.join(work, stdout_path))) or last_lines(log_path)
            if r["rc"] < 0:
                raise StepFailed("%s killed by signal %d" % (what or os.path.basename(argv[0]), -r["rc"]), r["rc"])
            raise StepFailed("%s exit %d: %s" % (what or os.path.basename(argv[0]), r["rc"], detail), r["rc"])
        return r

    if not os.path.isfile(path):
        raise StepFailed("%s: no such file" % path, 2)
    if step == "validate":
        r = run([tools["uni_mcap"], "validate", path] + extra, ok=(0, 1, 2), stdout_path="validate.txt")
        out = os.path.join(work, "validate.txt")
        if r["rc"] == 2:
            raise StepFailed("uni_mcap validate: unreadable: %s" % last_lines(out), 2)
        if r["rc"] == 1 and not options.accept_damaged:
            raise StepFailed("uni_mcap validate: damaged (--accept-damaged to go on): %s" % last_lines(out), 2)
        run([tools["uni_mcap"], "info", path, "--json"], stdout_path="info.json", what="uni_mcap info")
    elif step == "recover":
        if options.trajectory_source == "recover":
            run([tools["uni_recover"], path, "--backend", options.backend, "--out", name] + extra)
            report = read_json(os.path.join(work, name + ".report.json"))
            if report is None:
                raise StepFailed("uni_recover wrote no readable %s.report.json" % name)
            segs = report.get("segments", [])
            if not any(s.get("accepted") for s in segs):
                reasons = sorted({str(s.get("reason", "")).split(":")[0] for s in segs}) or ["no segment"]
                raise StepFailed("uni_recover: no accepted segment (%s)" % ", ".join(reasons), 2)
        else:
            gt = path[:-5] + ".tum" if path.endswith(".mcap") else path + ".tum"
            if not os.path.isfile(gt):
                raise StepFailed("--trajectory-source ground-truth: no %s beside the recording (uni_synth writes "
                                 "it; phone recordings need uni_recover)" % os.path.basename(gt), 2)
            logf.write("# ground truth: copy %s\n" % gt)
            shutil.copyfile(gt, os.path.join(work, name + ".tum"))
    elif step == "anonymize":
        run([tools["uni_anonymize"], path, name + ".mcap", "--report", name + ".anonymize.json", "--preview", "."]
            + extra)
    elif step == "export":
        src = path
        if options.export_source() == "anonymized":
            src = os.path.join(final_dirs["anonymize"], name + ".mcap")
        run([tools["mcap_to_bag"], src, ".", "--trajectory", trajectory_ref(final_dirs["recover"], name),
             "--outing", rec["outing"]] + extra)
    elif step == "report":
        manifest = os.path.join(work, "inputs.txt")
        with open(manifest, "w") as f:
            f.write("%s=%s outing=%s\n" % (path, trajectory_ref(final_dirs["recover"], name), rec["outing"]))
        run([tools["uni_dataset_report"], "inputs.txt", "--out", "report", "--name", name,
             "--uni-mcap", tools["uni_mcap"]] + extra)
    elif step == "audit":
        argv = [tools["uni_audit"], path, "--out", name]
        if "recover" in final_dirs:
            argv += ["--trajectory", trajectory_ref(final_dirs["recover"], name)]
        run(argv + extra + ["--quiet"])
    return results


class RecordingLock:
    """flock on OUT/recordings/<name>/.lock: one process works on a recording at a time (local workers, Slurm tasks,
    a second uni_corpus). Released when the process dies, so a killed run leaves no stale lock."""

    def __init__(self, path):
        self.path = path
        self.fd = None

    def acquire(self):
        self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return True
        except OSError as e:
            os.close(self.fd)
            self.fd = None
            if e.errno in (errno.EAGAIN, errno.EACCES):
                return False
            raise

    def release(self):
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


def new_status(rec):
    return {"format": STATUS_FORMAT, "name": rec["name"], "recording": rec["path"],
            "manifest": {k: rec[k] for k in MANIFEST_FIELDS}, "state": "pending", "reason": "", "steps": {},
            "fingerprint_cache": {}}


def load_status(tree, rec):
    st = read_json(tree.status(rec["name"]))
    if not st or st.get("format") != STATUS_FORMAT:
        st = new_status(rec)
    st["manifest"] = {k: rec[k] for k in MANIFEST_FIELDS}
    st["recording"] = rec["path"]
    return st


def recorded_seconds(tree, name):
    """The recording's duration: uni_mcap info's (validate step), else uni_dataset_report's (report step)."""
    info = read_json(os.path.join(tree.step_dir(name, "validate"), "info.json"))
    if info and info.get("duration_s"):
        return float(info["duration_s"])
    rep = read_json(os.path.join(tree.step_dir(name, "report"), "report", "report.json"))
    if rep and (rep.get("totals") or {}).get("recorded_s"):
        return float(rep["totals"]["recorded_s"])
    return None


def process_recording(tree, cfg, rec, runner, run_id):
    """Runs the steps of one recording that are not up to date. Returns a dict: name, result (done | skipped |
    failed | busy), reason, steps_ran, steps_skipped, wall_s, tool_wall_s."""
    t0 = time.monotonic()
    name = rec["name"]
    rdir = tree.rec_dir(name)
    os.makedirs(os.path.join(rdir, "logs"), exist_ok=True)
    lock = RecordingLock(os.path.join(rdir, ".lock"))
    if not lock.acquire():
        return {"name": name, "result": "busy", "reason": "another uni_corpus process holds %s" % lock.path,
                "steps_ran": [], "steps_skipped": [], "wall_s": 0.0, "tool_wall_s": 0.0}
    try:
        return _process_locked(tree, cfg, rec, runner, run_id, t0)
    except Exception as e:  # noqa: BLE001 -- one recording's unexpected error (disk full, ...) must not stop the others
        reason = "uni_corpus: %s: %s" % (type(e).__name__, e)
        last = {"run_id": run_id, "result": "failed", "reason": reason, "steps_ran": [], "steps_skipped": [],
                "wall_s": time.monotonic() - t0, "tool_wall_s": 0.0}
        try:
            status = load_status(tree, rec)
            status.update({"state": "failed", "reason": reason, "updated_unix": time.time(), "last_run": last})
            write_json(tree.status(name), status)
        except Exception:  # noqa: BLE001 -- the status cannot be written either: the run's output still says why
            pass
        return dict(last, name=name)
    finally:
        lock.release()


def _process_locked(tree, cfg, rec, runner, run_id, t0):
    options = Options.from_json(cfg["options"])
    name = rec["name"]
    status = load_status(tree, rec)
    ran, skipped = [], []
    tool_wall = 0.0
    result, reason = "done", ""
    # Leftovers of a run that was killed: half-written step folders.
    for step in STEPS:
        for suffix in (".partial", ".old"):
            remove_tree(tree.step_dir(name, step) + suffix)
    try:
        if not os.path.isfile(rec["path"]):
            raise StepFailed("%s: no such file" % rec["path"], 2)
        plan = plan_recording(rec, cfg, status)
    except (StepFailed, OSError) as e:
        reason = "recording: %s" % (e.reason if isinstance(e, StepFailed) else e)
        status.update({"state": "failed", "reason": reason, "updated_unix": time.time()})
        status["last_run"] = {"run_id": run_id, "result": "failed", "reason": reason, "steps_ran": [],
                              "steps_skipped": [], "wall_s": time.monotonic() - t0, "tool_wall_s": 0.0}
        write_json(tree.status(name), status)
        return dict(status["last_run"], name=name)
    final_dirs = {}
    status.update({"state": "running", "reason": "", "host": socket.gethostname(), "pid": os.getpid(),
                   "updated_unix": time.time(), "slurm": slurm_ids()})
    # Steps no longer requested are forgotten (their folders stay until a run needs the name again).
    status["steps"] = {s: v for s, v in status["steps"].items() if s in dict(plan)}
    write_json(tree.status(name), status)
    for step, key in plan:
        folder = tree.step_dir(name, step)
        entry = status["steps"].get(step)
        if step_up_to_date(entry, key, folder) and not set(reads(step, options)) & set(ran):
            skipped.append(step)
            final_dirs[step] = folder
            continue
        if (entry and entry.get("state") == "failed" and entry.get("key") == key and
                entry.get("rc") in DETERMINISTIC_RC and not options.retry_failed):
            result, reason = "failed", "%s: %s (unchanged since it failed; not retried without --retry-failed)" \
                % (step, entry.get("reason", ""))
            skipped.append(step)
            break
        work = folder + ".partial"
        remove_tree(work)
        os.makedirs(work)
        started = time.time()
        log_path = tree.log(name, step)
        entry = {"state": "running", "key": key, "started_unix": started}
        status["steps"][step] = entry
        status["updated_unix"] = started
        write_json(tree.status(name), status)
        with open(log_path, "w") as logf:
            try:
                results = run_step_commands(step, rec, cfg, work, final_dirs, runner, logf, log_path)
                failure = None
            except StepFailed as e:
                results, failure = [], e
            except OSError as e:
                results, failure = [], StepFailed("%s: %s" % (step, e), 1)
        cmd_wall = sum(r["wall_s"] for r in results)
        tool_wall += cmd_wall
        entry.update({"wall_s": time.time() - started, "tool_wall_s": cmd_wall,
                      "cpu_s": sum(r["cpu_s"] for r in results),
                      "max_rss_mib": max([r["max_rss_mib"] for r in results] or [0.0]), "run_id": run_id})
        if failure is not None:
            remove_tree(work)
            entry.update({"state": "failed", "rc": failure.rc, "reason": failure.reason,
                          "finished_unix": time.time()})
            result, reason = "failed", "%s: %s" % (step, failure.reason)
            ran.append(step)
            break
        # Publish: <step>.partial -> <step> (the previous version moved aside first, then removed).
        if os.path.lexists(folder):
            os.rename(folder, folder + ".old")
        os.rename(work, folder)
        remove_tree(folder + ".old")
        entry.update({"state": "done", "rc": 0, "reason": "", "outputs": outputs_of(folder),
                      "finished_unix": time.time()})
        final_dirs[step] = folder
        ran.append(step)
        write_json(tree.status(name), status)
    if result == "done" and not ran:
        result = "skipped"
    status["state"] = "failed" if result == "failed" else "done"
    status["reason"] = reason
    status["recorded_s"] = recorded_seconds(tree, name)
    status["updated_unix"] = time.time()
    status["last_run"] = {"run_id": run_id, "result": result, "reason": reason, "steps_ran": ran,
                          "steps_skipped": skipped, "wall_s": time.monotonic() - t0, "tool_wall_s": tool_wall}
    write_json(tree.status(name), status)
    return dict(status["last_run"], name=name)


def slurm_ids():
    """The Slurm job / array task this process runs in (None outside Slurm)."""
    env = os.environ
    if "SLURM_JOB_ID" not in env:
        return None
    return {"job": env["SLURM_JOB_ID"], "array_job": env.get("SLURM_ARRAY_JOB_ID"),
            "array_task": env.get("SLURM_ARRAY_TASK_ID"), "node": env.get("SLURMD_NODENAME")}


def recording_up_to_date(tree, cfg, rec):
    """True when every planned step of the recording is done with its current key and intact outputs."""
    status = read_json(tree.status(rec["name"]))
    if not status or status.get("format") != STATUS_FORMAT or status.get("state") != "done":
        return False
    try:
        plan = plan_recording(rec, cfg, status)
    except OSError:
        return False
    return all(step_up_to_date(status["steps"].get(s), k, tree.step_dir(rec["name"], s)) for s, k in plan)


# --- The corpus level ---------------------------------------------------------------------------------------------

def finished(tree, cfg):
    """Recordings whose status is done (all their planned steps finished), in manifest order, with their status."""
    out = []
    for rec in cfg["recordings"]:
        st = read_json(tree.status(rec["name"]))
        if st and st.get("state") == "done":
            out.append((rec, st))
    return out


def split_args(done):
    """uni_export split options from the manifest's split hints: with any hint, the test-hinted outings (of the
    finished part) are held out and every other outing trains; without hints, uni_export's own fraction applies."""
    hinted = any(rec["split"] for rec, _st in done)
    if not hinted:
        return []
    test = sorted({rec["outing"] for rec, _st in done if rec["split"] == "test"})
    return ["--test-outings", ",".join(test)] if test else ["--test-fraction", "0"]


def corpus_step(tree, cfg, cstatus, step, key, out_dir, argv_fn, runner):
    """A corpus-level step: skipped when its key (the keys of the recordings' steps it reads + options + tool) and
    outputs are unchanged; else the tool writes out_dir (it writes out_dir.partial and renames itself)."""
    entry = cstatus["steps"].get(step)
    if entry and entry.get("state") == "done" and entry.get("key") == key and outputs_intact(out_dir,
                                                                                           entry.get("outputs")):
        return "skipped", entry
    os.makedirs(os.path.join(tree.out, "logs"), exist_ok=True)
    log_path = os.path.join(tree.out, "logs", step + ".log")
    t0 = time.time()
    with open(log_path, "w") as logf:
        r = runner.run(argv_fn(), logf)
    entry = {"key": key, "started_unix": t0, "wall_s": r["wall_s"], "cpu_s": r["cpu_s"],
             "max_rss_mib": r["max_rss_mib"], "rc": r["rc"], "finished_unix": time.time()}
    if r["rc"] != 0:
        entry.update({"state": "failed", "reason": "%s exit %d: %s" % (step, r["rc"], last_lines(log_path))})
    else:
        entry.update({"state": "done", "reason": "", "outputs": outputs_of(out_dir)})
    cstatus["steps"][step] = entry
    write_json(tree.corpus_status(), cstatus)
    return ("done" if r["rc"] == 0 else "failed"), entry


def collect(tree, cfg, runner=None, run_id=None, wall_s=None, results=None):
    """The corpus-level steps over the finished part, then OUT/summary.json + summary.md. -> summary dict."""
    runner = runner or Runner()
    options = Options.from_json(cfg["options"])
    tools = cfg["tools"]
    done = finished(tree, cfg)
    cstatus = read_json(tree.corpus_status()) or {"format": STATUS_FORMAT, "steps": {}}
    corpus = {}
    for step in CORPUS_STEPS:
        if step not in options.corpus_steps:
            continue
        if not done:
            corpus[step] = {"result": "skipped", "reason": "no finished recording"}
            continue
        extra = options.args.get(step, [])
        if step == "dataset":
            inputs = [tree.step_dir(rec["name"], "export") for rec, _st in done]
            splits = split_args(done)
            key = sha256_json({"format": KEY_FORMAT, "step": step, "args": extra, "arg_files": arg_files(extra),
                               "splits": splits, "name": options.name,
                               "inputs": [(rec["name"], st["steps"]["export"]["key"]) for rec, st in done],
                               "tools": {t: tool_identity(tools[t]) for t in TOOLS[step]}})
            out_dir = os.path.join(tree.out, "dataset")
            def argv(out_dir=out_dir, inputs=inputs, splits=splits, extra=extra):
                return ([tools["uni_export"], out_dir] + inputs + ["--name", options.name, "--mcap-to-bag",
                                                                  tools["mcap_to_bag"], "--overwrite", "--quiet"]
                        + splits + extra)
        else:
            manifest = os.path.join(tree.out, "report_inputs.txt")
            lines = "".join("%s=%s outing=%s\n" % (rec["path"], trajectory_ref(tree.step_dir(rec["name"], "recover"),
                                                                               rec["name"]), rec["outing"])
                            for rec, _st in done)
            key = sha256_json({"format": KEY_FORMAT, "step": step, "args": extra, "arg_files": arg_files(extra),
                               "name": options.name, "inputs": lines,
                               "recover": [st["steps"]["recover"]["key"] for _rec, st in done],
                               "tools": {t: tool_identity(tools[t]) for t in TOOLS[step]}})
            out_dir = os.path.join(tree.out, "report")

            def argv(manifest=manifest, lines=lines, out_dir=out_dir, extra=extra):
                write_text(manifest, lines)
                return [tools["uni_dataset_report"], manifest, "--out", out_dir, "--name", options.name,
                        "--uni-mcap", tools["uni_mcap"], "--overwrite"] + extra
        result, entry = corpus_step(tree, cfg, cstatus, step, key, out_dir, argv, runner)
        corpus[step] = {"result": result, "reason": entry.get("reason", ""), "wall_s": entry.get("wall_s"),
                        "recordings": len(done)}
    summary = make_summary(tree, cfg, corpus, run_id or cfg.get("run_id"), wall_s, results)
    write_json(os.path.join(tree.out, "summary.json"), summary)
    write_text(os.path.join(tree.out, "summary.md"), summary_markdown(summary))
    return summary


def make_summary(tree, cfg, corpus, run_id, wall_s, results=None):
    options = Options.from_json(cfg["options"])
    rows = []
    per_step = {s: {"ran": 0, "skipped": 0, "failed": 0, "wall_s": 0.0, "tool_wall_s": 0.0, "cpu_s": 0.0,
                    "recorded_s": 0.0} for s in options.steps}
    counts = {"done": 0, "skipped": 0, "failed": 0, "not_run": 0, "busy": 0}
    groups = {}
    overhead = {"recordings": 0, "wall_s": 0.0, "tool_wall_s": 0.0}
    for rec in cfg["recordings"]:
        st = read_json(tree.status(rec["name"])) or {}
        last = st.get("last_run") or {}
        mine = {r["name"]: r for r in results or []}.get(rec["name"])
        if mine and last.get("run_id") != run_id:  # this run's result, its status file unwritable
            st = dict(st, state=mine["result"] if mine["result"] == "failed" else st.get("state"),
                      reason=mine["reason"])
            last = dict(mine, run_id=run_id)
        this_run = last.get("run_id") == run_id
        result = last.get("result") if this_run else "not_run"
        if result not in counts:
            result = "not_run"
        counts[result] += 1
        recorded = st.get("recorded_s")
        row = {"name": rec["name"], "recording": rec["path"], "outing": rec["outing"], "operator": rec["operator"],
               "city": rec["city"], "rig": rec["rig"], "split": rec["split"], "state": st.get("state", "pending"),
               "result": result, "reason": st.get("reason", "") if st.get("state") == "failed" else "",
               "recorded_s": recorded, "steps": {}}
        for s, e in (st.get("steps") or {}).items():
            row["steps"][s] = {"state": e.get("state"), "wall_s": e.get("wall_s"), "cpu_s": e.get("cpu_s"),
                               "max_rss_mib": e.get("max_rss_mib"), "reason": e.get("reason", "")}
            if s in per_step and this_run:
                if s in last.get("steps_ran", []):
                    ps = per_step[s]
                    ps["failed" if e.get("state") == "failed" else "ran"] += 1
                    ps["wall_s"] += e.get("wall_s") or 0.0
                    ps["tool_wall_s"] += e.get("tool_wall_s") or 0.0
                    ps["cpu_s"] += e.get("cpu_s") or 0.0
                    ps["recorded_s"] += recorded or 0.0
                elif s in last.get("steps_skipped", []):
                    per_step[s]["skipped"] += 1
        if this_run and last.get("steps_ran"):
            overhead["recordings"] += 1
            overhead["wall_s"] += last.get("wall_s", 0.0)
            overhead["tool_wall_s"] += last.get("tool_wall_s", 0.0)
        rows.append(row)
        for field in ("operator", "city", "rig"):
            g = groups.setdefault(field, {}).setdefault(rec[field] or "-", {"recordings": 0, "done": 0,
                                                                            "recorded_h": 0.0})
            g["recordings"] += 1
            if row["state"] == "done":
                g["done"] += 1
                g["recorded_h"] += (recorded or 0.0) / 3600.0
    for s, ps in per_step.items():
        ps["recorded_h_per_wall_h"] = ps["recorded_s"] / ps["wall_s"] if ps["wall_s"] > 0 else None
    overhead["overhead_s"] = overhead["wall_s"] - overhead["tool_wall_s"]
    overhead["overhead_share"] = overhead["overhead_s"] / overhead["wall_s"] if overhead["wall_s"] > 0 else None
    done_states = sum(1 for r in rows if r["state"] == "done")
    sl = slurm_ids()
    return {"format": "uni_corpus summary 1", "out": tree.out, "run_id": run_id, "options": options.to_json(),
            "collected_by": ("slurm job %s on %s" % (sl["job"], sl["node"])) if sl else
            "%s pid %d" % (socket.gethostname(), os.getpid()),
            "recordings": len(rows), "finished": done_states,
            "failed": sum(1 for r in rows if r["state"] == "failed"), "this_run": counts,
            "wall_s": wall_s, "recorded_h_finished": sum((r["recorded_s"] or 0.0) for r in rows
                                                          if r["state"] == "done") / 3600.0,
            "steps": per_step, "overhead": overhead, "corpus_steps": corpus, "groups": groups,
            "recordings_detail": rows}


def _fmt(v, spec="%.1f"):
    return "-" if v is None else spec % v


def summary_markdown(s):
    c = s["this_run"]
    lines = ["# uni_corpus summary", "",
             "%d recordings: %d finished, %d failed. This run (%s): %d done, %d skipped (unchanged), %d failed%s."
             % (s["recordings"], s["finished"], s["failed"], s["run_id"], c["done"], c["skipped"], c["failed"],
                (", %d not run" % c["not_run"]) if c["not_run"] else ""),
             "Recorded hours finished: %.3f h.%s" % (s["recorded_h_finished"],
                                                      (" Wall time of the run: %.1f s." % s["wall_s"])
                                                      if s.get("wall_s") else ""), "",
             "| recording | outing | operator | city | rig | split | state | this run | recorded s | reason |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in s["recordings_detail"]:
        lines.append("| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |"
                     % (r["name"], r["outing"], r["operator"] or "-", r["city"] or "-", r["rig"] or "-",
                        r["split"] or "-", r["state"], r["result"], _fmt(r["recorded_s"]),
                        r["reason"].replace("|", "/") or ""))
    lines += ["", "## Steps (this run)", "",
              "| step | ran | skipped | failed | wall s | CPU s | recorded h per wall h |", "|---|---|---|---|---|---|---|"]
    for step, ps in s["steps"].items():
        lines.append("| %s | %d | %d | %d | %.1f | %.1f | %s |" % (step, ps["ran"], ps["skipped"], ps["failed"],
                                                                   ps["wall_s"], ps["cpu_s"],
                                                                   _fmt(ps["recorded_h_per_wall_h"])))
    o = s["overhead"]
    lines += ["", "uni_corpus overhead (per recording: its wall time outside the tools): %.2f s of %.1f s over %d "
              "recordings (%s %%)." % (o["overhead_s"], o["wall_s"], o["recordings"],
                                       _fmt(o["overhead_share"] and 100 * o["overhead_share"], "%.2f")), ""]
    if s["corpus_steps"]:
        lines += ["## Corpus steps", "", "| step | result | recordings | wall s | reason |", "|---|---|---|---|---|"]
        for step, e in s["corpus_steps"].items():
            lines.append("| %s | %s | %s | %s | %s |" % (step, e["result"], e.get("recordings", "-"),
                                                         _fmt(e.get("wall_s")), e.get("reason", "")))
        lines.append("")
    for field, g in s["groups"].items():
        if list(g) == ["-"]:
            continue
        lines += ["## By %s" % field, "", "| %s | recordings | finished | recorded h |" % field, "|---|---|---|---|"]
        for k in sorted(g):
            lines.append("| %s | %d | %d | %.3f |" % (k, g[k]["recordings"], g[k]["done"], g[k]["recorded_h"]))
        lines.append("")
    return "\n".join(lines)


# --- Local runs ---------------------------------------------------------------------------------------------------

class CorpusLock:
    """flock on OUT/.uni_corpus.lock while a local run or a collect works on the tree."""

    def __init__(self, tree):
        self.lock = RecordingLock(os.path.join(tree.out, ".uni_corpus.lock"))

    def __enter__(self):
        if not self.lock.acquire():
            raise ut.InputError("%s: another uni_corpus run works on this output tree" % self.lock.path)
        return self

    def __exit__(self, *exc):
        self.lock.release()


def new_run_id():
    return time.strftime("%Y%m%dT%H%M%S", time.gmtime()) + "-%d" % os.getpid()


def install_signal_handlers(runner):
    def handler(signum, _frame):
        runner.terminate()
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, handler)


def run_local(tree, cfg, jobs, progress=True):
    """Every recording through its steps with `jobs` in parallel (threads that each run one recording's tools), then
    collect. -> summary."""
    t0 = time.monotonic()
    runner = Runner()
    install_signal_handlers(runner)
    run_id = cfg["run_id"]
    recs = cfg["recordings"]
    results = []
    with concurrent.futures.ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(process_recording, tree, cfg, rec, runner, run_id): rec for rec in recs}
        try:
            for n, fut in enumerate(concurrent.futures.as_completed(futures), 1):
                r = fut.result()
                results.append(r)
                if progress:
                    log("[%d/%d] %s: %s%s%s" % (n, len(recs), r["name"], r["result"],
                                                (" (" + ", ".join(r["steps_ran"]) + ")") if r["steps_ran"] else "",
                                                (": " + r["reason"]) if r["reason"] else ""))
        except KeyboardInterrupt:
            runner.terminate()
            for f in futures:
                f.cancel()
            raise
    if progress:
        log("collecting: %s" % (", ".join(Options.from_json(cfg["options"]).corpus_steps) or "summary"))
    return collect(tree, cfg, runner, run_id, time.monotonic() - t0, results)


def process_task(tree, index, tasks_file):
    """One Slurm array task: the recording on line `index` of tasks_file. Exit status 0 done/skipped, 1 failed."""
    cfg = load_config(tree)
    with open(tasks_file) as f:
        names = [ln.strip() for ln in f if ln.strip()]
    if not 0 <= index < len(names):
        raise ut.InputError("task index %d outside %s (%d tasks)" % (index, tasks_file, len(names)))
    by_name = {r["name"]: r for r in cfg["recordings"]}
    if names[index] not in by_name:
        raise ut.InputError("%s: recording %r is not in %s" % (tasks_file, names[index], tree.config()))
    runner = Runner()
    install_signal_handlers(runner)
    run_id = os.path.basename(tasks_file)[:-len(".tasks")]
    r = process_recording(tree, cfg, by_name[names[index]], runner, run_id)
    log("%s: %s%s" % (r["name"], r["result"], (": " + r["reason"]) if r["reason"] else ""))
    return EXIT_OK if r["result"] in ("done", "skipped") else EXIT_FAILURE


# --- Slurm --------------------------------------------------------------------------------------------------------

def slurm_scripts(tree, cfg, names, run_id):
    """-> (array script text, collect script text, tasks file path). One array task per recording name."""
    sl = cfg["options"]["slurm"]
    sdir = os.path.join(tree.out, "slurm")
    tasks = os.path.join(sdir, run_id + ".tasks")
    prog = [cfg["python"], cfg["uni_corpus"]]
    array = "0-%d" % (len(names) - 1)
    if sl.get("max_running"):
        array += "%%%d" % sl["max_running"]

    def header(job, lines):
        h = ["#!/bin/bash", "# written by uni_corpus for %s (run %s)" % (tree.out, run_id),
             "#SBATCH --job-name=%s" % job]
        h += ["#SBATCH %s" % ln for ln in lines]
        if sl.get("partition"):
            h.append("#SBATCH --partition=%s" % sl["partition"])
        if sl.get("account"):
            h.append("#SBATCH --account=%s" % sl["account"])
        h += ["#SBATCH %s" % e for e in sl.get("extra", [])]
        h += ["set -u"] + list(sl.get("setup", []))
        return h

    a = header(sl["job_name"], ["--array=%s" % array, "--cpus-per-task=%d" % sl["cpus_per_task"],
                                "--mem=%s" % sl["mem"], "--time=%s" % sl["time"],
                                "--output=%s" % os.path.join(sdir, "logs", "%A_%a.log")])
    a.append("# one recording per task: line $SLURM_ARRAY_TASK_ID of %s; its status in recordings/<name>/status.json"
             % tasks)
    a.append("exec %s task %s --tasks %s --index \"$SLURM_ARRAY_TASK_ID\""
             % (" ".join(shlex.quote(p) for p in prog), shlex.quote(tree.out), shlex.quote(tasks)))
    c = header(sl["job_name"] + "_collect", ["--cpus-per-task=%d" % sl["cpus_per_task"], "--mem=%s" % sl["mem"],
                                             "--time=%s" % sl["time"],
                                             "--output=%s" % os.path.join(sdir, "logs", "%j_collect.log")])
    c.append("# after every array task (afterany: failed tasks too): the corpus steps and the summary")
    c.append("exec %s collect %s --run-id %s" % (" ".join(shlex.quote(p) for p in prog), shlex.quote(tree.out),
                                                 shlex.quote(run_id)))
    return "\n".join(a) + "\n", "\n".join(c) + "\n", tasks


def submit_slurm(tree, cfg, dry_run=False, wait=False, sbatch="sbatch", squeue="squeue", poll_s=2.0, out=sys.stdout):
    """Writes OUT/slurm/<run>.sbatch (array, one task per recording that is not up to date), <run>.collect.sbatch
    (--dependency=afterany on the array) and <run>.tasks; submits both with sbatch unless dry_run (then prints the
    scripts). wait: polls squeue until both jobs have left the queue, then returns the summary. -> dict."""
    run_id = cfg["run_id"]
    names = [rec["name"] for rec in cfg["recordings"] if not recording_up_to_date(tree, cfg, rec)]
    up_to_date = len(cfg["recordings"]) - len(names)
    if not names:
        log("nothing to submit: all %d recordings are up to date; collecting here" % up_to_date)
        return {"submitted": False, "summary": collect(tree, cfg, run_id=run_id)}
    array, coll, tasks = slurm_scripts(tree, cfg, names, run_id)
    sdir = os.path.dirname(tasks)
    array_path = os.path.join(sdir, run_id + ".sbatch")
    coll_path = os.path.join(sdir, run_id + ".collect.sbatch")
    if dry_run:
        out.write("# %s (%d tasks; %d recordings up to date left out)\n" % (array_path, len(names), up_to_date))
        out.write(array)
        out.write("# %s\n" % coll_path)
        out.write(coll)
        out.write("# %s\n%s\n" % (tasks, "\n".join(names)))
        out.write("# submit: %s --parsable %s; %s --parsable --dependency=afterany:<array job> %s\n"
                  % (sbatch, array_path, sbatch, coll_path))
        return {"submitted": False, "tasks": names}
    os.makedirs(os.path.join(sdir, "logs"), exist_ok=True)
    write_text(tasks, "\n".join(names) + "\n")
    write_text(array_path, array)
    write_text(coll_path, coll)
    for rec in cfg["recordings"]:  # so that the summary of this run knows the up-to-date ones were looked at
        if rec["name"] not in names:
            st = read_json(tree.status(rec["name"]))
            if st:
                st["last_run"] = {"run_id": run_id, "result": "skipped", "reason": "", "steps_ran": [],
                                  "steps_skipped": list(st.get("steps", {})), "wall_s": 0.0, "tool_wall_s": 0.0}
                write_json(tree.status(rec["name"]), st)

    def sb(args):
        p = subprocess.run([sbatch, "--parsable"] + args, capture_output=True, text=True)
        if p.returncode != 0:
            raise ut.InputError("sbatch failed (exit %d): %s" % (p.returncode, (p.stderr or p.stdout).strip()))
        return p.stdout.strip().split(";")[0]

    t0 = time.monotonic()
    array_job = sb([array_path])
    coll_job = sb(["--dependency=afterany:%s" % array_job, coll_path])
    log("submitted array job %s (%d tasks) and collect job %s (afterany); logs in %s"
        % (array_job, len(names), coll_job, os.path.join(sdir, "logs")))
    jobs = read_json(os.path.join(sdir, "jobs.json"), []) or []
    jobs.append({"run_id": run_id, "array_job": array_job, "collect_job": coll_job, "tasks": len(names),
                 "submitted_unix": time.time()})
    write_json(os.path.join(sdir, "jobs.json"), jobs)
    result = {"submitted": True, "array_job": array_job, "collect_job": coll_job, "tasks": names}
    if wait:
        while True:
            p = subprocess.run([squeue, "-h", "-j", "%s,%s" % (array_job, coll_job), "-o", "%i"],
                               capture_output=True, text=True)
            if p.returncode == 0 and not p.stdout.strip():
                break
            if p.returncode != 0 and "Invalid job id" not in p.stderr:
                raise ut.InputError("squeue failed (exit %d): %s" % (p.returncode, p.stderr.strip()))
            if p.returncode != 0:
                break
            time.sleep(poll_s)
        result["wall_s"] = time.monotonic() - t0
        summary = read_json(os.path.join(tree.out, "summary.json"))
        if not summary or summary.get("run_id") != run_id:
            raise ut.InputError("the collect job %s left no summary of run %s (its log: %s)"
                                % (coll_job, run_id, os.path.join(sdir, "logs", "%s_collect.log" % coll_job)))
        result["summary"] = summary
    return result
