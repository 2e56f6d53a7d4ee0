#!/usr/bin/python3
"""Per-step latency of the reference deployment loop (visualnav-transformer deployment/src/navigate.py), in
Python/eager PyTorch, on the weights of an exported uni_nav policy file.

  OPENBLAS_NUM_THREADS=1 bench_policy_reference.py --model FILE.pt --case {single,topomap} [--steps N]
                                                   [--threads T] [--warmup W] [--no-grad] [--seed S]

What one step does (as navigate.py does it; camera frames are synthetic 160x120 RGB, the topological map is
``nodes`` synthetic 160x120 images, closest node fixed in the middle of the window):
  GNM / ViNT: for every node of the window, transform_images(context queue) and transform_images(node)
      (PIL bicubic resize to the model's image size, ToTensor, ImageNet normalise: the context stack is
      re-preprocessed once per node, as the reference does), one batched reference forward(obs, goal),
      argmin distance, chosen waypoint (close_threshold 3, waypoint index 2).
  NoMaD: transform_images(context) once, each node once; vision encoder batched over the nodes (obs stack
      repeated, goal mask 0), dist_pred_net, argmin, sub-goal; then 8 samples x 10 DDPM steps
      (diffusers-0.11.1-equivalent DDPMScheduler) conditioned on the chosen node, get_action (un-normalise,
      cumsum), chosen waypoint.
  Autograd: like navigate.py, the GNM/ViNT forward and the NoMaD vision encoder run with grad enabled and
  only the diffusion loop under torch.no_grad(); --no-grad runs everything under no_grad (a fairer
  comparison with an inference-mode C++ implementation).
Case ``single``: a window of one node (one goal); ``topomap``: a window of 9 nodes (radius 4).

The weights come from the TorchScript file's state_dict, loaded strictly into the eager reference modules of
scripts/policy_models.py (the TorchScript code itself is not used).  The last line printed is JSON with the
per-step latency (median, p90, mean, min, max in ms).

Threads: --threads sets torch.set_num_threads.  Debian's PyTorch may call an OpenBLAS that starts its own
thread pool: set OPENBLAS_NUM_THREADS=1 (and OMP_NUM_THREADS=T) in the environment for meaningful numbers.
"""

