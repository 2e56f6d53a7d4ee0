#!/usr/bin/python3
"""Export a GNM / ViNT / NoMaD policy to the TorchScript file the uni_nav C++ policy library reads.

  export_policy.py --model-type {gnm,vint,nomad} (--checkpoint PATH | --random-init --seed N) --out FILE.pt
                   [--metric-waypoint-spacing 0.25] [--context-size C] [--len-traj-pred L]
                   [--calibrate-bn] [--no-verify]

The contract (entry points, metadata) is docs/policy-export.md.  Checkpoints are read without vint_train,
efficientnet_pytorch, torchvision, diffusers or warmup_scheduler: a restricted unpickler resolves only what
tensors need (tensor/storage rebuild functions, torch.Size/dtype/device, OrderedDict, a few builtins) and
replaces every other class or function named in the pickle by an inert stub; the weights are then collected
from the stubs' ``_parameters`` / ``_buffers`` / ``_modules`` the way ``state_dict()`` does.  Nothing the pickle
names is executed besides those (a checkpoint cannot run code through this loader).

Accepted forms: {'model': <pickled module, possibly DataParallel>, ...} (gnm.pth, vint.pth),
{'state_dict': ...}, a plain state_dict (nomad.pth), a pickled module, a TorchScript file; ``module.``
prefixes are removed.  Key matching is strict: every missing and every unexpected key is printed and the
export fails unless the key is one the reference never uses (EfficientNet ``*._fc.*``, ViNT/NoMaD
``*sa_layer.*``), which are listed as ignored.

The file is written to FILE.pt.partial, loaded back and checked, then renamed to FILE.pt, so FILE.pt is
either absent, the previous file, or complete.

Exit status: 0 written; 2 bad arguments, missing/corrupt checkpoint, key or shape mismatch, write failure;
3 the exported entry points disagree with the reference forward (internal error); 1 anything unexpected.
"""

import _compat_pickle
import argparse
import collections
import hashlib
import json
import os
import pickle
import re
import sys
import types
import warnings

HERE = os.path.dirname(os.path.abspath(__file__))
EXTRA_FILE = "uni_nav_policy.json"
FRAME_SPACING_S = 0.25


class ExportError(Exception):
    def __init__(self, message, code=2):
        super().__init__(message)
        self.code = code


# ------------------------------------------------------------------------------------------------------
# Restricted, stubbing unpickler
# ------------------------------------------------------------------------------------------------------

class _Stub:
    """Stand-in for a class or function the loader does not resolve.  Records constructor arguments and
    pickled state; never runs anything."""

    _stub_qualname = "?"

    def __new__(cls, *args, **kwargs):
        self = object.__new__(cls)
        self.__dict__["_stub_args"] = args
        return self

    def __init__(self, *args, **kwargs):
        pass

    def __setstate__(self, state):
        if isinstance(state, tuple) and len(state) == 2 and (state[0] is None or isinstance(state[0], dict)):
            d, slots = state
            if d:
                self.__dict__.update(d)
            if isinstance(slots, dict):
                self.__dict__.update(slots)
        elif isinstance(state, dict):
            self.__dict__.update(state)
        else:
            self.__dict__["_stub_state"] = state

    def append(self, item):
        self.__dict__.setdefault("_stub_items", []).append(item)

    def extend(self, items):
        for item in items:
            self.append(item)

    def __setitem__(self, key, value):
        self.__dict__.setdefault("_stub_map", {})[key] = value

    def __repr__(self):
        return f"<stub {self._stub_qualname}>"


_STUBS = {}
_STUBBED_NAMES = set()

_SAFE_BUILTINS = {"set", "frozenset", "list", "dict", "tuple", "slice", "range", "complex", "bytearray",
                  "bytes", "str", "int", "float", "bool", "object"}
_SAFE_GLOBALS = {("collections", "OrderedDict"), ("copyreg", "_reconstructor"), ("_codecs", "encode"),
                 ("torch._tensor", "_rebuild_from_type"), ("torch._tensor", "_rebuild_from_type_v2"),
                 ("torch.storage", "_load_from_bytes"), ("torch.serialization", "_get_layout"),
                 ("torch", "Size"), ("torch", "device"), ("torch.nn.parameter", "Parameter"),
                 ("torch", "Tensor"), ("torch._tensor", "Tensor")}


