#!/usr/bin/python3
"""Tests of scripts/export_policy.py (run by ctest as: /usr/bin/python3 test/policy/check_export.py <workdir>).

(a) Checkpoints saved the way the released ones are (torch.save of {'model': module, 'optimizer', 'scheduler',
    'epoch', ...}, a DataParallel-wrapped one, a plain state_dict like nomad.pth, a {'state_dict': ...} with
    'module.' prefixes), pickled with classes under the reference's qualified names (vint_train.*,
    efficientnet_pytorch.*, torchvision.*, diffusion_policy.*, einops.*, warmup_scheduler.*) that exist only in
    a temporary directory of this process.  export_policy.py runs in a subprocess that cannot import them; the
    exported weights must equal the originals and the TorchScript entry points must reproduce the source
    module's reference forward (1e-5).
(b) Strictness: renamed / missing / extra key, a key of another model's ignore list, a wrong shape, the wrong
    model type, a truncated file, garbage, a missing file: exit 2, the key or file named, no traceback.
(c) OUT.partial: no partial left after success or failure, a stale partial is replaced, a failed export leaves
    the previous OUT intact, a failing rename cleans up, and OUT never holds a half-written file (SIGKILL during
    the write).
Exit 0 when everything passes.
"""

import collections
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
import unittest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPTS = os.path.join(ROOT, "scripts")
EXPORT = os.path.join(SCRIPTS, "export_policy.py")
sys.path.insert(0, SCRIPTS)

import numpy as np  # noqa: E402
import torch  # noqa: E402
import torch.nn as nn  # noqa: E402
import policy_models as pm  # noqa: E402

torch.set_num_threads(max(1, min(2, os.cpu_count() or 1)))
WORKDIR = None  # set in main()
FAKES = None

# ----------------------------------------------------------------------------------------------------------
# Fake reference packages: classes under the reference's module paths, subclassing policy_models' classes
# ----------------------------------------------------------------------------------------------------------

FAKE_FILES = {
    "vint_train/__init__.py": "",
    "vint_train/models/__init__.py": "",
    "vint_train/models/gnm/__init__.py": "",
    "vint_train/models/gnm/gnm.py": "import policy_models as _pm\nclass GNM(_pm.GNM): pass\n",
    "vint_train/models/vint/__init__.py": "",
    "vint_train/models/vint/vint.py": "import policy_models as _pm\nclass ViNT(_pm.ViNT): pass\n",
    "vint_train/models/vint/self_attention.py": textwrap.dedent("""\
        import policy_models as _pm
        class PositionalEncoding(_pm.PositionalEncoding): pass
        class MultiLayerDecoder(_pm.MultiLayerDecoder): pass
        """),
    "vint_train/models/nomad/__init__.py": "",
    "vint_train/models/nomad/nomad.py": textwrap.dedent("""\
        import policy_models as _pm
        class NoMaD(_pm.NoMaD): pass
        class DenseNetwork(_pm.DenseNetwork): pass
        """),
    "vint_train/models/nomad/nomad_vint.py": "import policy_models as _pm\nclass NoMaD_ViNT(_pm.NoMaD_ViNT): pass\n",
    "efficientnet_pytorch/__init__.py": "from .model import EfficientNet\n",
    "efficientnet_pytorch/model.py": textwrap.dedent("""\
        import policy_models as _pm
        class MBConvBlock(_pm.MBConvBlock): pass
        class EfficientNet(_pm.EfficientNet): pass
        """),
    "efficientnet_pytorch/utils.py": textwrap.dedent("""\
        import collections
        import policy_models as _pm
        GlobalParams = collections.namedtuple('GlobalParams', [
            'width_coefficient', 'depth_coefficient', 'image_size', 'dropout_rate', 'num_classes',
            'batch_norm_momentum', 'batch_norm_epsilon', 'drop_connect_rate', 'depth_divisor', 'min_depth',
            'include_top'])
        BlockArgs = collections.namedtuple('BlockArgs', [
            'num_repeat', 'kernel_size', 'stride', 'expand_ratio', 'input_filters', 'output_filters',
            'se_ratio', 'id_skip'])
        class Conv2dStaticSamePadding(_pm.Conv2dStaticSamePadding): pass
        class MemoryEfficientSwish(_pm.MemoryEfficientSwish): pass
        """),
    "torchvision/__init__.py": "",
    "torchvision/ops/__init__.py": "",
    "torchvision/ops/misc.py": "import policy_models as _pm\nclass ConvNormActivation(_pm.ConvNormActivation): pass\n",
    "torchvision/models/__init__.py": "",
    "torchvision/models/mobilenetv2.py": "import policy_models as _pm\nclass InvertedResidual(_pm.InvertedResidual): pass\n",
    "diffusion_policy/__init__.py": "",
    "diffusion_policy/model/__init__.py": "",
    "diffusion_policy/model/diffusion/__init__.py": "",
    "diffusion_policy/model/diffusion/conditional_unet1d.py": textwrap.dedent("""\
        import policy_models as _pm
        class ConditionalResidualBlock1D(_pm.ConditionalResidualBlock1D): pass
        class ConditionalUnet1D(_pm.ConditionalUnet1D): pass
        """),
    "diffusion_policy/model/diffusion/conv1d_components.py": textwrap.dedent("""\
        import policy_models as _pm
        class Downsample1d(_pm.Downsample1d): pass
        class Upsample1d(_pm.Upsample1d): pass
        class Conv1dBlock(_pm.Conv1dBlock): pass
        """),
    "diffusion_policy/model/diffusion/positional_embedding.py":
        "import policy_models as _pm\nclass SinusoidalPosEmb(_pm.SinusoidalPosEmb): pass\n",
    "einops/__init__.py": "",
    "einops/layers/__init__.py": "",
    "einops/layers/torch.py": "import policy_models as _pm\nclass Rearrange(_pm._AddTrailingDim): pass\n",
    "warmup_scheduler/__init__.py": textwrap.dedent("""\
        class GradualWarmupScheduler:
            def __init__(self, optimizer, multiplier, total_epoch, after_scheduler=None):
                self.optimizer = optimizer
                self.multiplier = multiplier
                self.total_epoch = total_epoch
                self.after_scheduler = after_scheduler
                self.finished = False
                self.last_epoch = 0
        """),
}

