"""The training loop of train_policy.py: options, initialisation, epochs, checkpoints, resume, logs.

Run folder (--out DIR):
  latest.pth          GNM/ViNT: {'model': <pickled module>, 'epoch', 'optimizer' (state_dict), 'avg_total_test_loss',
                      'uni_nav_training'} (the released gnm.pth / vint.pth form); NoMaD: the model's state_dict
  ema_latest.pth      NoMaD: the EMA model's state_dict (the released nomad.pth form: export this one)
  <epoch>.pth / ema_<epoch>.pth    the same for every epoch with --save-every-epoch
  resume.pth          what --resume needs: weights, optimizer, EMA, the epoch done, the options, the loss history
  losses.csv          one row per epoch: learning rate, examples, throughput, train and test losses
  losses.png          the losses over the epochs
  train_config.json   the options, the data (trajectories, frames, samples, stationary share), the export command
  cache/              decoded frames (data.py), unless --cache-dir
Every file is written as FILE.partial and renamed.

Determinism: the model is initialised under torch.manual_seed(seed); each epoch reseeds torch from (seed, epoch) and
draws its samples and their order from generators keyed on (seed, epoch, ...), so a run resumed after epoch k gives
the same weights as one that was not interrupted (same device and thread count).
"""

import collections
import copy
import csv
import hashlib
import json
import math
import os
import sys
import time

import numpy as np
import torch

from . import data as D
from . import objectives as O
from .progress import Progress, plot_losses

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if HERE not in sys.path:
    sys.path.insert(0, HERE)

import policy_models as pm  # noqa: E402

RESUME_FORMAT = "uni_nav train_policy resume 1"

# Per-architecture settings of the reference configs (train/config/{gnm,vint,nomad}.yaml).
MODEL_TRAIN_DEFAULTS = {
    "gnm": {"alpha": 0.5, "min_action_distance": 2, "max_action_distance": 10},
    "vint": {"alpha": 0.5, "min_action_distance": 0, "max_action_distance": 10},
    "nomad": {"alpha": 1e-4, "min_action_distance": 3, "max_action_distance": 20},
}

# Options that do not change what a run computes (they may differ when resuming).
_RUNTIME_ONLY = {"threads", "workers", "quiet", "stop_after", "cache_dir", "no_cache", "resume", "save_every_epoch",
                 "out", "device"}


class TrainError(Exception):
    """A problem the user can fix (bad option, unreadable data or checkpoint); exit status 2."""


