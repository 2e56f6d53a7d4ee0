#!/usr/bin/python3
"""Torch-only definitions of the GNM, ViNT and NoMaD navigation policies (uni_nav).

Written for this project from the published architecture facts (docs/policy-export.md,
shared/docs/reference-gnm-vint-nomad.md).  Parameter and buffer names equal those of the reference
implementation (visualnav-transformer with torchvision's MobileNetV2 blocks, EfficientNet-PyTorch 0.7.1 and
diffusion_policy's ConditionalUnet1D), so the released checkpoints load strictly.  Deliberately absent (the
reference never uses them in a forward pass): the EfficientNet classifiers ``*._fc.*`` and the template
``sa_layer`` that the reference's TransformerEncoder copies; the exporter reports them as ignored keys.

Each model class has
  * ``forward``: the reference's computation (the "reference path", used by benchmarks and parity tests);
  * the split entry points of the contract (``encode_frames`` / ``encode_context`` / ``encode_goal`` /
    ``decode`` / ``condition`` / ``distance`` / ``predict_noise``), marked ``@torch.jit.export``.
The ``*Policy`` subclasses are what ``export_policy.py`` scripts with ``torch.jit.script``: same parameter
names, a scriptable ``forward``.

No torchvision, efficientnet_pytorch, diffusers, einops or vint_train is needed.  Run this file to self-check
(split entry points == reference forward, eager and scripted).
"""

import math
from typing import List, Optional, Tuple

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

# --------------------------------------------------------------------------------------------------------
# Model-level facts (reference training configs: train/config/{gnm,vint,nomad}.yaml)
# --------------------------------------------------------------------------------------------------------

MODEL_DEFAULTS = {
    "gnm": {"image_size": [85, 64], "context_size": 5, "len_traj_pred": 5, "learn_angle": True,
            "encoding_size": 1024, "per_frame_encoding": False},
    "vint": {"image_size": [85, 64], "context_size": 5, "len_traj_pred": 5, "learn_angle": True,
             "encoding_size": 512, "per_frame_encoding": True},
    "nomad": {"image_size": [96, 96], "context_size": 3, "len_traj_pred": 8, "learn_angle": False,
              "encoding_size": 256, "per_frame_encoding": True},
}

# NoMaD action normalisation (train/vint_train/data/data_config.yaml) and DDPM settings (navigate.py).
NOMAD_ACTION_STATS = {"min": [-2.5, -4.0], "max": [5.0, 4.0]}
NOMAD_DIFFUSION = {"num_train_timesteps": 10, "beta_schedule": "squaredcos_cap_v2", "clip_sample": True,
                   "prediction_type": "epsilon", "variance_type": "fixed_small", "num_inference_steps": 10}

# Keys present in the reference checkpoints that no forward pass reads (regular expressions, full match).
IGNORED_KEY_PATTERNS = {
    "gnm": [],
    "vint": [r"(obs|goal)_encoder\._fc\.(weight|bias)", r"decoder\.sa_layer\..+"],
    "nomad": [r"vision_encoder\.(obs|goal)_encoder\._fc\.(weight|bias)", r"vision_encoder\.sa_layer\..+"],
}

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def _postprocess_actions(action_pred: torch.Tensor, len_traj: int, num_params: int,
                         learn_angle: bool) -> torch.Tensor:
    """Reference post-processing: reshape, cumulative sum of the position deltas, L2-normalised (cos, sin)."""
    action_pred = action_pred.reshape((action_pred.shape[0], len_traj, num_params))
    action_pred[:, :, :2] = torch.cumsum(action_pred[:, :, :2], dim=1)
    if learn_angle:
        action_pred[:, :, 2:] = F.normalize(action_pred[:, :, 2:].clone(), dim=-1)
    return action_pred


# --------------------------------------------------------------------------------------------------------
# EfficientNet-b0 (EfficientNet-PyTorch 0.7.1, EfficientNet.from_name: static "same" padding for 224x224)
# --------------------------------------------------------------------------------------------------------

# (num_repeat, kernel, stride, expand_ratio, input_filters, output_filters); se_ratio 0.25, id_skip for all.
_B0_BLOCKS = [
    (1, 3, 1, 1, 32, 16),
    (2, 3, 2, 6, 16, 24),
    (2, 5, 2, 6, 24, 40),
    (3, 3, 2, 6, 40, 80),
    (3, 5, 1, 6, 80, 112),
    (4, 5, 2, 6, 112, 192),
    (1, 3, 1, 6, 192, 320),
]
_B0_IMAGE_SIZE = 224
_B0_SE_RATIO = 0.25
_B0_DROP_CONNECT = 0.2
_B0_DROPOUT = 0.2
_B0_BN_MOMENTUM = 1 - 0.99   # PyTorch convention of the reference's 0.99
_B0_BN_EPS = 1e-3


def _output_image_size(image_size: List[int], stride: int) -> List[int]:
    return [int(math.ceil(image_size[0] / stride)), int(math.ceil(image_size[1] / stride))]