FAKE_PACKAGES = ["vint_train", "efficientnet_pytorch", "torchvision", "diffusion_policy", "einops",
                 "warmup_scheduler"]


def install_fakes(where):
    for rel, text in FAKE_FILES.items():
        path = os.path.join(where, rel)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, "w") as f:
            f.write(text)
    for name in FAKE_PACKAGES:
        assert name not in sys.modules, f"{name} already imported"
    sys.path.insert(0, where)  # this process only: the exporter's subprocess cannot see these
    import importlib
    mods = {}
    for rel in FAKE_FILES:
        modname = (os.path.dirname(rel) if rel.endswith("/__init__.py") else rel[:-3]).replace("/", ".")
        mods[modname] = importlib.import_module(modname)
    return mods


def reference_class_map(mods):
    """policy_models class -> fake class with the reference's qualified name."""
    m = mods
    return {
        pm.GNM: m["vint_train.models.gnm.gnm"].GNM,
        pm.ViNT: m["vint_train.models.vint.vint"].ViNT,
        pm.PositionalEncoding: m["vint_train.models.vint.self_attention"].PositionalEncoding,
        pm.MultiLayerDecoder: m["vint_train.models.vint.self_attention"].MultiLayerDecoder,
        pm.NoMaD: m["vint_train.models.nomad.nomad"].NoMaD,
        pm.DenseNetwork: m["vint_train.models.nomad.nomad"].DenseNetwork,
        pm.NoMaD_ViNT: m["vint_train.models.nomad.nomad_vint"].NoMaD_ViNT,
        pm.EfficientNet: m["efficientnet_pytorch.model"].EfficientNet,
        pm.MBConvBlock: m["efficientnet_pytorch.model"].MBConvBlock,
        pm.Conv2dStaticSamePadding: m["efficientnet_pytorch.utils"].Conv2dStaticSamePadding,
        pm.MemoryEfficientSwish: m["efficientnet_pytorch.utils"].MemoryEfficientSwish,
        pm.ConvNormActivation: m["torchvision.ops.misc"].ConvNormActivation,
        pm.InvertedResidual: m["torchvision.models.mobilenetv2"].InvertedResidual,
        pm.ConditionalUnet1D: m["diffusion_policy.model.diffusion.conditional_unet1d"].ConditionalUnet1D,
        pm.ConditionalResidualBlock1D:
            m["diffusion_policy.model.diffusion.conditional_unet1d"].ConditionalResidualBlock1D,
        pm.Conv1dBlock: m["diffusion_policy.model.diffusion.conv1d_components"].Conv1dBlock,
        pm.Downsample1d: m["diffusion_policy.model.diffusion.conv1d_components"].Downsample1d,
        pm.Upsample1d: m["diffusion_policy.model.diffusion.conv1d_components"].Upsample1d,
        pm.SinusoidalPosEmb: m["diffusion_policy.model.diffusion.positional_embedding"].SinusoidalPosEmb,
        pm._AddTrailingDim: m["einops.layers.torch"].Rearrange,
    }


