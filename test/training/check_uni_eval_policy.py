#!/usr/bin/python3
"""Tests of uni_eval_policy (ctest uni_eval_policy; usage: check_uni_eval_policy.py UNI_EVAL_POLICY MODELS_DIR WORKDIR).

A folder with known positions (test split of 3 trajectories of unequal length in 2 outings; one waits 3 s) is
evaluated with the build's random GNM and NoMaD policy files and the two baselines.  Checked here, with the
definitions re-implemented in this file:
  * the windows (range, truth in the local frame, stationary flag, goal offsets in range and reproducible) and that
    every model has a prediction for every window;
  * the baselines' ADE / FDE / ADE_shape / FDE_shape / heading, per trajectory and averaged with equal weight across
    trajectories, for all / moving / near-stationary windows;
  * the GNM predictions equal the TorchScript file's forward in Python on the same frames (the runner's context, goal
    and metric conversion), to 1e-3 m;
  * tables (Markdown, CSV), JSON, plots; --goal-current; determinism; the exit codes of bad input and usage.
"""
import csv
import json
import math
import os
import shutil
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(ROOT, "scripts"))

import numpy as np  # noqa: E402

import folders as F  # noqa: E402

check = F.Checks()
H = 5
SPACING = 0.2


def run(cmd):
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if p.returncode not in (0,):
        print("$ " + " ".join(cmd) + f"\n  -> {p.returncode}: {p.stderr.strip()[-600:]}")
    return p


def local(pos, yaw, t, i):
    d = pos[i] - pos[t]
    c, s = math.cos(yaw[t]), math.sin(yaw[t])
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])


def expected_metrics(trajs, names, windows, predict):
    """Per-trajectory means and equal-weight averages, by category, of the definitions (docs/training.md)."""
    per = {}
    for tn in names:
        ws = [w for w in windows if w["traj"] == tn]
        if not ws:
            continue
        preds = [predict(w) for w in ws]
        num = sum(float(np.sum(p * w["truth"])) for p, w in zip(preds, ws))
        den = sum(float(np.sum(p * p)) for p in preds)
        a = 1.0 if den < 1e-12 else max(0.0, num / den)
        vals = []
        for p, w in zip(preds, ws):
            e = np.linalg.norm(p - w["truth"], axis=1)
            es = np.linalg.norm(a * p - w["truth"], axis=1)
            tf, pf = w["truth"][-1], p[-1]
            if np.linalg.norm(tf) >= 0.25:
                pd = 0.0 if np.linalg.norm(pf) < 1e-9 else math.atan2(pf[1], pf[0])
                dd = pd - math.atan2(tf[1], tf[0])
                head = abs(math.degrees(math.atan2(math.sin(dd), math.cos(dd))))
            else:
                head = float("nan")
            vals.append({"ade": e.mean(), "fde": e[-1], "ade_shape": es.mean(), "fde_shape": es[-1],
                         "heading_deg": head, "stationary": w["stationary"]})
        per[tn] = (a, vals)
    out = {}
    for cat in ("all", "moving", "stationary"):
        out[cat] = {}
        for m in ("ade", "fde", "ade_shape", "fde_shape", "heading_deg"):
            means = []
            for tn, (a, vals) in per.items():
                v = [x[m] for x in vals if (cat == "all" or x["stationary"] == (cat == "stationary"))
                     and not math.isnan(x[m])]
                if v:
                    means.append(sum(v) / len(v))
            out[cat][m] = sum(means) / len(means) if means else None
    return out, per


