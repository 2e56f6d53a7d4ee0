"""Model-ready folders and the training samples drawn from them (the reference dataset's rules).

Folder format (CONTRACTS.md section 4, /work/shared/docs/training-data-format.md; visualnav-transformer's layout):

  ROOT/<dataset>/<traj>/0.jpg .. (N-1).jpg, traj_data.pkl {"position": (N, 2) float64, "yaw": (N,) float64}
  ROOT/data_splits/<dataset>/{train,test}/traj_names.txt      one trajectory folder name per line
  ROOT/data_config.yaml                                       <dataset>: {metric_waypoint_spacing: m, ...}

A sample (visualnav-transformer train/vint_train/data/vint_dataset.py, ViNT_Dataset) at frame t of a trajectory:

  * context: the C + 1 frames t - C*s, ..., t (s = waypoint_spacing in frames), oldest first;
  * t ranges over [C*s, N - end_slack - L*s) (L = len_traj_pred), so that L future poses exist;
  * goal: an offset k drawn uniformly from {0, ..., min(max_dist_cat, (N - 1 - t) // s)}; the goal frame is t + k*s
    and the distance label k.  k = 0 makes a negative: the goal is a frame of another trajectory of the same dataset
    split (the reference draws from every frame of the split, which may be the same trajectory; we take another
    trajectory when there is one), the distance label is max_dist_cat and the actions are masked;
  * actions: the poses t + s, ..., t + L*s in the local frame of frame t, R(yaw_t)^T (p - p_t), divided by
    metric_waypoint_spacing * s; with learn_angle each waypoint is [x, y, cos(yaw - yaw_t), sin(yaw - yaw_t)];
  * action mask: 1 when min_action_distance < k < max_action_distance and the goal is not negative.

Differences from the reference, all deliberate: the goal offset is counted in units of s (the reference multiplies
an offset already bounded in frames by s again, which can run past the end for s > 1); min_dist_cat is not used to
draw offsets (the reference ignores it too; it is 0 in every reference config); randomness comes from a generator
keyed on (seed, epoch, sample index), so a sample does not depend on worker processes or on how far a run got before
it was resumed.

Images: the reference's 4:3 centre crop (torchvision 0.14 center_crop semantics, zero padding when the crop is larger
than the image), then Pillow's resize to image_size with BICUBIC, uint8 RGB; ImageNet normalisation is applied per
batch.  The C++ policy library does the same (include/uni_nav/policy/preprocess.h, centre crop on), so evaluation sees
what training saw.

Cache: the decoded, cropped and resized frames of each trajectory are kept as one .npy file (memory-mapped when read)
named by a hash of everything that changes them: the cache format, the image size, the crop, the Pillow version,
the trajectory folder and, per image, its name, size and modification time.  The sample index is not cached at all:
it is recomputed from traj_data.pkl on every start (milliseconds), so neither can go stale.  (The reference keys its
index pickle on the distance range, context and slack only, not on the spacing or the prediction length, and its
LMDB on nothing.)
"""

import hashlib
import json
import math
import os
import pickle
import re

import numpy as np

CACHE_FORMAT = 1
IMAGENET_MEAN = np.array([0.485, 0.456, 0.406], dtype=np.float32)
IMAGENET_STD = np.array([0.229, 0.224, 0.225], dtype=np.float32)
STATIONARY_PATH_M = 0.25   # the paper: 2-D path over 5 consecutive steps below 0.25 m
STATIONARY_STEPS = 5


class DataError(Exception):
    """A folder, file or option that cannot be used; the message names it and says why."""


# ------------------------------------------------------------------------------------------------------------------
# Reading the folder format
# ------------------------------------------------------------------------------------------------------------------

