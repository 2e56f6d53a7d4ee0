#!/usr/bin/python3
"""Fine-tune or train GNM / ViNT / NoMaD on model-ready folders (docs/training.md).

  train_policy.py --model-type {gnm,vint,nomad} --data ROOT/<dataset> [--data ...]
                  (--checkpoint PATH | --random-init | --resume) --out RUN_DIR [options]

The defaults are the paper's recipe (AdamW, lr 5e-4, cosine schedule with 4 warm-up epochs, batch 128, 20 epochs)
and the reference configs' loss weights, goal and action ranges.  The checkpoints it writes are in the released
formats, so `export_policy.py` turns them into policy_node model files unchanged (the command is printed at the end
and stored in RUN_DIR/train_config.json).  The logic is scripts/uni_training/ (importable); this is its CLI.

Exit status: 0 done (or stopped by --stop-after); 2 bad options, unreadable data or checkpoint; 1 anything else;
130 interrupted (the last completed epoch is in RUN_DIR/resume.pth: continue with --resume).
"""

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from uni_training.trainer import TrainError, TrainOptions, Trainer  # noqa: E402


class _Parser(argparse.ArgumentParser):
    """argparse with the project's exit status for a usage error: 64 (README, "Conventions"), not argparse's 2."""

    def error(self, message):
        self.print_usage(sys.stderr)
        self.exit(64, "%s: error: %s\n" % (self.prog, message))


