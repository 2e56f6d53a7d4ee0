"""sim_scenarios: the simulated trial scenarios (config/scenarios/*.yaml) and their goals; the logic behind
`uni_sim_trials` (docs/closed-loop-simulation.md). Standard library + python3-yaml; the goals are made by the project's
own tools (uni_sim_view renders a goal image, uni_topomap makes a topological map of a rollator recording).
"""
import hashlib
import json
import math
import os
import random
import subprocess

import yaml

TYPES = ("stop", "traverse")
KEYS = {"name", "type", "street_seed", "start", "start_jitter", "goal", "feature_distance", "traverse_length",
        "time_limit", "rest_time", "camera"}
REQUIRED = ("name", "type", "street_seed", "start", "goal", "time_limit")
CAMERA_KEYS = ("x", "y", "z", "roll", "pitch", "yaw")
# wheelchair.launch's camera mount (urdf/wheelchair.urdf's phone holder)
DEFAULT_CAMERA = {"x": 0.45, "y": 0.0, "z": 0.80, "roll": 0.0, "pitch": 0.0, "yaw": 0.0}


class ScenarioError(Exception):
    """A scenario file that cannot be used; the message names the file and the key."""


def _number(where, value, positive=False, nonneg=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError("%s must be a number (got %r)" % (where, value))
    if positive and not value > 0:
        raise ScenarioError("%s must be > 0 (got %r)" % (where, value))
    if nonneg and not value >= 0:
        raise ScenarioError("%s must be >= 0 (got %r)" % (where, value))
    return float(value)


def _mapping(where, value, keys, required=()):
    if not isinstance(value, dict):
        raise ScenarioError("%s must be a mapping (got %r)" % (where, value))
    bad = sorted(set(value) - set(keys))
    if bad:
        raise ScenarioError("%s: unknown key(s) %s (known: %s)" % (where, ", ".join(map(str, bad)), ", ".join(keys)))
    missing = [k for k in required if k not in value]
    if missing:
        raise ScenarioError("%s: missing %s" % (where, ", ".join(missing)))
    return value


def load(path):
    """The scenario of a YAML file as a dict with every key filled in (defaults), "file" and "stem" added."""
    try:
        with open(path) as f:
            doc = yaml.safe_load(f)
    except OSError as e:
        raise ScenarioError("%s: cannot read: %s" % (path, e.strerror or e))
    except yaml.YAMLError as e:
        raise ScenarioError("%s: not valid YAML: %s" % (path, e))
    w = lambda key: "%s: %s" % (path, key)  # noqa: E731
    _mapping(path, doc, sorted(KEYS), REQUIRED)
    s = {"file": os.path.abspath(path), "stem": os.path.splitext(os.path.basename(path))[0]}
    if not isinstance(doc["name"], str) or not doc["name"].strip():
        raise ScenarioError("%s must be a non-empty text" % w("name"))
    s["name"] = doc["name"]
    if doc["type"] not in TYPES:
        raise ScenarioError("%s must be one of %s (got %r)" % (w("type"), ", ".join(TYPES), doc["type"]))
    s["type"] = doc["type"]
    seed = doc["street_seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError("%s must be an integer >= 0 (got %r)" % (w("street_seed"), seed))
    s["street_seed"] = seed
    start = _mapping(w("start"), doc["start"], ("x", "y", "yaw"), ("x", "y", "yaw"))
    s["start"] = {k: _number(w("start.%s" % k), start[k]) for k in ("x", "y", "yaw")}
    jit = _mapping(w("start_jitter"), doc.get("start_jitter") or {}, ("xy", "yaw"))
    s["start_jitter"] = {k: _number(w("start_jitter.%s" % k), jit.get(k, 0.0), nonneg=True) for k in ("xy", "yaw")}
    goal = _mapping(w("goal"), doc["goal"], ("image", "topomap"))
    if len(goal) != 1:
        raise ScenarioError("%s needs exactly one of image, topomap" % w("goal"))
    if "image" in goal:
        g = _mapping(w("goal.image"), goal["image"], ("x", "y", "yaw", "mount"), ("x", "y", "yaw"))
        mount = g.get("mount", "rollator")
        if mount not in ("rollator", "wheelchair"):
            raise ScenarioError("%s must be rollator or wheelchair (got %r)" % (w("goal.image.mount"), mount))
        s["goal"] = {"kind": "image", "mount": mount,
                     **{k: _number(w("goal.image.%s" % k), g[k]) for k in ("x", "y", "yaw")}}
    else:
        g = _mapping(w("goal.topomap"), goal["topomap"], ("recording", "start", "end", "spacing_m"),
                     ("recording", "start", "end", "spacing_m"))
        if not isinstance(g["recording"], str) or not g["recording"]:
            raise ScenarioError("%s must be 'rollator' or a recording path" % w("goal.topomap.recording"))
        t0 = _number(w("goal.topomap.start"), g["start"], nonneg=True)
        t1 = _number(w("goal.topomap.end"), g["end"], positive=True)
        if not t1 > t0:
            raise ScenarioError("%s must be after start" % w("goal.topomap.end"))
        rec = g["recording"]
        if rec != "rollator" and not os.path.isabs(rec):
            rec = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(path)), rec))
        s["goal"] = {"kind": "topomap", "recording": rec, "start": t0, "end": t1,
                     "spacing_m": _number(w("goal.topomap.spacing_m"), g["spacing_m"], positive=True)}
    for key in ("feature_distance", "traverse_length"):
        s[key] = _number(w(key), doc[key], positive=True) if doc.get(key) is not None else None
    if s["type"] == "traverse" and s["traverse_length"] is None:
        raise ScenarioError("%s is required for a traverse scenario" % w("traverse_length"))
    if s["type"] == "stop" and s["traverse_length"] is not None:
        raise ScenarioError("%s is for traverse scenarios only" % w("traverse_length"))
    if s["type"] == "traverse" and s["feature_distance"] is not None:
        raise ScenarioError("%s is for stop scenarios only" % w("feature_distance"))
    s["time_limit"] = _number(w("time_limit"), doc["time_limit"], positive=True)
    s["rest_time"] = _number(w("rest_time"), doc.get("rest_time", 1.0), positive=True)
    cam = _mapping(w("camera"), doc.get("camera") or {}, CAMERA_KEYS)
    s["camera"] = {k: _number(w("camera.%s" % k), cam.get(k, DEFAULT_CAMERA[k])) for k in CAMERA_KEYS}
    return s


