#!/usr/bin/python3
"""Reference vectors for the C++ policy parity test.

  make_reference_vectors.py <out_dir> [--seed N] [--models gnm,vint,nomad]

For each model type: export a random-init model with scripts/export_policy.py (``--random-init --seed N``,
plus ``--calibrate-bn`` for the BatchNorm models GNM/ViNT so that their outputs depend on the input) to
``<out_dir>/<model>.pt``, then write deterministic, already-preprocessed float32 inputs as raw little-endian
C-order files and a manifest ``<out_dir>/<model>_vectors.json``.  The expected outputs come from the
REFERENCE forward path of scripts/policy_models.py in eager mode (weights loaded strictly from the exported
file), never from the split entry points; the C++ test runs the split entry points against them.

Cases
  gnm / vint  single     obs stack [1, 3(C+1), H, W] + one goal [1, 3, H, W]: distance [1, 1], waypoints [1, L, 4]
              topomap9   the same kind of obs stack shared by 9 goals [9, 3, H, W] (navigate.py batches the
                         stack once per node): distance [9, 1], waypoints [9, L, 4]
  nomad       navigate   goal_mask 0; explore: goal_mask 1 (the goal input must not matter)
              both: cond = vision_encoder(obs, goal, mask) [1, 256], distance = dist_pred_net(cond) [1, 1];
              8 samples: x = initial_sample [8, L, 2]; for k, t in enumerate([9..0]):
              eps = noise_pred_net(x, t, cond repeated 8x); x = DDPM step (diffusers 0.11.1 DDPMScheduler,
              squaredcos_cap_v2, clip_sample, epsilon, fixed_small) with variance noise step_noise[k] (k = 9 - t;
              step_noise[9], for t = 0, is zeros and unused); waypoints = cumsum(unnormalise(x)) [8, L, 2]
              (float64 in the reference, numpy), normalised final sample naction [8, L, 2].

Each manifest also records the max abs difference that the Python TorchScript split path shows against the
expected values (``python_split_max_abs_err``): the error scale a correct C++ implementation should see.
"""

import argparse
import hashlib
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
SCRIPTS = os.path.join(ROOT, "scripts")
sys.path.insert(0, SCRIPTS)

import numpy as np  # noqa: E402
import torch  # noqa: E402
import policy_models as pm  # noqa: E402


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def write_f32(out_dir, name, t):
    arr = np.ascontiguousarray(t.detach().cpu().numpy().astype("<f4"))
    path = os.path.join(out_dir, name)
    tmp = path + ".partial"
    arr.tofile(tmp)
    os.replace(tmp, path)
    return {"file": name, "shape": list(arr.shape), "dtype": "float32", "byte_order": "little", "order": "C"}


def as_list(t, dtype="float32"):
    a = t.detach().cpu().numpy() if isinstance(t, torch.Tensor) else np.asarray(t)
    return {"shape": list(a.shape), "dtype": dtype, "data": [float(x) for x in a.reshape(-1)]}


