#!/usr/bin/python3
"""Tests of scripts/uni_training without training (ctest training_objectives; usage: check_objectives.py WORKDIR).

(a) The objectives on fixed batches against the reference formulas, computed here independently with numpy loops:
    GNM/ViNT action + distance losses and their weighting; NoMaD's forward diffusion (the squaredcos_cap_v2 schedule
    recomputed here in float64), action normalisation, masked noise-prediction loss, goal-masked distance loss; the
    EMA decay and update; the learning-rate schedule against torch's CosineAnnealingLR driven by a re-implementation
    of the reference's warm-up rule.
(b) The sampler on a tiny folder with known positions: index range, context spacing, goal offsets and distances,
    negatives from other trajectories with masked actions, local-frame actions divided by the metric spacing (also at
    waypoint spacing 2), learn_angle cos/sin, the action mask range, determinism per (seed, epoch, index), the
    stationary / random window drops, the 4:3 crop box, batch normalisation, the cache keys (a touched image or
    another size rebuilds), bad folders.
(c) Initialisation from a released-format checkpoint (export_policy.py's loader): the weights are the checkpoint's.
"""
import math
import os
import pickle
import shutil
import sys
import time
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, os.path.join(ROOT, "scripts"))
sys.path.insert(0, HERE)

import numpy as np  # noqa: E402
import torch  # noqa: E402

import folders as F  # noqa: E402
from uni_training import data as D  # noqa: E402
from uni_training import objectives as O  # noqa: E402

torch.set_num_threads(1)
WORK = None


def action_reduce_ref(u, mask):
    """numpy: per-sample mean over all non-batch dims, masked mean over the batch / (mean(mask) + 0.01)."""
    b = u.shape[0]
    per = np.array([u[i].mean() for i in range(b)])
    return sum(per[i] * mask[i] for i in range(b)) / b / (sum(mask) / b + 1e-2)


