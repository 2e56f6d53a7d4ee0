#!/usr/bin/env python3
"""da3_predict.py: Depth Anything 3 predictions for the windows uni_recover exported (run on a GPU machine).

    uni_recover REC.mcap --export-windows WINDOWS          # here: each window's frames + window.json
    python3 da3_predict.py WINDOWS [--model depth-anything/DA3-LARGE] [--process-res 504]   # on the GPU machine
    uni_recover REC.mcap --backend da3 --da3-dir WINDOWS --out PREFIX                       # here again

For every WINDOWS/window_NNNNNN/ with a window.json (frames in order, "image" paths) and no prediction.json yet, runs
DepthAnything3.inference on the window's images as one multi-view batch (the video-style reference view "middle",
processing resolution 504) and writes, beside window.json (docs/trajectory-recovery.md, "DA3 files"):

    depth.npy       (N, H, W) float32   depth along the optical axis, DA3's unit (one unknown scale per window)
    conf.npy        (N, H, W) float32   DA3's confidence
    extrinsics.npy  (N, 3, 4) float32   world-to-camera [R | t] (OpenCV axes), the window's own gauge
    intrinsics.npy  (N, 3, 3) float32   of the H x W depth grid
    prediction.json {"format": "uni_nav da3 prediction 1", "stamps_ns": [...], "model", "process_res",
                     "ref_view_strategy", ...}   -- written last: a window without it has no prediction

Needs Python 3.9+, PyTorch >= 2 with a GPU, numpy and the depth_anything_3 package with its weights (public repo
ByteDance-Seed/Depth-Anything-3; DA3-SMALL / DA3-BASE are Apache-2.0, DA3-LARGE / DA3-GIANT CC BY-NC 4.0). None of
that runs on this project's machines (Debian's LibTorch is 1.13): this script is not run by the tests, which use
DA3-like predictions made by uni_da3_synth instead.
"""
import argparse
import json
import os
import sys
import time


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    p.add_argument("windows", help="the folder uni_recover --export-windows wrote")
    p.add_argument("--model", default="depth-anything/DA3-LARGE",
                   help="DepthAnything3.from_pretrained() name or local folder (default %(default)s)")
    p.add_argument("--process-res", type=int, default=504, help="DA3 processing resolution (default %(default)s)")
    p.add_argument("--process-res-method", default="upper_bound_resize",
                   help="DA3 resize method (default %(default)s)")
    p.add_argument("--ref-view-strategy", default="middle", help="reference view (default %(default)s, for video)")
    p.add_argument("--device", default="cuda", help="torch device (default %(default)s)")
    p.add_argument("--overwrite", action="store_true", help="predict windows that have a prediction.json too")
    return p.parse_args(argv)


def save_npy(path, array):
    import numpy as np
    tmp = path + ".partial.npy"
    np.save(tmp, np.ascontiguousarray(array, dtype=np.float32))
    os.replace(tmp, path)


def predict_window(model, folder, args):
    import numpy as np
    with open(os.path.join(folder, "window.json")) as f:
        window = json.load(f)
    frames = window["frames"]
    images = [os.path.join(folder, fr["image"]) for fr in frames]
    missing = [p for p in images if not os.path.exists(p)]
    if missing:
        raise RuntimeError("%s: images missing (%s ...): export with uni_recover --export-windows" % (folder, missing[0]))
    pred = model.inference(image=images, ref_view_strategy=args.ref_view_strategy, process_res=args.process_res,
                           process_res_method=args.process_res_method)
    depth = np.asarray(pred.depth, dtype=np.float32)
    n = len(frames)
    if depth.ndim != 3 or depth.shape[0] != n:
        raise RuntimeError("%s: DA3 returned depth of shape %s for %d images" % (folder, depth.shape, n))
    ext = np.asarray(pred.extrinsics, dtype=np.float32)
    if ext.shape[1:] == (4, 4):
        ext = ext[:, :3, :4]
    if ext.shape != (n, 3, 4):
        raise RuntimeError("%s: DA3 returned extrinsics of shape %s" % (folder, ext.shape))
    intr = np.asarray(pred.intrinsics, dtype=np.float32)
    if intr.shape != (n, 3, 3):
        raise RuntimeError("%s: DA3 returned intrinsics of shape %s" % (folder, intr.shape))
    save_npy(os.path.join(folder, "depth.npy"), depth)
    if getattr(pred, "conf", None) is not None:
        save_npy(os.path.join(folder, "conf.npy"), np.asarray(pred.conf, dtype=np.float32))
    save_npy(os.path.join(folder, "extrinsics.npy"), ext)
    save_npy(os.path.join(folder, "intrinsics.npy"), intr)
    meta = {
        "format": "uni_nav da3 prediction 1",
        "window": window.get("window"),
        "stamps_ns": [int(fr["stamp_ns"]) for fr in frames],
        "model": args.model,
        "process_res": args.process_res,
        "process_res_method": args.process_res_method,
        "ref_view_strategy": args.ref_view_strategy,
        "depth_shape": list(depth.shape),
    }
    tmp = os.path.join(folder, "prediction.json.partial")
    with open(tmp, "w") as f:
        json.dump(meta, f, indent=1)
        f.write("\n")
    os.replace(tmp, os.path.join(folder, "prediction.json"))


def main(argv):
    args = parse_args(argv)
    folders = sorted(os.path.join(args.windows, d) for d in os.listdir(args.windows)
                     if d.startswith("window_") and os.path.exists(os.path.join(args.windows, d, "window.json")))
    if not folders:
        print("da3_predict.py: no window_*/window.json under %s" % args.windows, file=sys.stderr)
        return 2
    todo = [f for f in folders if args.overwrite or not os.path.exists(os.path.join(f, "prediction.json"))]
    print("da3_predict.py: %d windows, %d to predict" % (len(folders), len(todo)), file=sys.stderr)
    if not todo:
        return 0
    import torch  # noqa: F401  (fails clearly without PyTorch)
    from depth_anything_3.api import DepthAnything3
    model = DepthAnything3.from_pretrained(args.model).to(device=args.device)
    model.eval()
    t0 = time.time()
    for i, folder in enumerate(todo):
        predict_window(model, folder, args)
        print("da3_predict.py: %d / %d windows (%.1f s)" % (i + 1, len(todo), time.time() - t0), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
