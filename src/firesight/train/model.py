"""The compact fire/smoke segmentation network (PyTorch side; run time uses its ONNX export).

A small encoder–decoder of depthwise-separable convolutions (MobileNet-style blocks):
encoder strides 2, 4, 8, 16, 32 with a global context gate at 1/32, a decoder that upsamples
×2 four times with skip connections, and a 1×1 head giving **two logit maps** (fire, smoke)
at **1/2 of the input resolution** (a quarter-resolution output lost distant fires, issue 13).
The input is float32 RGB in [0, 1], N×3×H×W with H, W multiples of :data:`STRIDE`; the
per-channel normalisation is part of the network, so the exported graph takes plain [0, 1].
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F  # noqa: N812

__all__ = ["FireSmokeNet", "LogitMean", "STRIDE", "CLASSES", "count_parameters"]

STRIDE = 32
"""Input height and width must be multiples of this (the runtime pads)."""
CLASSES = ("fire", "smoke")
"""Output channel order."""
MEAN = (0.45, 0.42, 0.40)
STD = (0.27, 0.26, 0.27)


def _conv_bn(cin: int, cout: int, k: int = 3, stride: int = 1, groups: int = 1,
             dilation: int = 1, act: bool = True) -> nn.Sequential:
    pad = dilation * (k // 2)
    layers: list[nn.Module] = [
        nn.Conv2d(cin, cout, k, stride, pad, dilation=dilation, groups=groups, bias=False),
        nn.BatchNorm2d(cout),
    ]
    if act:
        layers.append(nn.ReLU(inplace=True))
    return nn.Sequential(*layers)


class DSBlock(nn.Module):
    """Depthwise 3×3 (stride) → pointwise 1×1; residual when shapes agree."""

    def __init__(self, cin: int, cout: int, stride: int = 1):
        super().__init__()
        self.dw = _conv_bn(cin, cin, 3, stride, groups=cin)
        self.pw = _conv_bn(cin, cout, 1, act=False)
        self.residual = stride == 1 and cin == cout

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.pw(self.dw(x))
        if self.residual:
            y = y + x
        return F.relu(y)


class FireSmokeNet(nn.Module):
    """Encoder–decoder → (N, 2, H/2, W/2) logits; ``width`` scales every channel count."""

    def __init__(self, width: float = 1.0):
        super().__init__()

        def c(n: int) -> int:
            return max(8, int(round(n * width / 8)) * 8)

        c1, c2, c3, c4, c5 = c(16), c(32), c(48), c(96), c(128)
        self.register_buffer("mean", torch.tensor(MEAN).view(1, 3, 1, 1))
        self.register_buffer("std", torch.tensor(STD).view(1, 3, 1, 1))
        self.stem = _conv_bn(3, c1, 3, 2)                                   # 1/2
        self.enc2 = nn.Sequential(DSBlock(c1, c2, 2), DSBlock(c2, c2))     # 1/4
        self.enc3 = nn.Sequential(DSBlock(c2, c3, 2), DSBlock(c3, c3))     # 1/8
        self.enc4 = nn.Sequential(DSBlock(c3, c4, 2), DSBlock(c4, c4))     # 1/16
        self.enc5 = nn.Sequential(DSBlock(c4, c5, 2), DSBlock(c5, c5))     # 1/32 (context)
        self.ctx = nn.Sequential(nn.AdaptiveAvgPool2d(1), nn.Conv2d(c5, c5, 1), nn.Sigmoid())
        self.lat4 = _conv_bn(c4, c4, 1)
        self.dec4 = nn.Sequential(_conv_bn(c5, c4, 1), DSBlock(c4, c4))
        self.lat3 = _conv_bn(c3, c3, 1)
        self.lat2 = _conv_bn(c2, c2, 1)
        self.lat1 = _conv_bn(c1, c1, 1)
        self.dec3 = nn.Sequential(_conv_bn(c4, c3, 1), DSBlock(c3, c3))
        self.dec2 = nn.Sequential(_conv_bn(c3, c2, 1), DSBlock(c2, c2))
        self.dec1 = nn.Sequential(_conv_bn(c2, c1, 1), DSBlock(c1, c1))
        self.head = nn.Conv2d(c1, len(CLASSES), 1)
        nn.init.constant_(self.head.bias, -3.0)  # start from "rarely fire/smoke"

    @staticmethod
    def _up(x: torch.Tensor) -> torch.Tensor:
        return F.interpolate(x, scale_factor=2.0, mode="bilinear", align_corners=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = (x - self.mean) / self.std
        s1 = self.stem(x)
        s2 = self.enc2(s1)
        s3 = self.enc3(s2)
        s4 = self.enc4(s3)
        s5 = self.enc5(s4)
        s5 = s5 * self.ctx(s5)  # global context gate (squeeze–excitation on the whole frame)
        d4 = self.dec4(self._up(s5)) + self.lat4(s4)
        d3 = self.dec3(self._up(d4)) + self.lat3(s3)
        d2 = self.dec2(self._up(d3)) + self.lat2(s2)
        d1 = self.dec1(self._up(d2)) + self.lat1(s1)
        return self.head(d1)


class LogitMean(nn.Module):
    """An ensemble: the mean of its members' logits (members of one architecture, trained with
    different seeds). Exported as one graph, so the run time sees a single model file."""

    def __init__(self, members: list[nn.Module]):
        super().__init__()
        self.members = nn.ModuleList(members)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.stack([m(x) for m in self.members]).mean(0)


def count_parameters(model: nn.Module) -> int:
    return int(sum(p.numel() for p in model.parameters()))