class Objectives(unittest.TestCase):
    def test_gnm_vint_losses(self):
        rng = np.random.default_rng(1)
        b, length = 6, 5
        dist_pred = rng.normal(5, 3, (b, 1)).astype(np.float32)
        dist_label = rng.integers(0, 21, b)
        ap = rng.normal(0, 1, (b, length, 4)).astype(np.float32)
        al = rng.normal(0, 1, (b, length, 4)).astype(np.float32)
        mask = np.array([1, 0, 1, 1, 0, 1], dtype=np.float32)
        alpha = 0.5
        out = O.gnm_vint_losses(torch.from_numpy(dist_pred), torch.from_numpy(ap), torch.from_numpy(dist_label),
                                torch.from_numpy(al), torch.from_numpy(mask), alpha)
        dist_ref = np.mean([(dist_pred[i, 0] - dist_label[i]) ** 2 for i in range(b)])
        sq = (ap.astype(np.float64) - al) ** 2
        act_ref = action_reduce_ref(sq, mask)
        self.assertAlmostEqual(out["dist_loss"].item(), dist_ref, delta=1e-4 * dist_ref)
        self.assertAlmostEqual(out["action_loss"].item(), act_ref, delta=1e-5 * act_ref)
        self.assertAlmostEqual(out["total_loss"].item(), alpha * 1e-2 * dist_ref + (1 - alpha) * act_ref,
                               delta=1e-5 * act_ref)
        # a masked sample does not change the action loss
        al2 = al.copy()
        al2[1] += 100
        out2 = O.gnm_vint_losses(torch.from_numpy(dist_pred), torch.from_numpy(ap), torch.from_numpy(dist_label),
                                 torch.from_numpy(al2), torch.from_numpy(mask), alpha)
        self.assertAlmostEqual(out2["action_loss"].item(), out["action_loss"].item(), places=6)

    def test_squaredcos_schedule_and_add_noise(self):
        T = 10

        def abar(t):
            return math.cos((t + 0.008) / 1.008 * math.pi / 2) ** 2
        betas = [min(1 - abar((i + 1) / T) / abar(i / T), 0.999) for i in range(T)]
        cum = np.cumprod([1 - bt for bt in betas])
        fd = O.ForwardDiffusion(T)
        np.testing.assert_allclose(fd.alphas_cumprod.numpy(), cum, rtol=1e-4)  # float32, as diffusers
        rng = np.random.default_rng(2)
        x0 = rng.normal(0, 1, (4, 8, 2)).astype(np.float32)
        noise = rng.normal(0, 1, (4, 8, 2)).astype(np.float32)
        ts = np.array([0, 3, 9, 5])
        got = fd.add_noise(torch.from_numpy(x0), torch.from_numpy(noise), torch.from_numpy(ts)).numpy()
        for i in range(4):
            ref = math.sqrt(cum[ts[i]]) * x0[i] + math.sqrt(1 - cum[ts[i]]) * noise[i]
            np.testing.assert_allclose(got[i], ref, rtol=1e-5, atol=1e-6)

    def test_nomad_objective(self):
        torch.manual_seed(0)
        b, length, e = 5, 8, 6

        class Fake(torch.nn.Module):
            """vision_encoder / dist_pred_net / noise_pred_net with known, simple outputs."""

            def __init__(self):
                super().__init__()
                self.w = torch.nn.Parameter(torch.tensor(0.7))

            class VE(torch.nn.Module):
                def forward(self, obs, goal, mask):
                    # cond depends on the mask so that masking matters
                    return obs.mean(dim=(2, 3)).repeat(1, 2)[:, :e] + mask.float()[:, None]

            class DP(torch.nn.Module):
                def forward(self, cond):
                    return cond.sum(dim=1, keepdim=True)

            class NP(torch.nn.Module):
                def forward(self, sample, timestep, cond):
                    return 0.5 * sample + 0.01 * timestep.float()[:, None, None] + cond[:, :1, None] * 0.1
        m = Fake()
        m.vision_encoder, m.dist_pred_net, m.noise_pred_net = Fake.VE(), Fake.DP(), Fake.NP()
        rng = np.random.default_rng(3)
        obs = rng.normal(0, 1, (b, 12, 4, 4)).astype(np.float32)
        goal = rng.normal(0, 1, (b, 3, 4, 4)).astype(np.float32)
        actions = np.cumsum(rng.normal(1, 0.5, (b, length, 2)), axis=1).astype(np.float32)
        distance = np.array([3, 20, 7, 0, 12])
        mask = np.array([1, 0, 1, 1, 0], dtype=np.float32)
        gmask = np.array([0, 1, 1, 0, 0])
        noise = rng.normal(0, 1, (b, length, 2)).astype(np.float32)
        ts = np.array([9, 0, 4, 2, 7])
        stats = {"min": [-2.5, -4.0], "max": [5.0, 4.0]}
        fd = O.ForwardDiffusion(10)
        for mode in ("reference", "masked"):
            out = O.nomad_losses(m, torch.from_numpy(obs), torch.from_numpy(goal), torch.from_numpy(actions),
                                 torch.from_numpy(distance), torch.from_numpy(mask), torch.from_numpy(gmask),
                                 torch.from_numpy(noise), torch.from_numpy(ts), fd, stats, 1e-4, mode)
            # reference, by hand
            cond = m.vision_encoder(torch.from_numpy(obs), None, torch.from_numpy(gmask)).numpy().astype(np.float64)
            dist_pred = cond.sum(axis=1)
            per = (dist_pred - distance) ** 2
            um = 1 - gmask
            if mode == "reference":
                dist_ref = per.mean() * um.mean() / (1e-2 + um.mean())
            else:
                dist_ref = (per * um).mean() / (1e-2 + um.mean())
            deltas = np.concatenate([actions[:, :1], np.diff(actions, axis=1)], axis=1).astype(np.float64)
            lo, hi = np.array(stats["min"]), np.array(stats["max"])
            nact = (deltas - lo) / (hi - lo) * 2 - 1
            cum = fd.alphas_cumprod.numpy().astype(np.float64)
            noisy = np.stack([math.sqrt(cum[ts[i]]) * nact[i] + math.sqrt(1 - cum[ts[i]]) * noise[i]
                              for i in range(b)])
            eps = 0.5 * noisy + 0.01 * ts[:, None, None] + cond[:, :1, None] * 0.1
            diff_ref = action_reduce_ref((eps - noise) ** 2, mask)
            self.assertAlmostEqual(out["dist_loss"].item(), dist_ref, delta=1e-4 * dist_ref, msg=mode)
            self.assertAlmostEqual(out["diffusion_loss"].item(), diff_ref, delta=1e-4 * diff_ref, msg=mode)
            self.assertAlmostEqual(out["total_loss"].item(), 1e-4 * dist_ref + (1 - 1e-4) * diff_ref,
                                   delta=1e-4 * diff_ref, msg=mode)

    def test_ema(self):
        model = torch.nn.Linear(2, 1)
        with torch.no_grad():
            model.weight.fill_(1.0)
            model.bias.fill_(0.0)
        ema = O.EMA(model, power=0.75)
        expected_decays = [0.0, 0.0] + [1 - (1 + k) ** -0.75 for k in range(1, 8)]
        avg = model.weight.detach().clone().numpy()
        for step in range(9):
            with torch.no_grad():
                model.weight.fill_(float(step + 2))
            ema.step(model)
            self.assertAlmostEqual(ema.decay, expected_decays[step], places=12)
            avg = expected_decays[step] * avg + (1 - expected_decays[step]) * (step + 2)
            np.testing.assert_allclose(ema.averaged_model.weight.detach().numpy(), avg, rtol=1e-6)
        self.assertFalse(ema.averaged_model.weight.requires_grad)
        st = ema.state_dict()
        ema2 = O.EMA(torch.nn.Linear(2, 1))
        ema2.load_state_dict(st)
        self.assertEqual(ema2.optimization_step, 9)
        self.assertTrue(torch.equal(ema2.averaged_model.weight, ema.averaged_model.weight))

    def test_learning_rate_schedule(self):
        base, epochs, warm = 5e-4, 20, 4
        p = torch.nn.Parameter(torch.zeros(1))
        opt = torch.optim.AdamW([p], lr=base)
        cosine = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=epochs)
        # The reference's GradualWarmupScheduler(multiplier=1, total_epoch=4, after_scheduler=cosine), written out:
        # last_epoch e: e <= W: base * e / W; first e > W: the cosine's last lr (its start); then cosine.step().
        lrs, finished = [], False
        for e in range(epochs):
            if e <= warm:
                lr = base * e / warm
            elif not finished:
                finished = True
                lr = cosine.get_last_lr()[0]
            else:
                cosine.step()
                lr = cosine.get_last_lr()[0]
            lrs.append(lr)
        for e in range(epochs):
            self.assertAlmostEqual(O.learning_rate(e, base, epochs, warm), lrs[e], delta=1e-12, msg=f"epoch {e}")
        self.assertEqual(O.learning_rate(0, base, epochs, warm), 0.0)
        self.assertAlmostEqual(O.learning_rate(0, base, epochs, 0), base)
        self.assertAlmostEqual(O.learning_rate(10, base, 20, 0), base / 2)


