"""uni_training: fine-tuning and training of GNM / ViNT / NoMaD on model-ready folders (docs/training.md).

  data        the folder format (visualnav-transformer's layout), the reference dataset's sampling, the image cache
  objectives  the reference losses (GNM/ViNT action + distance, NoMaD noise prediction + distance), NoMaD's action
              normalisation and forward diffusion, the EMA of the weights, the learning-rate schedule
  trainer     the training loop: options, checkpoints in the released formats, resume, CSV/PNG of the losses
  progress    a dependency-free progress bar and the loss plot (Pillow)

Needs Debian's python3-torch, python3-numpy and python3-pil only (python3-yaml is used when present).  The model
definitions are scripts/policy_models.py, the checkpoint reader scripts/export_policy.py.
"""
