"""The reference training objectives, NoMaD's action normalisation and forward diffusion, the EMA and the schedule.

Facts from visualnav-transformer (train/vint_train/training/train_utils.py, train_eval_loop.py, train.py, the
configs) and the packages it uses (diffusers 0.11.1 DDPMScheduler.add_noise and EMAModel, warmup_scheduler 0.3
GradualWarmupScheduler); written for this project.

GNM / ViNT (_compute_losses):
  dist_loss   = mean((dist_pred - distance)^2)                        over the whole batch (negatives included)
  action_loss = action_reduce((action_pred - action_label)^2)         masked per sample
  total       = alpha * 1e-2 * dist_loss + (1 - alpha) * action_loss   (alpha 0.5)
  action_reduce(u) = mean_b(mean_rest(u)_b * mask_b) / (mean_b(mask_b) + 1e-2)

NoMaD (train_nomad):
  goal_mask_b ~ Bernoulli(goal_mask_prob = 0.5); cond = vision_encoder(obs, goal, goal_mask)
  naction = normalise(deltas of the action labels, with a zero first waypoint) to [-1, 1] with action_stats
  noise ~ N(0, 1); t ~ U{0..T-1}; noisy = sqrt(abar_t) naction + sqrt(1 - abar_t) noise
  diffusion_loss = action_reduce((noise_pred_net(noisy, t, cond) - noise)^2)
  dist_loss = mean((dist_pred_net(cond) - distance)^2) * mean(1 - goal_mask) / (1e-2 + mean(1 - goal_mask))
              (the reference multiplies the already averaged loss by the mask's mean, so goal-masked samples still
              count; `dist_loss="masked"` averages over the unmasked samples instead)
  total = alpha * dist_loss + (1 - alpha) * diffusion_loss   (alpha 1e-4); EMA of the weights after every step.

EMA (EMAModel(model, power=0.75)): decay_k = 0 for k <= 1, else min(0.9999, max(0, 1 - (1 + (k - 1))^-0.75)) at
optimisation step k = 0, 1, 2, ...; averaged = decay * averaged + (1 - decay) * param for trainable parameters, copied
otherwise; buffers copied.

Learning rate (per epoch): the reference wraps CosineAnnealingLR(T_max = epochs) in GradualWarmupScheduler(multiplier
1, total_epoch = W): epoch e runs at base * e / W for e <= W (so epoch 0 at 0), then base * (1 + cos(pi (e - W - 1) /
epochs)) / 2.  W = 0 (which the reference cannot do): base * (1 + cos(pi e / epochs)) / 2.
"""

import math

import torch
import torch.nn.functional as F


def action_reduce(unreduced, mask):
    while unreduced.dim() > 1:
        unreduced = unreduced.mean(dim=-1)
    assert unreduced.shape == mask.shape, f"{unreduced.shape} != {mask.shape}"
    return (unreduced * mask).mean() / (mask.mean() + 1e-2)


def gnm_vint_losses(dist_pred, action_pred, dist_label, action_label, action_mask, alpha, learn_angle=True):
    dist_loss = F.mse_loss(dist_pred.squeeze(-1), dist_label.float())
    assert action_pred.shape == action_label.shape, f"{action_pred.shape} != {action_label.shape}"
    action_loss = action_reduce(F.mse_loss(action_pred, action_label, reduction="none"), action_mask)
    with torch.no_grad():
        cos_sim = action_reduce(F.cosine_similarity(action_pred[:, :, :2], action_label[:, :, :2], dim=-1),
                                action_mask)
    total = alpha * 1e-2 * dist_loss + (1 - alpha) * action_loss
    out = {"total_loss": total, "dist_loss": dist_loss, "action_loss": action_loss, "action_waypts_cos_sim": cos_sim}
    if learn_angle:
        with torch.no_grad():
            out["action_orien_cos_sim"] = action_reduce(
                F.cosine_similarity(action_pred[:, :, 2:], action_label[:, :, 2:], dim=-1), action_mask)
    return out


def get_delta(actions):
    """(B, L, 2) cumulative waypoints -> per-step deltas, the first from the origin."""
    zeros = torch.zeros_like(actions[:, :1, :])
    ex = torch.cat([zeros, actions], dim=1)
    return ex[:, 1:] - ex[:, :-1]


def normalize_deltas(deltas, action_stats):
    lo = torch.as_tensor(action_stats["min"], dtype=deltas.dtype, device=deltas.device)
    hi = torch.as_tensor(action_stats["max"], dtype=deltas.dtype, device=deltas.device)
    return (deltas - lo) / (hi - lo) * 2 - 1


