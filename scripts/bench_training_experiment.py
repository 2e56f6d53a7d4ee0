#!/usr/bin/python3
"""End-to-end training experiment on a synthetic corpus (a benchmark, not a CI test; docs/training.md).

  bench_training_experiment.py --out DIR [--outings 6] [--test-outings 2] [--duration 90] [--models gnm,vint,nomad]
                               [--epochs 3] [--ablation-model vint] [--trajectory gt|recover] [--export cmd|builtin]

Stages, each replaceable:
  1. corpus      uni_synth, one recording per outing (seeds 101, 102, ...; --width x --height at --fps)
  2. trajectory  gt: the recording's ground truth (REC.tum beside REC.mcap, a valid single segment in uni_recover's
                 output format, CONTRACTS.md section 2); recover: the --recover-cmd command(s) (repeatable, run in
                 order), by default "{bin}/uni_recover {mcap} --backend vio --out {prefix} --quiet"; their
                 PREFIX.report.json + PREFIX.seg<N>.tum (accepted segments) are the trajectory. DA3 on a synthetic
                 recording: --recover-cmd "{bin}/uni_da3_synth {mcap} --out {prefix}.da3 --quiet"
                 --recover-cmd "{bin}/uni_recover {mcap} --backend da3 --da3-dir {prefix}.da3 --out {prefix} --quiet"
  3. export      cmd (default): --export-cmd, by default "{bin}/uni_export {root} {inputs} --name synth
                 --test-outings {test_outings} --overwrite --quiet" ({inputs}: REC.mcap=TRAJECTORY per outing, the
                 TUM or the recovery PREFIX), which must write ROOT/synth in the model-ready format;
                 builtin: a minimal stand-in for uni_export inside this script (4 Hz frames picked by uni_topomap
                 --spacing-s 0.25, poses of the trajectory at those stamps, segments cut into parts of at most
                 --part-frames frames, splits by outing, metric_waypoint_spacing = the mean 4 Hz step while moving)
  4. train       train_policy.py from random initialisation for each model (the paper's recipe except the number of
                 epochs and the warm-up, which a CPU budget dictates); the stationary ablation: the ablation model
                 again with --drop-windows stationary and --drop-windows random
  5. export      export_policy.py of every checkpoint, and of a random initialisation per model (the "untrained" column)
  6. evaluate    uni_eval_policy on the held-out outings: all models, both baselines, paired comparisons; the tables
                 are printed and kept in DIR/eval/report.md
In the commands, {bin} is --bin-dir. Stages whose outputs exist are skipped (rerun with --force-stage NAME...), so
an interrupted experiment continues. Prints the training throughput (examples/s per model on this machine, the
median over epochs).
"""
import argparse
import csv
import glob
import json
import math
import os
import shlex
import shutil
import statistics
import subprocess
import sys
import time

DEFAULT_RECOVER = "{bin}/uni_recover {mcap} --backend vio --out {prefix} --quiet"
HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)


def log(msg):
    print(f"[experiment] {msg}", flush=True)


def sh(cmd, **kw):
    log("$ " + " ".join(shlex.quote(c) for c in cmd))
    t0 = time.monotonic()
    p = subprocess.run(cmd, **kw)
    if p.returncode != 0:
        sys.exit(f"[experiment] failed ({p.returncode}): {' '.join(cmd)}")
    return time.monotonic() - t0


# ------------------------------------------------------------------------------------------------------------------
# Trajectories (TUM, world_from_camera_optical)
# ------------------------------------------------------------------------------------------------------------------

def read_tum(path):
    rows = []
    with open(path) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            v = [float(x) for x in line.split()]
            rows.append(v)
    return rows


def pose2d(row):
    """(t, x, y, yaw) of a TUM row: the camera position and the heading of its optical axis (z) on the ground."""
    t, x, y, _, qx, qy, qz, qw = row
    fx = 2 * (qx * qz + qw * qy)
    fy = 2 * (qy * qz - qw * qx)
    return t, x, y, math.atan2(fy, fx)