def preprocessed_images(gen, n, channels, h, w):
    """Pixels u ~ U[0,1) per channel, normalised like ToTensor + Normalize(ImageNet): (u - mean) / std."""
    u = torch.rand(n, channels, h, w, generator=gen)
    mean = torch.tensor(pm.IMAGENET_MEAN * (channels // 3))[:, None, None]
    std = torch.tensor(pm.IMAGENET_STD * (channels // 3))[:, None, None]
    return (u - mean) / std


def export(model_type, seed, out_dir):
    out = os.path.join(out_dir, f"{model_type}.pt")
    cmd = ["/usr/bin/python3", os.path.join(SCRIPTS, "export_policy.py"), "--model-type", model_type,
           "--random-init", "--seed", str(seed), "--out", out]
    if model_type in ("gnm", "vint"):
        cmd.append("--calibrate-bn")
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)
    return out


def load_eager(model_type, path):
    extra = {"uni_nav_policy.json": ""}
    scripted = torch.jit.load(path, map_location="cpu", _extra_files=extra)
    meta = json.loads(extra["uni_nav_policy.json"])
    model = pm.build_model(model_type, meta["context_size"], meta["len_traj_pred"])
    model.load_state_dict(scripted.state_dict(), strict=True)
    model.eval()
    return model, scripted, meta


def gnm_vint_vectors(model_type, model, scripted, meta, seed, out_dir):
    w, h = meta["image_size"]
    c = meta["context_size"]
    cases = []
    worst = 0.0
    for name, n_goals, case_seed in (("single", 1, seed * 100 + 1), ("topomap9", 9, seed * 100 + 2)):
        gen = torch.Generator().manual_seed(case_seed)
        obs = preprocessed_images(gen, 1, 3 * (c + 1), h, w)
        goals = preprocessed_images(gen, n_goals, 3, h, w)
        with torch.no_grad():
            # reference path exactly as navigate.py calls it: the obs stack repeated once per goal
            ref_dist, ref_wp = model(obs.repeat(n_goals, 1, 1, 1), goals)
            # python TorchScript split path (what the C++ side does), for the error scale
            if model_type == "gnm":
                o = scripted.encode_context(obs).repeat(n_goals, 1)
                g = scripted.encode_goal(obs.repeat(n_goals, 1, 1, 1), goals)
            else:
                tokens = torch.stack([scripted.encode_frames(obs[:, 3 * i:3 * i + 3]) for i in range(c + 1)], dim=1)
                o = tokens.repeat(n_goals, 1, 1)
                g = scripted.encode_goal(obs[:, 3 * c:].repeat(n_goals, 1, 1, 1), goals)
            sd, sw = scripted.decode(o, g)
        err = max((sd - ref_dist).abs().max().item(), (sw - ref_wp).abs().max().item())
        worst = max(worst, err)
        spread = ref_wp.std(0).max().item() if n_goals > 1 else None
        prefix = f"{model_type}_{name}"
        cases.append({
            "name": name,
            "description": ("one goal" if n_goals == 1 else f"{n_goals} goals sharing one context (a topological-"
                            "map window); the reference repeats the obs stack per goal"),
            "inputs": {
                "obs_stack": dict(write_f32(out_dir, f"{prefix}_obs_stack.f32", obs),
                                  layout=f"[1, 3*(C+1), H, W]: frame i (0 = oldest, {c} = current) is channels "
                                         "3i..3i+2 (RGB)"),
                "goals": dict(write_f32(out_dir, f"{prefix}_goals.f32", goals), layout="[N, 3, H, W] RGB"),
            },
            "expected": {
                "distance": as_list(ref_dist),
                "waypoints": dict(as_list(ref_wp), units="normalised; [..., :2] cumulative (dx, dy), "
                                                         "[..., 2:] (cos, sin)"),
            },
            "python_split_max_abs_err": err,
            "waypoint_spread_across_goals": spread,
        })
        print(f"  {model_type} {name}: dist {ref_dist.flatten().tolist()[:3]}..., split err {err:.3g}")
    return cases, worst


def nomad_vectors(model, scripted, meta, seed, out_dir):
    w, h = meta["image_size"]
    c = meta["context_size"]
    L = meta["len_traj_pred"]
    num_samples = 8
    sampler = pm.DDPMSampler(meta["diffusion"]["num_train_timesteps"], meta["diffusion"]["num_inference_steps"])
    timesteps = [int(t) for t in sampler.timesteps]
    cases = []
    worst = 0.0
    for name, mask_value, case_seed in (("navigate", 0, seed * 100 + 3), ("explore", 1, seed * 100 + 4)):
        gen = torch.Generator().manual_seed(case_seed)
        obs = preprocessed_images(gen, 1, 3 * (c + 1), h, w)
        goal = preprocessed_images(gen, 1, 3, h, w)
        mask = torch.tensor([mask_value], dtype=torch.long)
        x0 = torch.randn(num_samples, L, 2, generator=gen)
        noise = torch.randn(len(timesteps), num_samples, L, 2, generator=gen)
        noise[[k for k, t in enumerate(timesteps) if t == 0]] = 0.0
        with torch.no_grad():
            ref = pm.NoMaD.forward  # reference dispatch, as navigate.py / explore.py call it
            cond = ref(model, "vision_encoder", obs_img=obs, goal_img=goal, input_goal_mask=mask)
            dist = ref(model, "dist_pred_net", obsgoal_cond=cond)
            obs_cond = cond.repeat(num_samples, 1)
            x = x0
            eps_first = None
            for k, t in enumerate(sampler.timesteps):
                eps = ref(model, "noise_pred_net", sample=x, timestep=t, global_cond=obs_cond)
                if eps_first is None:
                    eps_first = eps
                x = sampler.step(eps, int(t), x, noise=noise[k])
            naction = x
            waypoints = pm.get_action(naction, meta["action_stats"])
            # python TorchScript split path
            frames = torch.stack([scripted.encode_frames(obs[:, 3 * i:3 * i + 3]) for i in range(c + 1)], dim=1)
            s_cond = scripted.condition(frames, scripted.encode_goal(obs[:, 3 * c:], goal), mask)
            s_dist = scripted.distance(s_cond)
            sx = x0
            s_obs_cond = s_cond.repeat(num_samples, 1)
            for k, t in enumerate(sampler.timesteps):
                e = scripted.predict_noise(sx, t.reshape(1).expand(num_samples).contiguous(), s_obs_cond)
                sx = sampler.step(e, int(t), sx, noise=noise[k])
            s_wp = pm.get_action(sx, meta["action_stats"])
            if mask_value == 1:  # exploration: the goal must not matter
                other = preprocessed_images(torch.Generator().manual_seed(case_seed + 50), 1, 3, h, w)
                c2 = ref(model, "vision_encoder", obs_img=obs, goal_img=other, input_goal_mask=mask)
                assert (c2 - cond).abs().max().item() < 1e-5, "goal leaks into the masked condition"
        err = max((s_cond - cond).abs().max().item(), (s_dist - dist).abs().max().item(),
                  float(np.abs(s_wp - waypoints).max()))
        worst = max(worst, err)
        prefix = f"nomad_{name}"
        cases.append({
            "name": name,
            "description": "goal-conditioned navigation (goal_mask 0)" if mask_value == 0 else
                           "exploration (goal_mask 1: the goal token is masked; the goal input must not matter)",
            "inputs": {
                "obs_stack": dict(write_f32(out_dir, f"{prefix}_obs_stack.f32", obs),
                                  layout=f"[1, 3*(C+1), H, W]: frame i (0 = oldest, {c} = current) is channels "
                                         "3i..3i+2 (RGB)"),
                "goal": dict(write_f32(out_dir, f"{prefix}_goal.f32", goal), layout="[1, 3, H, W] RGB"),
                "goal_mask": {"shape": [1], "dtype": "int64", "data": [mask_value]},
                "initial_sample": dict(write_f32(out_dir, f"{prefix}_initial_sample.f32", x0),
                                       layout="[num_samples, L, 2]: torch.randn of the reference"),
                "step_noise": dict(write_f32(out_dir, f"{prefix}_step_noise.f32", noise),
                                   layout="[num_steps, num_samples, L, 2]: variance noise of step k (timestep "
                                          "timesteps[k]); zeros where the timestep is 0 (no noise added)"),
                "timesteps": timesteps,
                "num_samples": num_samples,
            },
            "expected": {
                "cond": dict(as_list(cond), note="vision_encoder output (NoMaD_ViNT forward)"),
                "distance": as_list(dist),
                "first_epsilon": dict(write_f32(out_dir, f"{prefix}_first_epsilon.f32", eps_first),
                                      note="noise_pred_net output of the first step (t = timesteps[0]), "
                                           "for debugging"),
                "naction": dict(as_list(naction), note="final normalised sample (deltas in [-1, 1] units)"),
                "waypoints": dict(as_list(waypoints, dtype="float64"),
                                  units="the reference's get_action output: cumsum over the L steps of "
                                        "(x+1)/2*(max-min)+min, numpy float64 (normalised waypoint units)"),
            },
            "python_split_max_abs_err": err,
        })
        print(f"  nomad {name}: dist {dist.item():.5f}, wp[0][-1] {waypoints[0][-1].tolist()}, split err {err:.3g}")
    sched = {"betas": [float(b) for b in sampler.betas], "alphas_cumprod": [float(a) for a in sampler.alphas_cumprod],
             "timesteps": timesteps, "rule": "diffusers 0.11.1 DDPMScheduler.step, float32: "
             "x0 = clamp((x - sqrt(1-a_t) eps) / sqrt(a_t), -1, 1); a_prev = acp[t-1] (1 at t=0); "
             "mean = sqrt(a_prev) beta_t / (1-a_t) x0 + sqrt(alpha_t) (1-a_prev) / (1-a_t) x; "
             "t > 0: + sqrt(max((1-a_prev)/(1-a_t) beta_t, 1e-20)) noise"}
    return cases, worst, sched


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out_dir")
    ap.add_argument("--seed", type=int, default=1, help="export seed and input seeds (default 1)")
    ap.add_argument("--models", default="gnm,vint,nomad")
    args = ap.parse_args()
    os.makedirs(args.out_dir, exist_ok=True)
    torch.set_num_threads(max(1, min(4, os.cpu_count() or 1)))
    worst_all = 0.0
    for model_type in args.models.split(","):
        path = export(model_type, args.seed, args.out_dir)
        model, scripted, meta = load_eager(model_type, path)
        manifest = {
            "format": "uni_nav_policy_vectors", "format_version": 1,
            "model_type": model_type, "model_file": os.path.basename(path), "model_sha256": sha256(path),
            "seed": args.seed, "image_size": meta["image_size"], "context_size": meta["context_size"],
            "len_traj_pred": meta["len_traj_pred"],
            "files": "raw float32, little-endian, C order; images NCHW, already preprocessed "
                     "((x/255 - mean)/std, ImageNet)",
            "expected_from": "eager reference forward of scripts/policy_models.py (not the split entry points)",
        }
        if model_type == "nomad":
            cases, worst, sched = nomad_vectors(model, scripted, meta, args.seed, args.out_dir)
            manifest["action_stats"] = meta["action_stats"]
            manifest["ddpm"] = sched
        else:
            cases, worst = gnm_vint_vectors(model_type, model, scripted, meta, args.seed, args.out_dir)
        manifest["cases"] = cases
        manifest["python_split_max_abs_err"] = worst
        mpath = os.path.join(args.out_dir, f"{model_type}_vectors.json")
        with open(mpath + ".partial", "w") as f:
            json.dump(manifest, f, indent=1)
        os.replace(mpath + ".partial", mpath)
        print(f"wrote {mpath} ({len(cases)} cases, python split-path max abs err {worst:.3g})")
        worst_all = max(worst_all, worst)
    if not worst_all < 1e-4:
        print(f"error: the Python split path differs from the reference by {worst_all:.3g}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