class ForwardDiffusion:
    """q(x_t | x_0) of diffusers' DDPMScheduler(beta_schedule='squaredcos_cap_v2'): the alphas_cumprod of the
    scheduler the C++ sampler and policy_models.DDPMSampler use."""

    def __init__(self, num_train_timesteps=10):
        import policy_models as pm
        self.num_train_timesteps = int(num_train_timesteps)
        self.alphas_cumprod = pm.DDPMSampler(self.num_train_timesteps, self.num_train_timesteps).alphas_cumprod

    def add_noise(self, original, noise, timesteps):
        ac = self.alphas_cumprod.to(device=original.device, dtype=original.dtype)
        sqrt_ac = ac[timesteps] ** 0.5
        sqrt_1m = (1 - ac[timesteps]) ** 0.5
        while sqrt_ac.dim() < original.dim():
            sqrt_ac = sqrt_ac.unsqueeze(-1)
            sqrt_1m = sqrt_1m.unsqueeze(-1)
        return sqrt_ac * original + sqrt_1m * noise


def nomad_losses(model, obs, goal, actions, distance, action_mask, goal_mask, noise, timesteps, diffusion,
                 action_stats, alpha, dist_loss_mode="reference"):
    """The reference NoMaD objective on one batch; `noise`, `timesteps`, `goal_mask` drawn by the caller."""
    cond = model.vision_encoder(obs, goal, goal_mask)
    dist_pred = model.dist_pred_net(cond)
    distance = distance.float()
    gm = goal_mask.float()
    if dist_loss_mode == "reference":
        dist_loss = F.mse_loss(dist_pred.squeeze(-1), distance)
        dist_loss = (dist_loss * (1 - gm)).mean() / (1e-2 + (1 - gm).mean())
    elif dist_loss_mode == "masked":
        per = (dist_pred.squeeze(-1) - distance) ** 2
        dist_loss = (per * (1 - gm)).mean() / (1e-2 + (1 - gm).mean())
    else:
        raise ValueError(dist_loss_mode)
    naction = normalize_deltas(get_delta(actions[:, :, :2]), action_stats)
    noisy = diffusion.add_noise(naction, noise, timesteps)
    noise_pred = model.noise_pred_net(noisy, timesteps, cond)
    diffusion_loss = action_reduce(F.mse_loss(noise_pred, noise, reduction="none"), action_mask)
    total = alpha * dist_loss + (1 - alpha) * diffusion_loss
    return {"total_loss": total, "dist_loss": dist_loss, "diffusion_loss": diffusion_loss}


class EMA:
    """Exponential moving average of a model's weights (diffusers 0.11.1 EMAModel semantics)."""

    def __init__(self, model, power=0.75, inv_gamma=1.0, min_value=0.0, max_value=0.9999, update_after_step=0):
        import copy
        self.averaged_model = copy.deepcopy(model).eval()
        self.averaged_model.requires_grad_(False)
        self.power = power
        self.inv_gamma = inv_gamma
        self.min_value = min_value
        self.max_value = max_value
        self.update_after_step = update_after_step
        self.optimization_step = 0
        self.decay = 0.0

    def get_decay(self, optimization_step):
        step = max(0, optimization_step - self.update_after_step - 1)
        if step <= 0:
            return 0.0
        value = 1 - (1 + step / self.inv_gamma) ** -self.power
        return max(self.min_value, min(value, self.max_value))

    @torch.no_grad()
    def step(self, model):
        self.decay = self.get_decay(self.optimization_step)
        avg = dict(self.averaged_model.named_parameters())
        for name, p in model.named_parameters():
            a = avg[name]
            if not p.requires_grad:
                a.copy_(p.detach().to(a.dtype))
            else:
                a.mul_(self.decay)
                a.add_(p.detach().to(a.dtype), alpha=1 - self.decay)
        avg_buf = dict(self.averaged_model.named_buffers())
        for name, b in model.named_buffers():
            avg_buf[name].copy_(b)
        self.optimization_step += 1

    def state_dict(self):
        return {"averaged_model": self.averaged_model.state_dict(), "optimization_step": self.optimization_step,
                "power": self.power}

    def load_state_dict(self, state):
        self.averaged_model.load_state_dict(state["averaged_model"], strict=True)
        self.optimization_step = int(state["optimization_step"])


def learning_rate(epoch, base_lr, epochs, warmup_epochs):
    """The reference's per-epoch learning rate (see the module docstring)."""
    if warmup_epochs <= 0:
        return base_lr * (1 + math.cos(math.pi * epoch / epochs)) / 2
    if epoch <= warmup_epochs:
        return base_lr * epoch / warmup_epochs
    return base_lr * (1 + math.cos(math.pi * (epoch - warmup_epochs - 1) / epochs)) / 2
