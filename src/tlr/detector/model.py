"""The paper's detector (method.md section 2): a Darknet-style residual backbone (Table 1) and a
backend predicting at three scales, the deeper map upsampled and **added** to the shallower one
("ours"), or concatenated (the MF, BR, MU, MFBR ablations of Table 3).

Each output cell predicts ``[objectness, dx, dy, log w, log h, class logits (num_classes)]``;
``tlr.detector.postprocess`` decodes them in numpy for both evaluation and the runtime.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from tlr.detector.config import ModelConfig


def conv(cin: int, cout: int, k: int = 3, s: int = 1) -> nn.Sequential:
    """Conv + BatchNorm + LeakyReLU(0.1), the Darknet unit."""
    return nn.Sequential(nn.Conv2d(cin, cout, k, s, k // 2, bias=False), nn.BatchNorm2d(cout), nn.LeakyReLU(0.1, inplace=True))


class Residual(nn.Module):
    """res[1x1 c/2, 3x3 c] with an identity shortcut."""

    def __init__(self, c: int):
        super().__init__()
        self.body = nn.Sequential(conv(c, c // 2, 1), conv(c // 2, c, 3))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.body(x)


def _ch(c: int, mult: float) -> int:
    return max(8, int(round(c * mult / 8)) * 8)


class Backbone(nn.Module):
    """Table 1. Returns feature maps at strides 2, 4, 8, 16, 32 (channels 32, 64, 128, 256, 512 x mult)."""

    def __init__(self, mult: float, first_residual: bool = True):
        super().__init__()
        c = [_ch(x, mult) for x in (32, 64, 128, 256, 512)]
        self.channels = {2: c[0], 4: c[1], 8: c[2], 16: c[3], 32: c[4]}
        self.stem = conv(3, c[0], 3, 1)
        self.s2 = nn.Sequential(conv(c[0], c[0], 3, 2), *([Residual(c[0])] if first_residual else []))
        self.s4 = nn.Sequential(conv(c[0], c[1], 3, 2), Residual(c[1]))
        self.s8 = nn.Sequential(conv(c[1], c[2], 3, 2), *[Residual(c[2]) for _ in range(4)])
        self.s16 = nn.Sequential(conv(c[2], c[3], 3, 2), *[Residual(c[3]) for _ in range(4)])
        self.s32 = nn.Sequential(conv(c[3], c[4], 3, 2), *[Residual(c[4]) for _ in range(2)])

    def forward(self, x: torch.Tensor) -> dict[int, torch.Tensor]:
        f2 = self.s2(self.stem(x))
        f4 = self.s4(f2)
        f8 = self.s8(f4)
        f16 = self.s16(f8)
        f32 = self.s32(f16)
        return {2: f2, 4: f4, 8: f8, 16: f16, 32: f32}


class Fuse(nn.Module):
    """Upsample the deeper map to the shallower one's size and add (or concatenate) them."""

    def __init__(self, c_deep: int, c_shallow: int, mode: str):
        super().__init__()
        self.mode = mode
        self.reduce = conv(c_deep, c_shallow, 1)
        self.out = conv(c_shallow * (2 if mode == "concat" else 1), c_shallow, 3)

    def forward(self, deep: torch.Tensor, shallow: torch.Tensor) -> torch.Tensor:
        up = F.interpolate(self.reduce(deep), size=shallow.shape[-2:], mode="nearest")
        x = up + shallow if self.mode == "add" else torch.cat([up, shallow], 1)
        return self.out(x)


class Detector(nn.Module):
    """Backbone + multi-scale backend + one prediction head per output stride.

    Input: ``(B, 3, H, W)`` float, RGB in [0, 1]. Output: a list, one tensor per stride in
    increasing order, of shape ``(B, H/s, W/s, 5 + num_classes)`` (channels last, raw logits).
    """

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        first, mult, fusion, strides = cfg.resolved()
        self.strides = strides
        self.num_outputs = 5 + cfg.num_classes
        self.backbone = Backbone(mult, first)
        ch = self.backbone.channels
        # a fusion for every output stride below the deepest, from the next deeper output stride
        self.fuse = nn.ModuleDict({str(s): Fuse(ch[d], ch[s], fusion)
                                   for s, d in zip(strides[:-1], strides[1:])})
        self.heads = nn.ModuleDict({str(s): nn.Sequential(conv(ch[s], ch[s], 3), nn.Conv2d(ch[s], self.num_outputs, 1))
                                    for s in strides})
        self._init_bias()

    def _init_bias(self) -> None:
        import math
        for head in self.heads.values():
            final = head[-1]
            nn.init.normal_(final.weight, std=0.01)
            nn.init.zeros_(final.bias)
            final.bias.data[0] = -math.log((1 - 0.01) / 0.01)  # objectness prior 0.01

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        feats = self.backbone(x)
        maps = {}
        deepest = max(self.strides)
        maps[deepest] = feats[deepest]
        for s, d in reversed(list(zip(self.strides[:-1], self.strides[1:]))):
            maps[s] = self.fuse[str(s)](maps[d], feats[s])
        return [self.heads[str(s)](maps[s]).permute(0, 2, 3, 1) for s in self.strides]


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