def main():
    if len(sys.argv) != 4:
        print("usage: check_uni_eval_policy.py UNI_EVAL_POLICY MODELS_DIR WORKDIR", file=sys.stderr)
        return 64
    tool, models_dir, work = sys.argv[1], sys.argv[2], os.path.abspath(sys.argv[3])
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    gnm, nomad = os.path.join(models_dir, "gnm_random.pt"), os.path.join(models_dir, "nomad_random.pt")
    trajs = {
        "outA_seg0": F.walk(30, 0.2, turn_rate=0.03),
        "outA_seg1": F.walk(18, 0.2, turn_rate=-0.08, x0=4.0),
        "outB_seg0": F.walk(36, 0.2, stop=(12, 24), yaw0=0.7, x0=-3.0),
        "train_seg0": F.walk(20, 0.2),
    }
    data = F.write_dataset(os.path.join(work, "data"), "known", trajs, SPACING,
                           {"train": ["train_seg0"], "test": ["outA_seg0", "outA_seg1", "outB_seg0"]})
    names = ["outA_seg0", "outA_seg1", "outB_seg0"]
    out = os.path.join(work, "eval")
    base = [tool, "--data", data, "--model", f"random={gnm}", "--model", f"random={nomad}", "--num-samples", "2",
            "--bootstrap", "200", "--threads", "2", "--plots", "4", "--seed", "5", "--compare", "gnm/random:cv",
            "--quiet"]
    p = run(base + ["--out", out])
    check(p.returncode == 0, "uni_eval_policy exit 0")
    if p.returncode:
        return 1

    # Windows: every frame with 5 context steps and max(H, goal_min=5) future steps.
    with open(os.path.join(out, "windows.csv")) as f:
        wrows = list(csv.DictReader(f))
    windows = []
    for tn in names:
        pos, yaw = trajs[tn]
        n = len(pos)
        got = [r for r in wrows if r["trajectory"] == tn]
        check([int(r["t"]) for r in got] == list(range(5, n - 5)), f"{tn}: windows t = 5..{n - 6}")
        for r in got:
            t = int(r["t"])
            truth = np.array([local(pos, yaw, t, t + k) for k in range(1, H + 1)])
            ok = np.allclose([float(r[f"x{k}"]) for k in range(1, H + 1)], truth[:, 0], atol=1e-4) and \
                np.allclose([float(r[f"y{k}"]) for k in range(1, H + 1)], truth[:, 1], atol=1e-4)
            path = float(np.sum(np.linalg.norm(np.diff(np.vstack([[0, 0], truth]), axis=0), axis=1)))
            k = int(r["goal_offset"])
            if not (ok and int(r["stationary"]) == int(path < 0.25) and 5 <= k <= min(9, n - 1 - t) and
                    int(r["goal_t"]) == t + k and r["outing"] == tn.split("_seg")[0]):
                check(False, f"{tn} window {t}: truth / stationary / goal / outing")
                break
            windows.append({"traj": tn, "t": t, "truth": truth, "stationary": path < 0.25,
                            "goal_t": int(r["goal_t"])})
    st = sum(w["stationary"] for w in windows)
    check(st > 3 and st < len(windows), f"near-stationary windows present ({st} of {len(windows)})")
    with open(os.path.join(out, "predictions.csv")) as f:
        prows = list(csv.DictReader(f))
    keys = sorted({r["model"] for r in prows})
    check(keys == sorted(["gnm/random", "nomad/random", "still", "cv"]), f"models in predictions.csv: {keys}")
    for k in keys:
        got = [(r["trajectory"], int(r["t"])) for r in prows if r["model"] == k]
        check(got == [(w["traj"], w["t"]) for w in windows], f"{k}: one prediction per window, same windows")

    # Baselines against the definitions.
    rep = json.load(open(os.path.join(out, "metrics.json")))
    by_key = {m["key"]: m for m in rep["models"]}

    def cv(w):
        pos, yaw = trajs[w["traj"]]
        t = w["t"]
        v = (local(pos, yaw, t, t) - local(pos, yaw, t, t - 5)) / 5
        return np.array([k * v for k in range(1, H + 1)])
    for key, fn in (("still", lambda w: np.zeros((H, 2))), ("cv", cv)):
        exp, per = expected_metrics(trajs, names, windows, fn)
        got = by_key[key]["datasets"][0]
        for cat in exp:
            for m, v in exp[cat].items():
                g = got[cat][m]["mean"]
                check((v is None and g is None) or (v is not None and g is not None and abs(g - v) < 1e-6),
                      f"{key} {cat} {m}: {g} == {v}")
        for tj in got["per_trajectory"]:
            if tj["name"] in per:
                check(abs(tj["scale"] - per[tj["name"]][0]) < 1e-6, f"{key} {tj['name']}: shape scale")
    # equal weight across trajectories differs from a window-weighted mean here (unequal window counts)
    still_w = np.mean([np.linalg.norm(w["truth"], axis=1).mean() for w in windows])
    check(abs(by_key["still"]["datasets"][0]["all"]["ade"]["mean"] - still_w) > 1e-3,
          "equal weighting across trajectories is not the window average")
    ci = by_key["cv"]["datasets"][0]["all"]["ade"]["ci95"]
    check(ci[0] <= by_key["cv"]["datasets"][0]["all"]["ade"]["mean"] <= ci[1], "bootstrap interval around the mean")

    # GNM predictions == the TorchScript forward in Python on the same frames.
    import torch
    from uni_training import data as D
    torch.set_num_threads(2)
    m = torch.jit.load(gnm, map_location="cpu")
    pred = {(r["trajectory"], int(r["t"])): np.array([[float(r[f"x{k}"]), float(r[f"y{k}"])]
                                                       for k in range(1, H + 1)])
            for r in prows if r["model"] == "gnm/random"}
    worst = 0.0
    for w in windows[::7]:
        folder = os.path.join(data, w["traj"])
        frames = [D.load_image(os.path.join(folder, f"{i}.jpg"), (85, 64), True) for i in range(w["t"] - 5, w["t"] + 1)]
        obs = torch.from_numpy(D.normalize_images(np.stack(frames))).reshape(1, 18, 64, 85)
        goal = torch.from_numpy(D.normalize_images(D.load_image(os.path.join(folder, f"{w['goal_t']}.jpg"),
                                                                (85, 64), True)[None]))
        with torch.no_grad():
            _, act = m(obs, goal)
        ref = act[0, :H, :2].numpy() * SPACING
        worst = max(worst, float(np.abs(ref - pred[(w["traj"], w["t"])]).max()))
    check(worst < 1e-3, f"GNM predictions equal the TorchScript forward on the same frames (max diff {worst:.2e} m)")
    nomad_p = np.array([[float(r[f"x{k}"]) for k in range(1, H + 1)] for r in prows if r["model"] == "nomad/random"])
    check(np.isfinite(nomad_p).all(), "NoMaD predictions finite")

    # Outputs.
    md = open(os.path.join(out, "report.md")).read()
    for title in ("Model comparison", "Moving vs near-stationary", "Shape and heading", "Per outing",
                  "Cross-dataset", "bootstrap intervals", "Paired comparisons", "Sample windows"):
        check(title in md, f"report.md has '{title}'")
    check("| GNM |" in md and "| NoMaD |" in md, "comparison table rows per architecture")
    for t in ("comparison", "stationary", "shape", "per_outing", "cross_dataset", "full", "paired"):
        with open(os.path.join(out, "tables", t + ".csv")) as f:
            r = list(csv.reader(f))
        check(len(r) >= 2, f"tables/{t}.csv")
    with open(os.path.join(out, "tables", "per_outing.csv")) as f:
        outs = [r["Outing"] for r in csv.DictReader(f)]
    check(outs == ["outA", "outB"], f"per-outing rows {outs}")
    paired = [c for c in rep["comparisons"] if c["metric"] == "ade" and c["category"] == "all"]
    check(len(paired) == 1 and paired[0]["trajectories"] == 3 and 0 < paired[0]["wilcoxon_p"] <= 1,
          "paired comparison gnm/random vs cv")
    pngs = sorted(os.listdir(os.path.join(out, "plots")))
    check(len([x for x in pngs if x.startswith("window_")]) == 4 and "summary.png" in pngs, f"plots {pngs}")
    with open(os.path.join(out, "plots", pngs[0]), "rb") as f:
        check(f.read(8) == b"\x89PNG\r\n\x1a\n", "PNG files")
    check(not os.path.exists(out + ".partial"), "no .partial left")

    # Determinism and --goal-current (baselines only: fast).
    again = os.path.join(work, "again")
    p = run([tool, "--data", data, "--out", again, "--seed", "5", "--plots", "0", "--quiet", "--model",
             f"random={gnm}"])
    check(p.returncode == 0 and open(os.path.join(again, "windows.csv")).read() ==
          open(os.path.join(out, "windows.csv")).read(), "same seed: same windows and goals")
    cur = os.path.join(work, "current")
    p = run([tool, "--data", data, "--out", cur, "--goal-current", "--plots", "0", "--quiet"])
    with open(os.path.join(cur, "windows.csv")) as f:
        rr = list(csv.DictReader(f))
    check(p.returncode == 0 and all(r["goal_t"] == r["t"] for r in rr), "--goal-current: the goal is the frame")

    # Bad input and usage.
    cases = [
        ([tool, "--data", data, "--out", out], 2, "exists"),
        ([tool, "--data", data, "--out", os.path.join(work, "x1"), "--split", "nope"], 2, "nope"),
        ([tool, "--data", os.path.join(work, "missing"), "--out", os.path.join(work, "x2")], 2, "not a directory"),
        ([tool, "--data", data, "--out", os.path.join(work, "x3"), "--model", os.path.join(work, "data",
                                                                                          "data_config.yaml")], 2, ""),
        ([tool, "--data", data, "--out", os.path.join(work, "x4"), "--bogus"], 64, "unknown"),
        ([tool, "--out", os.path.join(work, "x5")], 64, "--data"),
        ([tool, "--data", data, "--out", os.path.join(work, "x6"), "--compare", "a:b"], 64, "unknown model"),
        ([tool, "--data", data, "--out", os.path.join(work, "x7"), "--horizon", "6", "--model", gnm], 2, "fewer"),
    ]
    for cmd, code, text in cases:
        p = run(cmd)
        check(p.returncode == code and text in p.stderr, f"{' '.join(cmd[3:])[-60:]}: exit {code} ({p.returncode})")
        check(not any(x.endswith(".partial") for x in os.listdir(work)), "no .partial after a failure")
    h = run([tool, "--help"])
    check(h.returncode == 0 and "ADE_shape" in h.stdout and "usage" in h.stdout, "--help")

    return check.finish()


if __name__ == "__main__":
    sys.exit(main())
