#!/usr/bin/env python3
"""Training data end to end (issue 12) on uni_synth recordings (320x180, 10 fps), checked with Python's rosbag,
pickle + numpy and Pillow against the ground truth (the TUM beside each recording):

1. training bags (mcap_to_bag --trajectory): from the plain TUM every image has exactly one Odometry at its stamp,
   equal to the ground truth in the base frame 0.40 m below the camera; from a recovery PREFIX written here by hand
   (4 Hz samples cut from the ground truth: segment 0 accepted, 1 rejected, 2 accepted with a gap) one bag per run,
   nothing from the rejected segment, the images between samples interpolated (linear + slerp, recomputed here),
   the left-out images counted by reason;
2. uni_export from recordings and from training bags: names, shapes, dtypes, positions equal to the trajectory at
   the kept frames' times, images decodable at the stated size, 4 Hz; the crossing wait (found in the ground truth:
   the poses stay exactly constant) present and counted near-stationary; what visualnav's cutting rule would delete;
   splits by outing (held-out list, seeded fraction); --drop-stationary / --drop-random;
3. uni_dataset_report over a corpus (recordings + a trajectory-only PREFIX with a "vio" block): totals against an
   independent recomputation, reasons, PNGs;
4. bad input: no accepted segment, another recording's trajectory (outside its span; stamps that match no image),
   an unwritable output folder: exit 2 / 1 with a clear message, no folder under the final name, no .partial left.
Usage: check_training_data.py UNI_SYNTH MCAP_TO_BAG SCRIPTS_DIR WORK_DIR [UNI_MCAP]"""
import json
import math
import os
import pickle
import shutil
import subprocess
import sys

import numpy as np
import rosbag
import yaml
from PIL import Image

synth, m2b, scripts, work = (os.path.abspath(a) for a in sys.argv[1:5])
uni_mcap = os.path.abspath(sys.argv[5]) if len(sys.argv) > 5 else None
# Run with this interpreter (Debian's python3 with numpy, Pillow, rosbag), not whatever "python3" PATH finds first.
export_tool = [sys.executable, os.path.join(scripts, "uni_export")]
report_tool = [sys.executable, os.path.join(scripts, "uni_dataset_report")]
failures = []
HEIGHT = 0.40


def check(cond, what):
    if not cond:
        failures.append(what)
        print("FAIL:", what)
    return cond


def run(cmd, expect=0, timeout=600):
    p = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=timeout)
    check(p.returncode == expect, "%s: exit %d (expected %d)\n%s%s" % (" ".join(map(str, cmd)), p.returncode, expect,
                                                                        p.stdout[-3000:], p.stderr[-3000:]))
    return p


def read_tum(path):
    rows = [l.split() for l in open(path) if l.strip() and not l.startswith("#")]
    stamps = [int(r[0].replace(".", "")) if "." in r[0] and len(r[0].split(".")[1]) == 9 else None for r in rows]
    assert all(s is not None for s in stamps), path
    return np.array(stamps, dtype=np.int64), np.array([[float(v) for v in r[1:]] for r in rows])