def straight(n, speed, heading, x0=0.0, y0=0.0):
    pos = np.array([[x0 + i * speed * math.cos(heading), y0 + i * speed * math.sin(heading)] for i in range(n)])
    return pos, np.full(n, heading)


class Sampler(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.root = os.path.join(WORK, "sampler")
        shutil.rmtree(cls.root, ignore_errors=True)
        # a: along +y at 0.3 m/step (yaw 90 deg); b: a left turn; c: standing still for steps 10..19
        turn = np.zeros((30, 2))
        yaw = np.zeros(30)
        x = y = th = 0.0
        for i in range(30):
            turn[i], yaw[i] = (x, y), th
            x += 0.25 * math.cos(th)
            y += 0.25 * math.sin(th)
            th += 0.1
        cls.trajs = {"a_seg0": straight(30, 0.3, math.pi / 2, 5.0, -2.0), "b_seg0": (turn, yaw),
                     "c_seg0": F.walk(30, 0.25, stop=(10, 20))}
        F.write_dataset(cls.root, "tiny", cls.trajs, 0.25, {"train": ["a_seg0", "b_seg0", "c_seg0"],
                                                             "test": ["a_seg0"]})
        cls.split = D.load_split(os.path.join(cls.root, "tiny"), "train")
        cls.cache = os.path.join(WORK, "sampler_cache")
        shutil.rmtree(cls.cache, ignore_errors=True)
        for t in cls.split.trajectories:
            D.load_images(t, (85, 64), True, cls.cache)

    def index(self, **kw):
        o = dict(context_size=5, len_traj_pred=5, learn_angle=True, waypoint_spacing=1, max_dist_cat=20,
                 min_action_distance=0, max_action_distance=10)
        o.update(kw)
        return D.SampleIndex([self.split], D.SampleOptions(**o))

    def test_index_range_and_context(self):
        for c, length, s, slack in ((5, 5, 1, 0), (3, 8, 1, 0), (5, 5, 2, 0), (5, 5, 1, 3)):
            idx = self.index(context_size=c, len_traj_pred=length, waypoint_spacing=s, end_slack=slack)
            ts = sorted(int(t) for ti, t in idx.entries if ti == 0)
            self.assertEqual(ts, list(range(c * s, 30 - slack - length * s)), (c, length, s))
            d = idx.draw(3, seed=0, epoch=0)
            self.assertEqual(d["context"], [d["t"] - (c - j) * s for j in range(c + 1)])

    def test_actions_in_the_local_frame(self):
        idx = self.index()
        for i in range(len(idx)):
            d = idx.draw(i, 0, 0)
            ti, t = d["traj"], d["t"]
            pos, yaw = self.trajs[idx.trajs[ti].name]
            c, s = math.cos(yaw[t]), math.sin(yaw[t])
            for k in range(1, 6):
                dx, dy = pos[t + k] - pos[t]
                ex = (c * dx + s * dy) / 0.25
                ey = (-s * dx + c * dy) / 0.25
                self.assertAlmostEqual(float(d["actions"][k - 1, 0]), ex, places=5)
                self.assertAlmostEqual(float(d["actions"][k - 1, 1]), ey, places=5)
                self.assertAlmostEqual(float(d["actions"][k - 1, 2]), math.cos(yaw[t + k] - yaw[t]), places=6)
                self.assertAlmostEqual(float(d["actions"][k - 1, 3]), math.sin(yaw[t + k] - yaw[t]), places=6)
        # the straight walk along +y: forward 0.3 / 0.25 = 1.2 units per step, no lateral motion
        d = next(idx.draw(i, 0, 0) for i in range(len(idx)) if idx.draw(i, 0, 0)["traj"] == 0)
        np.testing.assert_allclose(d["actions"][:, 0], 1.2 * np.arange(1, 6), atol=1e-5)
        np.testing.assert_allclose(d["actions"][:, 1], 0, atol=1e-5)
        # NoMaD's shape: 8 waypoints, no angle; waypoint spacing 2 divides by 2 * 0.25
        d8 = self.index(context_size=3, len_traj_pred=8, learn_angle=False).draw(0, 0, 0)
        self.assertEqual(d8["actions"].shape, (8, 2))
        d2 = self.index(waypoint_spacing=2)
        e = next(d2.draw(i, 0, 0) for i in range(len(d2)) if d2.draw(i, 0, 0)["traj"] == 0)
        np.testing.assert_allclose(e["actions"][:, 0], 2 * 0.3 / 0.5 * np.arange(1, 6), atol=1e-5)

    def test_goals_distances_negatives_masks(self):
        idx = self.index(min_action_distance=2, max_action_distance=10)
        offsets, negatives = set(), 0
        for epoch in range(40):
            for i in range(len(idx)):
                d = idx.draw(i, 7, epoch)
                t, n = d["t"], len(idx.trajs[d["traj"]])
                if d["negative"]:
                    negatives += 1
                    self.assertNotEqual(d["goal_traj"], d["traj"])
                    self.assertEqual(d["distance"], 20)
                    self.assertEqual(d["action_mask"], 0.0)
                    self.assertLess(d["goal_t"], len(idx.trajs[d["goal_traj"]]))
                else:
                    k = d["goal_t"] - t
                    self.assertEqual(d["goal_traj"], d["traj"])
                    self.assertEqual(d["distance"], k)
                    self.assertGreaterEqual(k, 1)
                    self.assertLessEqual(k, min(20, n - 1 - t))
                    offsets.add(k)
                    self.assertEqual(d["action_mask"], float(2 < k < 10))
        self.assertEqual(offsets, set(range(1, 21)))
        # about 1 in (hi + 1) draws is a negative (hi <= 20)
        self.assertGreater(negatives, 0.03 * 40 * len(idx))
        # spacing 2: goal offsets in steps of 2 frames
        idx2 = self.index(waypoint_spacing=2)
        for i in range(len(idx2)):
            d = idx2.draw(i, 1, 0)
            if not d["negative"]:
                self.assertEqual((d["goal_t"] - d["t"]) % 2, 0)
                self.assertEqual(d["distance"], (d["goal_t"] - d["t"]) // 2)

    def test_determinism(self):
        idx = self.index()
        a = [idx.draw(i, 3, 5) for i in range(len(idx))]
        b = [idx.draw(i, 3, 5) for i in range(len(idx))]
        c = [idx.draw(i, 3, 6) for i in range(len(idx))]
        self.assertEqual([(x["goal_traj"], x["goal_t"]) for x in a], [(x["goal_traj"], x["goal_t"]) for x in b])
        self.assertNotEqual([(x["goal_traj"], x["goal_t"]) for x in a], [(x["goal_traj"], x["goal_t"]) for x in c])

    def test_drop_windows(self):
        base = self.index()
        # c: the steps from frames 10..19 do not move; a window is near-stationary when its next 5 steps cover
        # less than 0.25 m: no moving step at all (one step is exactly 0.25 m)
        c = base.trajs.index(next(t for t in base.trajs if t.name == "c_seg0"))
        st = [int(t) for (ti, t), s in zip(base.entries, base.stationary) if s]
        self.assertEqual(sorted(t for (ti, t), s in zip(base.entries, base.stationary) if s and ti == c),
                         list(range(10, 16)))
        self.assertEqual(len(st), 6)
        drop = self.index(drop_windows="stationary")
        self.assertEqual(len(drop), len(base) - 6)
        self.assertFalse(drop.entry_stationary.any())
        rnd = self.index(drop_windows="random", drop_seed=4)
        self.assertEqual(len(rnd), len(base) - 6)
        self.assertTrue(rnd.entry_stationary.any())

    def test_crop_box(self):
        self.assertEqual(D.center_crop_43_box(160, 90), (20, 0, 140, 90))
        self.assertEqual(D.center_crop_43_box(160, 120), (0, 0, 160, 120))
        self.assertEqual(D.center_crop_43_box(64, 48), (0, 0, 64, 48))
        self.assertEqual(D.center_crop_43_box(48, 64), (0, 14, 48, 50))
        self.assertEqual(D.center_crop_43_box(100, 90), (-10, 0, 110, 90))  # narrower than 4:3: zero padding
        self.assertEqual(D.center_crop_43_box(1280, 720), (160, 0, 1120, 720))

    def test_batch_normalisation(self):
        idx = self.index()
        b = D.make_batch(idx, [0, 5], seed=0, epoch=0)
        self.assertEqual(b["obs"].shape, (2, 18, 64, 85))
        self.assertEqual(b["goal"].shape, (2, 3, 64, 85))
        d = b["draws"][1]
        img = idx.trajs[d["traj"]].images[d["context"][2]]  # the third context frame
        for ch in range(3):
            ref = (img[10, 20, ch] / 255.0 - D.IMAGENET_MEAN[ch]) / D.IMAGENET_STD[ch]
            self.assertAlmostEqual(float(b["obs"][1, 6 + ch, 10, 20]), ref, places=5)
        g = idx.trajs[d["goal_traj"]].images[d["goal_t"]]
        self.assertAlmostEqual(float(b["goal"][1, 1, 3, 4]), (g[3, 4, 1] / 255.0 - 0.456) / 0.224, places=5)
        self.assertEqual(b["distance"].dtype, np.int64)

    def test_cache_keys(self):
        t = D.load_split(os.path.join(self.root, "tiny"), "test").trajectories[0]
        self.assertEqual(D.load_images(t, (85, 64), True, self.cache), "hit")
        self.assertEqual(D.load_images(t, (96, 96), True, self.cache), "built")
        self.assertEqual(D.load_images(t, (85, 64), False, self.cache), "built")
        ref = np.array(t.images)
        # the cached frames are the decoded, cropped, resized files
        np.testing.assert_array_equal(ref[4], D.load_image(t.image_path(4), (85, 64), False))
        # a replaced image (new content and time) must not be served from the old entry
        p = t.image_path(4)
        F.render(9, 9, 1.0, (1, 0, 0)).save(p, quality=90)
        os.utime(p, ns=(time.time_ns(), time.time_ns() + 10 ** 9))
        self.assertEqual(D.load_images(t, (85, 64), False, self.cache), "built")
        self.assertFalse(np.array_equal(np.array(t.images)[4], ref[4]))
        np.testing.assert_array_equal(np.array(t.images)[4], D.load_image(p, (85, 64), False))

    def test_bad_folders(self):
        bad = os.path.join(WORK, "bad")
        shutil.rmtree(bad, ignore_errors=True)
        F.write_dataset(bad, "d", {"x_seg0": straight(8, 0.2, 0.0)}, 0.2, {"train": ["x_seg0"]})
        os.remove(os.path.join(bad, "d", "x_seg0", "7.jpg"))
        with self.assertRaisesRegex(D.DataError, "7.jpg"):
            D.load_split(os.path.join(bad, "d"), "train")
        with self.assertRaisesRegex(D.DataError, "test"):
            D.load_split(os.path.join(bad, "d"), "test")
        with open(os.path.join(bad, "d", "x_seg0", "traj_data.pkl"), "wb") as f:
            pickle.dump({"position": np.zeros((8, 3)), "yaw": np.zeros(8)}, f)
        with self.assertRaisesRegex(D.DataError, r"shape \(8, 3\)"):
            D.load_split(os.path.join(bad, "d"), "train")
        with open(os.path.join(bad, "d", "x_seg0", "traj_data.pkl"), "wb") as f:
            pickle.dump({"position": np.zeros((8, 2)), "yaw": np.zeros(8), "f": os.getcwd}, f)
        with self.assertRaisesRegex(D.DataError, "not allowed"):
            D.load_split(os.path.join(bad, "d"), "train")


class Initialisation(unittest.TestCase):
    def test_from_released_format_checkpoint(self):
        import policy_models as pm
        from uni_training.trainer import TrainOptions, Trainer
        root = os.path.join(WORK, "init")
        shutil.rmtree(root, ignore_errors=True)
        F.write_dataset(root, "d", {"a_seg0": straight(14, 0.25, 0.0), "b_seg0": straight(14, 0.2, 1.0)}, 0.25,
                        {"train": ["a_seg0"], "test": ["b_seg0"]})
        torch.manual_seed(123)
        src = pm.build_model("gnm")
        ckpt = os.path.join(root, "gnm.pth")
        torch.save({"model": src, "epoch": 3, "optimizer": None}, ckpt)  # the released gnm.pth form
        o = TrainOptions(model_type="gnm", data=[os.path.join(root, "d")], checkpoint=ckpt,
                         out=os.path.join(root, "run"), quiet=True, threads=1)
        tr = Trainer(o, log=lambda m: None)
        tr.setup()
        got = tr.model.state_dict()
        for k, v in src.state_dict().items():
            self.assertTrue(torch.equal(got[k], v), k)
        # a checkpoint of another architecture is refused, naming the mismatch
        torch.save(pm.build_model("nomad").state_dict(), ckpt)
        with self.assertRaises(Exception) as cm:
            Trainer(o, log=lambda m: None).setup()
        self.assertIn("does not match the gnm architecture", str(cm.exception))


def main():
    global WORK
    if len(sys.argv) < 2:
        print("usage: check_objectives.py WORKDIR", file=sys.stderr)
        return 64
    WORK = os.path.abspath(sys.argv[1])
    shutil.rmtree(WORK, ignore_errors=True)
    os.makedirs(WORK)
    prog = unittest.main(argv=[sys.argv[0], "-v"], exit=False)
    return 0 if prog.result.wasSuccessful() else 1


if __name__ == "__main__":
    sys.exit(main())