class _TrajDataUnpickler(pickle.Unpickler):
    """traj_data.pkl holds numpy arrays: resolve numpy's array/scalar reconstruction and plain containers only (a
    pickle cannot run code through this reader)."""

    _ALLOWED = {
        ("numpy.core.multiarray", "_reconstruct"), ("numpy.core.multiarray", "scalar"),
        ("numpy._core.multiarray", "_reconstruct"), ("numpy._core.multiarray", "scalar"),
        ("numpy.core.numeric", "_frombuffer"), ("numpy._core.numeric", "_frombuffer"),
        ("numpy", "ndarray"), ("numpy", "dtype"), ("collections", "OrderedDict"),
        ("builtins", "list"), ("builtins", "dict"), ("builtins", "tuple"), ("builtins", "float"),
        ("builtins", "int"), ("_codecs", "encode"), ("copyreg", "_reconstructor"), ("builtins", "object"),
    }

    def find_class(self, module, name):
        if (module, name) in self._ALLOWED or (module == "__builtin__" and ("builtins", name) in self._ALLOWED) \
                or (module == "copy_reg" and ("copyreg", name) in self._ALLOWED):
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"{module}.{name} is not allowed in traj_data.pkl")


def read_traj_data(path):
    """-> (positions (N, 2) float64, yaw (N,) float64); DataError naming the file and the problem."""
    try:
        with open(path, "rb") as f:
            obj = _TrajDataUnpickler(f).load()
    except FileNotFoundError:
        raise DataError(f"{path}: no such file")
    except Exception as e:  # noqa: BLE001 - any parse failure is a bad file for the user
        raise DataError(f"{path}: cannot be read ({type(e).__name__}: {str(e)[:200]})")
    if not isinstance(obj, dict) or "position" not in obj or "yaw" not in obj:
        raise DataError(f"{path}: expected a dict with 'position' and 'yaw'")
    try:
        pos = np.asarray(obj["position"], dtype=np.float64)
        yaw = np.asarray(obj["yaw"], dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise DataError(f"{path}: position/yaw are not numeric arrays ({e})")
    if yaw.ndim == 2 and yaw.shape[1] == 1:
        yaw = yaw[:, 0]
    if pos.ndim != 2 or pos.shape[1] != 2:
        raise DataError(f"{path}: position has shape {pos.shape}, expected (N, 2)")
    if yaw.shape != (pos.shape[0],):
        raise DataError(f"{path}: yaw has shape {yaw.shape}, expected ({pos.shape[0]},)")
    if not (np.isfinite(pos).all() and np.isfinite(yaw).all()):
        raise DataError(f"{path}: non-finite positions or yaws")
    return pos, yaw


def _parse_simple_yaml(text, path):
    """The subset of YAML that data_config.yaml uses (nested mappings of scalars and [flow, lists]), for machines
    without python3-yaml."""
    root = {}
    stack = [(-1, root)]
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = re.sub(r"(^|\s)#.*$", "", raw).rstrip()
        if not line.strip():
            continue
        indent = len(line) - len(line.lstrip(" "))
        m = re.match(r"^\s*([^:]+?)\s*:\s*(.*)$", line)
        if not m:
            raise DataError(f"{path}:{lineno}: cannot parse {raw.strip()!r} (install python3-yaml)")
        key, value = m.group(1).strip().strip("'\""), m.group(2).strip()
        while stack[-1][0] >= indent:
            stack.pop()
        parent = stack[-1][1]
        if value == "":
            child = {}
            parent[key] = child
            stack.append((indent, child))
        else:
            parent[key] = _yaml_scalar(value)
    return root


def _yaml_scalar(v):
    if v.startswith("[") and v.endswith("]"):
        return [_yaml_scalar(x.strip()) for x in v[1:-1].split(",") if x.strip()]
    for conv in (int, float):
        try:
            return conv(v)
        except ValueError:
            pass
    if v in ("true", "True"):
        return True
    if v in ("false", "False"):
        return False
    return v.strip("'\"")


def read_yaml(path):
    with open(path) as f:
        text = f.read()
    try:
        import yaml
    except ImportError:
        return _parse_simple_yaml(text, path)
    try:
        return yaml.safe_load(text) or {}
    except yaml.YAMLError as e:
        raise DataError(f"{path}: not valid YAML ({e})")


class Trajectory:
    """One trajectory folder: positions, yaws and its frame files."""

    def __init__(self, dataset, name, folder, positions, yaw):
        self.dataset = dataset
        self.name = name
        self.folder = folder
        self.positions = positions
        self.yaw = yaw
        self.images = None  # (N, H, W, 3) uint8 once loaded (memory-mapped cache)

    def __len__(self):
        return self.positions.shape[0]

    def image_path(self, i):
        return os.path.join(self.folder, f"{i}.jpg")


class DatasetSplit:
    """The trajectories of one split of one dataset folder."""

    def __init__(self, name, folder, split, metric_waypoint_spacing, trajectories, split_file):
        self.name = name
        self.folder = folder
        self.split = split
        self.metric_waypoint_spacing = metric_waypoint_spacing
        self.trajectories = trajectories
        self.split_file = split_file

    def frames(self):
        return sum(len(t) for t in self.trajectories)


def dataset_paths(data_folder, splits_root=None, data_config=None):
    """(name, split folder root, data_config path or None) of a dataset folder ROOT/<name>."""
    folder = os.path.abspath(data_folder.rstrip("/"))
    name = os.path.basename(folder)
    root = os.path.dirname(folder)
    splits = os.path.join(splits_root, name) if splits_root else os.path.join(root, "data_splits", name)
    if data_config is None:
        for cand in (os.path.join(root, "data_config.yaml"), os.path.join(folder, "data_config.yaml")):
            if os.path.isfile(cand):
                data_config = cand
                break
    return name, splits, data_config


def load_split(data_folder, split, splits_root=None, data_config=None, metric_waypoint_spacing=None):
    """Reads a split of a dataset folder.  metric_waypoint_spacing (if given) overrides data_config.yaml."""
    name, splits, config_path = dataset_paths(data_folder, splits_root, data_config)
    folder = os.path.abspath(data_folder)
    if not os.path.isdir(folder):
        raise DataError(f"dataset folder {folder}: not a directory")
    split_file = os.path.join(splits, split, "traj_names.txt")
    if not os.path.isfile(split_file):
        raise DataError(f"split {split!r} of {name}: {split_file} does not exist")
    with open(split_file) as f:
        names = [ln.strip() for ln in f.read().split("\n") if ln.strip()]
    if not names:
        raise DataError(f"{split_file}: no trajectory names")
    mws = metric_waypoint_spacing
    if mws is None:
        if config_path is None:
            raise DataError(f"{name}: no data_config.yaml beside {folder} (give --metric-waypoint-spacing)")
        cfg = read_yaml(config_path)
        entry = cfg.get(name) if isinstance(cfg, dict) else None
        if not isinstance(entry, dict) or "metric_waypoint_spacing" not in entry:
            raise DataError(f"{config_path}: no '{name}: {{metric_waypoint_spacing: ...}}' entry")
        mws = float(entry["metric_waypoint_spacing"])
    if not (mws > 0 and math.isfinite(mws)):
        raise DataError(f"{name}: metric_waypoint_spacing must be > 0 (got {mws})")
    trajs = []
    seen = set()
    for tn in names:
        if tn in seen:
            raise DataError(f"{split_file}: trajectory {tn!r} listed twice")
        seen.add(tn)
        tfolder = os.path.join(folder, tn)
        pos, yaw = read_traj_data(os.path.join(tfolder, "traj_data.pkl"))
        n = pos.shape[0]
        missing = [i for i in (0, n - 1) if not os.path.isfile(os.path.join(tfolder, f"{i}.jpg"))]
        if missing or os.path.isfile(os.path.join(tfolder, f"{n}.jpg")):
            raise DataError(f"{tfolder}: traj_data.pkl has {n} poses but the images are not 0.jpg..{n - 1}.jpg "
                            f"({'missing ' + str(missing[0]) + '.jpg' if missing else f'{n}.jpg exists'})")
        trajs.append(Trajectory(name, tn, tfolder, pos, yaw))
    return DatasetSplit(name, folder, split, mws, trajs, split_file)


# ------------------------------------------------------------------------------------------------------------------
# Images and the cache
# ------------------------------------------------------------------------------------------------------------------

def center_crop_43_box(width, height):
    """(left, top, right, bottom) of the reference's 4:3 centre crop (torchvision 0.14 center_crop with the size
    (h, int(h * 4/3)) for landscape images, (int(w / (4/3)), w) otherwise); a box past the image edges means zero
    padding (Pillow's crop fills with zeros)."""
    aspect = 4 / 3
    if width > height:
        ch, cw = height, int(height * aspect)
    else:
        ch, cw = int(width / aspect), width
    pad_l = (cw - width) // 2 if cw > width else 0
    pad_t = (ch - height) // 2 if ch > height else 0
    pad_r = (cw - width + 1) // 2 if cw > width else 0
    pad_b = (ch - height + 1) // 2 if ch > height else 0
    pw, ph = width + pad_l + pad_r, height + pad_t + pad_b
    top = int(round((ph - ch) / 2.0))
    left = int(round((pw - cw) / 2.0))
    return (left - pad_l, top - pad_t, left - pad_l + cw, top - pad_t + ch)


def load_image(path, image_size, center_crop=True):
    """-> (H, W, 3) uint8: RGB, 4:3 centre crop (optional), Pillow BICUBIC resize to image_size (W, H)."""
    from PIL import Image
    try:
        with Image.open(path) as im:
            im = im.convert("RGB")
            if center_crop:
                im = im.crop(center_crop_43_box(*im.size))
            im = im.resize(tuple(image_size), Image.BICUBIC)
            return np.asarray(im, dtype=np.uint8).copy()
    except FileNotFoundError:
        raise DataError(f"{path}: no such file")
    except Exception as e:  # noqa: BLE001
        raise DataError(f"{path}: cannot be decoded ({type(e).__name__}: {str(e)[:200]})")


def cache_key(traj, image_size, center_crop):
    import PIL
    files = []
    for i in range(len(traj)):
        st = os.stat(traj.image_path(i))
        files.append((i, st.st_size, st.st_mtime_ns))
    key = {"format": CACHE_FORMAT, "image_size": list(image_size), "center_crop": bool(center_crop),
           "resample": "PIL.BICUBIC", "pillow": PIL.__version__, "folder": os.path.abspath(traj.folder),
           "files": files}
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:20]
    return digest, key


