"""The state classifier: a small CNN on a 32x32 crop -> logits (red, yellow, green, off, and
red_yellow where it was trained with that class)."""

from __future__ import annotations

import torch
from torch import nn


def _block(cin: int, cout: int, stride: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class StateNet(nn.Module):
    """Five 3x3 convolutions (three of stride 2: 32 -> 16 -> 8 -> 4 px), global average and max
    pooling, one linear layer. Input: RGB in 0..1, (N, 3, S, S); output: (N, classes) logits. At width
    16 about 5.8 M multiply-adds a crop: it runs on every tracked light on every frame."""

    def __init__(self, width: int = 16, num_classes: int = 4):
        super().__init__()
        w = width
        self.features = nn.Sequential(_block(3, w, 1), _block(w, 2 * w, 2), _block(2 * w, 2 * w, 1),
                                      _block(2 * w, 4 * w, 2), _block(4 * w, 4 * w, 2))
        self.head = nn.Sequential(nn.Dropout(0.2), nn.Linear(8 * w, num_classes))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        f = self.features(x)
        # the lit lamp is a few bright pixels: max pooling keeps them, the mean keeps the context
        return self.head(torch.cat([f.mean((2, 3)), f.amax((2, 3))], 1))