class MemoryEfficientSwish(nn.Module):
    """x * sigmoid(x), as the reference's Swish (its autograd.Function is only a training-memory trick)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * torch.sigmoid(x)


class Conv2dStaticSamePadding(nn.Conv2d):
    """Conv2d with TensorFlow-"same" zero padding computed once for a fixed ``image_size`` (H, W)."""

    def __init__(self, in_channels: int, out_channels: int, kernel_size: int, stride: int = 1,
                 image_size: Optional[List[int]] = None, bias: bool = True, groups: int = 1):
        super().__init__(in_channels, out_channels, kernel_size, stride, padding=0, groups=groups, bias=bias)
        assert image_size is not None
        ih, iw = image_size
        kh, kw = self.weight.shape[-2:]
        sh, sw = self.stride
        oh, ow = math.ceil(ih / sh), math.ceil(iw / sw)
        pad_h = max((oh - 1) * sh + (kh - 1) * self.dilation[0] + 1 - ih, 0)
        pad_w = max((ow - 1) * sw + (kw - 1) * self.dilation[1] + 1 - iw, 0)
        self.pad = (pad_w // 2, pad_w - pad_w // 2, pad_h // 2, pad_h - pad_h // 2)  # left, right, top, bottom
        if pad_h > 0 or pad_w > 0:
            self.static_padding = nn.ZeroPad2d(self.pad)
        else:
            self.static_padding = nn.Identity()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.static_padding(x)
        return F.conv2d(x, self.weight, self.bias, self.stride, self.padding, self.dilation, self.groups)


def _norm2d(num_features: int, norm: str) -> nn.Module:
    if norm == "bn":
        return nn.BatchNorm2d(num_features, momentum=_B0_BN_MOMENTUM, eps=_B0_BN_EPS)
    if norm == "gn":  # NoMaD's replace_bn_with_gn: GroupNorm(C // 16, C), default eps
        return nn.GroupNorm(num_features // 16, num_features)
    raise ValueError(norm)


class MBConvBlock(nn.Module):
    """Mobile inverted bottleneck with squeeze-excite (EfficientNet-PyTorch's MBConvBlock)."""

    __constants__ = ["has_expand", "has_se", "use_skip"]

    def __init__(self, kernel_size: int, stride: int, expand_ratio: int, input_filters: int,
                 output_filters: int, image_size: List[int], norm: str, stride_is_list: bool):
        super().__init__()
        inp = input_filters
        oup = input_filters * expand_ratio
        self.has_expand = expand_ratio != 1
        if self.has_expand:
            self._expand_conv = Conv2dStaticSamePadding(inp, oup, 1, image_size=image_size, bias=False)
            self._bn0 = _norm2d(oup, norm)
        else:
            self._expand_conv = nn.Identity()
            self._bn0 = nn.Identity()
        self._depthwise_conv = Conv2dStaticSamePadding(oup, oup, kernel_size, stride=stride, groups=oup,
                                                       image_size=image_size, bias=False)
        self._bn1 = _norm2d(oup, norm)
        image_size = _output_image_size(image_size, stride)
        self.has_se = True
        num_squeezed = max(1, int(input_filters * _B0_SE_RATIO))
        self._se_reduce = Conv2dStaticSamePadding(oup, num_squeezed, 1, image_size=[1, 1])
        self._se_expand = Conv2dStaticSamePadding(num_squeezed, oup, 1, image_size=[1, 1])
        self._project_conv = Conv2dStaticSamePadding(oup, output_filters, 1, image_size=image_size, bias=False)
        self._bn2 = _norm2d(output_filters, norm)
        self._swish = MemoryEfficientSwish()
        # Reference: `id_skip and block_args.stride == 1 and in == out`; the first block of a stage carries the
        # stride as a list ([1] != 1), the repeats as the int 1.
        self.use_skip = (not stride_is_list) and stride == 1 and input_filters == output_filters

    def forward(self, inputs: torch.Tensor, drop_connect_rate: float = 0.0) -> torch.Tensor:
        x = inputs
        if self.has_expand:
            x = self._expand_conv(inputs)
            x = self._bn0(x)
            x = self._swish(x)
        x = self._depthwise_conv(x)
        x = self._bn1(x)
        x = self._swish(x)
        if self.has_se:
            x_squeezed = F.adaptive_avg_pool2d(x, 1)
            x_squeezed = self._se_reduce(x_squeezed)
            x_squeezed = self._swish(x_squeezed)
            x_squeezed = self._se_expand(x_squeezed)
            x = torch.sigmoid(x_squeezed) * x
        x = self._project_conv(x)
        x = self._bn2(x)
        if self.use_skip:
            if drop_connect_rate > 0.0 and self.training:
                keep_prob = 1.0 - drop_connect_rate
                random_tensor = keep_prob + torch.rand([x.shape[0], 1, 1, 1], dtype=x.dtype, device=x.device)
                x = x / keep_prob * torch.floor(random_tensor)
            x = x + inputs
        return x


class EfficientNet(nn.Module):
    """EfficientNet-b0 feature extractor as built by ``EfficientNet.from_name('efficientnet-b0', in_channels)``
    (static padding computed for 224x224 and applied unchanged to any input size).  ``norm='gn'`` gives NoMaD's
    GroupNorm variant.  The classifier ``_fc`` is omitted (unused by GNM/ViNT/NoMaD)."""

    def __init__(self, in_channels: int = 3, norm: str = "bn"):
        super().__init__()
        image_size = [_B0_IMAGE_SIZE, _B0_IMAGE_SIZE]
        self._conv_stem = Conv2dStaticSamePadding(in_channels, 32, 3, stride=2, image_size=image_size, bias=False)
        self._bn0 = _norm2d(32, norm)
        image_size = _output_image_size(image_size, 2)
        blocks = []
        for num_repeat, k, s, e, i, o in _B0_BLOCKS:
            blocks.append(MBConvBlock(k, s, e, i, o, image_size, norm, stride_is_list=True))
            image_size = _output_image_size(image_size, s)
            for _ in range(num_repeat - 1):
                blocks.append(MBConvBlock(k, 1, e, o, o, image_size, norm, stride_is_list=False))
        self._blocks = nn.ModuleList(blocks)
        self._conv_head = Conv2dStaticSamePadding(320, 1280, 1, image_size=image_size, bias=False)
        self._bn1 = _norm2d(1280, norm)
        self._avg_pooling = nn.AdaptiveAvgPool2d(1)
        self._dropout = nn.Dropout(_B0_DROPOUT)
        self._swish = MemoryEfficientSwish()
        self.num_features = 1280
        self.drop_connect_rate = _B0_DROP_CONNECT

    def extract_features(self, inputs: torch.Tensor) -> torch.Tensor:
        x = self._swish(self._bn0(self._conv_stem(inputs)))
        n = len(self._blocks)
        for idx, block in enumerate(self._blocks):
            rate = self.drop_connect_rate * float(idx) / n
            x = block(x, rate)
        x = self._swish(self._bn1(self._conv_head(x)))
        return x

    def pooled(self, inputs: torch.Tensor) -> torch.Tensor:
        """extract_features -> _avg_pooling -> flatten -> _dropout (what ViNT/NoMaD do with include_top)."""
        x = self.extract_features(inputs)
        x = self._avg_pooling(x)
        x = x.flatten(start_dim=1)
        x = self._dropout(x)
        return x

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        return self.pooled(inputs)


# --------------------------------------------------------------------------------------------------------
# MobileNetV2 blocks (torchvision's ConvNormActivation / InvertedResidual names) and GNM
# --------------------------------------------------------------------------------------------------------

def _make_divisible(v: float, divisor: int, min_value: Optional[int] = None) -> int:
    if min_value is None:
        min_value = divisor
    new_v = max(min_value, int(v + divisor / 2) // divisor * divisor)
    if new_v < 0.9 * v:
        new_v += divisor
    return new_v


class ConvNormActivation(nn.Sequential):
    """Conv2d (no bias) -> BatchNorm2d -> ReLU6, padding (k-1)//2: keys ``0.weight``, ``1.*``."""

    def __init__(self, in_channels: int, out_channels: int, kernel_size: int = 3, stride: int = 1,
                 groups: int = 1):
        padding = (kernel_size - 1) // 2
        super().__init__(
            nn.Conv2d(in_channels, out_channels, kernel_size, stride, padding, groups=groups, bias=False),
            nn.BatchNorm2d(out_channels),
            nn.ReLU6(inplace=True),
        )
        self.out_channels = out_channels


class InvertedResidual(nn.Module):
    __constants__ = ["use_res_connect"]

    def __init__(self, inp: int, oup: int, stride: int, expand_ratio: int):
        super().__init__()
        assert stride in (1, 2)
        hidden_dim = int(round(inp * expand_ratio))
        self.stride = stride
        self.use_res_connect = stride == 1 and inp == oup
        layers: List[nn.Module] = []
        if expand_ratio != 1:
            layers.append(ConvNormActivation(inp, hidden_dim, kernel_size=1))
        layers.extend([
            ConvNormActivation(hidden_dim, hidden_dim, stride=stride, groups=hidden_dim),
            nn.Conv2d(hidden_dim, oup, 1, 1, 0, bias=False),
            nn.BatchNorm2d(oup),
        ])
        self.conv = nn.Sequential(*layers)
        self.out_channels = oup

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.use_res_connect:
            return x + self.conv(x)
        return self.conv(x)


_MOBILENET_SETTING = [[1, 16, 1, 1], [6, 24, 2, 2], [6, 32, 3, 2], [6, 64, 4, 2],
                      [6, 96, 3, 1], [6, 160, 3, 2], [6, 320, 1, 1]]


def mobilenet_features(num_images: int) -> Tuple[nn.Sequential, int]:
    """``MobileNetEncoder(num_images).features`` of the reference (GNM keeps only the features)."""
    input_channel = _make_divisible(32, 8)
    last_channel = _make_divisible(1280, 8)
    features: List[nn.Module] = [ConvNormActivation(num_images * 3, input_channel, stride=2)]
    for t, c, n, s in _MOBILENET_SETTING:
        output_channel = _make_divisible(c, 8)
        for i in range(n):
            features.append(InvertedResidual(input_channel, output_channel, s if i == 0 else 1, expand_ratio=t))
            input_channel = output_channel
    features.append(ConvNormActivation(input_channel, last_channel, kernel_size=1))
    return nn.Sequential(*features), last_channel


class GNM(nn.Module):
    __constants__ = ["context_size", "len_trajectory_pred", "num_action_params", "learn_angle"]

    def __init__(self, context_size: int = 5, len_traj_pred: int = 5, learn_angle: bool = True,
                 obs_encoding_size: int = 1024, goal_encoding_size: int = 1024):
        super().__init__()
        self.context_size = context_size
        self.learn_angle = learn_angle
        self.len_trajectory_pred = len_traj_pred
        self.num_action_params = 4 if learn_angle else 2
        self.obs_mobilenet, last_channel = mobilenet_features(1 + context_size)
        self.obs_encoding_size = obs_encoding_size
        self.compress_observation = nn.Sequential(nn.Linear(last_channel, obs_encoding_size), nn.ReLU())
        self.goal_mobilenet, last_channel = mobilenet_features(2 + context_size)
        self.goal_encoding_size = goal_encoding_size
        self.compress_goal = nn.Sequential(nn.Linear(last_channel, 1024), nn.ReLU(),
                                           nn.Linear(1024, goal_encoding_size), nn.ReLU())
        self.linear_layers = nn.Sequential(nn.Linear(goal_encoding_size + obs_encoding_size, 256), nn.ReLU(),
                                           nn.Linear(256, 32), nn.ReLU())
        self.dist_predictor = nn.Sequential(nn.Linear(32, 1))
        self.action_predictor = nn.Sequential(nn.Linear(32, len_traj_pred * self.num_action_params))

    def flatten(self, z: torch.Tensor) -> torch.Tensor:
        z = F.adaptive_avg_pool2d(z, (1, 1))
        return torch.flatten(z, 1)

    def forward(self, obs_img: torch.Tensor, goal_img: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor]:
        """Reference GNM.forward: obs stack [N, 3(C+1), H, W], goal [N, 3, H, W]."""
        obs_encoding = self.obs_mobilenet(obs_img)
        obs_encoding = self.flatten(obs_encoding)
        obs_encoding = self.compress_observation(obs_encoding)
        obs_goal_input = torch.cat([obs_img, goal_img], dim=1)
        goal_encoding = self.goal_mobilenet(obs_goal_input)
        goal_encoding = self.flatten(goal_encoding)
        goal_encoding = self.compress_goal(goal_encoding)
        z = torch.cat([obs_encoding, goal_encoding], dim=1)
        z = self.linear_layers(z)
        dist_pred = self.dist_predictor(z)
        action_pred = self.action_predictor(z)
        action_pred = _postprocess_actions(action_pred, self.len_trajectory_pred, self.num_action_params,
                                           self.learn_angle)
        return dist_pred, action_pred

    @torch.jit.export
    def encode_context(self, stack: torch.Tensor) -> torch.Tensor:
        return self.compress_observation(self.flatten(self.obs_mobilenet(stack)))

    @torch.jit.export
    def encode_goal(self, current: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return self.compress_goal(self.flatten(self.goal_mobilenet(torch.cat([current, goal], dim=1))))

    @torch.jit.export
    def decode(self, obs: torch.Tensor, goal: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor]:
        z = self.linear_layers(torch.cat([obs, goal], dim=1))
        action_pred = _postprocess_actions(self.action_predictor(z), self.len_trajectory_pred,
                                           self.num_action_params, self.learn_angle)
        return self.dist_predictor(z), action_pred


# --------------------------------------------------------------------------------------------------------
# ViNT
# --------------------------------------------------------------------------------------------------------

class PositionalEncoding(nn.Module):
    def __init__(self, d_model: int, max_seq_len: int = 6):
        super().__init__()
        pos_enc = torch.zeros(max_seq_len, d_model)
        pos = torch.arange(0, max_seq_len, dtype=torch.float).unsqueeze(1)
        div_term = torch.exp(torch.arange(0, d_model, 2).float() * (-math.log(10000.0) / d_model))
        pos_enc[:, 0::2] = torch.sin(pos * div_term)
        pos_enc[:, 1::2] = torch.cos(pos * div_term)
        self.register_buffer("pos_enc", pos_enc.unsqueeze(0))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.pos_enc[:, :x.size(1), :]


def _transformer(d_model: int, nhead: int, ff: int, num_layers: int) -> nn.TransformerEncoder:
    layer = nn.TransformerEncoderLayer(d_model=d_model, nhead=nhead, dim_feedforward=ff, activation="gelu",
                                       batch_first=True, norm_first=True)
    return nn.TransformerEncoder(layer, num_layers=num_layers)


class MultiLayerDecoder(nn.Module):
    """Reference self_attention.MultiLayerDecoder without its unused template layer ``sa_layer``."""

    def __init__(self, embed_dim: int = 512, seq_len: int = 7, output_layers: Tuple[int, ...] = (256, 128, 64, 32),
                 nhead: int = 4, num_layers: int = 4, ff_dim_factor: int = 4):
        super().__init__()
        self.positional_encoding = PositionalEncoding(embed_dim, max_seq_len=seq_len)
        self.sa_decoder = _transformer(embed_dim, nhead, ff_dim_factor * embed_dim, num_layers)
        layers = [nn.Linear(seq_len * embed_dim, embed_dim), nn.Linear(embed_dim, output_layers[0])]
        for i in range(len(output_layers) - 1):
            layers.append(nn.Linear(output_layers[i], output_layers[i + 1]))
        self.output_layers = nn.ModuleList(layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.positional_encoding(x)
        x = self.sa_decoder(x)
        x = x.reshape(x.shape[0], -1)
        for layer in self.output_layers:
            x = F.relu(layer(x))
        return x


class ViNT(nn.Module):
    __constants__ = ["context_size", "len_trajectory_pred", "num_action_params", "learn_angle",
                     "obs_encoding_size", "goal_encoding_size"]

    def __init__(self, context_size: int = 5, len_traj_pred: int = 5, learn_angle: bool = True,
                 obs_encoding_size: int = 512, mha_num_attention_heads: int = 4,
                 mha_num_attention_layers: int = 4, mha_ff_dim_factor: int = 4):
        super().__init__()
        self.context_size = context_size
        self.learn_angle = learn_angle
        self.len_trajectory_pred = len_traj_pred
        self.num_action_params = 4 if learn_angle else 2
        self.obs_encoding_size = obs_encoding_size
        self.goal_encoding_size = obs_encoding_size
        self.obs_encoder = EfficientNet(in_channels=3)
        self.goal_encoder = EfficientNet(in_channels=6)
        self.compress_obs_enc = nn.Linear(self.obs_encoder.num_features, obs_encoding_size)
        self.compress_goal_enc = nn.Linear(self.goal_encoder.num_features, obs_encoding_size)
        self.decoder = MultiLayerDecoder(embed_dim=obs_encoding_size, seq_len=context_size + 2,
                                         output_layers=(256, 128, 64, 32), nhead=mha_num_attention_heads,
                                         num_layers=mha_num_attention_layers, ff_dim_factor=mha_ff_dim_factor)
        self.dist_predictor = nn.Sequential(nn.Linear(32, 1))
        self.action_predictor = nn.Sequential(nn.Linear(32, len_traj_pred * self.num_action_params))

    def forward(self, obs_img: torch.Tensor, goal_img: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor]:
        """Reference ViNT.forward (late_fusion False): obs stack [N, 3(C+1), H, W], goal [N, 3, H, W]."""
        obsgoal_img = torch.cat([obs_img[:, 3 * self.context_size:, :, :], goal_img], dim=1)
        goal_encoding = self.goal_encoder.extract_features(obsgoal_img)
        goal_encoding = self.goal_encoder._avg_pooling(goal_encoding)
        goal_encoding = goal_encoding.flatten(start_dim=1)
        goal_encoding = self.goal_encoder._dropout(goal_encoding)
        goal_encoding = self.compress_goal_enc(goal_encoding)
        if len(goal_encoding.shape) == 2:
            goal_encoding = goal_encoding.unsqueeze(1)
        assert goal_encoding.shape[2] == self.goal_encoding_size
        obs_split = torch.split(obs_img, 3, dim=1)
        obs_all = torch.cat(obs_split, dim=0)
        obs_encoding = self.obs_encoder.extract_features(obs_all)
        obs_encoding = self.obs_encoder._avg_pooling(obs_encoding)
        obs_encoding = obs_encoding.flatten(start_dim=1)
        obs_encoding = self.obs_encoder._dropout(obs_encoding)
        obs_encoding = self.compress_obs_enc(obs_encoding)
        obs_encoding = obs_encoding.reshape((self.context_size + 1, -1, self.obs_encoding_size))
        obs_encoding = torch.transpose(obs_encoding, 0, 1)
        tokens = torch.cat((obs_encoding, goal_encoding), dim=1)
        final_repr = self.decoder(tokens)
        dist_pred = self.dist_predictor(final_repr)
        action_pred = self.action_predictor(final_repr)
        action_pred = _postprocess_actions(action_pred, self.len_trajectory_pred, self.num_action_params,
                                           self.learn_angle)
        return dist_pred, action_pred

    @torch.jit.export
    def encode_frames(self, frames: torch.Tensor) -> torch.Tensor:
        return self.compress_obs_enc(self.obs_encoder.pooled(frames))

    @torch.jit.export
    def encode_goal(self, current: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return self.compress_goal_enc(self.goal_encoder.pooled(torch.cat([current, goal], dim=1)))

    @torch.jit.export
    def decode(self, obs: torch.Tensor, goal: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor]:
        final_repr = self.decoder(torch.cat((obs, goal.unsqueeze(1)), dim=1))
        action_pred = _postprocess_actions(self.action_predictor(final_repr), self.len_trajectory_pred,
                                           self.num_action_params, self.learn_angle)
        return self.dist_predictor(final_repr), action_pred


# --------------------------------------------------------------------------------------------------------
# NoMaD: vision encoder (NoMaD_ViNT), distance head (DenseNetwork), ConditionalUnet1D
# --------------------------------------------------------------------------------------------------------

class NoMaD_ViNT(nn.Module):
    __constants__ = ["context_size", "obs_encoding_size", "goal_encoding_size"]

    def __init__(self, context_size: int = 3, obs_encoding_size: int = 256, mha_num_attention_heads: int = 4,
                 mha_num_attention_layers: int = 4, mha_ff_dim_factor: int = 4):
        super().__init__()
        self.obs_encoding_size = obs_encoding_size
        self.goal_encoding_size = obs_encoding_size
        self.context_size = context_size
        self.obs_encoder = EfficientNet(in_channels=3, norm="gn")
        self.goal_encoder = EfficientNet(in_channels=6, norm="gn")
        self.compress_obs_enc = nn.Linear(self.obs_encoder.num_features, obs_encoding_size)
        self.compress_goal_enc = nn.Linear(self.goal_encoder.num_features, obs_encoding_size)
        self.positional_encoding = PositionalEncoding(obs_encoding_size, max_seq_len=context_size + 2)
        self.sa_encoder = _transformer(obs_encoding_size, mha_num_attention_heads,
                                       mha_ff_dim_factor * obs_encoding_size, mha_num_attention_layers)

    def _mask_tables(self, device: torch.device) -> Tuple[torch.Tensor, torch.Tensor]:
        """The reference's all_masks [2, C+2] (bool key padding: row 0 none, row 1 the goal token) and
        avg_pool_mask [2, C+2] (row 1: obs tokens (C+2)/(C+1), goal 0), built on the fly (the reference keeps
        them as plain tensor attributes, outside the state_dict)."""
        goal_mask = torch.zeros((1, self.context_size + 2), dtype=torch.bool, device=device)
        goal_mask[:, -1] = True
        no_mask = torch.zeros((1, self.context_size + 2), dtype=torch.bool, device=device)
        all_masks = torch.cat([no_mask, goal_mask], dim=0)
        avg_pool_mask = torch.cat([1 - no_mask.float(), (1 - goal_mask.float()) *
                                   ((self.context_size + 2) / (self.context_size + 1))], dim=0)
        return all_masks, avg_pool_mask

    def forward(self, obs_img: torch.Tensor, goal_img: torch.Tensor,
                input_goal_mask: Optional[torch.Tensor] = None) -> torch.Tensor:
        """Reference NoMaD_ViNT.forward: obs stack [N, 3(C+1), H, W], goal [N, 3, H, W], mask [N] -> [N, E]."""
        obsgoal_img = torch.cat([obs_img[:, 3 * self.context_size:, :, :], goal_img], dim=1)
        obsgoal_encoding = self.goal_encoder.extract_features(obsgoal_img)
        obsgoal_encoding = self.goal_encoder._avg_pooling(obsgoal_encoding)
        obsgoal_encoding = obsgoal_encoding.flatten(start_dim=1)
        obsgoal_encoding = self.goal_encoder._dropout(obsgoal_encoding)
        obsgoal_encoding = self.compress_goal_enc(obsgoal_encoding)
        if len(obsgoal_encoding.shape) == 2:
            obsgoal_encoding = obsgoal_encoding.unsqueeze(1)
        assert obsgoal_encoding.shape[2] == self.goal_encoding_size
        goal_encoding = obsgoal_encoding
        obs_split = torch.split(obs_img, 3, dim=1)
        obs_all = torch.cat(obs_split, dim=0)
        obs_encoding = self.obs_encoder.extract_features(obs_all)
        obs_encoding = self.obs_encoder._avg_pooling(obs_encoding)
        obs_encoding = obs_encoding.flatten(start_dim=1)
        obs_encoding = self.obs_encoder._dropout(obs_encoding)
        obs_encoding = self.compress_obs_enc(obs_encoding)
        obs_encoding = obs_encoding.unsqueeze(1)
        obs_encoding = obs_encoding.reshape((self.context_size + 1, -1, self.obs_encoding_size))
        obs_encoding = torch.transpose(obs_encoding, 0, 1)
        obs_encoding = torch.cat((obs_encoding, goal_encoding), dim=1)
        return self._pool_tokens(obs_encoding, input_goal_mask)

    def _pool_tokens(self, tokens: torch.Tensor, goal_mask: Optional[torch.Tensor]) -> torch.Tensor:
        src_key_padding_mask: Optional[torch.Tensor] = None
        no_goal_mask = torch.zeros([0], dtype=torch.long, device=tokens.device)
        all_masks, avg_pool_mask = self._mask_tables(tokens.device)
        if goal_mask is not None:
            no_goal_mask = goal_mask.long()
            src_key_padding_mask = torch.index_select(all_masks, 0, no_goal_mask)
        tokens = self.positional_encoding(tokens)
        out = self.sa_encoder(tokens, src_key_padding_mask=src_key_padding_mask)
        if src_key_padding_mask is not None:
            avg_mask = torch.index_select(avg_pool_mask, 0, no_goal_mask).unsqueeze(-1)
            out = out * avg_mask
        return torch.mean(out, dim=1)

    @torch.jit.export
    def encode_frames(self, frames: torch.Tensor) -> torch.Tensor:
        return self.compress_obs_enc(self.obs_encoder.pooled(frames))

    @torch.jit.export
    def encode_goal(self, current: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return self.compress_goal_enc(self.goal_encoder.pooled(torch.cat([current, goal], dim=1)))

    @torch.jit.export
    def condition(self, obs: torch.Tensor, goal: torch.Tensor, goal_mask: torch.Tensor) -> torch.Tensor:
        return self._pool_tokens(torch.cat((obs, goal.unsqueeze(1)), dim=1), goal_mask)


class DenseNetwork(nn.Module):
    __constants__ = ["embedding_dim"]

    def __init__(self, embedding_dim: int = 256):
        super().__init__()
        self.embedding_dim = embedding_dim
        self.network = nn.Sequential(
            nn.Linear(embedding_dim, embedding_dim // 4), nn.ReLU(),
            nn.Linear(embedding_dim // 4, embedding_dim // 16), nn.ReLU(),
            nn.Linear(embedding_dim // 16, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.network(x.reshape((-1, self.embedding_dim)))


class SinusoidalPosEmb(nn.Module):
    __constants__ = ["dim"]

    def __init__(self, dim: int):
        super().__init__()
        self.dim = dim

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        half_dim = self.dim // 2
        emb = math.log(10000) / (half_dim - 1)
        emb_t = torch.exp(torch.arange(half_dim, device=x.device) * -emb)
        emb_t = x[:, None] * emb_t[None, :]
        return torch.cat((emb_t.sin(), emb_t.cos()), dim=-1)


class Downsample1d(nn.Module):
    def __init__(self, dim: int):
        super().__init__()
        self.conv = nn.Conv1d(dim, dim, 3, 2, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv(x)


class Upsample1d(nn.Module):
    def __init__(self, dim: int):
        super().__init__()
        self.conv = nn.ConvTranspose1d(dim, dim, 4, 2, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv(x)


class Conv1dBlock(nn.Module):
    """Conv1d -> GroupNorm -> Mish."""

    def __init__(self, inp_channels: int, out_channels: int, kernel_size: int, n_groups: int = 8):
        super().__init__()
        self.block = nn.Sequential(
            nn.Conv1d(inp_channels, out_channels, kernel_size, padding=kernel_size // 2),
            nn.GroupNorm(n_groups, out_channels),
            nn.Mish())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.block(x)


class _AddTrailingDim(nn.Module):
    """einops Rearrange('batch t -> batch t 1') (no parameters)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x.unsqueeze(-1)


class ConditionalResidualBlock1D(nn.Module):
    def __init__(self, in_channels: int, out_channels: int, cond_dim: int, kernel_size: int = 3,
                 n_groups: int = 8):
        super().__init__()
        self.blocks = nn.ModuleList([
            Conv1dBlock(in_channels, out_channels, kernel_size, n_groups=n_groups),
            Conv1dBlock(out_channels, out_channels, kernel_size, n_groups=n_groups)])
        self.out_channels = out_channels
        # cond_predict_scale False (NoMaD): FiLM bias only
        self.cond_encoder = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, out_channels), _AddTrailingDim())
        self.residual_conv = nn.Conv1d(in_channels, out_channels, 1) if in_channels != out_channels \
            else nn.Identity()

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        out = self.blocks[0](x)
        out = out + self.cond_encoder(cond)
        out = self.blocks[1](out)
        return out + self.residual_conv(x)

    def forward_bias(self, x: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
        """forward() with cond_encoder(cond) given: bias [B or 1, out_channels, 1]."""
        out = self.blocks[0](x)
        out = out + bias
        out = self.blocks[1](out)
        return out + self.residual_conv(x)


class ConditionalUnet1D(nn.Module):
    """diffusion_policy's ConditionalUnet1D without local conditioning and with cond_predict_scale False."""

    def __init__(self, input_dim: int = 2, global_cond_dim: int = 256, diffusion_step_embed_dim: int = 256,
                 down_dims: Tuple[int, ...] = (64, 128, 256), kernel_size: int = 3, n_groups: int = 8):
        super().__init__()
        all_dims = [input_dim] + list(down_dims)
        start_dim = down_dims[0]
        dsed = diffusion_step_embed_dim
        self.diffusion_step_encoder = nn.Sequential(
            SinusoidalPosEmb(dsed), nn.Linear(dsed, dsed * 4), nn.Mish(), nn.Linear(dsed * 4, dsed))
        cond_dim = dsed + global_cond_dim
        in_out = list(zip(all_dims[:-1], all_dims[1:]))
        mid_dim = all_dims[-1]
        self.mid_modules = nn.ModuleList([
            ConditionalResidualBlock1D(mid_dim, mid_dim, cond_dim, kernel_size, n_groups),
            ConditionalResidualBlock1D(mid_dim, mid_dim, cond_dim, kernel_size, n_groups)])
        down = []
        for ind, (dim_in, dim_out) in enumerate(in_out):
            is_last = ind >= (len(in_out) - 1)
            down.append(nn.ModuleList([
                ConditionalResidualBlock1D(dim_in, dim_out, cond_dim, kernel_size, n_groups),
                ConditionalResidualBlock1D(dim_out, dim_out, cond_dim, kernel_size, n_groups),
                Downsample1d(dim_out) if not is_last else nn.Identity()]))
        self.down_modules = nn.ModuleList(down)
        up = []
        for ind, (dim_in, dim_out) in enumerate(reversed(in_out[1:])):
            is_last = ind >= (len(in_out) - 1)
            up.append(nn.ModuleList([
                ConditionalResidualBlock1D(dim_out * 2, dim_in, cond_dim, kernel_size, n_groups),
                ConditionalResidualBlock1D(dim_in, dim_in, cond_dim, kernel_size, n_groups),
                Upsample1d(dim_in) if not is_last else nn.Identity()]))
        self.up_modules = nn.ModuleList(up)
        self.final_conv = nn.Sequential(Conv1dBlock(start_dim, start_dim, kernel_size=kernel_size),
                                        nn.Conv1d(start_dim, input_dim, 1))

    def forward(self, sample: torch.Tensor, timestep: torch.Tensor,
                global_cond: Optional[torch.Tensor] = None) -> torch.Tensor:
        """sample [B, T, input_dim], timestep int64 [B] or [] , global_cond [B, cond] -> [B, T, input_dim]."""
        sample = sample.transpose(1, 2)  # 'b h t -> b t h'
        timesteps = timestep
        if len(timesteps.shape) == 0:
            timesteps = timesteps[None].to(sample.device)
        timesteps = timesteps.expand(sample.shape[0])
        global_feature = self.diffusion_step_encoder(timesteps)
        if global_cond is not None:
            global_feature = torch.cat([global_feature, global_cond], dim=-1)
        x = sample
        h: List[torch.Tensor] = []
        for level in self.down_modules:
            x = level[0](x, global_feature)
            x = level[1](x, global_feature)
            h.append(x)
            x = level[2](x)
        for mid_module in self.mid_modules:
            x = mid_module(x, global_feature)
        for level in self.up_modules:
            x = torch.cat((x, h.pop()), dim=1)
            x = level[0](x, global_feature)
            x = level[1](x, global_feature)
            x = level[2](x)
        x = self.final_conv(x)
        return x.transpose(1, 2)  # 'b t h -> b h t'

    # The same network split in two for the sampling loop, where the conditioning is one vector and the timesteps are
    # known in advance: film() computes, once per timestep, every residual block's conditioning term
    # (cond_encoder(cat(step_embedding(t), global_cond)), the FiLM bias) concatenated in block order; forward_film()
    # runs the convolutions with them. forward_film(sample, film(t, c)[i]) == forward(sample, t[i], c) (same ops on
    # the same values, only not repeated per sample and per step).
    def film(self, timesteps: torch.Tensor, global_cond: torch.Tensor) -> torch.Tensor:
        """timesteps int64 [K], global_cond [1, cond] -> [K, sum of the blocks' out_channels]."""
        global_feature = self.diffusion_step_encoder(timesteps)
        global_feature = torch.cat([global_feature, global_cond.expand(timesteps.shape[0], -1)], dim=-1)
        parts: List[torch.Tensor] = []
        for level in self.down_modules:
            parts.append(level[0].cond_encoder(global_feature).squeeze(-1))
            parts.append(level[1].cond_encoder(global_feature).squeeze(-1))
        for mid_module in self.mid_modules:
            parts.append(mid_module.cond_encoder(global_feature).squeeze(-1))
        for level in self.up_modules:
            parts.append(level[0].cond_encoder(global_feature).squeeze(-1))
            parts.append(level[1].cond_encoder(global_feature).squeeze(-1))
        return torch.cat(parts, dim=1)

    def forward_film(self, sample: torch.Tensor, film: torch.Tensor) -> torch.Tensor:
        """sample [B, T, input_dim], film [F] (one row of film()) -> [B, T, input_dim]."""
        x = sample.transpose(1, 2)
        o = 0
        h: List[torch.Tensor] = []
        for level in self.down_modules:
            c0 = level[0].out_channels
            x = level[0].forward_bias(x, film[o:o + c0].view(1, c0, 1))
            o += c0
            c1 = level[1].out_channels
            x = level[1].forward_bias(x, film[o:o + c1].view(1, c1, 1))
            o += c1
            h.append(x)
            x = level[2](x)
        for mid_module in self.mid_modules:
            c = mid_module.out_channels
            x = mid_module.forward_bias(x, film[o:o + c].view(1, c, 1))
            o += c
        for level in self.up_modules:
            x = torch.cat((x, h.pop()), dim=1)
            c0 = level[0].out_channels
            x = level[0].forward_bias(x, film[o:o + c0].view(1, c0, 1))
            o += c0
            c1 = level[1].out_channels
            x = level[1].forward_bias(x, film[o:o + c1].view(1, c1, 1))
            o += c1
            x = level[2](x)
        x = self.final_conv(x)
        return x.transpose(1, 2)


class NoMaD(nn.Module):
    __constants__ = ["context_size", "len_traj_pred", "encoding_size"]

    def __init__(self, context_size: int = 3, len_traj_pred: int = 8, encoding_size: int = 256,
                 mha_num_attention_heads: int = 4, mha_num_attention_layers: int = 4, mha_ff_dim_factor: int = 4,
                 down_dims: Tuple[int, ...] = (64, 128, 256)):
        super().__init__()
        self.context_size = context_size
        self.len_traj_pred = len_traj_pred
        self.encoding_size = encoding_size
        self.vision_encoder = NoMaD_ViNT(context_size, encoding_size, mha_num_attention_heads,
                                         mha_num_attention_layers, mha_ff_dim_factor)
        self.noise_pred_net = ConditionalUnet1D(input_dim=2, global_cond_dim=encoding_size, down_dims=down_dims)
        self.dist_pred_net = DenseNetwork(embedding_dim=encoding_size)

    def forward(self, func_name, **kwargs):
        """Reference NoMaD.forward (eager only): dispatch on 'vision_encoder', 'noise_pred_net', 'dist_pred_net'."""
        if func_name == "vision_encoder":
            return self.vision_encoder(kwargs["obs_img"], kwargs["goal_img"], input_goal_mask=kwargs["input_goal_mask"])
        if func_name == "noise_pred_net":
            return self.noise_pred_net(sample=kwargs["sample"], timestep=kwargs["timestep"],
                                       global_cond=kwargs["global_cond"])
        if func_name == "dist_pred_net":
            return self.dist_pred_net(kwargs["obsgoal_cond"])
        raise NotImplementedError(func_name)

    @torch.jit.export
    def encode_frames(self, frames: torch.Tensor) -> torch.Tensor:
        return self.vision_encoder.encode_frames(frames)

    @torch.jit.export
    def encode_goal(self, current: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return self.vision_encoder.encode_goal(current, goal)

    @torch.jit.export
    def condition(self, obs: torch.Tensor, goal: torch.Tensor, goal_mask: torch.Tensor) -> torch.Tensor:
        return self.vision_encoder.condition(obs, goal, goal_mask)

    @torch.jit.export
    def distance(self, cond: torch.Tensor) -> torch.Tensor:
        return self.dist_pred_net(cond)

    @torch.jit.export
    def predict_noise(self, sample: torch.Tensor, timestep: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        return self.noise_pred_net(sample, timestep, cond)

    @torch.jit.export
    def diffusion_film(self, timesteps: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        """The U-Net's conditioning at each timestep ([K] int64) for one conditioning vector ([1, E]): [K, F]."""
        return self.noise_pred_net.film(timesteps, cond)

    @torch.jit.export
    def predict_noise_film(self, sample: torch.Tensor, film: torch.Tensor) -> torch.Tensor:
        """predict_noise with the conditioning of one timestep precomputed (a row of diffusion_film)."""
        return self.noise_pred_net.forward_film(sample, film)


# --------------------------------------------------------------------------------------------------------
# Scriptable wrappers (what export_policy.py saves).  Same parameter names as the models.
# --------------------------------------------------------------------------------------------------------

class GNMPolicy(GNM):
    """TorchScript surface: forward (= reference forward), encode_context, encode_goal, decode."""


class ViNTPolicy(ViNT):
    """TorchScript surface: forward (= reference forward), encode_frames, encode_goal, decode."""


class NoMaDPolicy(NoMaD):
    """TorchScript surface: forward(obs_img, goal_img, goal_mask) (= reference vision_encoder), encode_frames,
    encode_goal, condition, distance, predict_noise, diffusion_film + predict_noise_film (the sampling loop's fast path)."""

    def forward(self, obs_img: torch.Tensor, goal_img: torch.Tensor, goal_mask: torch.Tensor) -> torch.Tensor:
        return self.vision_encoder(obs_img, goal_img, goal_mask)


ENTRY_POINTS = {
    "gnm": ["forward", "encode_context", "encode_goal", "decode"],
    "vint": ["forward", "encode_frames", "encode_goal", "decode"],
    "nomad": ["forward", "encode_frames", "encode_goal", "condition", "distance", "predict_noise", "diffusion_film",
              "predict_noise_film"],
}


def build_model(model_type: str, context_size: Optional[int] = None, len_traj_pred: Optional[int] = None,
                policy: bool = False) -> nn.Module:
    """The architecture with PyTorch's default initialisation (seed it with torch.manual_seed first).
    ``policy=True`` returns the scriptable *Policy subclass (same parameters, same eager behaviour)."""
    d = MODEL_DEFAULTS[model_type]
    c = d["context_size"] if context_size is None else context_size
    n = d["len_traj_pred"] if len_traj_pred is None else len_traj_pred
    if model_type == "gnm":
        return (GNMPolicy if policy else GNM)(c, n, True, 1024, 1024)
    if model_type == "vint":
        return (ViNTPolicy if policy else ViNT)(c, n, True, 512, 4, 4, 4)
    if model_type == "nomad":
        return (NoMaDPolicy if policy else NoMaD)(c, n, 256, 4, 4, 4, (64, 128, 256))
    raise ValueError(f"unknown model type {model_type!r}")


def unused_reference_parameter_count(model_type: str) -> int:
    """Parameters of the reference checkpoints that this implementation leaves out (``_fc``, ``sa_layer``)."""
    if model_type == "gnm":
        return 0
    fc = 2 * (1280 * 1000 + 1000)
    d, ff = (512, 2048) if model_type == "vint" else (256, 1024)
    sa = 4 * d * d + 4 * d + 2 * d * ff + ff + d + 4 * d  # in_proj, out_proj, linear1/2, norm1/2
    return fc + sa


# --------------------------------------------------------------------------------------------------------
# Reference helpers shared by the vector generator and the benchmark
# --------------------------------------------------------------------------------------------------------

def transform_images(pil_imgs, image_size: List[int]) -> torch.Tensor:
    """deployment/src/utils.transform_images without centre crop: PIL resize (BICUBIC, antialiased) to
    image_size (W, H) -> ToTensor -> ImageNet normalise -> concatenated on channels, oldest first."""
    from PIL import Image as PILImage
    if not isinstance(pil_imgs, list):
        pil_imgs = [pil_imgs]
    mean = torch.tensor(IMAGENET_MEAN, dtype=torch.float32)[:, None, None]
    std = torch.tensor(IMAGENET_STD, dtype=torch.float32)[:, None, None]
    out = []
    for img in pil_imgs:
        img = img.resize(tuple(image_size), PILImage.BICUBIC)
        arr = torch.from_numpy(np.array(img, dtype=np.uint8, copy=True))
        t = arr.view(img.size[1], img.size[0], len(img.getbands())).permute((2, 0, 1)).contiguous()
        t = t.to(dtype=torch.float32).div(255)
        t = t.sub(mean).div(std)
        out.append(t.unsqueeze(0))
    return torch.cat(out, dim=1)


class DDPMSampler:
    """diffusers 0.11.1 DDPMScheduler(num_train_timesteps=N, beta_schedule='squaredcos_cap_v2',
    clip_sample=True, prediction_type='epsilon', variance_type='fixed_small'), float32 arithmetic in the
    same order as diffusers, timesteps [N-1 .. 0] (num_inference_steps == N)."""

    def __init__(self, num_train_timesteps: int = 10, num_inference_steps: int = 10):
        def alpha_bar(t):
            return math.cos((t + 0.008) / 1.008 * math.pi / 2) ** 2
        betas = []
        for i in range(num_train_timesteps):
            t1 = i / num_train_timesteps
            t2 = (i + 1) / num_train_timesteps
            betas.append(min(1 - alpha_bar(t2) / alpha_bar(t1), 0.999))
        self.betas = torch.tensor(betas, dtype=torch.float32)
        self.alphas = 1.0 - self.betas
        self.alphas_cumprod = torch.cumprod(self.alphas, dim=0)
        self.one = torch.tensor(1.0)
        n = min(num_train_timesteps, num_inference_steps)
        self.timesteps = torch.from_numpy(
            np.arange(0, num_train_timesteps, num_train_timesteps // n)[::-1].copy())

    def step(self, model_output: torch.Tensor, t: int, sample: torch.Tensor,
             noise: Optional[torch.Tensor] = None) -> torch.Tensor:
        """One reverse step; ``noise`` is the variance noise (torch.randn of model_output's shape if None;
        unused at t == 0)."""
        t = int(t)
        alpha_prod_t = self.alphas_cumprod[t]
        alpha_prod_t_prev = self.alphas_cumprod[t - 1] if t > 0 else self.one
        beta_prod_t = 1 - alpha_prod_t
        beta_prod_t_prev = 1 - alpha_prod_t_prev
        pred_original_sample = (sample - beta_prod_t ** (0.5) * model_output) / alpha_prod_t ** (0.5)
        pred_original_sample = torch.clamp(pred_original_sample, -1, 1)
        pred_original_sample_coeff = (alpha_prod_t_prev ** (0.5) * self.betas[t]) / beta_prod_t
        current_sample_coeff = self.alphas[t] ** (0.5) * beta_prod_t_prev / beta_prod_t
        pred_prev_sample = pred_original_sample_coeff * pred_original_sample + current_sample_coeff * sample
        if t > 0:
            if noise is None:
                noise = torch.randn(model_output.shape, dtype=model_output.dtype, device=model_output.device)
            variance = (1 - alpha_prod_t_prev) / (1 - alpha_prod_t) * self.betas[t]
            variance = torch.clamp(variance, min=1e-20)
            pred_prev_sample = pred_prev_sample + (variance ** 0.5) * noise
        return pred_prev_sample


def get_action(naction: torch.Tensor, action_stats=None) -> np.ndarray:
    """train_utils.get_action: un-normalise the deltas ((x+1)/2*(max-min)+min, numpy float64), cumulative sum."""
    stats = NOMAD_ACTION_STATS if action_stats is None else action_stats
    lo = np.array(stats["min"])
    hi = np.array(stats["max"])
    ndeltas = naction.reshape(naction.shape[0], -1, 2).detach().cpu().numpy()
    ndeltas = (ndeltas + 1) / 2
    deltas = ndeltas * (hi - lo) + lo
    return np.cumsum(deltas, axis=1)


def count_parameters(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


def calibrate_batchnorm(model: nn.Module, model_type: str, seed: int, batches: int = 2, batch: int = 8) -> int:
    """Set the BatchNorm running statistics (buffers only; parameters untouched) from forward passes of the
    reference path on N(0, 1) inputs drawn from a generator seeded with ``seed``: cumulative averages of the
    batch statistics, no dropout / drop-connect.  With PyTorch's default initialisation and identity running
    statistics, GNM's and ViNT's activations vanish layer by layer and every output is the same for every
    input; after this calibration a random-init model reacts to its inputs (useful for tests and demos).
    NoMaD (GroupNorm) has no BatchNorm: nothing to do.  Returns the number of BatchNorm layers calibrated."""
    bns = [m for m in model.modules() if isinstance(m, nn.modules.batchnorm._BatchNorm)]
    if not bns:
        return 0
    d = MODEL_DEFAULTS[model_type]
    w, h = d["image_size"]
    c = getattr(model, "context_size", d["context_size"])
    gen = torch.Generator().manual_seed(int(seed))
    was_training = model.training
    model.eval()
    saved = []
    for m in bns:
        saved.append(m.momentum)
        m.reset_running_stats()
        m.momentum = None  # cumulative moving average
        m.train()
    with torch.no_grad():
        for _ in range(batches):
            obs = torch.randn(batch, 3 * (c + 1), h, w, generator=gen)
            goal = torch.randn(batch, 3, h, w, generator=gen)
            model(obs, goal)  # GNM / ViNT reference forward (only they have BatchNorm)
    for m, mom in zip(bns, saved):
        m.momentum = mom
        m.eval()
    model.train(was_training)
    return len(bns)


# --------------------------------------------------------------------------------------------------------
# Self-check
# --------------------------------------------------------------------------------------------------------

def _randomize_norm_stats(model: nn.Module, gen: torch.Generator) -> None:
    """Make BatchNorm/GroupNorm non-trivial (trained-like) so parity checks exercise them."""
    with torch.no_grad():
        for m in model.modules():
            if isinstance(m, (nn.BatchNorm2d, nn.GroupNorm)):
                m.weight.copy_(1 + 0.2 * torch.randn(m.weight.shape, generator=gen))
                m.bias.copy_(0.1 * torch.randn(m.bias.shape, generator=gen))
            if isinstance(m, nn.BatchNorm2d):
                m.running_mean.copy_(0.1 * torch.randn(m.running_mean.shape, generator=gen))
                m.running_var.copy_(0.5 + torch.rand(m.running_var.shape, generator=gen))


def self_check(model_type: str, scripted: bool = True, batch: int = 2, verbose: bool = True) -> float:
    """Split entry points (eager, and scripted if requested) vs the reference forward; returns the max error."""
    torch.manual_seed(0)
    model = build_model(model_type, policy=True)
    _randomize_norm_stats(model, torch.Generator().manual_seed(1))
    calibrate_batchnorm(model, model_type, seed=1)  # else GNM/ViNT outputs ignore the input
    model.eval()
    d = MODEL_DEFAULTS[model_type]
    w, h = d["image_size"]
    c = d["context_size"]
    gen = torch.Generator().manual_seed(2)
    obs = torch.randn(batch, 3 * (c + 1), h, w, generator=gen)
    goal = torch.randn(batch, 3, h, w, generator=gen)
    impls = [("eager", model)]
    if scripted:
        impls.append(("scripted", torch.jit.script(model)))
    worst = 0.0
    with torch.no_grad():
        if model_type in ("gnm", "vint"):
            ref_d, ref_a = model(obs, goal)
            for name, m in impls:
                if model_type == "gnm":
                    o = m.encode_context(obs)
                    g = m.encode_goal(obs, goal)
                else:
                    frames = [m.encode_frames(obs[:, 3 * i:3 * i + 3]) for i in range(c + 1)]
                    o = torch.stack(frames, dim=1)
                    g = m.encode_goal(obs[:, 3 * c:], goal)
                dd, aa = m.decode(o, g)
                err = max((dd - ref_d).abs().max().item(), (aa - ref_a).abs().max().item())
                if name == "scripted":
                    fd, fa = m(obs, goal)
                    err = max(err, (fd - ref_d).abs().max().item(), (fa - ref_a).abs().max().item())
                worst = max(worst, err)
                if verbose:
                    print(f"{model_type} {name}: max |split - reference| = {err:.3g}")
        else:
            mask = torch.tensor([0, 1][:batch] + [0] * max(0, batch - 2), dtype=torch.long)
            ref = NoMaD.forward  # the reference dispatching forward (NoMaDPolicy overrides forward)
            ref_cond = ref(model, "vision_encoder", obs_img=obs, goal_img=goal, input_goal_mask=mask)
            ref_dist = ref(model, "dist_pred_net", obsgoal_cond=ref_cond)
            sample = torch.randn(batch, d["len_traj_pred"], 2, generator=gen)
            ts = torch.tensor(7)
            ref_eps = ref(model, "noise_pred_net", sample=sample, timestep=ts, global_cond=ref_cond)
            for name, m in impls:
                frames = [m.encode_frames(obs[:, 3 * i:3 * i + 3]) for i in range(c + 1)]
                cond = m.condition(torch.stack(frames, dim=1), m.encode_goal(obs[:, 3 * c:], goal), mask)
                dist = m.distance(cond)
                eps = m.predict_noise(sample, ts.repeat(batch), cond)
                err = max((cond - ref_cond).abs().max().item(), (dist - ref_dist).abs().max().item(),
                          (eps - ref_eps).abs().max().item())
                if name == "scripted":
                    err = max(err, (m(obs, goal, mask) - ref_cond).abs().max().item())
                worst = max(worst, err)
                if verbose:
                    print(f"nomad {name}: max |split - reference| = {err:.3g}")
    return worst


if __name__ == "__main__":
    import sys
    types = sys.argv[1:] or ["gnm", "vint", "nomad"]
    bad = False
    for t in types:
        m = build_model(t)
        print(f"{t}: {count_parameters(m)} parameters "
              f"(+{unused_reference_parameter_count(t)} unused in the reference checkpoints)")
        e = self_check(t)
        if not e < 1e-5:
            print(f"FAIL {t}: {e}")
            bad = True
    sys.exit(1 if bad else 0)