def load_images(traj, image_size, center_crop, cache_dir, progress=None):
    """Sets traj.images from the cache (building it when absent).  cache_dir None: in memory only."""
    if cache_dir is None:
        traj.images = np.stack([load_image(traj.image_path(i), image_size, center_crop) for i in range(len(traj))])
        return "memory"
    digest, key = cache_key(traj, image_size, center_crop)
    safe = re.sub(r"[^A-Za-z0-9_.-]", "_", f"{traj.dataset}__{traj.name}")
    path = os.path.join(cache_dir, f"{safe}-{digest}.npy")
    if os.path.isfile(path):
        try:
            arr = np.load(path, mmap_mode="r")
            w, h = image_size
            if arr.shape == (len(traj), h, w, 3) and arr.dtype == np.uint8:
                traj.images = arr
                return "hit"
        except (OSError, ValueError):
            pass  # unreadable: rebuilt below
    os.makedirs(cache_dir, exist_ok=True)
    frames = []
    for i in range(len(traj)):
        frames.append(load_image(traj.image_path(i), image_size, center_crop))
        if progress:
            progress(1)
    arr = np.stack(frames)
    partial = path + ".partial"
    with open(partial, "wb") as f:
        np.save(f, arr)
    os.replace(partial, path)
    with open(path[:-4] + ".json", "w") as f:
        json.dump(key, f)
    traj.images = np.load(path, mmap_mode="r")
    return "built"