def parse_args(argv):
    ap = _Parser(
        prog="train_policy.py",
        description="Fine-tune a released GNM / ViNT / NoMaD checkpoint, or train one from random initialisation, "
                    "on model-ready folders (ROOT/<dataset>/<traj>/{0..N-1}.jpg + traj_data.pkl, "
                    "ROOT/data_splits/<dataset>/{train,test}/traj_names.txt, ROOT/data_config.yaml).",
        epilog="Exit status: 0 done; 64 usage; 2 bad options, data or checkpoint; 1 unexpected error; 130 interrupted "
               "(continue with --resume).  Outputs in RUN_DIR: latest.pth (GNM/ViNT; NoMaD: ema_latest.pth) for "
               "export_policy.py, resume.pth, losses.csv, losses.png, train_config.json.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    g = ap.add_argument_group("what to train")
    g.add_argument("--model-type", required=True, choices=["gnm", "vint", "nomad"])
    src = g.add_mutually_exclusive_group()
    src.add_argument("--checkpoint", metavar="PATH", help="start from this checkpoint (gnm.pth / vint.pth / "
                     "nomad.pth or one of ours; read with export_policy.py's loader, keys matched strictly)")
    src.add_argument("--random-init", action="store_true", help="start from PyTorch's default initialisation "
                     "under torch.manual_seed(--seed)")
    g.add_argument("--resume", action="store_true", help="continue the run in --out from its resume.pth (the "
                   "options must be those of the interrupted run)")
    g.add_argument("--out", required=True, metavar="RUN_DIR", help="run folder (created)")
    d = ap.add_argument_group("data")
    d.add_argument("--data", action="append", required=True, metavar="ROOT/DATASET",
                   help="a dataset folder (repeat for several; their samples are pooled)")
    d.add_argument("--splits-root", metavar="DIR", help="split folders DIR/<dataset>/{train,test}/traj_names.txt "
                   "(default: ROOT/data_splits)")
    d.add_argument("--data-config", metavar="YAML", help="data_config.yaml (default: ROOT/data_config.yaml, "
                   "else ROOT/<dataset>/data_config.yaml)")
    d.add_argument("--metric-waypoint-spacing", type=float, metavar="M",
                   help="metres per 4 Hz step, overriding data_config.yaml")
    d.add_argument("--train-split", default="train")
    d.add_argument("--test-split", default="test", help="test losses per epoch on this split (if it exists)")
    d.add_argument("--waypoint-spacing", type=int, default=1, metavar="FRAMES",
                   help="frames between context frames and between waypoints")
    d.add_argument("--max-dist-cat", type=int, default=20, help="largest goal offset (steps); the distance label "
                   "of negatives")
    d.add_argument("--min-action-distance", type=int, help="actions are learned for goals strictly between the "
                   "min and max action distance (defaults: GNM 2..10, ViNT 0..10, NoMaD 3..20)")
    d.add_argument("--max-action-distance", type=int)
    d.add_argument("--end-slack", type=int, default=0, help="frames left out at the end of each trajectory")
    d.add_argument("--context-size", type=int, help="only for a non-reference architecture (GNM/ViNT 5, NoMaD 3)")
    d.add_argument("--len-traj-pred", type=int, help="only for a non-reference architecture (GNM/ViNT 5, NoMaD 8)")
    d.add_argument("--drop-windows", choices=["none", "stationary", "random"], default="none",
                   help="the paper's ablation: remove the near-stationary training windows (2-D path over the next "
                        "5 steps < 0.25 m), or as many random ones")
    d.add_argument("--drop-seed", type=int, default=0, help="seed of --drop-windows random")
    d.add_argument("--max-train-samples", type=int, metavar="N", help="at most N training samples per epoch "
                   "(a random subset each epoch)")
    d.add_argument("--no-center-crop", dest="center_crop", action="store_false",
                   help="skip the reference's 4:3 centre crop")
    d.add_argument("--cache-dir", metavar="DIR", help="decoded-frame cache (default RUN_DIR/cache; shareable "
                   "between runs: entries are keyed on the image size, crop and the files)")
    d.add_argument("--no-cache", action="store_true", help="keep decoded frames in memory only")
    t = ap.add_argument_group("optimisation")
    t.add_argument("--epochs", type=int, default=20)
    t.add_argument("--batch-size", type=int, default=128)
    t.add_argument("--eval-batch-size", type=int, help="default: --batch-size")
    t.add_argument("--lr", type=float, default=5e-4)
    t.add_argument("--weight-decay", type=float, default=0.01, help="AdamW's")
    t.add_argument("--warmup-epochs", type=int, default=4, help="the reference's linear warm-up (epoch 0 runs at "
                   "lr 0, epoch W at lr); 0: cosine from the first epoch")
    t.add_argument("--alpha", type=float, help="loss weight (GNM/ViNT: alpha*1e-2*dist + (1-alpha)*action, default "
                   "0.5; NoMaD: alpha*dist + (1-alpha)*diffusion, default 1e-4)")
    t.add_argument("--goal-mask-prob", type=float, default=0.5, help="NoMaD: probability of masking the goal")
    t.add_argument("--nomad-dist-loss", choices=["reference", "masked"], default="reference",
                   help="NoMaD distance loss: the reference's (goal-masked samples included), or averaged over the "
                        "samples whose goal is not masked")
    t.add_argument("--ema-power", type=float, default=0.75, help="NoMaD: EMA warm-up power")
    t.add_argument("--eval-fraction", type=float, default=1.0, help="share of the test batches evaluated per epoch")
    t.add_argument("--seed", type=int, default=0)
    r = ap.add_argument_group("running")
    r.add_argument("--threads", type=int, help="torch intra-op threads (default: torch's)")
    r.add_argument("--workers", type=int, default=0, help="batch-building worker processes")
    r.add_argument("--device", default="auto", help="auto (CUDA when this torch has it), cpu, cuda, cuda:N")
    r.add_argument("--stop-after", type=int, metavar="N", help="stop after N epochs of this invocation "
                   "(continue later with --resume)")
    r.add_argument("--save-every-epoch", action="store_true", help="also keep <epoch>.pth (NoMaD: ema_<epoch>.pth)")
    r.add_argument("--quiet", action="store_true", help="no progress bars")
    args = ap.parse_args(argv)
    if not (args.checkpoint or args.random_init or args.resume):
        ap.error("one of --checkpoint PATH, --random-init or --resume is required")
    return args


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    kw = {k: v for k, v in vars(args).items()}
    try:
        opts = TrainOptions(**kw)
        return Trainer(opts, log=lambda m: print(m, flush=True)).run()
    except TrainError as e:
        print(f"train_policy.py: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("train_policy.py: interrupted; continue with --resume (the last completed epoch is kept)",
              file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