def sample_poses(track, stamps):
    """Poses at the stamps: the row at the same time (uni_synth writes one per camera frame), else interpolated."""
    import bisect
    ts = [p[0] for p in track]
    out = []
    for s in stamps:
        i = bisect.bisect_left(ts, s - 1e-6)
        if i < len(ts) and abs(ts[i] - s) < 1e-6:
            out.append(track[i][1:])
            continue
        if i == 0 or i >= len(ts):
            out.append(None)
            continue
        a, b = track[i - 1], track[i]
        w = (s - a[0]) / (b[0] - a[0])
        dyaw = math.atan2(math.sin(b[3] - a[3]), math.cos(b[3] - a[3]))
        out.append((a[1] + w * (b[1] - a[1]), a[2] + w * (b[2] - a[2]), a[3] + w * dyaw))
    return out


def fmt_cmd(template, **values):
    """A command template -> argv; every value is shell-quoted before substitution (paths with spaces stay one
    argument; a value holding several arguments, like {inputs}, is quoted piece by piece by the caller)."""
    return shlex.split(template.format(**{k: v if isinstance(v, Raw) else shlex.quote(v) for k, v in values.items()}))


class Raw(str):
    """A template value already quoted (several arguments)."""


def trajectory_of(mcap, mode, recover_cmds, work, bin_dir):
    """The trajectory of one recording as uni_export takes it: the TUM path (gt) or the recovery PREFIX (recover;
    the recovery runs when PREFIX.report.json is missing)."""
    if mode == "gt":
        tum = mcap[:-5] + ".tum"
        if not os.path.isfile(tum):
            sys.exit(f"[experiment] {tum}: no ground truth beside {mcap}")
        return tum
    os.makedirs(work, exist_ok=True)
    prefix = os.path.join(work, os.path.basename(mcap)[:-5])
    if not os.path.isfile(prefix + ".report.json"):
        for template in recover_cmds:
            sh(fmt_cmd(template, mcap=mcap, prefix=prefix, bin=bin_dir))
    if not os.path.isfile(prefix + ".report.json"):
        sys.exit(f"[experiment] {prefix}.report.json: the recovery command wrote no report")
    return prefix


def segments_of(trajectory):
    """[(segment name, TUM path)] of a trajectory from trajectory_of() (the builtin export's input)."""
    if trajectory.endswith(".tum"):
        return [("seg0", trajectory)]
    segs = sorted(glob.glob(trajectory + ".seg*.tum"), key=lambda p: int(p.rsplit(".seg", 1)[1][:-4]))
    return [(os.path.basename(p).rsplit(".", 2)[1], p) for p in segs]


# ------------------------------------------------------------------------------------------------------------------
# The built-in stand-in exporter (--export builtin; uni_export is the real one)
# ------------------------------------------------------------------------------------------------------------------

