"""Panorama encoders: a per-view CNN with shared weights, then an aggregation over views.

``ResNet18`` follows He et al. (2016) with BasicBlocks [2, 2, 2, 2], trained from scratch (no
weight downloads). Normalisation is configurable: GroupNorm for RL, where BatchNorm's
running statistics drift between acting and updating; BatchNorm is fine for stage 1.
``SmallCNN`` is a four-layer network sized for CPU experiments. Aggregation ``sum`` is
invariant to rotating the panorama (rolling the views); ``cat+fc`` keeps their order.
Both backbones run their convolutions on channels-last (NHWC) tensors: oneDNN's kernels on a
CPU are 1.6x faster for the small CNN's forward and backward than on NCHW, cuDNN's are the
ones mixed precision uses, and uint8 panoramas arrive in that layout anyway.
"""

from __future__ import annotations

from typing import Literal

import torch
from torch import nn

MIN_VIEW_SIZE = 8
"""The smallest view side (pixels) memnav takes. Both encoders bring 8 px down to a single
feature cell (``SmallCNN`` after three stride-2 layers, ``ResNet18`` after its stem, pool and
first strided stage), so a smaller view leaves the remaining layers nothing to resolve; it
is also the smallest size the tests run."""

Norm = Literal["group", "batch"]


def to_channels_last(x: torch.Tensor, enabled: bool = True) -> torch.Tensor:
    """``x`` (N, C, H, W) laid out channels-last (a copy only where it is not already)."""
    return x.contiguous(memory_format=torch.channels_last) if enabled else x.contiguous()
Aggregation = Literal["sum", "cat+fc", "none"]


def check_view_size(size: object, where: str) -> None:
    """Refuses a view side the encoders cannot use; ``where`` names the option."""
    if isinstance(size, bool) or not isinstance(size, int) or size < MIN_VIEW_SIZE:
        raise ValueError(f"{where}: {size!r} pixels per view side is below what the encoders "
                         f"take; use at least {MIN_VIEW_SIZE} (the CPU configs use 64, the "
                         f"paper 128)")