def make_reference_like(model_type, seed):
    """A model whose pickle looks like the reference's: reference class names, the reference-only attributes
    (GlobalParams/BlockArgs namedtuples, unused _fc classifiers and sa_layer templates), trained-like norms."""
    torch.manual_seed(seed)
    model = pm.build_model(model_type)
    pm._randomize_norm_stats(model, torch.Generator().manual_seed(seed + 1))  # trained-like affine norms
    pm.calibrate_batchnorm(model, model_type, seed + 2)  # running stats that keep the activations alive
    utils = FAKES["efficientnet_pytorch.utils"]
    for mod in model.modules():
        if isinstance(mod, pm.EfficientNet):
            mod._global_params = utils.GlobalParams(1.0, 1.0, 224, 0.2, 1000, 0.99, 1e-3, 0.2, 8, None, True)
            mod._blocks_args = [utils.BlockArgs(r, k, [s], e, i, o, 0.25, True) for r, k, s, e, i, o in pm._B0_BLOCKS]
            mod._fc = nn.Linear(1280, 1000)  # unused by the policies -> ignored keys
        if isinstance(mod, pm.MBConvBlock):
            mod._block_args = utils.BlockArgs(1, 3, [1], 6, 16, 16, 0.25, True)
    d = 512 if model_type == "vint" else 256
    layer = nn.TransformerEncoderLayer(d, 4, 4 * d, activation="gelu", batch_first=True, norm_first=True)
    if model_type == "vint":
        model.decoder.sa_layer = layer
    elif model_type == "nomad":
        model.vision_encoder.sa_layer = layer
    cmap = reference_class_map(FAKES)
    for mod in model.modules():
        if type(mod) in cmap:
            mod.__class__ = cmap[type(mod)]
    model.eval()
    return model


def model_inputs(model_type, batch=2, seed=7):
    d = pm.MODEL_DEFAULTS[model_type]
    w, h = d["image_size"]
    c = d["context_size"]
    g = torch.Generator().manual_seed(seed)
    obs = torch.randn(batch, 3 * (c + 1), h, w, generator=g)
    goal = torch.randn(batch, 3, h, w, generator=g)
    return obs, goal


def run_export(*args, timeout=300):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP")}
    env["OMP_NUM_THREADS"] = env.get("OMP_NUM_THREADS", "2")
    env["OPENBLAS_NUM_THREADS"] = "1"
    p = subprocess.run(["/usr/bin/python3", EXPORT] + list(args), cwd=WORKDIR, env=env, capture_output=True,
                       text=True, timeout=timeout)
    return p.returncode, p.stdout, p.stderr