def builtin_export(recordings, trajectories, root, name, test_outings, bin_dir, part_frames):
    """Writes ROOT/<name>/<outing>_<seg>_part<k>/{0..N-1}.jpg + traj_data.pkl (segments cut into nearly equal parts
    of at most part_frames frames: UNI's export has ~108 frames per trajectory), uni_export.json (the outings), the
    splits by outing and data_config.yaml."""
    import pickle

    import numpy as np
    from PIL import Image
    ds = os.path.join(root, name)
    partial = ds + ".partial"
    shutil.rmtree(partial, ignore_errors=True)
    os.makedirs(partial)
    splits = {"train": [], "test": []}
    steps = []
    meta = []
    for outing, mcap in recordings:
        frames_dir = os.path.join(root, "frames", outing)
        if not os.path.isfile(os.path.join(frames_dir, "topomap.yaml")):
            shutil.rmtree(frames_dir, ignore_errors=True)
            sh([os.path.join(bin_dir, "uni_topomap"), mcap, "--spacing-s", "0.25", "--include-last", "--out",
                frames_dir, "--quiet"])
        stamps = _topomap_stamps(os.path.join(frames_dir, "topomap.yaml"))
        for seg, tum in trajectories[outing]:
            track = [pose2d(r) for r in read_tum(tum)]
            poses = sample_poses(track, stamps)
            keep = [i for i, p in enumerate(poses) if p is not None]
            nparts = max(1, math.ceil(len(keep) / part_frames)) if part_frames else 1
            bounds = [round(k * len(keep) / nparts) for k in range(nparts + 1)]
            for k in range(nparts):
                part = keep[bounds[k]:bounds[k + 1]]
                if len(part) < 20:
                    continue
                tn = f"{outing}_{seg}_part{k}"
                td = os.path.join(partial, tn)
                os.makedirs(td)
                for j, i in enumerate(part):
                    Image.open(os.path.join(frames_dir, f"{i}.png")).convert("RGB").save(
                        os.path.join(td, f"{j}.jpg"), quality=95)
                pos = np.array([[poses[i][0], poses[i][1]] for i in part], dtype=np.float64)
                yaw = np.array([poses[i][2] for i in part], dtype=np.float64)
                with open(os.path.join(td, "traj_data.pkl"), "wb") as f:
                    pickle.dump({"position": pos, "yaw": yaw}, f)
                split = "test" if outing in test_outings else "train"
                splits[split].append(tn)
                meta.append({"name": tn, "outing": outing, "recording": mcap, "segment": seg, "part": k,
                             "t_start": stamps[part[0]], "frames": len(part), "stamps": [stamps[i] for i in part]})
                if split == "train":
                    d = np.linalg.norm(np.diff(pos, axis=0), axis=1)
                    steps.extend(d[d >= 0.05].tolist())
    for split, names in splits.items():
        d = os.path.join(root, "data_splits", name, split)
        os.makedirs(d, exist_ok=True)
        with open(os.path.join(d, "traj_names.txt"), "w") as f:
            f.write("\n".join(names) + "\n")
    with open(os.path.join(partial, "uni_export.json"), "w") as f:
        json.dump({"format": "bench_training_experiment builtin export (stand-in for uni_export)",
                   "trajectories": meta, "splits": splits}, f)
    spacing = statistics.mean(steps)
    with open(os.path.join(root, "data_config.yaml"), "w") as f:
        f.write(f"# written by bench_training_experiment.py (built-in stand-in for uni_export): the mean 4 Hz step\n"
                f"# of the training trajectories over the steps of at least 0.05 m ({len(steps)} steps)\n"
                f"{name}:\n  metric_waypoint_spacing: {spacing:.4f}\n")
    shutil.rmtree(ds, ignore_errors=True)
    os.replace(partial, ds)
    return ds


def _topomap_stamps(path):
    import yaml
    with open(path) as f:
        y = yaml.safe_load(f)
    return [float(n["stamp"]) for n in y["nodes"]]


# ------------------------------------------------------------------------------------------------------------------