def fmt(ns):
    return "%d.%09d" % (ns // 10**9, ns % 10**9)


def write_tum(path, stamps, poses):
    with open(path, "w") as f:
        f.write("# written by check_training_data.py\n")
        for s, p in zip(stamps, poses):
            f.write(fmt(int(s)) + " " + " ".join("%.9f" % v for v in p) + "\n")


def rot(q):  # xyzw -> 3x3
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def slerp(q0, q1, u):
    q0, q1 = q0 / np.linalg.norm(q0), q1 / np.linalg.norm(q1)
    d = float(np.dot(q0, q1))
    if d < 0:
        q1, d = -q1, -d
    if d > 1 - 1e-12:
        return q0
    th = math.acos(d)
    return (math.sin((1 - u) * th) * q0 + math.sin(u * th) * q1) / math.sin(th)


def base_of(pose):
    """Ground-truth base pose (x, y, z, yaw) of a TUM row (tx ty tz qx qy qz qw, world_from_camera_optical)."""
    fwd = rot(pose[3:7])[:, 2]  # optical z = viewing direction
    return pose[0], pose[1], pose[2] - HEIGHT, math.atan2(fwd[1], fwd[0])


def interp(stamps, poses, t):
    i = int(np.searchsorted(stamps, t))
    if stamps[i] == t:
        return poses[i]
    a, b = i - 1, i
    u = (t - stamps[a]) / (stamps[b] - stamps[a])
    return np.concatenate([(1 - u) * poses[a, :3] + u * poses[b, :3], slerp(poses[a, 3:], poses[b, 3:], u)])


def yaw_of(q):
    return 2 * math.atan2(q.z, q.w) if abs(q.x) < 1e-9 and abs(q.y) < 1e-9 else float("nan")


def angle_diff(a, b):
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


def read_training_bag(path):
    images, odom, infos, tf = {}, {}, [], 0
    with rosbag.Bag(path) as b:
        for topic, msg, t in b.read_messages():
            ns = t.to_nsec()
            if topic == "/camera/rgb/image_raw/compressed":
                check(ns not in images, "%s: two images at %d" % (path, ns))
                check(msg.header.stamp.to_nsec() == ns, "%s: image header stamp != bag time" % path)
                images[ns] = msg
            elif topic == "/odom":
                check(msg._type == "nav_msgs/Odometry", "odom type " + msg._type)
                check(msg.header.stamp.to_nsec() == ns, "%s: odometry stamp != bag time" % path)
                check(msg.header.frame_id == "odom" and msg.child_frame_id == "base_link", "odometry frames")
                odom.setdefault(ns, []).append(msg)
            elif topic == "/uni_nav/training_bag":
                infos.append(json.loads(msg.data))
            elif topic == "/tf":
                tf += 1
    return images, odom, infos, tf


def no_partials(folder):
    bad = []
    for root, dirs, files in os.walk(folder):
        bad += [os.path.join(root, n) for n in files + dirs if n.endswith(".partial") or ".partial" in n]
    return bad


if os.path.exists(work):
    shutil.rmtree(work)
os.makedirs(work)
os.chdir(work)

# --- Recordings -----------------------------------------------------------------------------------------------------
recs = {"recA": (1, 50), "recB": (2, 12), "recC": (3, 12)}
for name, (seed, dur) in recs.items():
    run([synth, "--out", name + ".mcap", "--seed", seed, "--duration", dur, "--width", 320, "--height", 180,
         "--fps", 10, "--quiet"])
run([synth, "--out", "other12.mcap", "--seed", 4, "--duration", 4, "--width", 160, "--height", 90, "--fps", 12,
     "--render-scale", 1, "--quiet"])
gt = {n: read_tum(n + ".tum") for n in list(recs) + ["other12"]}
stA, poseA = gt["recA"]
# The crossing wait: the longest run of exactly constant ground-truth poses.
same = np.all(np.diff(poseA[:, :3], axis=0) == 0, axis=1)
best, i = (0, 0), 0
while i < len(same):
    j = i
    while j < len(same) and same[j]:
        j += 1
    if j - i > best[1] - best[0]:
        best = (i, j)
    i = j + 1
wait_t0, wait_t1 = stA[best[0]], stA[best[1]]
check((wait_t1 - wait_t0) * 1e-9 >= 5, "recA has a crossing wait of 5 s or more (%.1f s)" % ((wait_t1 - wait_t0) * 1e-9))

# --- 1a. Training bag from the plain TUM ----------------------------------------------------------------------------
p = run([m2b, "recA.mcap", "bags_plain", "--trajectory", "recA.tum", "--quiet"])
bag = "bags_plain/recA_seg0.bag"
check(os.path.exists(bag), "plain TUM: one bag recA_seg0.bag (%s)" % os.listdir("bags_plain") if os.path.isdir(
    "bags_plain") else "no bags_plain")
if os.path.exists(bag):
    images, odom, infos, tf = read_training_bag(bag)
    check(len(images) == len(stA), "every image of recA kept (%d of %d)" % (len(images), len(stA)))
    check(len(infos) == 1 and infos[0]["outing"] == "recA" and infos[0]["segment"] == 0, "info message %s" % infos)
    check(tf == len(images), "one /tf per image")
    worst = 0.0
    for k, t in enumerate(stA):
        msgs = odom.get(int(t), [])
        if not check(len(msgs) == 1, "image at %d has %d Odometry" % (t, len(msgs))):
            break
        o = msgs[0].pose.pose
        x, y, z, yaw = base_of(poseA[k])
        err = max(abs(o.position.x - x), abs(o.position.y - y), abs(o.position.z - z),
                  angle_diff(yaw_of(o.orientation), yaw))
        worst = max(worst, err)
    check(worst < 1e-6, "plain TUM: Odometry = ground truth in the base frame (worst %.2e)" % worst)
    check(set(odom) == set(images), "no Odometry without its image")
    # The process_bags_config.yaml entry we document names this bag's topics, with the types its functions read.
    entry = yaml.safe_load(open(os.path.join(os.path.dirname(scripts), "config",
                                             "visualnav_process_bags_config.yaml")))["uni"]
    with rosbag.Bag(bag) as b:
        types = {k: v.msg_type for k, v in b.get_type_and_topic_info().topics.items()}
    check(types.get(entry["odomtopics"]) == "nav_msgs/Odometry" and
          types.get(entry["imtopics"]) == "sensor_msgs/CompressedImage" and entry["ang_offset"] == 0.0 and
          entry["img_process_func"] == "process_scand_img" and entry["odom_process_func"] == "nav_to_xy_yaw",
          "the process_bags entry matches the bag: %s vs %s" % (entry, types))

# --- 1b. Training bags from a recovery PREFIX (hand-written, cut from the ground truth) ----------------------------
t0 = stA[0]


def sel4(lo, hi):
    """Ground-truth rows at 4 Hz as a recovery selects its frames: for each tick lo, lo + 0.25, ... < hi (seconds
    since the start) the frame nearest to it (at 10 fps every 2nd or 3rd frame)."""
    rel = (stA - t0) * 1e-9
    out = []
    for tick in np.arange(lo, hi - 1e-9, 0.25):
        k = int(np.argmin(np.abs(rel - tick)))
        if not out or k != out[-1]:
            out.append(k)
    return out


seg0 = sel4(2.0, 20.0)
seg1 = sel4(20.0, 28.0)
seg2 = [k for k in sel4(28.0, 50.0) if not 38.0 <= (stA[k] - t0) * 1e-9 < 39.5]  # a 1.5 s gap inside
os.makedirs("rec", exist_ok=True)
write_tum("rec/recA.seg0.tum", stA[seg0], poseA[seg0])
write_tum("rec/recA.seg2.tum", stA[seg2], poseA[seg2])
report = {"format": "uni_recover report 1", "recording": "recA.mcap", "backend": "groundtruth-cut",
          "frames": {"selected": len(seg0) + len(seg1) + len(seg2), "rate_hz": 4.0},
          "segments": [
              {"index": 0, "accepted": True, "reason": "", "t_start": stA[seg0[0]] * 1e-9,
               "t_end": stA[seg0[-1]] * 1e-9, "frames": len(seg0), "file": "rec/recA.seg0.tum"},
              {"index": 1, "accepted": False, "reason": "no_metric_support: test", "t_start": stA[seg1[0]] * 1e-9,
               "t_end": stA[seg1[-1]] * 1e-9, "frames": len(seg1)},
              {"index": 2, "accepted": True, "reason": "", "t_start": stA[seg2[0]] * 1e-9,
               "t_end": stA[seg2[-1]] * 1e-9, "frames": len(seg2), "file": "rec/recA.seg2.tum"}],
          "vio": {"chunks": 10, "implausible_chunks": 2, "implausible_share": 0.2}}
with open("rec/recA.report.json", "w") as f:
    json.dump(report, f)
run([m2b, "recA.mcap", "bags_prefix", "--trajectory", "rec/recA", "--quiet"])
expected_bags = ["recA_seg0.bag", "recA_seg2_part0.bag", "recA_seg2_part1.bag"]
got_bags = sorted(f for f in os.listdir("bags_prefix") if f.endswith(".bag")) if os.path.isdir("bags_prefix") else []
check(got_bags == expected_bags, "PREFIX: bags %s (expected %s)" % (got_bags, expected_bags))
summary = json.load(open("bags_prefix/recA.training_bags.json")) if os.path.exists(
    "bags_prefix/recA.training_bags.json") else {}
gap_lo = max(k for k in seg2 if (stA[k] - t0) * 1e-9 < 38.0)
gap_hi = min(k for k in seg2 if (stA[k] - t0) * 1e-9 >= 39.5)
runs_rows = [(seg0[0], seg0[-1], seg0), (seg2[0], gap_lo, [k for k in seg2 if k <= gap_lo]),
             (gap_hi, seg2[-1], [k for k in seg2 if k >= gap_hi])]
kept_expected = sum(hi - lo + 1 for lo, hi, _ in runs_rows)
rejected_expected = sum(1 for t in stA if stA[seg1[0]] <= t <= stA[seg1[-1]])
gap_expected = gap_hi - gap_lo - 1
check(summary.get("images_kept") == kept_expected, "PREFIX: %s images kept (expected %d)" % (
    summary.get("images_kept"), kept_expected))
check(summary.get("left_out", {}).get("rejected_segment") == rejected_expected,
      "rejected-segment images counted: %s (expected %d)" % (summary.get("left_out"), rejected_expected))
check(summary.get("left_out", {}).get("gap") == gap_expected, "gap images counted: %s (expected %d)" % (
    summary.get("left_out"), gap_expected))
check(sum(summary.get("left_out", {}).values()) + kept_expected == len(stA), "every image kept or counted")
worst_interp, worst_gt = 0.0, 0.0
for bagname, (lo, hi, samples) in zip(expected_bags, runs_rows):
    if not os.path.exists("bags_prefix/" + bagname):
        continue
    images, odom, infos, _ = read_training_bag("bags_prefix/" + bagname)
    want = set(int(t) for t in stA[lo:hi + 1])
    check(set(images) == want, "%s: images exactly frames %d..%d (%d, got %d)" % (bagname, lo, hi, len(want),
                                                                                len(images)))
    check(not any(stA[seg1[0]] <= t <= stA[seg1[-1]] for t in images), bagname + ": an image of the rejected segment")
    check(infos and infos[0]["name"] == bagname[:-4], bagname + ": info names it")
    sst, spose = stA[samples], poseA[samples]
    for t in sorted(images):
        msgs = odom.get(t, [])
        if not check(len(msgs) == 1, "%s: image at %d has %d Odometry" % (bagname, t, len(msgs))):
            break
        o = msgs[0].pose.pose
        x, y, z, yaw = base_of(interp(sst, spose, t))
        worst_interp = max(worst_interp, abs(o.position.x - x), abs(o.position.y - y), abs(o.position.z - z),
                           angle_diff(yaw_of(o.orientation), yaw))
        gx, gy, _gz, _gyaw = base_of(poseA[int(np.searchsorted(stA, t))])
        worst_gt = max(worst_gt, math.hypot(o.position.x - gx, o.position.y - gy))
check(worst_interp < 1e-6, "PREFIX: Odometry = the trajectory interpolated at the image (worst %.2e)" % worst_interp)
check(worst_gt < 0.03, "PREFIX: interpolated positions within 3 cm of the ground truth (worst %.3f m)" % worst_gt)

# --- 2. uni_export --------------------------------------------------------------------------------------------------


def load_export(out, name="uni"):
    meta = json.load(open(os.path.join(out, name, "uni_export.json")))
    splits = {}
    for part in ("train", "test"):
        path = os.path.join(out, "data_splits", name, part, "traj_names.txt")
        splits[part] = [l.strip() for l in open(path) if l.strip()]
    return meta, splits


p = run(export_tool + ["out1", "recA.mcap", "recB.mcap", "recC.mcap", "--test-outings", "recB",
         "--mcap-to-bag", m2b, "--quiet"])
check(not os.path.exists("out1.partial"), "no out1.partial left")
if check(os.path.isdir("out1"), "uni_export wrote out1"):
    meta, splits = load_export("out1")
    trajs = {t["name"]: t for t in meta["trajectories"]}
    check(sorted(trajs) == ["recA_seg0", "recB_seg0", "recC_seg0"], "trajectory names %s" % sorted(trajs))
    check(splits["test"] == ["recB_seg0"] and sorted(splits["train"]) == ["recA_seg0", "recC_seg0"],
          "held-out outing recB in test only: %s" % splits)
    for name, t in trajs.items():
        folder = os.path.join("out1", "uni", name)
        with open(os.path.join(folder, "traj_data.pkl"), "rb") as f:
            d = pickle.load(f)
        pos, yaw = d["position"], d["yaw"]
        n = t["frames"]
        check(isinstance(pos, np.ndarray) and pos.dtype == np.float64 and pos.shape == (n, 2),
              "%s: position (N, 2) float64, got %s %s" % (name, getattr(pos, "dtype", None), getattr(pos, "shape", 0)))
        check(isinstance(yaw, np.ndarray) and yaw.dtype == np.float64 and yaw.shape == (n,), name + ": yaw (N,) float64")
        jpgs = sorted(f for f in os.listdir(folder) if f.endswith(".jpg"))
        check(jpgs == sorted("%d.jpg" % i for i in range(n)), "%s: 0.jpg..%d.jpg" % (name, n - 1))
        for i in (0, n // 2, n - 1):
            im = Image.open(os.path.join(folder, "%d.jpg" % i))
            im.load()
            check(im.size == (160, 120) and im.mode == "RGB", "%s/%d.jpg: 160x120 RGB, got %s %s" % (
                name, i, im.size, im.mode))
        st, poses = gt[t["outing"]]
        stamps = np.array([round(s * 1e9) for s in t["stamps"]], dtype=np.int64)
        rows = np.searchsorted(st, stamps)
        check(np.all(st[np.minimum(rows, len(st) - 1)] == stamps), name + ": every kept stamp is a frame's stamp")
        exp_pos = poses[rows, :2]
        exp_yaw = np.array([base_of(poses[r])[3] for r in rows])
        check(np.max(np.abs(pos - exp_pos)) < 1e-6, "%s: positions = ground truth at the kept frames (%.2e)" % (
            name, np.max(np.abs(pos - exp_pos))))
        check(max(angle_diff(a, b) for a, b in zip(yaw, exp_yaw)) < 1e-6, name + ": yaw = ground-truth heading")
        dt = np.diff(stamps) * 1e-9
        check(abs(dt.mean() - 0.25) < 0.01 and dt.min() >= 0.15 and dt.max() <= 0.35, "%s: 4 Hz (%.3f..%.3f, mean "
              "%.4f)" % (name, dt.min(), dt.max(), dt.mean()))
    # The crossing wait: present, and its windows near-stationary.
    a = trajs.get("recA_seg0")
    if check(a is not None, "recA exported as one trajectory (its stops do not cut it)"):
        stamps = np.array([round(s * 1e9) for s in a["stamps"]])
        inside = np.flatnonzero((stamps >= wait_t0) & (stamps <= wait_t1))
        check(len(inside) >= 4 * 5 - 1, "the crossing wait's frames are exported (%d)" % len(inside))
        stat = set(a["stationary_windows"])
        full = [i for i in inside if i + 5 <= inside[-1]]
        check(full and all(i in stat for i in full), "every window inside the wait is near-stationary")
        # Recomputed here from the pickle: 2-D path over 5 steps < 0.25 m.
        d = pickle.load(open("out1/uni/recA_seg0/traj_data.pkl", "rb"))["position"]
        s = np.hypot(*np.diff(d, axis=0).T)
        mine = [i for i in range(len(d) - 5) if s[i:i + 5].sum() < 0.25]
        check(mine == sorted(stat), "stationary windows = the paper's rule recomputed (%d vs %d)" % (len(mine),
                                                                                                     len(stat)))
    stn = meta["stationary"]
    check(stn["share"] > 0.05, "near-stationary share counted (%.3f)" % stn["share"])
    check(stn["visualnav_cut"]["deleted_share"] > 0.1 and stn["visualnav_cut"]["stationary_share"] < stn["share"] / 4,
          "visualnav's rule would delete the stops: %s" % stn["visualnav_cut"])
    cfg = yaml.safe_load(open("out1/data_config.yaml"))
    spacing = cfg["uni"]["metric_waypoint_spacing"]
    allpos = [pickle.load(open("out1/uni/%s/traj_data.pkl" % n, "rb"))["position"] for n in trajs]
    steps = np.concatenate([np.hypot(*np.diff(q, axis=0).T) for q in allpos])
    check(abs(spacing - steps[steps >= 0.05].mean()) < 1e-3 and 0.2 < spacing < 0.35,
          "metric_waypoint_spacing %.4f = mean moving step %.4f" % (spacing, steps[steps >= 0.05].mean()))

# From the training bags (the PREFIX's): names from the bags, the gap splits segment 2, outing from the bag.
run(export_tool + ["out_bags", "bags_prefix", "--test-fraction", "0", "--image-size", "96x72", "--quiet"])
if check(os.path.isdir("out_bags"), "export from training bags"):
    meta, splits = load_export("out_bags")
    names = sorted(t["name"] for t in meta["trajectories"])
    check(names == ["recA_seg0", "recA_seg2_part0", "recA_seg2_part1"], "names from bags %s" % names)
    check({t["outing"] for t in meta["trajectories"]} == {"recA"}, "outing from the bag's info")
    check(Image.open("out_bags/uni/recA_seg0/0.jpg").size == (96, 72), "--image-size 96x72")
    for t in meta["trajectories"]:
        st = np.array([round(s * 1e9) for s in t["stamps"]])
        check(not np.any((st >= stA[seg1[0]]) & (st <= stA[seg1[-1]])), t["name"] + ": nothing from the rejected "
              "segment")

# Seeded fraction: reproducible, no outing on both sides.
for seed in (1, 2):
    for k in (1, 2):
        run(export_tool + ["frac_%d_%d" % (seed, k), "recA.mcap", "recB.mcap", "recC.mcap", "--test-fraction", "0.34",
             "--seed", seed, "--mcap-to-bag", m2b, "--quiet"])
splits_seen = []
for seed in (1, 2):
    if not (os.path.isdir("frac_%d_1" % seed) and os.path.isdir("frac_%d_2" % seed)):
        continue
    m1, s1 = load_export("frac_%d_1" % seed)
    m2, s2 = load_export("frac_%d_2" % seed)
    check(s1 == s2, "seed %d: the same split twice" % seed)
    out_of = {t["name"]: t["outing"] for t in m1["trajectories"]}
    tr = {out_of[n] for n in s1["train"]}
    te = {out_of[n] for n in s1["test"]}
    check(not tr & te and len(te) == 1 and len(tr) == 2, "seed %d: outings train %s test %s" % (seed, tr, te))
    splits_seen.append(sorted(te))

# Ablations (train outings recA, recC; test recB untouched).
run(export_tool + ["abl_stat", "recA.mcap", "recB.mcap", "recC.mcap", "--test-outings", "recB", "--drop-stationary",
     "--mcap-to-bag", m2b, "--quiet"])
run(export_tool + ["abl_rand", "recA.mcap", "recB.mcap", "recC.mcap", "--test-outings", "recB", "--drop-random",
     "--seed", 3, "--mcap-to-bag", m2b, "--quiet"])
if os.path.isdir("abl_stat") and os.path.isdir("abl_rand") and os.path.isdir("out1"):
    base, _ = load_export("out1")
    ms, ss = load_export("abl_stat")
    mr, sr = load_export("abl_rand")
    train_stat = sum(len(t["stationary_windows"]) for t in ms["trajectories"] if t["split"] == "train")
    check(train_stat == 0, "--drop-stationary: no near-stationary window left in training (%d)" % train_stat)
    check(ms["ablation"]["removed_windows"] > 0 and ms["ablation"]["removed_windows"] ==
          ms["ablation"]["stationary_train_windows"], "--drop-stationary removed them all: %s" % ms["ablation"])
    check(mr["ablation"]["removed_windows"] == ms["ablation"]["removed_windows"],
          "--drop-random removes as many windows (%d vs %d)" % (mr["ablation"]["removed_windows"],
                                                                 ms["ablation"]["removed_windows"]))
    rand_stat = sum(len(t["stationary_windows"]) for t in mr["trajectories"] if t["split"] == "train")
    check(rand_stat > 0, "--drop-random keeps most stationary windows (%d)" % rand_stat)
    test_base = [(t["name"], t["frames"]) for t in base["trajectories"] if t["split"] == "test"]
    for m in (ms, mr):
        check([(t["name"], t["frames"]) for t in m["trajectories"] if t["split"] == "test"] == test_base,
              "ablations leave the test outings alone")
    check(any("_part" in t["name"] for t in ms["trajectories"] if t["outing"] == "recA"),
          "--drop-stationary cuts recA at its stops")

# --- 3. uni_dataset_report -------------------------------------------------------------------------------------------
os.makedirs("corpus")
for n in ("recB", "recC"):
    os.symlink(os.path.abspath(n + ".mcap"), "corpus/%s.mcap" % n)
    shutil.copy(n + ".tum", "corpus/%s.tum" % n)
shutil.copy("rec/recA.report.json", "corpus/recA_rec.report.json")
for s in ("seg0", "seg2"):
    shutil.copy("rec/recA.%s.tum" % s, "corpus/recA_rec.%s.tum" % s)
cmd = report_tool + ["corpus", "--out", "report", "--name", "synthetic", "--quiet"]
if uni_mcap:
    cmd += ["--uni-mcap", uni_mcap]
run(cmd)
if check(os.path.isdir("report"), "report written"):
    rep = json.load(open("report/report.json"))
    t = rep["totals"]
    check(t["outings"] == 3, "3 outings (%s)" % t["outings"])
    check(t["segments"] == 5 and t["segments_rejected"] == 1, "5 segments, 1 rejected: %s" % t)
    check(abs(t["rejected_by_reason_pct"].get("no_metric_support", 0) - 20.0) < 1e-9, "rejected by reason %s" %
          t["rejected_by_reason_pct"])
    check(t["vio"] and abs(t["vio"]["plausible_pct"] - 80.0) < 1e-9, "VIO plausible share %s" % t["vio"])
    check(t["trajectories"] == 5, "trajectories: recB, recC, recA's seg0 and seg2 in two parts: got %d" %
          t["trajectories"])
    # Independent km: the 4 Hz ground-truth rows of recB, recC (every 2nd/3rd frame nearest each tick).
    if os.path.isdir("out1"):
        base, _ = load_export("out1")
        frames_bc = sum(x["frames"] for x in base["trajectories"] if x["outing"] in ("recB", "recC"))
        rows = {r["outing"]: r for r in rep["outings"]}
        check(rows["recB"]["frames"] + rows["recC"]["frames"] == frames_bc,
              "report frames = export frames for recB + recC (%d vs %d)" % (
                  rows["recB"]["frames"] + rows["recC"]["frames"], frames_bc))
        km_bc = sum(x["path_m"] for x in base["trajectories"] if x["outing"] in ("recB", "recC")) / 1000
        check(abs(rows["recB"]["km"] + rows["recC"]["km"] - km_bc) < 1e-6, "report km = export path")
        if uni_mcap:
            check(abs(rows["recB"]["recorded_s"] - 12.0) < 0.2, "recorded duration from the MCAP (%.2f)" %
                  rows["recB"]["recorded_s"])
    for png in ("trajectories.png", "speed_hist.png", "stop_durations.png"):
        ok = os.path.exists("report/" + png) and open("report/" + png, "rb").read(8) == b"\x89PNG\r\n\x1a\n"
        check(ok, png + " written")
    md = open("report/report.md").read()
    check("| hours (recorded)" in md and "## Per outing" in md and "recA_rec" in md, "report.md tables")

# --- 4. Bad input ---------------------------------------------------------------------------------------------------
with open("rec/none.report.json", "w") as f:
    json.dump({"format": "uni_recover report 1", "recording": "recB.mcap", "segments": [
        {"index": 0, "accepted": False, "reason": "too_short: 3 frames", "t_start": 1.0, "t_end": 2.0}]}, f)
p = run([m2b, "recB.mcap", "bad1", "--trajectory", "rec/none", "--quiet"], expect=2)
check("no accepted segment" in p.stderr and "too_short" in p.stderr, "mcap_to_bag: says no accepted segment: " +
      p.stderr)
check(not os.path.exists("bad1"), "mcap_to_bag made no folder for a trajectory without accepted segment")
p = run(export_tool + ["bad_out", "recB.mcap=rec/none", "--mcap-to-bag", m2b, "--quiet"], expect=2)
check("no accepted segment" in p.stderr, "uni_export: no accepted segment: " + p.stderr)
check(not os.path.exists("bad_out") and not os.path.exists("bad_out.partial"), "uni_export: nothing left")
# Another recording's trajectory: outside its span; inside it but at other stamps (12 fps vs 10 fps).
p = run([m2b, "recB.mcap", "bad2", "--trajectory", "recA.tum", "--quiet"], expect=2)
check("not this recording's trajectory" in p.stderr, "mcap_to_bag: another recording's span: " + p.stderr)
p = run([m2b, "recB.mcap", "bad3", "--trajectory", "other12.tum", "--quiet"], expect=2)
check("match no image" in p.stderr and "other12.tum" in p.stderr, "mcap_to_bag: stamps match no image: " + p.stderr)
check(not os.path.exists("bad2") and not os.path.exists("bad3"), "no folder for another recording's trajectory")
p = run(export_tool + ["bad_out", "recB.mcap=other12.tum", "--mcap-to-bag", m2b, "--quiet"], expect=2)
check("match no image" in p.stderr, "uni_export: another recording's trajectory: " + p.stderr)
check(not os.path.exists("bad_out") and not os.path.exists("bad_out.partial"), "uni_export: nothing left (2)")
# Unwritable output (a path below a file; root ignores permissions).
open("a_file", "w").close()
p = run([m2b, "recB.mcap", "a_file/out", "--trajectory", "recB.tum", "--quiet"], expect=1)
check("a_file" in p.stderr, "mcap_to_bag: unwritable output named: " + p.stderr)
p = run(export_tool + ["a_file/out", "recB.mcap", "--mcap-to-bag", m2b, "--quiet"], expect=1)
check("cannot create" in p.stderr and "a_file" in p.stderr, "uni_export: unwritable output named: " + p.stderr)
p = run(report_tool + ["corpus", "--out", "a_file/rep", "--quiet"], expect=1)
check("a_file" in p.stderr, "uni_dataset_report: unwritable output named: " + p.stderr)
# Usage and a recording without a trajectory.
run(export_tool + ["x", "recB.mcap", "--drop-stationary", "--drop-random"], expect=64)
run(export_tool + ["x", "recB.mcap", "--image-size", "big"], expect=64)
run(report_tool + ["corpus"], expect=64)
os.makedirs("lonely")
os.symlink(os.path.abspath("recB.mcap"), "lonely/recZ.mcap")
p = run(export_tool + ["bad_out", "lonely/recZ.mcap", "--quiet"], expect=2)
check("no trajectory beside it" in p.stderr, "uni_export: recording without trajectory: " + p.stderr)
os.makedirs("dup")
os.symlink(os.path.abspath("recB.mcap"), "dup/recB.mcap")
shutil.copy("recB.tum", "dup/recB.tum")
p = run(export_tool + ["bad_out", "recB.mcap", "dup/recB.mcap", "--quiet"], expect=2)
check("outing names used twice: recB" in p.stderr, "uni_export: two outings of one name: " + p.stderr)
run([m2b, "recB.mcap", "x", "--trajectory", "recB.tum", "--start", "1"], expect=64)
p = run(export_tool + ["--help"])
check("4:3 centre crop" in p.stdout, "uni_export --help")
run(report_tool + ["--help"])
check(not no_partials(work), "no .partial anywhere: %s" % no_partials(work))

if failures:
    print("\n%d check(s) failed" % len(failures))
    sys.exit(1)
print("training data: all checks passed")