import argparse
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from uni_nav_stats import percentile  # noqa: E402 (the project's one definition)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 epilog="Set OPENBLAS_NUM_THREADS=1 (Debian's torch may use OpenBLAS, whose own "
                                        "thread pool would otherwise compete with --threads).",
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", required=True, help="exported policy file (export_policy.py)")
    ap.add_argument("--case", choices=["single", "topomap"], default="single")
    ap.add_argument("--steps", type=int, default=20, help="timed steps (default 20)")
    ap.add_argument("--warmup", type=int, default=2, help="untimed steps first (default 2)")
    ap.add_argument("--threads", type=int, default=None, help="torch.set_num_threads (default: torch's)")
    ap.add_argument("--no-grad", action="store_true", help="run every model call under torch.no_grad()")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--nodes", type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.steps < 1 or args.warmup < 0:
        ap.error("--steps must be >= 1 and --warmup >= 0")

    if os.environ.get("OPENBLAS_NUM_THREADS") is None:
        print("note: OPENBLAS_NUM_THREADS is not set (set it to 1 for meaningful timings)", file=sys.stderr)

    import numpy as np
    import torch
    from PIL import Image as PILImage
    import policy_models as pm

    if args.threads is not None:
        torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)

    extra = {"uni_nav_policy.json": ""}
    scripted = torch.jit.load(args.model, map_location="cpu", _extra_files=extra)
    meta = json.loads(extra["uni_nav_policy.json"])
    model_type = meta["model_type"]
    model = pm.build_model(model_type, meta["context_size"], meta["len_traj_pred"])
    model.load_state_dict(scripted.state_dict(), strict=True)
    del scripted
    model.eval()
    image_size = meta["image_size"]
    context_size = meta["context_size"]

    radius, close_threshold, waypoint_index, num_samples = 4, 3, 2, 8
    n_nodes = args.nodes or (1 if args.case == "single" else 2 * radius + 1)
    closest_node = 0 if n_nodes == 1 else radius
    goal_node = n_nodes - 1

    def camera_frame():
        return PILImage.fromarray(rng.integers(0, 256, size=(120, 160, 3), dtype=np.uint8), "RGB")

    topomap = [camera_frame() for _ in range(n_nodes)]
    context_queue = [camera_frame() for _ in range(context_size + 1)]

    sampler = pm.DDPMSampler(meta.get("diffusion", {}).get("num_train_timesteps", 10),
                             meta.get("diffusion", {}).get("num_inference_steps", 10))
    grad_ctx = torch.no_grad if args.no_grad else torch.enable_grad

    def step():
        start = max(closest_node - radius, 0)
        end = min(closest_node + radius + 1, goal_node)
        if model_type == "nomad":
            with grad_ctx():
                obs_images = pm.transform_images(context_queue, image_size)
                obs_images = torch.split(obs_images, 3, dim=1)
                obs_images = torch.cat(obs_images, dim=1)
                mask = torch.zeros(1).long()
                goal_image = [pm.transform_images(g, image_size) for g in topomap[start:end + 1]]
                goal_image = torch.concat(goal_image, dim=0)
                obsgoal_cond = model("vision_encoder", obs_img=obs_images.repeat(len(goal_image), 1, 1, 1),
                                     goal_img=goal_image, input_goal_mask=mask.repeat(len(goal_image)))
                dists = model("dist_pred_net", obsgoal_cond=obsgoal_cond)
                dists = dists.flatten().detach().cpu().numpy()
            min_idx = int(np.argmin(dists))
            sg_idx = min(min_idx + int(dists[min_idx] < close_threshold), len(obsgoal_cond) - 1)
            obs_cond = obsgoal_cond[sg_idx].unsqueeze(0)
            with torch.no_grad():
                obs_cond = obs_cond.repeat(num_samples, 1)
                naction = torch.randn((num_samples, meta["len_traj_pred"], 2))
                for k in sampler.timesteps[:]:
                    noise_pred = model("noise_pred_net", sample=naction, timestep=k, global_cond=obs_cond)
                    naction = sampler.step(noise_pred, int(k), naction)
            actions = pm.get_action(naction, meta["action_stats"])
            return actions[0][waypoint_index], len(goal_image)
        batch_obs_imgs, batch_goal_data = [], []
        with grad_ctx():
            for sg_img in topomap[start:end + 1]:
                batch_obs_imgs.append(pm.transform_images(context_queue, image_size))
                batch_goal_data.append(pm.transform_images(sg_img, image_size))
            batch_obs_imgs = torch.cat(batch_obs_imgs, dim=0)
            batch_goal_data = torch.cat(batch_goal_data, dim=0)
            distances, waypoints = model(batch_obs_imgs, batch_goal_data)
            distances = distances.detach().cpu().numpy()
            waypoints = waypoints.detach().cpu().numpy()
        min_dist_idx = int(np.argmin(distances))
        if distances[min_dist_idx] > close_threshold:
            chosen = waypoints[min_dist_idx][waypoint_index]
        else:
            chosen = waypoints[min(min_dist_idx + 1, len(waypoints) - 1)][waypoint_index]
        return chosen, len(waypoints)

    lat = []
    nodes_used = None
    for i in range(args.warmup + args.steps):
        context_queue.pop(0)
        context_queue.append(camera_frame())  # the camera callback (not timed)
        t0 = time.perf_counter()
        _, nodes_used = step()
        dt = (time.perf_counter() - t0) * 1e3
        if i >= args.warmup:
            lat.append(dt)
    s = sorted(lat)
    result = {
        "bench": "policy_reference_python", "model_type": model_type, "model": os.path.basename(args.model),
        "case": args.case, "nodes": nodes_used, "steps": len(lat), "warmup": args.warmup,
        "threads": torch.get_num_threads(), "openblas_num_threads": os.environ.get("OPENBLAS_NUM_THREADS"),
        "grad": not args.no_grad, "torch": torch.__version__,
        "median_ms": round(percentile(s, 0.5), 3), "p90_ms": round(percentile(s, 0.9), 3),
        "mean_ms": round(sum(s) / len(s), 3) if s else None, "min_ms": round(s[0], 3) if s else None,
        "max_ms": round(s[-1], 3) if s else None,
    }
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