def sha256(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def read_meta(path):
    extra = {"uni_nav_policy.json": ""}
    m = torch.jit.load(path, map_location="cpu", _extra_files=extra)
    return m, json.loads(extra["uni_nav_policy.json"])


class Fixture:
    """Checkpoints shared by the tests (built once)."""
    built = False

    @classmethod
    def build(cls):
        if cls.built:
            return
        cls.dir = tempfile.mkdtemp(prefix="ckpt_", dir=WORKDIR)
        cls.models = {}
        cls.paths = {}
        # GNM as released: {'model': module, 'optimizer': <AdamW with state>, 'scheduler': warmup, ...}
        gnm = make_reference_like("gnm", 11)
        opt = torch.optim.AdamW(gnm.parameters(), lr=1e-4)
        for p in gnm.parameters():
            p.grad = torch.zeros_like(p)
        opt.step()
        opt.zero_grad(set_to_none=True)
        warm = FAKES["warmup_scheduler"].GradualWarmupScheduler(
            opt, 1, 4, torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=10))
        cls.paths["gnm"] = os.path.join(cls.dir, "gnm.pth")
        torch.save({"epoch": 3, "model": gnm, "optimizer": opt, "avg_total_test_loss": np.mean([0.5, 0.7]),
                    "scheduler": warm}, cls.paths["gnm"])
        cls.models["gnm"] = gnm
        # ViNT trained on several GPUs: the module wrapped in DataParallel
        vint = make_reference_like("vint", 12)
        opt = torch.optim.AdamW(vint.parameters(), lr=5e-4)
        cls.paths["vint"] = os.path.join(cls.dir, "vint.pth")
        torch.save({"epoch": 7, "model": nn.DataParallel(vint), "optimizer": opt,
                    "avg_total_test_loss": np.float64(1.5), "scheduler": None}, cls.paths["vint"])
        cls.models["vint"] = vint
        # NoMaD as released: a plain state_dict with vision_encoder. / noise_pred_net. / dist_pred_net.
        nomad = make_reference_like("nomad", 13)
        cls.paths["nomad"] = os.path.join(cls.dir, "nomad.pth")
        torch.save(nomad.state_dict(), cls.paths["nomad"])
        cls.models["nomad"] = nomad
        # a fine-tuned GNM as {'state_dict': {'module.' + k: ...}}
        cls.paths["gnm_sd"] = os.path.join(cls.dir, "gnm_sd.pth")
        torch.save({"state_dict": collections.OrderedDict(("module." + k, v) for k, v in gnm.state_dict().items()),
                    "epoch": 1}, cls.paths["gnm_sd"])
        cls.built = True


# ----------------------------------------------------------------------------------------------------------
# (a) checkpoints like the released ones
# ----------------------------------------------------------------------------------------------------------