def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--outings", type=int, default=6)
    ap.add_argument("--test-outings", type=int, default=2, help="the last N outings are held out")
    ap.add_argument("--duration", type=float, default=90.0, help="seconds per outing")
    ap.add_argument("--first-seed", type=int, default=101)
    ap.add_argument("--width", type=int, default=160, help="uni_synth RGB width")
    ap.add_argument("--height", type=int, default=90, help="uni_synth RGB height")
    ap.add_argument("--fps", type=float, default=30.0, help="uni_synth camera / depth / VIO rate (at least 4: the "
                    "exports keep 4 Hz)")
    ap.add_argument("--pedestrians", action="store_true")
    ap.add_argument("--models", default="gnm,vint,nomad")
    ap.add_argument("--epochs", type=int, default=3)
    ap.add_argument("--warmup-epochs", type=int, default=0, help="the paper's recipe has 4 (of 20)")
    ap.add_argument("--batch-size", type=int, default=32)
    ap.add_argument("--lr", type=float, default=5e-4)
    ap.add_argument("--max-train-samples", type=int, help="per epoch")
    ap.add_argument("--eval-fraction", type=float, default=0.25, help="share of the test batches for the per-epoch "
                    "test loss (the reference's default)")
    ap.add_argument("--ablation-model", default="vint", help="'' for no ablation")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--workers", type=int, default=0)
    ap.add_argument("--trajectory", choices=["gt", "recover"], default="gt")
    ap.add_argument("--recover-cmd", action="append", help="--trajectory recover: a command ({mcap}, {prefix}, "
                    "{bin}) that writes PREFIX.report.json + PREFIX.seg<N>.tum; repeat for several, run in order "
                    "(default: " + DEFAULT_RECOVER + ")")
    ap.add_argument("--export", choices=["cmd", "builtin"], default="cmd")
    ap.add_argument("--export-cmd", default="{bin}/uni_export {root} {inputs} --name synth "
                                            "--test-outings {test_outings} --overwrite --quiet",
                    help="--export cmd: {root}, {inputs} (REC.mcap=TRAJECTORY per outing), {test_outings} "
                    "(comma-separated), {bin}")
    ap.add_argument("--part-frames", type=int, default=120, help="builtin export: trajectories of at most this many "
                    "frames (UNI's export: ~108 per trajectory); 0: one per segment")
    ap.add_argument("--eval-stride", type=int, default=1)
    ap.add_argument("--num-samples", type=int, default=8, help="NoMaD samples per window in the evaluation")
    ap.add_argument("--bin-dir", default=os.path.join(REPO, "catkin_build", "devel", "lib", "uni_nav"))
    ap.add_argument("--force-stage", nargs="*", default=[], choices=["corpus", "export", "train", "eval"])
    a = ap.parse_args()
    out = os.path.abspath(a.out)
    os.makedirs(out, exist_ok=True)
    models = [m for m in a.models.split(",") if m]
    timings = {}

    # 1. corpus
    corpus = os.path.join(out, "corpus")
    os.makedirs(corpus, exist_ok=True)
    recordings = []
    t0 = time.monotonic()
    for k in range(a.outings):
        outing = f"outing{k + 1:02d}"
        mcap = os.path.join(corpus, f"{outing}.mcap")
        if "corpus" in a.force_stage or not os.path.isfile(mcap):
            cmd = [os.path.join(a.bin_dir, "uni_synth"), "--out", mcap, "--seed", str(a.first_seed + k),
                   "--duration", str(a.duration), "--width", str(a.width), "--height", str(a.height),
                   "--fps", str(a.fps), "--render-scale", "1", "--quiet"]
            if a.pedestrians:
                cmd.append("--pedestrians")
            sh(cmd)
        recordings.append((outing, mcap))
    timings["corpus_s"] = time.monotonic() - t0
    test_outings = [o for o, _ in recordings[-a.test_outings:]] if a.test_outings else []

    # 2. trajectories, 3. export
    root = os.path.join(out, "data")
    ds = os.path.join(root, "synth")
    if "export" in a.force_stage or not os.path.isdir(ds):
        t0 = time.monotonic()
        trajectories = {o: trajectory_of(m, a.trajectory, a.recover_cmd or [DEFAULT_RECOVER],
                                         os.path.join(out, "recovery"), a.bin_dir) for o, m in recordings}
        if a.export == "builtin":
            log("export: the built-in stand-in for uni_export (frames via uni_topomap, poses of the trajectory)")
            os.makedirs(root, exist_ok=True)
            builtin_export(recordings, {o: segments_of(t) for o, t in trajectories.items()}, root, "synth",
                           set(test_outings), a.bin_dir, a.part_frames)
        else:
            inputs = " ".join(shlex.quote(f"{m}={trajectories[o]}") for o, m in recordings)
            sh(fmt_cmd(a.export_cmd, root=root, inputs=Raw(inputs), test_outings=",".join(test_outings),
                       bin=a.bin_dir))
            if not os.path.isdir(ds):
                sys.exit(f"[experiment] {ds}: the export command did not write the dataset")
        timings["export_s"] = time.monotonic() - t0

    # 4. train, 5. export the policies
    runs = [(m, "trained", []) for m in models]
    if a.ablation_model:
        runs += [(a.ablation_model, "no-stationary", ["--drop-windows", "stationary"]),
                 (a.ablation_model, "random-removal", ["--drop-windows", "random", "--drop-seed", "1"])]
    eval_models = []
    throughput = {}
    py = "/usr/bin/python3"
    for m in models:
        pt = os.path.join(out, "policies", f"{m}_random-init.pt")
        if not os.path.isfile(pt):
            os.makedirs(os.path.dirname(pt), exist_ok=True)
            sh([py, os.path.join(HERE, "export_policy.py"), "--model-type", m, "--random-init", "--seed", "1",
                "--calibrate-bn", "--out", pt, "--no-verify"])
        eval_models.append(("random-init", pt))
    cache = os.path.join(out, "train_cache")
    for m, variant, extra in runs:
        run_dir = os.path.join(out, "runs", f"{m}_{variant}")
        pt = os.path.join(out, "policies", f"{m}_{variant}.pt")
        done = os.path.isfile(os.path.join(run_dir, "losses.csv")) and \
            len(list(csv.DictReader(open(os.path.join(run_dir, "losses.csv"))))) >= a.epochs
        if "train" in a.force_stage or not done:
            cmd = [py, os.path.join(HERE, "train_policy.py"), "--model-type", m, "--random-init", "--data", ds,
                   "--out", run_dir, "--epochs", str(a.epochs), "--warmup-epochs", str(a.warmup_epochs),
                   "--batch-size", str(a.batch_size), "--lr", str(a.lr), "--threads", str(a.threads),
                   "--workers", str(a.workers), "--cache-dir", cache, "--eval-fraction", str(a.eval_fraction)] + extra
            if a.max_train_samples:
                cmd += ["--max-train-samples", str(a.max_train_samples)]
            if os.path.isfile(os.path.join(run_dir, "resume.pth")) and "train" not in a.force_stage:
                cmd.append("--resume")
            sh(cmd)
        with open(os.path.join(run_dir, "losses.csv")) as f:
            rows = list(csv.DictReader(f))
        if variant == "trained":
            throughput[m] = statistics.median(float(r["train_examples_per_s"]) for r in rows)
        if "train" in a.force_stage or not os.path.isfile(pt) or os.path.getmtime(pt) < os.path.getmtime(
                os.path.join(run_dir, "resume.pth")):
            cfg = json.load(open(os.path.join(run_dir, "train_config.json")))
            cmd = [py, os.path.join(HERE, "export_policy.py")] + cfg["export_command"][1:]
            cmd[cmd.index("--out") + 1] = pt
            sh(cmd + ["--no-verify"])
        eval_models.append((variant, pt))

    # 6. evaluate
    ev = os.path.join(out, "eval")
    cmd = [os.path.join(a.bin_dir, "uni_eval_policy"), "--data", ds, "--out", ev, "--force", "--stride",
           str(a.eval_stride), "--num-samples", str(a.num_samples), "--threads", str(a.threads), "--plots", "8"]
    for variant, pt in eval_models:
        cmd += ["--model", f"{variant}={pt}"]
    for m in models:
        cmd += ["--compare", f"{m}/trained:cv", "--compare", f"{m}/trained:still",
                "--compare", f"{m}/trained:{m}/random-init"]
    if a.ablation_model:
        cmd += ["--compare", f"{a.ablation_model}/no-stationary:{a.ablation_model}/random-removal",
                "--compare", f"{a.ablation_model}/trained:{a.ablation_model}/no-stationary"]
    t0 = time.monotonic()
    sh(cmd, stdout=subprocess.DEVNULL)
    timings["eval_s"] = time.monotonic() - t0
    report = open(os.path.join(ev, "report.md")).read()
    print(report.split("## Sample windows")[0])
    print("## Training throughput (examples/s, median over epochs)\n")
    print("| model | examples/s |\n| --- | ---: |")
    for m, v in throughput.items():
        print(f"| {m} | {v:.2f} |")
    cfg = json.load(open(os.path.join(out, "runs", f"{models[0]}_trained", "train_config.json")))
    summary = {"throughput_examples_per_s": throughput, "timings_s": timings, "data": cfg["data"],
               "args": vars(a)}
    with open(os.path.join(out, "experiment.json"), "w") as f:
        json.dump(summary, f, indent=2)
    log(f"wrote {out}/experiment.json and {ev}/report.md")


if __name__ == "__main__":
    main()
