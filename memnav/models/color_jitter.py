"""Colour jitter (brightness, contrast, saturation, hue) as one colour matrix and offset per image.

kornia's ColorJitter shifts hue through HSV and back, pixel by pixel: on a 2-core CPU it runs at
~600 views of 64² a second (docs/log/2026-12-20-stop-cost-lt-memory.md), the data-augmentation
variant's bottleneck. Each of the four adjustments is affine in RGB, so their composition is one
matrix and one offset per image, applied by a single batched matmul:

- brightness ``b``: ``x -> b x`` (torchvision's multiplicative factor);
- contrast ``c``: ``x -> c x + (1 - c) mean(grey(x))``, the image's mean grey;
- saturation ``s``: ``x -> s x + (1 - s) grey(x)``, ``grey = w . x`` with ITU-R 601 luma ``w``;
- hue ``h`` (turns): a rotation about the grey axis by ``2 pi h``, the W3C filter-effects
  ``hueRotate`` matrix (it keeps Rec. 709 luma and greys; HSV's shift keeps max and min).

Brightness, contrast and saturation equal kornia's (torchvision's) formulas applied in that order
wherever no channel leaves [0, 1] midway: torchvision clamps after every step and this clamps once
at the end. Factors are drawn as kornia's ColorJitter draws them, independently per image:
``b, c, s ~ U[max(0, 1 - j), 1 + j]``, ``h ~ U[-j, j]``.
"""

from __future__ import annotations

import math

import torch
from torch import nn

LUMA = (0.299, 0.587, 0.114)  # kornia.color.rgb_to_grayscale's weights


def hue_rotation(turns: torch.Tensor) -> torch.Tensor:
    """``(N, 3, 3)`` W3C ``hueRotate`` matrices for hue shifts of ``turns`` (of a full circle)."""
    a = turns.to(torch.float32) * (2.0 * math.pi)
    cos, sin = torch.cos(a)[:, None, None], torch.sin(a)[:, None, None]
    rows = {"device": turns.device}
    base = torch.tensor([[0.213, 0.715, 0.072]] * 3, **rows)
    cos_m = torch.tensor([[0.787, -0.715, -0.072], [-0.213, 0.285, -0.072],
                          [-0.213, -0.715, 0.928]], **rows)
    sin_m = torch.tensor([[-0.213, -0.715, 0.928], [0.143, 0.140, -0.283],
                          [-0.787, 0.715, 0.072]], **rows)
    return base + cos * cos_m + sin * sin_m


def jitter_affine(brightness: torch.Tensor, contrast: torch.Tensor, saturation: torch.Tensor,
                  hue: torch.Tensor, mean_grey: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The ``(N, 3, 3)`` matrix ``A`` and ``(N, 3)`` offset ``o`` with ``jitter(x) = A x + o``.

    Args:
        brightness, contrast, saturation: ``(N,)`` factors (1 leaves the image as it is).
        hue: ``(N,)`` hue shifts in turns (0 leaves it).
        mean_grey: ``(N,)`` mean grey level of each input image (contrast's pivot).
    """
    w = torch.tensor(LUMA, device=hue.device)
    eye = torch.eye(3, device=hue.device)
    s = saturation[:, None, None]
    sat = s * eye + (1.0 - s) * w.expand(3, 3)  # every row w: grey(x) in each channel
    scale = (brightness * contrast)[:, None, None]
    matrix = hue_rotation(hue) @ sat * scale
    # the contrast pivot (1 - c) b m is grey, and saturation and hue both map grey to itself
    offset = ((1.0 - contrast) * brightness * mean_grey)[:, None].expand(-1, 3)
    return matrix, offset


class LinearColorJitter(nn.Module):
    """Random colour jitter on float images ``(N, 3, H, W)`` in [0, 1], one draw per image.

    Args:
        brightness, contrast, saturation: factors drawn from ``[max(0, 1 - j), 1 + j]``.
        hue: shifts drawn from ``[-hue, hue]`` turns (at most 0.5).
    """

    def __init__(self, brightness: float = 0.2, contrast: float = 0.2, saturation: float = 0.2,
                 hue: float = 0.2):
        super().__init__()
        if not 0.0 <= hue <= 0.5:
            raise ValueError(f"LinearColorJitter: hue={hue} must lie in [0, 0.5] turns")
        for name, j in (("brightness", brightness), ("contrast", contrast),
                        ("saturation", saturation)):
            if j < 0:
                raise ValueError(f"LinearColorJitter: {name}={j} must be >= 0")
        self.ranges = [(max(0.0, 1.0 - j), 1.0 + j) for j in (brightness, contrast, saturation)]
        self.ranges.append((-hue, hue))

    def draw(self, n: int) -> list[torch.Tensor]:
        """``n`` draws of (brightness, contrast, saturation, hue) from torch's generator."""
        u = torch.rand(4, n)
        return [lo + (hi - lo) * u[i] for i, (lo, hi) in enumerate(self.ranges)]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # drawn on the CPU generator, so a seed gives the same jitter on every device
        return self.apply(x, *(f.to(x.device) for f in self.draw(x.shape[0])))

    @staticmethod
    def apply(x: torch.Tensor, brightness: torch.Tensor, contrast: torch.Tensor,
              saturation: torch.Tensor, hue: torch.Tensor) -> torch.Tensor:
        """Jitter ``x`` ``(N, 3, H, W)`` with the given per-image factors, clamped to [0, 1]."""
        n, c, h, w = x.shape
        if c != 3:
            raise ValueError(f"LinearColorJitter: expected 3 colour channels, got {tuple(x.shape)}")
        flat = x.reshape(n, 3, h * w)
        luma = torch.tensor(LUMA, dtype=x.dtype, device=x.device)
        mean_grey = torch.einsum("c,nc->n", luma, flat.mean(-1))
        matrix, offset = jitter_affine(brightness, contrast, saturation, hue, mean_grey)
        out = torch.baddbmm(offset.to(x.dtype)[:, :, None], matrix.to(x.dtype), flat)
        return out.clamp_(0.0, 1.0).reshape(n, 3, h, w)