def normalize_images(batch_uint8):
    """(..., H, W, 3) uint8 -> float32 (..., 3, H, W): x / 255, minus the ImageNet mean, over its std (torchvision
    ToTensor + Normalize, in that order)."""
    x = batch_uint8.astype(np.float32) / np.float32(255.0)
    x = (x - IMAGENET_MEAN) / IMAGENET_STD
    return np.moveaxis(x, -1, -3)


# ------------------------------------------------------------------------------------------------------------------
# Samples
# ------------------------------------------------------------------------------------------------------------------

def to_local(points, origin, yaw0):
    """R(yaw0)^T (p - origin) for points (..., 2)."""
    d = np.asarray(points, dtype=np.float64) - origin
    c, s = math.cos(yaw0), math.sin(yaw0)
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)


def path_length(positions, t, steps, spacing):
    """2-D path length over `steps` steps of `spacing` frames from frame t (clipped at the end)."""
    n = positions.shape[0]
    idx = [min(t + j * spacing, n - 1) for j in range(steps + 1)]
    p = positions[idx]
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))


class SampleOptions:
    """Everything that decides a sample (the model's context/prediction shape and the reference's ranges)."""

    FIELDS = ("context_size", "len_traj_pred", "learn_angle", "waypoint_spacing", "max_dist_cat",
              "min_action_distance", "max_action_distance", "end_slack", "negative_mining", "drop_windows",
              "drop_seed")

    def __init__(self, context_size, len_traj_pred, learn_angle, waypoint_spacing=1, max_dist_cat=20,
                 min_action_distance=0, max_action_distance=10, end_slack=0, negative_mining=True,
                 drop_windows="none", drop_seed=0):
        self.context_size = int(context_size)
        self.len_traj_pred = int(len_traj_pred)
        self.learn_angle = bool(learn_angle)
        self.waypoint_spacing = int(waypoint_spacing)
        self.max_dist_cat = int(max_dist_cat)
        self.min_action_distance = int(min_action_distance)
        self.max_action_distance = int(max_action_distance)
        self.end_slack = int(end_slack)
        self.negative_mining = bool(negative_mining)
        self.drop_windows = drop_windows
        self.drop_seed = int(drop_seed)

    def validate(self):
        p = []
        if self.context_size < 0:
            p.append("context_size must be >= 0")
        if self.len_traj_pred < 1:
            p.append("len_traj_pred must be >= 1")
        if self.waypoint_spacing < 1:
            p.append("waypoint_spacing must be >= 1 frame")
        if self.max_dist_cat < 1:
            p.append("max_dist_cat must be >= 1")
        if self.min_action_distance >= self.max_action_distance:
            p.append("min_action_distance must be < max_action_distance")
        if self.end_slack < 0:
            p.append("end_slack must be >= 0")
        if self.drop_windows not in ("none", "stationary", "random"):
            p.append("drop_windows must be none, stationary or random")
        return p

    def as_dict(self):
        return {k: getattr(self, k) for k in self.FIELDS}