class TrainOptions:
    DEFAULTS = collections.OrderedDict([
        ("model_type", None), ("data", []), ("splits_root", None), ("data_config", None),
        ("metric_waypoint_spacing", None), ("train_split", "train"), ("test_split", "test"),
        ("out", None), ("checkpoint", None), ("random_init", False),
        ("epochs", 20), ("batch_size", 128), ("eval_batch_size", None), ("lr", 5e-4), ("weight_decay", 0.01),
        ("warmup_epochs", 4), ("seed", 0), ("threads", None), ("device", "auto"), ("workers", 0),
        ("alpha", None), ("min_action_distance", None), ("max_action_distance", None), ("max_dist_cat", 20),
        ("end_slack", 0), ("waypoint_spacing", 1), ("context_size", None), ("len_traj_pred", None),
        ("goal_mask_prob", 0.5), ("nomad_dist_loss", "reference"), ("ema_power", 0.75), ("eval_fraction", 1.0),
        ("max_train_samples", None), ("drop_windows", "none"), ("drop_seed", 0), ("center_crop", True),
        ("cache_dir", None), ("no_cache", False), ("resume", False), ("stop_after", None),
        ("save_every_epoch", False), ("quiet", False),
    ])

    def __init__(self, **kw):
        for k, v in self.DEFAULTS.items():
            setattr(self, k, copy.deepcopy(v))
        for k, v in kw.items():
            if k not in self.DEFAULTS:
                raise TypeError(f"unknown option {k}")
            setattr(self, k, v)
        self.resolve()

    def resolve(self):
        """Fills the per-architecture defaults (alpha, action range, context size, prediction length)."""
        if self.model_type in pm.MODEL_DEFAULTS:
            d = MODEL_TRAIN_DEFAULTS[self.model_type]
            m = pm.MODEL_DEFAULTS[self.model_type]
            for k in ("alpha", "min_action_distance", "max_action_distance"):
                if getattr(self, k) is None:
                    setattr(self, k, d[k])
            if self.context_size is None:
                self.context_size = m["context_size"]
            if self.len_traj_pred is None:
                self.len_traj_pred = m["len_traj_pred"]
        if self.eval_batch_size is None:
            self.eval_batch_size = self.batch_size

    def validate(self):
        p = []
        if self.model_type not in pm.MODEL_DEFAULTS:
            p.append(f"model type must be gnm, vint or nomad (got {self.model_type!r})")
        if not self.data:
            p.append("at least one dataset folder (--data)")
        if not self.out:
            p.append("an output folder (--out)")
        if bool(self.checkpoint) == bool(self.random_init) and not self.resume:
            p.append("exactly one of --checkpoint PATH and --random-init (or --resume)")
        if not (isinstance(self.epochs, int) and self.epochs >= 1):
            p.append("epochs must be >= 1")
        if not (isinstance(self.batch_size, int) and self.batch_size >= 1):
            p.append("batch size must be >= 1")
        if not (self.eval_batch_size >= 1):
            p.append("eval batch size must be >= 1")
        if not (self.lr > 0 and math.isfinite(self.lr)):
            p.append("learning rate must be > 0")
        if not (self.weight_decay >= 0):
            p.append("weight decay must be >= 0")
        if not (isinstance(self.warmup_epochs, int) and self.warmup_epochs >= 0):
            p.append("warm-up epochs must be >= 0")
        if self.threads is not None and self.threads < 1:
            p.append("threads must be >= 1")
        if self.workers < 0:
            p.append("workers must be >= 0")
        if self.device not in ("auto", "cpu") and not str(self.device).startswith("cuda"):
            p.append("device must be auto, cpu or cuda[:N]")
        if self.alpha is not None and not (0 <= self.alpha <= 1):
            p.append("alpha must be in [0, 1]")
        if not (0 <= self.goal_mask_prob <= 1):
            p.append("goal mask probability must be in [0, 1]")
        if self.nomad_dist_loss not in ("reference", "masked"):
            p.append("NoMaD distance loss must be reference or masked")
        if not (0 < self.ema_power):
            p.append("EMA power must be > 0")
        if not (0 < self.eval_fraction <= 1):
            p.append("eval fraction must be in (0, 1]")
        if self.max_train_samples is not None and self.max_train_samples < 1:
            p.append("max train samples must be >= 1")
        if self.stop_after is not None and self.stop_after < 1:
            p.append("stop after must be >= 1 epoch")
        if self.metric_waypoint_spacing is not None and not (self.metric_waypoint_spacing > 0):
            p.append("metric waypoint spacing must be > 0")
        if self.model_type == "nomad" and self.len_traj_pred is not None and self.len_traj_pred % 4:
            p.append("NoMaD's prediction length must be a multiple of 4 (its U-Net halves it twice)")
        if self.model_type in ("gnm", "vint") and self.context_size is not None and self.context_size < 0:
            p.append("context size must be >= 0")
        so = self.sample_options()
        if so is not None:
            p.extend(so.validate())
        return p

    def sample_options(self):
        if self.model_type not in pm.MODEL_DEFAULTS:
            return None
        return D.SampleOptions(
            context_size=self.context_size, len_traj_pred=self.len_traj_pred,
            learn_angle=pm.MODEL_DEFAULTS[self.model_type]["learn_angle"], waypoint_spacing=self.waypoint_spacing,
            max_dist_cat=self.max_dist_cat, min_action_distance=self.min_action_distance,
            max_action_distance=self.max_action_distance, end_slack=self.end_slack,
            drop_windows=self.drop_windows, drop_seed=self.drop_seed)

    def as_dict(self):
        return collections.OrderedDict((k, getattr(self, k)) for k in self.DEFAULTS)

    def result_affecting(self):
        d = self.as_dict()
        out = {k: v for k, v in d.items() if k not in _RUNTIME_ONLY}
        out["data"] = [os.path.abspath(x) for x in out["data"]]
        if out.get("checkpoint"):
            out["checkpoint"] = os.path.abspath(out["checkpoint"])
        return out