def _stub(module, name):
    key = (module, name)
    if key not in _STUBS:
        qual = f"{module}.{name}"
        cls = type(name.split(".")[-1], (_Stub,), {"__module__": "uni_nav_stub." + module,
                                                     "_stub_qualname": qual})
        _STUBS[key] = cls
    _STUBBED_NAMES.add(f"{module}.{name}")
    return _STUBS[key]


class CheckpointUnpickler(pickle.Unpickler):
    def find_class(self, module, name):
        import torch
        # protocol < 3 pickles (torch.save's default is 2) carry Python 2 names (__builtin__, copy_reg)
        if (module, name) in _compat_pickle.NAME_MAPPING:
            module, name = _compat_pickle.NAME_MAPPING[(module, name)]
        elif module in _compat_pickle.IMPORT_MAPPING:
            module = _compat_pickle.IMPORT_MAPPING[module]
        allowed = False
        if module == "builtins":
            allowed = name in _SAFE_BUILTINS
        elif (module, name) in _SAFE_GLOBALS:
            allowed = True
        elif module == "torch._utils" and name.startswith("_rebuild"):
            allowed = True
        elif (module == "torch" or module.startswith("torch.")) and "Storage" in name:
            allowed = True
        if allowed:
            try:
                return super().find_class(module, name)
            except (ImportError, AttributeError):
                return _stub(module, name)
        if module == "torch":
            # dtypes, layouts, memory formats are pickled as globals of the torch module
            try:
                obj = super().find_class(module, name)
            except (ImportError, AttributeError):
                return _stub(module, name)
            if isinstance(obj, (torch.dtype, torch.layout, torch.memory_format)):
                return obj
        return _stub(module, name)


def _pickle_load(f, **kwargs):
    return CheckpointUnpickler(f, **kwargs).load()


checkpoint_pickle = types.ModuleType("uni_nav_checkpoint_pickle")
checkpoint_pickle.Unpickler = CheckpointUnpickler
checkpoint_pickle.load = _pickle_load
checkpoint_pickle.loads = lambda data, **kw: CheckpointUnpickler(__import__("io").BytesIO(data), **kw).load()
checkpoint_pickle.UnpicklingError = pickle.UnpicklingError
checkpoint_pickle.HIGHEST_PROTOCOL = pickle.HIGHEST_PROTOCOL
checkpoint_pickle.DEFAULT_PROTOCOL = pickle.DEFAULT_PROTOCOL


def _is_module_like(obj):
    d = getattr(obj, "__dict__", None)
    return isinstance(d, dict) and ("_modules" in d or "_parameters" in d)


def _walk_module(obj, prefix, out, depth=0):
    import torch
    if depth > 200:
        raise ExportError(f"module nesting deeper than 200 at {prefix!r}")
    d = vars(obj)
    non_persistent = d.get("_non_persistent_buffers_set") or set()
    for group in ("_parameters", "_buffers"):
        entries = d.get(group) or {}
        if not hasattr(entries, "items"):
            raise ExportError(f"{prefix or '<root>'}: {group} is not a mapping")
        for name, t in entries.items():
            if t is None or (group == "_buffers" and name in non_persistent):
                continue
            if not isinstance(t, torch.Tensor):
                raise ExportError(f"{prefix}{name} is a {type(t).__name__}, not a tensor")
            out[prefix + name] = t
    children = d.get("_modules") or {}
    for name, child in children.items():
        if child is None:
            continue
        if not _is_module_like(child):
            raise ExportError(f"{prefix}{name} is a {type(child).__name__}, not a module")
        _walk_module(child, prefix + name + ".", out, depth + 1)