class A_ReleasedForms(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        Fixture.build()

    def _check(self, model_type, ckpt_key, expect_form, expect_stubs):
        src = Fixture.models[model_type]
        path = Fixture.paths[ckpt_key]
        out = os.path.join(Fixture.dir, f"{ckpt_key}.pt")
        rc, so, se = run_export("--model-type", model_type, "--checkpoint", path, "--out", out)
        self.assertEqual(rc, 0, so + se)
        self.assertIn(expect_form, so)
        for s in expect_stubs:  # the loader really ran without the fake packages
            self.assertIn(s, so)
        self.assertFalse(os.path.exists(out + ".partial"))
        scripted, meta = read_meta(out)
        # weights equal the originals; ignored keys are exactly the reference's unused ones
        src_sd = src.state_dict()
        patterns = pm.IGNORED_KEY_PATTERNS[model_type]
        import re
        ignored = [k for k in src_sd if any(re.fullmatch(p, k) for p in patterns)]
        if model_type != "gnm":
            self.assertEqual(len(ignored), 16)
        self.assertEqual(sorted(meta["ignored_keys"]), sorted(ignored))
        for k in ignored:
            self.assertIn(f"ignored key (unused by the reference): {k}", so)
        exp_sd = scripted.state_dict()
        self.assertEqual(sorted(exp_sd), sorted(k for k in src_sd if k not in ignored))
        for k, v in exp_sd.items():
            self.assertTrue(torch.equal(v, src_sd[k]), k)
        # metadata
        self.assertEqual(meta["format"], "uni_nav_policy")
        self.assertEqual(meta["format_version"], 1)
        self.assertEqual(meta["model_type"], model_type)
        self.assertEqual(meta["source_sha256"], sha256(path))
        self.assertEqual(meta["source"], path)
        self.assertIs(meta["random_init"], False)
        self.assertIsNone(meta["seed"])
        d = pm.MODEL_DEFAULTS[model_type]
        for k in ("image_size", "context_size", "len_traj_pred", "learn_angle", "encoding_size",
                  "per_frame_encoding"):
            self.assertEqual(meta[k], d[k], k)
        self.assertEqual(meta["metric_waypoint_spacing"], 0.25)
        self.assertEqual(meta["frame_spacing_s"], 0.25)
        if model_type == "nomad":
            self.assertEqual(meta["action_stats"], {"min": [-2.5, -4.0], "max": [5.0, 4.0]})
            self.assertEqual(meta["diffusion"]["num_train_timesteps"], 10)
            self.assertEqual(meta["diffusion"]["beta_schedule"], "squaredcos_cap_v2")
        # outputs: the exported entry points == the source module's reference forward
        obs, goal = model_inputs(model_type)
        c = d["context_size"]
        with torch.no_grad():
            frames = [obs[:, 3 * i:3 * i + 3] for i in range(c + 1)]
            if model_type in ("gnm", "vint"):
                ref_d, ref_w = src(obs, goal)
                if model_type == "gnm":
                    o, g = scripted.encode_context(obs), scripted.encode_goal(obs, goal)
                else:
                    o = torch.stack([scripted.encode_frames(f) for f in frames], dim=1)
                    g = scripted.encode_goal(frames[-1], goal)
                    self.assertEqual(tuple(o.shape), (2, c + 1, 512))
                dd, ww = scripted.decode(o, g)
                fd, fw = scripted(obs, goal)
                for a, b in ((ref_d, dd), (ref_w, ww), (ref_d, fd), (ref_w, fw)):
                    self.assertEqual(a.shape, b.shape)
                    self.assertLess((a - b).abs().max().item(), 1e-5)
                self.assertEqual(tuple(ww.shape), (2, d["len_traj_pred"], 4))
                self.assertGreater(ref_w.std(0).max().item(), 1e-4, "outputs must depend on the input")
            else:
                for mask in ([0, 0], [1, 1], [0, 1]):
                    mk = torch.tensor(mask, dtype=torch.long)
                    ref_c = pm.NoMaD.forward(src, "vision_encoder", obs_img=obs, goal_img=goal, input_goal_mask=mk)
                    o = torch.stack([scripted.encode_frames(f) for f in frames], dim=1)
                    cond = scripted.condition(o, scripted.encode_goal(frames[-1], goal), mk)
                    self.assertLess((cond - ref_c).abs().max().item(), 1e-5)
                    self.assertLess((scripted(obs, goal, mk) - ref_c).abs().max().item(), 1e-5)
                    ref_dist = pm.NoMaD.forward(src, "dist_pred_net", obsgoal_cond=ref_c)
                    self.assertLess((scripted.distance(cond) - ref_dist).abs().max().item(), 1e-5)
                sample = torch.randn(2, d["len_traj_pred"], 2, generator=torch.Generator().manual_seed(3))
                for t in (9, 4, 0):
                    ref_e = pm.NoMaD.forward(src, "noise_pred_net", sample=sample, timestep=torch.tensor(t),
                                             global_cond=ref_c)
                    e = scripted.predict_noise(sample, torch.full((2,), t, dtype=torch.long), ref_c)
                    self.assertLess((e - ref_e).abs().max().item(), 1e-5)
                # goal masked: the goal does not matter
                mk = torch.ones(2, dtype=torch.long)
                o = torch.stack([scripted.encode_frames(f) for f in frames], dim=1)
                c1 = scripted.condition(o, scripted.encode_goal(frames[-1], goal), mk)
                c2 = scripted.condition(o, torch.zeros(2, 256), mk)
                self.assertLess((c1 - c2).abs().max().item(), 1e-5)
        return meta

    def test_gnm_pickled_module(self):
        self._check("gnm", "gnm", "dict['model']: pickled module vint_train.models.gnm.gnm.GNM",
                    ["vint_train.models.gnm.gnm.GNM", "torchvision.models.mobilenetv2.InvertedResidual",
                     "warmup_scheduler.GradualWarmupScheduler"])

    def test_vint_dataparallel(self):
        self._check("vint", "vint", "DataParallel 'module.' prefix removed",
                    ["vint_train.models.vint.vint.ViNT", "efficientnet_pytorch.utils.Conv2dStaticSamePadding",
                     "efficientnet_pytorch.utils.GlobalParams"])

    def test_nomad_plain_state_dict(self):
        self._check("nomad", "nomad", "plain state_dict", [])

    def test_gnm_state_dict_form(self):
        self._check("gnm", "gnm_sd", "dict['state_dict'] (DataParallel 'module.' prefix removed)", [])


# ----------------------------------------------------------------------------------------------------------
# (b) strictness and corrupt files
# ----------------------------------------------------------------------------------------------------------

class B_Strictness(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        Fixture.build()
        cls.base = collections.OrderedDict(Fixture.models["gnm"].state_dict())

    def _fails(self, ckpt_path, model_type="gnm", must_name=()):
        out = os.path.join(Fixture.dir, "strict_out.pt")
        rc, so, se = run_export("--model-type", model_type, "--checkpoint", ckpt_path, "--out", out)
        text = so + se
        self.assertEqual(rc, 2, text)
        self.assertNotIn("Traceback", text)
        self.assertIn(os.path.basename(ckpt_path), se)
        for s in must_name:
            self.assertIn(s, text)
        self.assertFalse(os.path.exists(out))
        self.assertFalse(os.path.exists(out + ".partial"))
        return text

    def _save(self, name, sd):
        path = os.path.join(Fixture.dir, name)
        torch.save(sd, path)
        return path

    def test_renamed_key(self):
        sd = collections.OrderedDict(self.base)
        sd["linear_layers.0.weight_renamed"] = sd.pop("linear_layers.0.weight")
        t = self._fails(self._save("renamed.pth", sd),
                        must_name=["MISSING key: linear_layers.0.weight", "UNEXPECTED key: linear_layers.0.weight_renamed"])
        self.assertIn("1 missing", t)

    def test_missing_key(self):
        sd = collections.OrderedDict(self.base)
        del sd["dist_predictor.0.bias"]
        self._fails(self._save("missing.pth", {"model_state_dict": sd}), must_name=["MISSING key: dist_predictor.0.bias"])

    def test_extra_key(self):
        sd = collections.OrderedDict(self.base)
        sd["extra_head.weight"] = torch.zeros(3)
        self._fails(self._save("extra.pth", sd), must_name=["UNEXPECTED key: extra_head.weight"])

    def test_other_models_ignored_key_is_not_ignored(self):
        sd = collections.OrderedDict(self.base)
        sd["obs_encoder._fc.weight"] = torch.zeros(1000, 1280)
        self._fails(self._save("fc_in_gnm.pth", sd), must_name=["UNEXPECTED key: obs_encoder._fc.weight"])

    def test_wrong_shape(self):
        sd = collections.OrderedDict(self.base)
        sd["action_predictor.0.weight"] = torch.zeros(16, 32)
        self._fails(self._save("shape.pth", sd), must_name=["SHAPE MISMATCH: action_predictor.0.weight"])

    def test_wrong_model_type(self):
        self._fails(Fixture.paths["nomad"], model_type="vint", must_name=["does not match the vint architecture"])

    def test_non_finite(self):
        sd = collections.OrderedDict(self.base)
        sd["linear_layers.2.bias"] = torch.full((32,), float("nan"))
        self._fails(self._save("nan.pth", sd), must_name=["non-finite", "linear_layers.2.bias"])

    def test_truncated(self):
        with open(Fixture.paths["gnm"], "rb") as f:
            data = f.read()
        path = os.path.join(Fixture.dir, "truncated.pth")
        with open(path, "wb") as f:
            f.write(data[: len(data) // 2])
        self._fails(path, must_name=["cannot be read"])

    def test_garbage(self):
        path = os.path.join(Fixture.dir, "garbage.pth")
        with open(path, "wb") as f:
            f.write(os.urandom(4096))
        self._fails(path, must_name=["cannot be read"])

    def test_not_a_checkpoint(self):
        self._fails(self._save("list.pth", [1, 2, 3]), must_name=["unrecognised checkpoint content"])

    def test_pickle_cannot_run_code(self):
        marker = os.path.join(Fixture.dir, "code_ran")

        class Evil:
            def __reduce__(self):
                return (os.system, (f"touch {marker}",))

        path = os.path.join(Fixture.dir, "evil.pth")
        torch.save({"state_dict": {"linear_layers.0.weight": Evil()}}, path)
        self._fails(path, must_name=["not a state_dict"])
        self.assertFalse(os.path.exists(marker))

    def test_missing_file(self):
        self._fails(os.path.join(Fixture.dir, "does_not_exist.pth"), must_name=["no such file"])


# ----------------------------------------------------------------------------------------------------------
# (c) OUT.partial
# ----------------------------------------------------------------------------------------------------------

class C_Partial(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        Fixture.build()

    def test_stale_partial_replaced_and_failed_export_keeps_previous(self):
        out = os.path.join(Fixture.dir, "keep.pt")
        with open(out + ".partial", "wb") as f:
            f.write(b"left over by a crashed export")
        rc, so, se = run_export("--model-type", "gnm", "--random-init", "--seed", "5", "--calibrate-bn",
                                "--out", out)
        self.assertEqual(rc, 0, so + se)
        self.assertFalse(os.path.exists(out + ".partial"))
        _, meta = read_meta(out)
        self.assertIs(meta["random_init"], True)
        self.assertEqual(meta["seed"], 5)
        self.assertEqual(meta["source"], "random-init")
        self.assertIsNone(meta["source_sha256"])
        before = sha256(out)
        trunc = os.path.join(Fixture.dir, "trunc2.pth")
        with open(Fixture.paths["gnm"], "rb") as f:
            data = f.read()
        with open(trunc, "wb") as f:
            f.write(data[:1000])
        rc, so, se = run_export("--model-type", "gnm", "--checkpoint", trunc, "--out", out)
        self.assertEqual(rc, 2)
        self.assertEqual(sha256(out), before)
        self.assertFalse(os.path.exists(out + ".partial"))

    def test_random_init_is_deterministic(self):
        a = os.path.join(Fixture.dir, "det_a.pt")
        b = os.path.join(Fixture.dir, "det_b.pt")
        for out in (a, b):
            rc, so, se = run_export("--model-type", "gnm", "--random-init", "--seed", "3", "--out", out)
            self.assertEqual(rc, 0, so + se)
        sa, sb = torch.jit.load(a).state_dict(), torch.jit.load(b).state_dict()
        self.assertTrue(all(torch.equal(sa[k], sb[k]) for k in sa))
        torch.manual_seed(3)
        ref = pm.build_model("gnm").state_dict()
        self.assertTrue(all(torch.equal(sa[k], ref[k]) for k in ref))

    def test_rename_failure_cleans_up(self):
        out = os.path.join(Fixture.dir, "a_directory.pt")
        os.makedirs(os.path.join(out, "inside"), exist_ok=True)
        rc, so, se = run_export("--model-type", "gnm", "--random-init", "--seed", "1", "--no-verify", "--out", out)
        self.assertEqual(rc, 2, so + se)
        self.assertNotIn("Traceback", so + se)
        self.assertIn("cannot write", se)
        self.assertTrue(os.path.isdir(os.path.join(out, "inside")))
        self.assertFalse(os.path.exists(out + ".partial"))

    def test_never_a_half_file_under_the_final_name(self):
        out = os.path.join(Fixture.dir, "killed.pt")
        env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
        p = subprocess.Popen(["/usr/bin/python3", EXPORT, "--model-type", "gnm", "--random-init", "--seed", "2",
                              "--no-verify", "--out", out], cwd=WORKDIR, env=env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.time() + 120
        try:
            while time.time() < deadline and p.poll() is None and not os.path.exists(out + ".partial"):
                time.sleep(0.002)
            if p.poll() is None:
                p.send_signal(signal.SIGKILL)
        finally:
            p.wait()
        if os.path.exists(out):  # the rename happened before the kill: then the file must be whole
            read_meta(out)
        else:
            self.assertFalse(os.path.exists(out))


def main():
    global WORKDIR, FAKES
    if len(sys.argv) < 2:
        print("usage: check_export.py <workdir> [unittest args]", file=sys.stderr)
        return 2
    base = os.path.abspath(sys.argv[1])
    os.makedirs(base, exist_ok=True)
    WORKDIR = tempfile.mkdtemp(prefix="policy_export_", dir=base)
    FAKES = install_fakes(os.path.join(WORKDIR, "fake_reference_packages"))
    t0 = time.time()
    prog = unittest.main(argv=[sys.argv[0]] + sys.argv[2:], exit=False, verbosity=2)
    ok = prog.result.wasSuccessful()
    print(f"check_export: {'PASS' if ok else 'FAIL'} in {time.time() - t0:.1f} s (workdir {WORKDIR})")
    if ok:
        shutil.rmtree(WORKDIR, ignore_errors=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