def norm_layer(kind: Norm, channels: int) -> nn.Module:
    if kind == "batch":
        return nn.BatchNorm2d(channels)
    if kind == "group":
        return nn.GroupNorm(min(32, channels // 4) or 1, channels)
    raise ValueError(f"norm: expected 'group' or 'batch', got {kind!r}")


class BasicBlock(nn.Module):
    def __init__(self, cin: int, cout: int, stride: int, norm: Norm):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.n1 = norm_layer(norm, cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.n2 = norm_layer(norm, cout)
        self.down = None
        if stride != 1 or cin != cout:
            self.down = nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False),
                                      norm_layer(norm, cout))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = torch.relu(self.n1(self.conv1(x)))
        out = self.n2(self.conv2(out))
        return torch.relu(out + (x if self.down is None else self.down(x)))


class ResNet18(nn.Module):
    """ResNet18 trunk: image (N, 3, H, W) in [0, 1] -> (N, 512) after global pooling."""

    out_dim = 512
    channels_last = True
    """Convolve in channels-last layout (the same numbers up to float rounding)."""

    def __init__(self, norm: Norm = "group", width: int = 64):
        super().__init__()
        self.stem = nn.Sequential(nn.Conv2d(3, width, 7, 2, 3, bias=False),
                                  norm_layer(norm, width), nn.ReLU(inplace=True),
                                  nn.MaxPool2d(3, 2, 1))
        layers, cin = [], width
        for k, mult in enumerate((1, 2, 4, 8)):
            cout = width * mult
            layers += [BasicBlock(cin, cout, 1 if k == 0 else 2, norm),
                       BasicBlock(cout, cout, 1, norm)]
            cin = cout
        self.layers = nn.Sequential(*layers)
        self.out_dim = cin
        self.pool = nn.AdaptiveAvgPool2d(1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = to_channels_last(x, self.channels_last)
        return self.pool(self.layers(self.stem(x))).flatten(1)


class SmallCNN(nn.Module):
    """A small CNN for CPU-sized configs: (N, 3, H, W) -> (N, out_dim)."""

    channels_last = True
    """Convolve in channels-last layout (the same numbers up to float rounding)."""

    def __init__(self, norm: Norm = "group", out_dim: int = 256, width: int = 32):
        super().__init__()
        chans = [3, width, width * 2, width * 4, width * 4]
        layers = []
        for cin, cout in zip(chans[:-1], chans[1:]):
            layers += [nn.Conv2d(cin, cout, 3, 2, 1, bias=False), norm_layer(norm, cout),
                       nn.ReLU(inplace=True)]
        self.features = nn.Sequential(*layers, nn.AdaptiveAvgPool2d(2), nn.Flatten())
        self.fc = nn.Sequential(nn.Linear(chans[-1] * 4, out_dim), nn.ReLU(inplace=True))
        self.out_dim = out_dim

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc(self.features(to_channels_last(x, self.channels_last)))


MEAN = torch.tensor([0.5, 0.5, 0.5]).view(1, 3, 1, 1)
STD = torch.tensor([0.25, 0.25, 0.25]).view(1, 3, 1, 1)


class PanoramaEncoder(nn.Module):
    """Encodes panoramas ``(B, V, H, W, 3)`` uint8 (or ``(B, V, 3, H, W)`` float in [0, 1]).

    Args:
        backbone: ``"resnet18"`` or ``"small"``.
        norm: ``"group"`` (RL) or ``"batch"`` (stage 1 may use it).
        aggregation: ``"sum"`` over views (rotation invariant), ``"cat+fc"`` (concatenate the
            views' features, then a linear layer to ``out_dim``) or ``"none"`` (``(B, V, D)``).
        views: number of views (needed by ``cat+fc``).
        out_dim: output size for ``cat+fc`` (defaults to the backbone's feature size).
    """

    def __init__(self, backbone: str = "resnet18", norm: Norm = "group",
                 aggregation: Aggregation = "sum", views: int = 4, out_dim: int | None = None):
        super().__init__()
        if backbone == "resnet18":
            self.backbone: nn.Module = ResNet18(norm)
        elif backbone == "small":
            self.backbone = SmallCNN(norm)
        else:
            raise ValueError(f"backbone: expected 'resnet18' or 'small', got {backbone!r}")
        if aggregation not in ("sum", "cat+fc", "none"):
            raise ValueError(f"aggregation: expected 'sum', 'cat+fc' or 'none', got {aggregation!r}")
        self.aggregation, self.views = aggregation, views
        self.backbone_name, self.norm = backbone, norm  # to rebuild it per view (stage 1 -> 2)
        feat = self.backbone.out_dim
        self.fc = None
        if aggregation == "cat+fc":
            self.fc = nn.Sequential(nn.Linear(views * feat, out_dim or feat), nn.ReLU(inplace=True))
        self.out_dim = (out_dim or feat) if aggregation == "cat+fc" else feat
        self.register_buffer("mean", MEAN.clone(), persistent=False)
        self.register_buffer("std", STD.clone(), persistent=False)

    @staticmethod
    def to_float(pano: torch.Tensor) -> torch.Tensor:
        """uint8 ``(..., V, H, W, 3)`` -> float ``(..., V, 3, H, W)`` in [0, 1]."""
        return pano.movedim(-1, -3).float() / 255.0

    def forward(self, pano: torch.Tensor) -> torch.Tensor:
        x = self.to_float(pano) if pano.dtype == torch.uint8 else pano
        b, v = x.shape[:2]
        if v != self.views and self.aggregation == "cat+fc":
            raise ValueError(f"expected {self.views} views, got {v}")
        feats = self.backbone((x.flatten(0, 1) - self.mean) / self.std).view(b, v, -1)
        if self.aggregation == "sum":
            return feats.sum(1)
        if self.aggregation == "cat+fc":
            return self.fc(feats.flatten(1))
        return feats
