#!/usr/bin/python3
"""Smoke training run (ctest training_smoke; usage: check_training_smoke.py UNI_EVAL_POLICY WORKDIR).

On a tiny folder written here (3 training and 1 test trajectories of 14 frames, 64x48 JPEGs):
  * train_policy.py, 2 epochs of GNM and of NoMaD from random initialisation (batch 3, 1 thread): exit 0, the CSV
    has both epochs, the training and test losses decrease, the loss plot and the released-format checkpoints exist
    ({'model': module} for GNM; state_dicts for NoMaD, the EMA one for export);
  * NoMaD (EMA, optimizer, schedule) interrupted after epoch 1 (--stop-after 1) and resumed (--resume): the same
    weights, EMA weights and losses as the uninterrupted run; a resume with changed options is refused;
  * export_policy.py turns both checkpoints into policy files unchanged, and uni_eval_policy (the C++ loader that
    policy_node uses: uni_nav::policy::PolicyModel::load) evaluates them on the folder.
Kept small for CI: about 2-3 minutes on 2 cores.
"""
import csv
import json
import os
import shutil
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
TRAIN = os.path.join(ROOT, "scripts", "train_policy.py")
EXPORT = os.path.join(ROOT, "scripts", "export_policy.py")
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(ROOT, "scripts"))

import numpy as np  # noqa: E402

import folders as F  # noqa: E402

check = F.Checks()


def run(cmd, **kw):
    print("$ " + " ".join(cmd), flush=True)
    env = dict(os.environ, OMP_NUM_THREADS="1")
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env, **kw)
    if p.returncode != 0:
        print(p.stdout[-3000:])
    return p


def rows(run_dir):
    with open(os.path.join(run_dir, "losses.csv")) as f:
        return list(csv.DictReader(f))


def train(model, out, extra=()):
    return run(["/usr/bin/python3", TRAIN, "--model-type", model, "--random-init", "--data", DATA, "--out", out,
                "--epochs", "2",
                "--batch-size", "3", "--threads", "1", "--warmup-epochs", "0", "--lr", "5e-4", "--seed", "3",
                "--quiet", "--cache-dir", os.path.join(WORK, "cache")] + list(extra))