def extract_state_dict(obj):
    """-> (OrderedDict name -> tensor, description of the form found)."""
    import torch
    if isinstance(obj, torch.jit.ScriptModule):
        return collections.OrderedDict(obj.state_dict()), "TorchScript module"
    form = None
    inner = obj
    if isinstance(obj, dict):
        for key in ("model", "state_dict", "model_state_dict"):
            if key in obj:
                inner, form = obj[key], f"dict[{key!r}]"
                break
        else:
            inner, form = obj, "plain state_dict"
    if _is_module_like(inner):
        out = collections.OrderedDict()
        _walk_module(inner, "", out)
        what = getattr(type(inner), "_stub_qualname", None) or f"{type(inner).__module__}.{type(inner).__name__}"
        form = f"{form + ': ' if form else ''}pickled module {what}"
    elif isinstance(inner, dict):
        bad = [k for k, v in inner.items() if not isinstance(v, torch.Tensor)]
        if bad or not inner:
            raise ExportError(f"{form or 'object'} is not a state_dict "
                              f"({'empty' if not inner else 'non-tensor entries: ' + ', '.join(map(str, bad[:5]))})")
        out = collections.OrderedDict((str(k), v) for k, v in inner.items())
        form = form or "state_dict"
    else:
        raise ExportError(f"unrecognised checkpoint content: {type(inner).__name__}"
                          f"{' in ' + form if form else ''} (expected a module, a state_dict, or a dict "
                          f"with 'model' / 'state_dict')")
    while out and all(k.startswith("module.") for k in out):
        out = collections.OrderedDict((k[len("module."):], v) for k, v in out.items())
        form += " (DataParallel 'module.' prefix removed)"
    return out, form


