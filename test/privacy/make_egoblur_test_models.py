#!/usr/bin/env python3
"""TorchScript modules with the input/output signature of EgoBlur's released detectors (script/demo_ego_blur.py,
gen1): forward(image) with image a uint8 tensor [3, H, W] in BGR order (not normalised), returning
(boxes [N, 4] float x0 y0 x1 y1 in input pixels, labels [N] int64, scores [N] float, dims). They are NOT the real
models (those cannot be downloaded here); they let the tests check loading, the tensor layout and channel order,
the box format, NMS and the score threshold, and time the C++ side.

  blue_patch.pt    the bounding box of the pure-blue pixels (B > 200, G < 60, R < 60), score 0.97, plus a copy
                   shifted by 2 px (score 0.95: NMS must drop it) and a box elsewhere with score 0.30 (the threshold
                   must drop it); nothing when there is no blue. Refuses any input that is not uint8 [3, H, W].
  red_patch.pt     the same for pure red (R > 200, G < 60, B < 60): only right if the channels are in BGR order.
  center_box.pt    always one box, the image's centre quarter (x W/4..3W/4, y H/4..3H/4), score 0.99.
Usage: make_egoblur_test_models.py OUTDIR"""
import os
import sys
from typing import List, Tuple

import torch


def check(image: torch.Tensor):
    if image.dim() != 3 or image.size(0) != 3 or image.dtype != torch.uint8:
        raise RuntimeError("expected a uint8 tensor [3, H, W] (BGR)")


class Patch(torch.nn.Module):
    def __init__(self, channel: int):
        super().__init__()
        self.channel = channel  # 0: blue, 2: red (BGR order)
        self.other_a = 1
        self.other_b = 2 if channel == 0 else 0

    def forward(self, image: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor, List[int]]:
        check(image)
        h, w = image.size(1), image.size(2)
        x = image.to(torch.int32)
        mask = (x[self.channel] > 200) & (x[self.other_a] < 60) & (x[self.other_b] < 60)
        nz = torch.nonzero(mask)
        if nz.size(0) == 0:
            return torch.zeros((0, 4)), torch.zeros((0,), dtype=torch.int64), torch.zeros((0,)), [h, w]
        y0 = nz[:, 0].min().to(torch.float32)
        y1 = nz[:, 0].max().to(torch.float32) + 1.0
        x0 = nz[:, 1].min().to(torch.float32)
        x1 = nz[:, 1].max().to(torch.float32) + 1.0
        box = torch.stack([x0, y0, x1, y1])
        shifted = box + 2.0
        far = torch.tensor([0.0, 0.0, 8.0, 8.0])
        boxes = torch.stack([box, shifted, far])
        scores = torch.tensor([0.97, 0.95, 0.30])
        return boxes, torch.zeros((3,), dtype=torch.int64), scores, [h, w]


class CenterBox(torch.nn.Module):
    def forward(self, image: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor, List[int]]:
        check(image)
        h, w = image.size(1), image.size(2)
        boxes = torch.tensor([[w / 4.0, h / 4.0, 3.0 * w / 4.0, 3.0 * h / 4.0]])
        return boxes, torch.zeros((1,), dtype=torch.int64), torch.tensor([0.99]), [h, w]


def main():
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    for name, module in (("blue_patch.pt", Patch(0)), ("red_patch.pt", Patch(2)), ("center_box.pt", CenterBox())):
        torch.jit.script(module).save(os.path.join(out, name + ".partial"))
        os.replace(os.path.join(out, name + ".partial"), os.path.join(out, name))
    print("wrote blue_patch.pt, red_patch.pt, center_box.pt to " + out)


if __name__ == "__main__":
    main()