def find(name_or_path, scenarios_dir):
    """A scenario file: a path, or the stem of a file in scenarios_dir ("curb_cut")."""
    if os.path.isfile(name_or_path):
        return name_or_path
    p = os.path.join(scenarios_dir, name_or_path + ".yaml")
    if os.path.isfile(p):
        return p
    known = sorted(os.path.splitext(f)[0] for f in os.listdir(scenarios_dir) if f.endswith(".yaml")) \
        if os.path.isdir(scenarios_dir) else []
    raise ScenarioError("no scenario %r (a file, or one of: %s)" % (name_or_path, ", ".join(known) or "none"))


def start_pose(scenario, trial):
    """The start (x, y, yaw) of trial k: the scenario's for k = 0, moved by the seeded jitter for k > 0."""
    st, j = scenario["start"], scenario["start_jitter"]
    if trial == 0 or (j["xy"] == 0 and j["yaw"] == 0):
        return st["x"], st["y"], st["yaw"]
    rng = random.Random("%s/%d" % (scenario["stem"], trial))
    return (st["x"] + rng.uniform(-j["xy"], j["xy"]), st["y"] + rng.uniform(-j["xy"], j["xy"]),
            st["yaw"] + rng.uniform(-j["yaw"], j["yaw"]))


def goal_key(scenario):
    """What the prepared goal depends on (a change means preparing it again)."""
    return hashlib.sha256(json.dumps({"seed": scenario["street_seed"], "goal": scenario["goal"]},
                                     sort_keys=True).encode()).hexdigest()[:16]


def prepare_goal(scenario, goals_dir, bin_dir, rollator=None, log=None):
    """Makes the scenario's goal in goals_dir/<stem>/ (goal.png or topomap/) with uni_sim_view / uni_topomap and
    returns {"goal_image": path} or {"topomap_dir": path}. rollator: the rollator recording of 'rollator' goals."""
    g = scenario["goal"]
    out = os.path.join(goals_dir, scenario["stem"])
    os.makedirs(out, exist_ok=True)

    def run(cmd):
        if log:
            log(" ".join(cmd))
        r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, universal_newlines=True)
        if r.returncode != 0:
            raise ScenarioError("%s: preparing the goal failed (%s exited %d): %s"
                                % (scenario["file"], os.path.basename(cmd[0]), r.returncode, r.stdout.strip()))

    if g["kind"] == "image":
        path = os.path.join(out, "goal.png")
        run([os.path.join(bin_dir, "uni_sim_view"), "--seed", str(scenario["street_seed"]),
             "--base", "%r,%r,%r" % (g["x"], g["y"], g["yaw"]), "--mount", g["mount"], "--out", path])
        return {"goal_image": path}
    rec = g["recording"]
    if rec == "rollator":
        if not rollator:
            raise ScenarioError("%s: goal.topomap.recording 'rollator' needs the build's rollator recording "
                                "(--rollator)" % scenario["file"])
        if scenario["street_seed"] != 1:
            raise ScenarioError("%s: the build's rollator recording is of street 1, not %d: give a recording path"
                                % (scenario["file"], scenario["street_seed"]))
        rec = rollator
    path = os.path.join(out, "topomap")
    run([os.path.join(bin_dir, "uni_topomap"), rec, "--spacing-m", repr(g["spacing_m"]), "--start", repr(g["start"]),
         "--end", repr(g["end"]), "--include-last", "--max-width", "320", "--out", path, "--force", "--quiet"])
    return {"topomap_dir": path}


def prepared(scenario, goals_dir):
    """The goal prepared for this scenario in goals_dir (its index prepared.yaml), or None if absent or stale."""
    index = os.path.join(goals_dir, "prepared.yaml")
    try:
        with open(index) as f:
            doc = yaml.safe_load(f) or {}
    except (OSError, yaml.YAMLError):
        return None
    e = doc.get(scenario["stem"])
    if not isinstance(e, dict) or e.get("key") != goal_key(scenario):
        return None
    goal = {k: os.path.join(goals_dir, v) for k, v in e.items() if k in ("goal_image", "topomap_dir")}
    return goal if goal and all(os.path.exists(p) for p in goal.values()) else None


def write_index(goals_dir, entries):
    """goals_dir/prepared.yaml: {stem: {key, goal_image | topomap_dir (relative)}}, written atomically."""
    doc = {}
    for scenario, goal in entries:
        e = {"key": goal_key(scenario), "scenario": scenario["file"]}
        e.update({k: os.path.relpath(v, goals_dir) for k, v in goal.items()})
        doc[scenario["stem"]] = e
    tmp = os.path.join(goals_dir, "prepared.yaml.partial")
    with open(tmp, "w") as f:
        f.write("# The prepared goals of the simulated trial scenarios (uni_sim_trials --prepare-only).\n")
        yaml.safe_dump(doc, f, sort_keys=True)
    os.replace(tmp, os.path.join(goals_dir, "prepared.yaml"))