def _atomic_save(obj, path):
    partial = path + ".partial"
    torch.save(obj, partial)
    os.replace(partial, path)


def _atomic_text(path, text):
    partial = path + ".partial"
    with open(partial, "w") as f:
        f.write(text)
    os.replace(partial, path)


def _seed_of(*parts):
    h = hashlib.sha256(repr(parts).encode()).digest()
    return int.from_bytes(h[:8], "little") & ((1 << 63) - 1)


class _Batches(torch.utils.data.Dataset):
    """The batches of one pass, built by workers when --workers > 0."""

    def __init__(self, index, batches, seed, epoch):
        self.index, self.batches, self.seed, self.epoch = index, batches, seed, epoch

    def __len__(self):
        return len(self.batches)

    def __getitem__(self, b):
        out = D.make_batch(self.index, self.batches[b], self.seed, self.epoch)
        out.pop("draws")
        return out


def _loader(index, batches, seed, epoch, workers):
    ds = _Batches(index, batches, seed, epoch)
    if workers <= 0:
        for b in range(len(ds)):
            yield {k: torch.from_numpy(v) for k, v in ds[b].items()}
        return
    dl = torch.utils.data.DataLoader(ds, batch_size=None, shuffle=False, num_workers=workers,
                                     persistent_workers=False)
    for item in dl:
        yield item