class SampleIndex:
    """The (trajectory, frame) pairs of a split that can be samples, and the per-sample draw."""

    def __init__(self, splits, options):
        problems = options.validate()
        if problems:
            raise DataError("invalid sample options: " + "; ".join(problems))
        self.options = options
        self.splits = splits
        self.trajs = [t for sp in splits for t in sp.trajectories]
        self.spacing_m = [next(sp.metric_waypoint_spacing for sp in splits if t in sp.trajectories)
                          for t in self.trajs]
        c, s, n_pred = options.context_size, options.waypoint_spacing, options.len_traj_pred
        entries = []
        for ti, traj in enumerate(self.trajs):
            begin = c * s
            end = len(traj) - options.end_slack - n_pred * s
            entries.extend((ti, t) for t in range(begin, end))
        self.stationary = np.array([path_length(self.trajs[ti].positions, t, STATIONARY_STEPS, s) < STATIONARY_PATH_M
                                    for ti, t in entries], dtype=bool)
        self.all_entries = len(entries)
        self.dropped = 0
        keep = np.ones(len(entries), dtype=bool)
        n_stationary = int(self.stationary.sum())
        if options.drop_windows == "stationary":
            keep &= ~self.stationary
        elif options.drop_windows == "random" and n_stationary:
            rng = np.random.default_rng([options.drop_seed, 0x5EED])
            keep[rng.choice(len(entries), size=n_stationary, replace=False)] = False
        self.dropped = int((~keep).sum())
        self.entries = np.array([e for e, k in zip(entries, keep) if k], dtype=np.int64).reshape(-1, 2)
        self.entry_stationary = self.stationary[keep]
        # Negative goals: the frames of the other trajectories of the same dataset split.
        self.split_of = []
        for traj in self.trajs:
            self.split_of.append(next(i for i, sp in enumerate(splits) if traj in sp.trajectories))
        self.split_trajs = [[ti for ti in range(len(self.trajs)) if self.split_of[ti] == si]
                            for si in range(len(splits))]

    def __len__(self):
        return self.entries.shape[0]

    def stationary_share(self):
        return float(self.stationary.mean()) if self.stationary.size else 0.0

    def _negative(self, ti, rng):
        pool = [tj for tj in self.split_trajs[self.split_of[ti]] if tj != ti] or [ti]
        sizes = np.array([len(self.trajs[tj]) for tj in pool])
        r = int(rng.integers(0, int(sizes.sum())))
        k = int(np.searchsorted(np.cumsum(sizes), r, side="right"))
        return pool[k], r - int(sizes[:k].sum())

    def draw(self, i, seed, epoch):
        """The i-th sample of an epoch: dict with the context frame indices, the goal, labels and mask."""
        o = self.options
        ti, t = (int(v) for v in self.entries[i])
        traj = self.trajs[ti]
        n = len(traj)
        s = o.waypoint_spacing
        rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, int(epoch) & 0xFFFFFFFF, int(i)])
        hi = min(o.max_dist_cat, (n - 1 - t) // s)
        k = int(rng.integers(0, hi + 1))
        negative = k == 0 and o.negative_mining
        if negative:
            gti, gt = self._negative(ti, rng)
            distance = o.max_dist_cat
        else:
            gti, gt = ti, t + k * s
            distance = k
        actions = compute_actions(traj.positions, traj.yaw, t, s, o.len_traj_pred, o.learn_angle,
                                  self.spacing_m[ti])
        mask = float(o.min_action_distance < distance < o.max_action_distance and not negative)
        context = [t - (o.context_size - j) * s for j in range(o.context_size + 1)]
        return {"traj": ti, "t": t, "context": context, "goal_traj": gti, "goal_t": gt, "negative": negative,
                "distance": distance, "actions": actions, "action_mask": mask}


def compute_actions(positions, yaw, t, spacing, len_traj_pred, learn_angle, metric_waypoint_spacing):
    """Action labels at frame t: (L, 4) [x, y, cos, sin] with learn_angle, else (L, 2), normalised units."""
    n = positions.shape[0]
    idx = [min(t + j * spacing, n - 1) for j in range(len_traj_pred + 1)]
    pos = positions[idx]
    yw = yaw[idx]
    wp = to_local(pos[1:], pos[0], yw[0]) / (metric_waypoint_spacing * spacing)
    if learn_angle:
        d = yw[1:] - yw[0]
        return np.concatenate([wp, np.cos(d)[:, None], np.sin(d)[:, None]], axis=1).astype(np.float32)
    return wp.astype(np.float32)


def make_batch(index, ids, seed, epoch):
    """Stacks the samples `ids` of an epoch: obs (B, 3(C+1), H, W) and goal (B, 3, H, W) float32 normalised,
    actions, distance (int64), action_mask (float32), plus the raw draws."""
    draws = [index.draw(int(i), seed, epoch) for i in ids]
    obs = np.stack([index.trajs[d["traj"]].images[d["context"]] for d in draws])       # B, C+1, H, W, 3
    goal = np.stack([index.trajs[d["goal_traj"]].images[d["goal_t"]] for d in draws])  # B, H, W, 3
    obs = normalize_images(obs)                                                         # B, C+1, 3, H, W
    b, f, ch, h, w = obs.shape
    return {
        "obs": np.ascontiguousarray(obs.reshape(b, f * ch, h, w)),
        "goal": np.ascontiguousarray(normalize_images(goal)),
        "actions": np.stack([d["actions"] for d in draws]),
        "distance": np.array([d["distance"] for d in draws], dtype=np.int64),
        "action_mask": np.array([d["action_mask"] for d in draws], dtype=np.float32),
        "draws": draws,
    }