def sha256_of(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def load_checkpoint(path):
    import torch
    if not os.path.exists(path):
        raise ExportError(f"checkpoint {path}: no such file")
    if not os.path.isfile(path):
        raise ExportError(f"checkpoint {path}: not a regular file")
    _STUBBED_NAMES.clear()
    try:
        # torch 1.13's torch.load replaces a pickle_module argument by the stdlib pickle unless weights_only
        # (it does `pickle_module = pickle`): pass ours and also stand it in for that module global.
        saved_pickle = getattr(torch.serialization, "pickle", None)
        try:
            torch.serialization.pickle = checkpoint_pickle
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                obj = torch.load(path, map_location="cpu", pickle_module=checkpoint_pickle)
        finally:
            if saved_pickle is not None:
                torch.serialization.pickle = saved_pickle
    except ExportError:
        raise
    except MemoryError:
        raise ExportError(f"checkpoint {path}: out of memory while reading it (corrupt?)")
    except Exception as e:  # noqa: BLE001 - any failure to parse is a corrupt checkpoint for the user
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise ExportError(f"checkpoint {path}: cannot be read (truncated or corrupt?): "
                          f"{type(e).__name__}: {msg[:300]}")
    try:
        sd, form = extract_state_dict(obj)
    except ExportError as e:
        raise ExportError(f"checkpoint {path}: {e}")
    except Exception as e:  # noqa: BLE001 - malformed content
        raise ExportError(f"checkpoint {path}: unexpected content ({type(e).__name__}: {str(e)[:300]})")
    return sd, form, sorted(_STUBBED_NAMES)


# ------------------------------------------------------------------------------------------------------
# Export
# ------------------------------------------------------------------------------------------------------

def match_keys(model_type, model_sd, ckpt_sd, source):
    """Strict comparison; returns the list of ignored keys or raises ExportError."""
    import policy_models as pm
    patterns = [re.compile(p) for p in pm.IGNORED_KEY_PATTERNS[model_type]]
    expected = set(model_sd)
    got = set(ckpt_sd)
    missing = [k for k in model_sd if k not in got]
    unexpected = [k for k in ckpt_sd if k not in expected]
    ignored = [k for k in unexpected if any(p.fullmatch(k) for p in patterns)]
    unexpected = [k for k in unexpected if k not in ignored]
    shape_bad = [(k, tuple(ckpt_sd[k].shape), tuple(model_sd[k].shape))
                 for k in model_sd if k in got and tuple(ckpt_sd[k].shape) != tuple(model_sd[k].shape)]
    for k in ignored:
        print(f"  ignored key (unused by the reference): {k} {tuple(ckpt_sd[k].shape)}")
    for k in missing:
        print(f"  MISSING key: {k} {tuple(model_sd[k].shape)}", file=sys.stderr)
    for k in unexpected:
        print(f"  UNEXPECTED key: {k} {tuple(ckpt_sd[k].shape)}", file=sys.stderr)
    for k, a, b in shape_bad:
        print(f"  SHAPE MISMATCH: {k}: checkpoint {a}, {model_type} expects {b}", file=sys.stderr)
    if missing or unexpected or shape_bad:
        parts = []
        if missing:
            parts.append(f"{len(missing)} missing (first: {missing[0]})")
        if unexpected:
            parts.append(f"{len(unexpected)} unexpected (first: {unexpected[0]})")
        if shape_bad:
            parts.append(f"{len(shape_bad)} with the wrong shape (first: {shape_bad[0][0]})")
        raise ExportError(f"checkpoint {source} does not match the {model_type} architecture: "
                          + "; ".join(parts))
    bad_dtype = [k for k in model_sd if ckpt_sd[k].is_floating_point() != model_sd[k].is_floating_point()]
    if bad_dtype:
        raise ExportError(f"checkpoint {source}: {bad_dtype[0]} has dtype {ckpt_sd[bad_dtype[0]].dtype}, "
                          f"expected {model_sd[bad_dtype[0]].dtype}")
    import torch
    nonfinite = [k for k in model_sd if ckpt_sd[k].is_floating_point() and not torch.isfinite(ckpt_sd[k]).all()]
    if nonfinite:
        raise ExportError(f"checkpoint {source}: non-finite values in {nonfinite[0]}"
                          f"{' and %d more' % (len(nonfinite) - 1) if len(nonfinite) > 1 else ''} (corrupt?)")
    return ignored


def verify(model_type, eager, scripted, context_size, len_traj_pred):
    """Split entry points of the scripted module vs the eager reference forward, random inputs, batch 2."""
    import torch
    import policy_models as pm
    d = pm.MODEL_DEFAULTS[model_type]
    w, h = d["image_size"]
    c = context_size
    g = torch.Generator().manual_seed(1234)
    obs = torch.randn(2, 3 * (c + 1), h, w, generator=g)
    goal = torch.randn(2, 3, h, w, generator=g)
    errs = []
    with torch.no_grad():
        if model_type in ("gnm", "vint"):
            ref = eager(obs, goal)
            if model_type == "gnm":
                o = scripted.encode_context(obs)
                gl = scripted.encode_goal(obs, goal)
            else:
                o = torch.stack([scripted.encode_frames(obs[:, 3 * i:3 * i + 3]) for i in range(c + 1)], dim=1)
                gl = scripted.encode_goal(obs[:, 3 * c:], goal)
            out = scripted.decode(o, gl)
            fwd = scripted(obs, goal)
            pairs = list(zip(ref, out)) + list(zip(ref, fwd))
        else:
            mask = torch.tensor([0, 1], dtype=torch.long)
            ref_c = eager.vision_encoder(obs, goal, mask)
            ref_d = eager.dist_pred_net(ref_c)
            sample = torch.randn(2, len_traj_pred, 2, generator=g)
            t = torch.tensor([9, 0], dtype=torch.long)
            ref_e = eager.noise_pred_net(sample, t, ref_c)
            o = torch.stack([scripted.encode_frames(obs[:, 3 * i:3 * i + 3]) for i in range(c + 1)], dim=1)
            cond = scripted.condition(o, scripted.encode_goal(obs[:, 3 * c:], goal), mask)
            pairs = [(ref_c, cond), (ref_c, scripted(obs, goal, mask)), (ref_d, scripted.distance(cond)),
                     (ref_e, scripted.predict_noise(sample, t, ref_c))]
            # The sampling loop's fast path: the conditioning of each timestep precomputed, one sample at a time.
            for i in range(2):
                film = scripted.diffusion_film(t, ref_c[i:i + 1])
                for k in range(2):
                    pairs.append((eager.noise_pred_net(sample[i:i + 1], t[k:k + 1], ref_c[i:i + 1]),
                                  scripted.predict_noise_film(sample[i:i + 1], film[k])))
        for a, b in pairs:
            scale = max(1.0, a.abs().max().item())
            errs.append((a - b).abs().max().item() / scale)
    return max(errs)


def build_metadata(args, model_type, c, n, source, source_sha, ignored, nparams):
    import torch
    import policy_models as pm
    d = pm.MODEL_DEFAULTS[model_type]
    meta = collections.OrderedDict()
    meta["format"] = "uni_nav_policy"
    meta["format_version"] = 1
    meta["model_type"] = model_type
    meta["image_size"] = list(d["image_size"])
    meta["context_size"] = c
    meta["len_traj_pred"] = n
    meta["learn_angle"] = d["learn_angle"]
    meta["encoding_size"] = d["encoding_size"]
    meta["per_frame_encoding"] = d["per_frame_encoding"]
    if model_type == "nomad":
        meta["action_stats"] = {"min": list(pm.NOMAD_ACTION_STATS["min"]), "max": list(pm.NOMAD_ACTION_STATS["max"])}
        meta["diffusion"] = dict(pm.NOMAD_DIFFUSION)
    meta["metric_waypoint_spacing"] = args.metric_waypoint_spacing
    meta["frame_spacing_s"] = FRAME_SPACING_S
    meta["random_init"] = bool(args.random_init)
    meta["seed"] = args.seed if args.random_init else None
    meta["source"] = source
    meta["source_sha256"] = source_sha
    meta["ignored_keys"] = ignored
    meta["torch_version"] = torch.__version__
    meta["exported_by"] = "uni_nav export_policy.py"
    # additions beyond the contract (informative)
    meta["entry_points"] = list(pm.ENTRY_POINTS[model_type])
    meta["parameter_count"] = nparams
    if args.random_init:
        meta["bn_calibrated"] = bool(args.calibrate_bn)
    return meta


def export(args):
    import torch
    sys.path.insert(0, HERE)
    import policy_models as pm

    model_type = args.model_type
    d = pm.MODEL_DEFAULTS[model_type]
    c = d["context_size"] if args.context_size is None else args.context_size
    n = d["len_traj_pred"] if args.len_traj_pred is None else args.len_traj_pred
    if c < 0:
        raise ExportError("--context-size must be >= 0")
    if n < 1 or (model_type == "nomad" and n % 4 != 0):
        raise ExportError("--len-traj-pred must be >= 1 (NoMaD: a multiple of 4, the U-Net halves it twice)")
    if not (args.metric_waypoint_spacing > 0):
        raise ExportError("--metric-waypoint-spacing must be > 0")
    out = args.out
    out_dir = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(out_dir):
        raise ExportError(f"output directory {out_dir} does not exist")

    print(f"[export] model type {model_type}: image {d['image_size'][0]}x{d['image_size'][1]}, context {c}, "
          f"len_traj_pred {n}")
    source, source_sha, ckpt_sd, form = "random-init", None, None, None
    if args.checkpoint:
        source = args.checkpoint
        print(f"[export] reading checkpoint {source}")
        source_sha = sha256_of(source) if os.path.isfile(source) else None
        ckpt_sd, form, stubbed = load_checkpoint(source)
        print(f"[export]   form: {form}; {len(ckpt_sd)} tensors; sha256 {source_sha}")
        if stubbed:
            print(f"[export]   classes stubbed while unpickling ({len(stubbed)}): {', '.join(stubbed)}")

    torch.manual_seed(args.seed if args.random_init else 0)
    policy = pm.build_model(model_type, c, n, policy=True)
    model_sd = policy.state_dict()
    ignored = []
    if ckpt_sd is not None:
        ignored = match_keys(model_type, model_sd, ckpt_sd, source)
        policy.load_state_dict(collections.OrderedDict((k, ckpt_sd[k]) for k in model_sd), strict=True)
        print(f"[export]   loaded {len(model_sd)} keys strictly; ignored {len(ignored)} unused key(s)")
    else:
        print(f"[export] random initialisation (PyTorch defaults) with torch.manual_seed({args.seed})")
        if args.calibrate_bn:
            nbn = pm.calibrate_batchnorm(policy, model_type, args.seed)
            print(f"[export]   BatchNorm running statistics calibrated on N(0,1) inputs: {nbn} layers")
    policy.eval()
    for p in policy.parameters():
        p.requires_grad_(False)
    nparams = pm.count_parameters(policy)
    print(f"[export] parameters: {nparams} ({nparams / 1e6:.2f} M; the reference checkpoint also carries "
          f"{pm.unused_reference_parameter_count(model_type)} unused ones: "
          f"{(nparams + pm.unused_reference_parameter_count(model_type)) / 1e6:.2f} M in all)")

    print("[export] scripting (torch.jit.script) ...")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scripted = torch.jit.script(policy)
    if args.verify:
        err = verify(model_type, policy, scripted, c, n)
        print(f"[export] check: entry points vs reference forward, max scaled error {err:.3g}")
        if not err < 1e-4:
            raise ExportError(f"exported entry points disagree with the reference forward (error {err:.3g})", 3)

    meta = build_metadata(args, model_type, c, n, source, source_sha, ignored, nparams)
    meta_json = json.dumps(meta, indent=2)
    partial = out + ".partial"
    try:
        if os.path.lexists(partial):
            os.remove(partial)
        torch.jit.save(scripted, partial, _extra_files={EXTRA_FILE: meta_json})
        with open(partial, "rb+") as f:
            os.fsync(f.fileno())
        # read back what was written: metadata, entry points, weights
        extra = {EXTRA_FILE: ""}
        back = torch.jit.load(partial, map_location="cpu", _extra_files=extra)
        if json.loads(extra[EXTRA_FILE]) != json.loads(meta_json):
            raise ExportError(f"{partial}: metadata did not read back", 3)
        for name in pm.ENTRY_POINTS[model_type]:
            if not hasattr(back, name):
                raise ExportError(f"{partial}: entry point {name} missing after reload", 3)
        back_sd = back.state_dict()
        for k, v in policy.state_dict().items():
            if k not in back_sd or not torch.equal(back_sd[k], v):
                raise ExportError(f"{partial}: weight {k} did not read back", 3)
        os.replace(partial, out)
    except BaseException as e:
        try:
            if os.path.lexists(partial):
                os.remove(partial)
        except OSError:
            pass
        if isinstance(e, ExportError):
            raise
        if isinstance(e, OSError):
            raise ExportError(f"cannot write {out}: {e.strerror or e}")
        raise
    try:
        fd = os.open(out_dir, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError:
        pass
    size = os.path.getsize(out)
    print(f"[export] wrote {out} ({size / 1e6:.1f} MB): {model_type}, {nparams} parameters, "
          f"{len(model_sd)} tensors, entry points {', '.join(pm.ENTRY_POINTS[model_type])}")
    return 0


def parse_args(argv):
    ap = argparse.ArgumentParser(
        prog="export_policy.py",
        description="Export a GNM / ViNT / NoMaD checkpoint (or a random initialisation) to the TorchScript "
                    "policy file of the uni_nav C++ policy library (docs/policy-export.md).",
        epilog="Exit status: 0 written; 2 bad arguments, missing/corrupt checkpoint, key/shape mismatch or "
               "write failure; 3 internal verification failure; 1 unexpected error.  The output appears "
               "under its final name only when complete (written as OUT.partial, then renamed).")
    ap.add_argument("--model-type", required=True, choices=["gnm", "vint", "nomad"])
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--checkpoint", metavar="PATH",
                     help="gnm.pth / vint.pth ({'model': module}), nomad.pth (state_dict), or a fine-tuned "
                          "checkpoint in any of these forms")
    src.add_argument("--random-init", action="store_true",
                     help="PyTorch's default initialisation under torch.manual_seed(--seed) (tests, demos)")
    ap.add_argument("--seed", type=int, default=None, help="seed for --random-init (required with it)")
    ap.add_argument("--calibrate-bn", action="store_true",
                    help="with --random-init: set the BatchNorm running statistics from seeded N(0,1) inputs "
                         "(GNM/ViNT; otherwise their outputs do not depend on the input at all)")
    ap.add_argument("--out", required=True, metavar="FILE.pt", help="output TorchScript file")
    ap.add_argument("--metric-waypoint-spacing", type=float, default=0.25, metavar="M",
                    help="metres per normalised waypoint unit, recorded in the metadata (default 0.25)")
    ap.add_argument("--context-size", type=int, default=None, metavar="C",
                    help="only if the checkpoint differs from the reference (GNM/ViNT 5, NoMaD 3)")
    ap.add_argument("--len-traj-pred", type=int, default=None, metavar="L",
                    help="only if the checkpoint differs from the reference (GNM/ViNT 5, NoMaD 8)")
    ap.add_argument("--no-verify", dest="verify", action="store_false",
                    help="skip the check of the scripted entry points against the reference forward")
    args = ap.parse_args(argv)
    if args.random_init and args.seed is None:
        ap.error("--random-init needs --seed N")
    if args.seed is not None and not args.random_init:
        ap.error("--seed only goes with --random-init")
    if args.calibrate_bn and not args.random_init:
        ap.error("--calibrate-bn only goes with --random-init")
    return args


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        return export(args)
    except ExportError as e:
        print(f"export_policy.py: error: {e}", file=sys.stderr)
        return e.code
    except KeyboardInterrupt:
        print("export_policy.py: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
