"""Per-view data augmentation (paper §V-A): random resized crop and colour jitter.

Parameters are drawn independently for every view of every sample: the views are flattened
into kornia's batch dimension, and kornia samples each batch element's parameters on its own.
Everything runs batched on the tensor's device. Disabled, the module is an exact identity.
Reproducible under ``torch.manual_seed`` (kornia and the jitter draw from torch's generator).
The crop is kornia's; the colour jitter is one colour matrix per view (models/color_jitter.py),
~45x faster on a CPU than kornia's HSV-based ColorJitter with the same factor ranges.
"""

from __future__ import annotations

import kornia.augmentation as K
import torch
from torch import nn

from memnav.models.color_jitter import LinearColorJitter


class PanoramaAugment(nn.Module):
    """Augments float panoramas ``(B, V, 3, H, W)`` in [0, 1] (or uint8 ``(B, V, H, W, 3)``).

    Args:
        enabled: off gives the input back unchanged.
        crop_scale: area range of the random resized crop (paper: at least 0.8).
        jitter: brightness, contrast, saturation and hue strength (paper: 0.2 each).
    """

    def __init__(self, enabled: bool = True, crop_scale: tuple[float, float] = (0.8, 1.0),
                 jitter: float = 0.2):
        super().__init__()
        self.enabled = enabled
        self.crop_scale, self.jitter = tuple(crop_scale), jitter
        self.color = LinearColorJitter(jitter, jitter, jitter, jitter)
        self._crops: dict[tuple[int, int], nn.Module] = {}

    def _crop(self, size: tuple[int, int]) -> nn.Module:
        if size not in self._crops:
            self._crops[size] = K.RandomResizedCrop(size, scale=self.crop_scale, ratio=(0.9, 1.1),
                                                    p=1.0, same_on_batch=False)
        return self._crops[size]

    def forward(self, pano: torch.Tensor) -> torch.Tensor:
        if not self.enabled:
            return pano
        uint8 = pano.dtype == torch.uint8
        x = pano.movedim(-1, -3).float() / 255.0 if uint8 else pano
        b, v, c, h, w = x.shape
        out = self.color(self._crop((h, w)).to(x.device)(x.reshape(b * v, c, h, w)))
        out = out.reshape(b, v, c, h, w)
        if uint8:
            return (out * 255.0).round().to(torch.uint8).movedim(-3, -1)
        return out