class Trainer:
    def __init__(self, options, log=print):
        self.o = options
        self.log = log
        problems = options.validate()
        if problems:
            raise TrainError("invalid options: " + "; ".join(problems))

    # ------------------------------------------------------------------------------------------------------------
    def setup(self):
        o = self.o
        if o.threads:
            torch.set_num_threads(int(o.threads))
        if o.device == "auto":
            self.device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
        else:
            if str(o.device).startswith("cuda") and not torch.cuda.is_available():
                raise TrainError(f"device {o.device}: this torch has no CUDA (torch {torch.__version__})")
            self.device = torch.device(o.device)
        os.makedirs(o.out, exist_ok=True)
        self.mtype = o.model_type
        self.image_size = pm.MODEL_DEFAULTS[self.mtype]["image_size"]
        so = o.sample_options()
        try:
            self.train_splits = [D.load_split(f, o.train_split, o.splits_root, o.data_config,
                                              o.metric_waypoint_spacing) for f in o.data]
            self.test_splits = []
            for f in o.data:
                name, splits, _ = D.dataset_paths(f, o.splits_root, o.data_config)
                if os.path.isfile(os.path.join(splits, o.test_split, "traj_names.txt")):
                    self.test_splits.append(D.load_split(f, o.test_split, o.splits_root, o.data_config,
                                                         o.metric_waypoint_spacing))
                else:
                    self.log(f"[train] {name}: no {o.test_split} split; no test losses for it")
            self.train_index = D.SampleIndex(self.train_splits, so)
            test_so = copy.deepcopy(so)
            test_so.drop_windows = "none"
            self.test_index = D.SampleIndex(self.test_splits, test_so) if self.test_splits else None
        except D.DataError as e:
            raise TrainError(str(e))
        if len(self.train_index) == 0:
            raise TrainError("the training split has no samples (trajectories shorter than the context + the "
                             "prediction: C*s + L*s + end_slack frames)")
        overlap = {(t.dataset, t.name) for sp in self.train_splits for t in sp.trajectories} & \
                  {(t.dataset, t.name) for sp in self.test_splits for t in sp.trajectories}
        if overlap:
            raise TrainError(f"trajectory {sorted(overlap)[0]} is in both the {o.train_split} and the "
                             f"{o.test_split} split")
        spacings = sorted({sp.metric_waypoint_spacing for sp in self.train_splits})
        self.metric_waypoint_spacing = spacings[0] * o.waypoint_spacing
        if len(spacings) > 1:
            self.log(f"[train] datasets with different metric_waypoint_spacing {spacings}: the export will carry "
                     f"the first ({spacings[0]}); labels are normalised per dataset")
        self._load_images()
        self._describe()
        torch.manual_seed(o.seed)
        self.model = pm.build_model(self.mtype, o.context_size, o.len_traj_pred)
        self.init_form = "random-init"
        if o.checkpoint and not o.resume:
            self._load_checkpoint(o.checkpoint)
        self.model.to(self.device)
        self.optimizer = torch.optim.AdamW(self.model.parameters(), lr=o.lr, weight_decay=o.weight_decay)
        self.ema = O.EMA(self.model, power=o.ema_power) if self.mtype == "nomad" else None
        self.diffusion = O.ForwardDiffusion(pm.NOMAD_DIFFUSION["num_train_timesteps"]) \
            if self.mtype == "nomad" else None
        self.history = []
        self.start_epoch = 0
        if o.resume:
            self._resume()

    def _load_images(self):
        o = self.o
        cache = None if o.no_cache else (o.cache_dir or os.path.join(o.out, "cache"))
        trajs = {id(t): t for t in self.train_index.trajs}
        if self.test_index:
            trajs.update({id(t): t for t in self.test_index.trajs})
        total = sum(len(t) for t in trajs.values())
        bar = Progress(total, "[train] frames", unit="frames", quiet=o.quiet)
        stats = collections.Counter()
        try:
            for t in trajs.values():
                before = bar.done
                r = D.load_images(t, self.image_size, o.center_crop, cache, progress=bar.update)
                stats[r] += 1
                if bar.done == before:
                    bar.update(len(t))
        except D.DataError as e:
            raise TrainError(str(e))
        bar.close()
        self.log(f"[train] image cache {cache or '(memory only)'}: {stats.get('hit', 0)} trajectories reused, "
                 f"{stats.get('built', 0) + stats.get('memory', 0)} decoded")

    def _describe(self):
        ti, te = self.train_index, self.test_index
        self.data_summary = {
            "train": {"trajectories": len(ti.trajs), "frames": sum(len(t) for t in ti.trajs), "samples": len(ti),
                      "windows_before_drop": ti.all_entries, "dropped_windows": ti.dropped,
                      "stationary_share": ti.stationary_share()},
            "test": None if te is None else {"trajectories": len(te.trajs), "frames": sum(len(t) for t in te.trajs),
                                             "samples": len(te), "stationary_share": te.stationary_share()},
            "metric_waypoint_spacing": self.metric_waypoint_spacing,
        }
        s = self.data_summary["train"]
        self.log(f"[train] {self.mtype}: train {s['trajectories']} trajectories, {s['frames']} frames, "
                 f"{s['samples']} samples ({100 * s['stationary_share']:.1f}% near-stationary windows"
                 f"{', dropped %d (%s)' % (ti.dropped, self.o.drop_windows) if ti.dropped else ''})")
        if te is not None:
            t = self.data_summary["test"]
            self.log(f"[train] test {t['trajectories']} trajectories, {t['frames']} frames, {t['samples']} samples")

    def _load_checkpoint(self, path):
        import export_policy as ep
        try:
            sd, form, stubbed = ep.load_checkpoint(path)
            model_sd = self.model.state_dict()
            ignored = ep.match_keys(self.mtype, model_sd, sd, path)
        except ep.ExportError as e:
            raise TrainError(str(e))
        self.model.load_state_dict(collections.OrderedDict((k, sd[k]) for k in model_sd), strict=True)
        self.init_form = f"{path} ({form}; {len(ignored)} unused keys ignored)"
        self.log(f"[train] initialised from {path}: {form}; {len(model_sd)} tensors loaded strictly")

    def _resume(self):
        o = self.o
        path = os.path.join(o.out, "resume.pth")
        if not os.path.isfile(path):
            raise TrainError(f"--resume: {path} does not exist")
        try:
            st = torch.load(path, map_location=self.device)
        except Exception as e:  # noqa: BLE001
            raise TrainError(f"--resume: {path} cannot be read ({type(e).__name__}: {e})")
        if not isinstance(st, dict) or st.get("format") != RESUME_FORMAT:
            raise TrainError(f"--resume: {path} is not a train_policy resume file")
        saved = st["options"]
        now = o.result_affecting()
        # --resume alone takes the saved initialisation
        for k in ("checkpoint", "random_init"):
            if not getattr(o, k):
                now[k] = saved.get(k)
        diff = sorted(k for k in set(saved) | set(now) if saved.get(k) != now.get(k))
        if diff:
            raise TrainError("--resume: options differ from the interrupted run's: " +
                             ", ".join(f"{k} {saved.get(k)!r} -> {now.get(k)!r}" for k in diff))
        self.model.load_state_dict(st["model"], strict=True)
        self.optimizer.load_state_dict(st["optimizer"])
        if self.ema is not None:
            self.ema.load_state_dict(st["ema"])
        self.history = st["history"]
        self.start_epoch = int(st["epoch"]) + 1
        self.init_form = st.get("init_form", self.init_form)
        self.log(f"[train] resumed after epoch {st['epoch']} from {path}")

    # ------------------------------------------------------------------------------------------------------------
    def _to(self, batch):
        return {k: v.to(self.device, non_blocking=True) for k, v in batch.items()}

    def _losses(self, model, b, gen=None):
        if self.mtype in ("gnm", "vint"):
            dist, action = model(b["obs"], b["goal"])
            return O.gnm_vint_losses(dist, action, b["distance"], b["actions"], b["action_mask"], self.o.alpha,
                                     learn_angle=True)
        bsz = b["obs"].shape[0]
        dev = self.device
        goal_mask = (torch.rand((bsz,), generator=gen) < self.o.goal_mask_prob).long().to(dev)
        noise = torch.randn(b["actions"][:, :, :2].shape, generator=gen).to(dev)
        timesteps = torch.randint(0, self.diffusion.num_train_timesteps, (bsz,), generator=gen).long().to(dev)
        return O.nomad_losses(model, b["obs"], b["goal"], b["actions"], b["distance"], b["action_mask"], goal_mask,
                              noise, timesteps, self.diffusion, pm.NOMAD_ACTION_STATS, self.o.alpha,
                              self.o.nomad_dist_loss)

    def _batches(self, n, size, rng, fraction=1.0, limit=None):
        perm = rng.permutation(n)
        if limit is not None:
            perm = perm[:limit]
        out = [perm[i:i + size] for i in range(0, len(perm), size)]
        if fraction < 1.0:
            out = out[:max(1, int(math.ceil(len(out) * fraction)))]
        return out

    def train_epoch(self, epoch):
        o = self.o
        lr = O.learning_rate(epoch, o.lr, o.epochs, o.warmup_epochs)
        for g in self.optimizer.param_groups:
            g["lr"] = lr
        torch.manual_seed(_seed_of(o.seed, "epoch", epoch))
        rng = np.random.default_rng([o.seed & 0xFFFFFFFF, epoch, 0xBA7C])
        batches = self._batches(len(self.train_index), o.batch_size, rng, limit=o.max_train_samples)
        n = sum(len(b) for b in batches)
        self.model.train()
        sums = collections.Counter()
        bar = Progress(n, f"[train] epoch {epoch + 1}/{o.epochs}", quiet=o.quiet)
        t0 = time.monotonic()
        for batch in _loader(self.train_index, batches, o.seed, epoch, o.workers):
            b = self._to(batch)
            losses = self._losses(self.model, b)
            self.optimizer.zero_grad(set_to_none=True)
            losses["total_loss"].backward()
            self.optimizer.step()
            if self.ema is not None:
                self.ema.step(self.model)
            bs = b["obs"].shape[0]
            for k, v in losses.items():
                sums[k] += float(v.detach()) * bs
            sums["n"] += bs
            bar.update(bs, extra=f"loss {sums['total_loss'] / sums['n']:.4g} lr {lr:.3g}")
        bar.close()
        secs = time.monotonic() - t0
        row = {"epoch": epoch, "lr": lr, "train_examples": sums["n"], "train_seconds": secs,
               "train_examples_per_s": sums["n"] / secs if secs > 0 else float("nan")}
        for k, v in sums.items():
            if k != "n":
                row["train_" + k] = v / sums["n"]
        return row

    @torch.no_grad()
    def test_epoch(self, epoch):
        if self.test_index is None or len(self.test_index) == 0:
            return {}
        o = self.o
        model = self.ema.averaged_model if self.ema is not None else self.model
        model.eval()
        rng = np.random.default_rng([o.seed & 0xFFFFFFFF, 0x7E57])
        batches = self._batches(len(self.test_index), o.eval_batch_size, rng, o.eval_fraction)
        gen = torch.Generator().manual_seed(_seed_of(o.seed, "test"))
        sums = collections.Counter()
        n = sum(len(b) for b in batches)
        bar = Progress(n, "[train] test", quiet=o.quiet)
        for batch in _loader(self.test_index, batches, o.seed, -1, o.workers):
            b = self._to(batch)
            losses = self._losses(model, b, gen=gen)
            bs = b["obs"].shape[0]
            for k, v in losses.items():
                sums[k] += float(v) * bs
            sums["n"] += bs
            bar.update(bs)
        bar.close()
        model.train()
        self.model.train()
        return {"test_examples": sums["n"], **{"test_" + k: v / sums["n"] for k, v in sums.items() if k != "n"}}

    # ------------------------------------------------------------------------------------------------------------
    def save(self, epoch):
        o = self.o
        test_loss = self.history[-1].get("test_total_loss", float("nan"))
        info = {"format": "uni_nav train_policy 1", "model_type": self.mtype, "epoch": epoch,
                "context_size": o.context_size, "len_traj_pred": o.len_traj_pred,
                "metric_waypoint_spacing": self.metric_waypoint_spacing, "init": self.init_form,
                "torch_version": torch.__version__}
        if self.mtype in ("gnm", "vint"):
            ckpt = {"model": self.model, "epoch": epoch, "optimizer": self.optimizer.state_dict(),
                    "avg_total_test_loss": test_loss, "scheduler": None, "uni_nav_training": info}
            _atomic_save(ckpt, os.path.join(o.out, "latest.pth"))
            if o.save_every_epoch:
                _atomic_save(ckpt, os.path.join(o.out, f"{epoch}.pth"))
        else:
            _atomic_save(self.model.state_dict(), os.path.join(o.out, "latest.pth"))
            _atomic_save(self.ema.averaged_model.state_dict(), os.path.join(o.out, "ema_latest.pth"))
            if o.save_every_epoch:
                _atomic_save(self.model.state_dict(), os.path.join(o.out, f"{epoch}.pth"))
                _atomic_save(self.ema.averaged_model.state_dict(), os.path.join(o.out, f"ema_{epoch}.pth"))
        state = {"format": RESUME_FORMAT, "options": o.result_affecting(), "epoch": epoch,
                 "model": self.model.state_dict(), "optimizer": self.optimizer.state_dict(),
                 "ema": self.ema.state_dict() if self.ema is not None else None, "history": self.history,
                 "init_form": self.init_form}
        _atomic_save(state, os.path.join(o.out, "resume.pth"))
        self._write_logs()

    def export_checkpoint(self):
        return os.path.join(self.o.out, "ema_latest.pth" if self.mtype == "nomad" else "latest.pth")

    def export_command(self):
        o = self.o
        cmd = ["export_policy.py", "--model-type", self.mtype, "--checkpoint", self.export_checkpoint(),
               "--out", os.path.join(o.out, f"{self.mtype}.pt"),
               "--metric-waypoint-spacing", f"{self.metric_waypoint_spacing:g}"]
        d = pm.MODEL_DEFAULTS[self.mtype]
        if o.context_size != d["context_size"]:
            cmd += ["--context-size", str(o.context_size)]
        if o.len_traj_pred != d["len_traj_pred"]:
            cmd += ["--len-traj-pred", str(o.len_traj_pred)]
        return cmd

    def _write_logs(self):
        o = self.o
        keys = []
        for row in self.history:
            for k in row:
                if k not in keys:
                    keys.append(k)
        partial = os.path.join(o.out, "losses.csv.partial")
        with open(partial, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=keys)
            w.writeheader()
            for row in self.history:
                w.writerow({k: (f"{v:.9g}" if isinstance(v, float) else v) for k, v in row.items()})
        os.replace(partial, os.path.join(o.out, "losses.csv"))
        comp = "diffusion_loss" if self.mtype == "nomad" else "action_loss"
        epochs = [r["epoch"] for r in self.history]
        panels = []
        for ylabel, names in (("total and " + comp.replace("_", " "), ("total_loss", comp)),
                              ("distance loss", ("dist_loss",))):
            series = []
            for split in ("train", "test"):
                for k in names:
                    key = f"{split}_{k}"
                    if any(key in r for r in self.history):
                        series.append((key, [r.get(key) for r in self.history]))
            panels.append((ylabel, series))
        plot_losses(os.path.join(o.out, "losses.png"), epochs, panels,
                    f"{self.mtype} training losses ({os.path.basename(os.path.abspath(o.out))})")
        cfg = {"options": o.as_dict(), "data": self.data_summary, "init": self.init_form,
               "device": str(self.device), "threads": torch.get_num_threads(), "torch_version": torch.__version__,
               "export_checkpoint": self.export_checkpoint(), "export_command": self.export_command(),
               "epochs_done": len(self.history)}
        _atomic_text(os.path.join(o.out, "train_config.json"), json.dumps(cfg, indent=2, default=str))

    # ------------------------------------------------------------------------------------------------------------
    def run(self):
        self.setup()
        o = self.o
        if self.start_epoch >= o.epochs:
            self.log(f"[train] all {o.epochs} epochs are done already")
            return 0
        self.log(f"[train] device {self.device}, {torch.get_num_threads()} threads, batch {o.batch_size}, "
                 f"lr {o.lr:g} (AdamW, cosine, {o.warmup_epochs} warm-up epochs), epochs {self.start_epoch + 1}.."
                 f"{o.epochs}, init {self.init_form}")
        ran = 0
        for epoch in range(self.start_epoch, o.epochs):
            row = self.train_epoch(epoch)
            row.update(self.test_epoch(epoch))
            self.history.append(row)
            self.save(epoch)
            msg = ", ".join(f"{k} {row[k]:.4g}" for k in ("train_total_loss", "test_total_loss") if k in row)
            self.log(f"[train] epoch {epoch + 1}/{o.epochs}: {msg}; {row['train_examples_per_s']:.1f} examples/s")
            ran += 1
            if o.stop_after is not None and ran >= o.stop_after and epoch + 1 < o.epochs:
                self.log(f"[train] stopping after {ran} epoch(s) (--stop-after); continue with --resume")
                break
        self.log(f"[train] checkpoint for export: {self.export_checkpoint()}")
        self.log("[train] export: " + " ".join(self.export_command()))
        return 0