def main():
    global WORK, DATA
    if len(sys.argv) != 3:
        print("usage: check_training_smoke.py UNI_EVAL_POLICY WORKDIR", file=sys.stderr)
        return 64
    evaluator, WORK = sys.argv[1], os.path.abspath(sys.argv[2])
    shutil.rmtree(WORK, ignore_errors=True)
    os.makedirs(WORK)
    trajs = {
        "w1_seg0": F.walk(14, 0.25, turn_rate=0.05),
        "w2_seg0": F.walk(14, 0.25, turn_rate=-0.05, x0=3.0),
        "w3_seg0": F.walk(14, 0.25, stop=(4, 9), x0=-2.0),
        "w4_seg0": F.walk(14, 0.25, turn_rate=0.02, x0=1.0, y0=1.0),
    }
    DATA = F.write_dataset(os.path.join(WORK, "data"), "tiny", trajs, 0.25,
                           {"train": ["w1_seg0", "w2_seg0", "w3_seg0"], "test": ["w4_seg0"]})
    import torch
    torch.set_num_threads(1)

    for model in ("gnm", "nomad"):
        out = os.path.join(WORK, model)
        p = train(model, out)
        check(p.returncode == 0, f"{model}: train_policy.py exit 0")
        if p.returncode:
            continue
        r = rows(out)
        check(len(r) == 2, f"{model}: two epochs in losses.csv")
        tr = [float(x["train_total_loss"]) for x in r]
        te = [float(x["test_total_loss"]) for x in r]
        check(tr[1] < tr[0], f"{model}: training loss decreases {tr}")
        check(te[1] < te[0], f"{model}: test loss decreases {te}")
        check(all(float(x["train_examples_per_s"]) > 0 for x in r), f"{model}: throughput logged")
        check(os.path.getsize(os.path.join(out, "losses.png")) > 1000, f"{model}: losses.png")
        cfg = json.load(open(os.path.join(out, "train_config.json")))
        check(cfg["epochs_done"] == 2 and cfg["data"]["train"]["samples"] > 0, f"{model}: train_config.json")
        ck = torch.load(os.path.join(out, "latest.pth"), map_location="cpu")
        if model == "gnm":
            check(isinstance(ck, dict) and isinstance(ck.get("model"), torch.nn.Module) and ck["epoch"] == 1,
                  "gnm: latest.pth is {'model': <module>, 'epoch', ...} (the released gnm.pth form)")
        else:
            ema = torch.load(os.path.join(out, "ema_latest.pth"), map_location="cpu")
            check(all(k.split(".")[0] in ("vision_encoder", "noise_pred_net", "dist_pred_net") for k in ema) and
                  all(isinstance(v, torch.Tensor) for v in ema.values()),
                  "nomad: ema_latest.pth is a state_dict with the reference prefixes (the released nomad.pth form)")
            check(any(not torch.equal(ema[k], ck[k]) for k in ema), "nomad: the EMA weights differ from the raw ones")

    # NoMaD interrupted after one epoch, then resumed: identical to the uninterrupted run.
    part = os.path.join(WORK, "nomad_resumed")
    p1 = train("nomad", part, ["--stop-after", "1"])
    check(p1.returncode == 0 and len(rows(part)) == 1, "nomad: --stop-after 1 stops after one epoch")
    bad = run(["/usr/bin/python3", TRAIN, "--model-type", "nomad", "--data", DATA, "--out", part, "--epochs", "3",
               "--batch-size", "3", "--threads", "1", "--warmup-epochs", "0", "--seed", "3", "--quiet", "--resume"])
    check(bad.returncode == 2 and "epochs 2 -> 3" in bad.stdout, "nomad: a resume with other options is refused")
    p2 = train("nomad", part, ["--resume"])
    check(p2.returncode == 0 and len(rows(part)) == 2, "nomad: --resume runs the second epoch")
    full = os.path.join(WORK, "nomad")
    if p2.returncode == 0 and os.path.isfile(os.path.join(full, "ema_latest.pth")):
        for name in ("latest.pth", "ema_latest.pth"):
            a = torch.load(os.path.join(full, name), map_location="cpu")
            b = torch.load(os.path.join(part, name), map_location="cpu")
            same = a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
            check(same, f"nomad: resumed {name} equals the uninterrupted run's")
        ra, rb = rows(full), rows(part)
        keys = [k for k in ra[0] if "loss" in k]
        check(all(ra[i][k] == rb[i][k] for i in range(2) for k in keys), "nomad: resumed losses equal")

    # Export unchanged, evaluate with the C++ loader.
    models = []
    for model, ck in (("gnm", "gnm/latest.pth"), ("nomad", "nomad/ema_latest.pth")):
        pt = os.path.join(WORK, f"{model}.pt")
        p = run(["/usr/bin/python3", EXPORT, "--model-type", model, "--checkpoint", os.path.join(WORK, ck), "--out",
                 pt, "--metric-waypoint-spacing", "0.25", "--no-verify"])
        check(p.returncode == 0 and os.path.isfile(pt), f"{model}: export_policy.py exports the checkpoint")
        models.append(f"trained={pt}")
    ev = os.path.join(WORK, "eval")
    p = run([evaluator, "--data", DATA, "--out", ev, "--num-samples", "2", "--plots", "1", "--bootstrap", "50",
             "--threads", "1", "--quiet"] + sum((["--model", m] for m in models), []))
    check(p.returncode == 0, "uni_eval_policy loads and evaluates the exported models")
    if p.returncode == 0:
        rep = json.load(open(os.path.join(ev, "metrics.json")))
        keys = [m["key"] for m in rep["models"]]
        check(keys == ["gnm/trained", "nomad/trained", "still", "cv"], f"models evaluated: {keys}")
        ade = [m["datasets"][0]["all"]["ade"]["mean"] for m in rep["models"]]
        check(all(a is not None and np.isfinite(a) for a in ade), f"finite ADE for every model {ade}")

    return check.finish()


if __name__ == "__main__":
    sys.exit(main())
