"""The siamese base of the goal-bearing network and the near-goal detector (not in the paper).

One per-view CNN encodes a panorama and its goal's; a shared FC layer over the product of
every current view's normalised features with every goal view's gives a learned match per
(view, goal view) pair. A head (``BearingNet``'s, ``NearGoalNet``'s) reads the features and
the match, at one alignment or at every quarter-turn roll of the current views.
"""

from __future__ import annotations

import torch
from torch import nn

from memnav.models.encoder import PanoramaEncoder, check_view_size

PAIR = 16
"""Features per (current view, goal view) pair."""


class SiameseViews(nn.Module):
    """Per-view CNN + view-by-view match; subclasses add ``head(a, g)``.

    Args:
        backbone, norm: the per-view encoder's (``PanoramaEncoder``).
        views: views per panorama.
        frozen: keep the encoder fixed (only the head trains).
        input_size: area-downsample views larger than this many pixels a side before the
            CNN (None: as given).
    """

    def __init__(self, backbone: str = "small", norm: str = "batch", views: int = 4,
                 frozen: bool = False, input_size: int | None = None):
        super().__init__()
        self.args = {"backbone": backbone, "norm": norm, "views": views}
        if input_size is not None:
            check_view_size(input_size, "input_size")
            self.args["input_size"] = input_size
        self.input_size = input_size
        self.encoder = PanoramaEncoder(backbone, norm, aggregation="none", views=views)
        self.frozen = frozen
        if frozen:
            self.encoder.requires_grad_(False).eval()
        self.pair = nn.Sequential(nn.Linear(self.encoder.out_dim, PAIR), nn.ReLU())

    @classmethod
    def from_stage1(cls, checkpoint: str | None, where: str, backbone: str, norm: str, **kwargs):
        """``cls(backbone, norm, **kwargs)``; with a stage-1 ``checkpoint`` (an error names
        the flag ``where``), its per-view CNN's architecture and weights instead."""
        if not checkpoint:
            return cls(backbone=backbone, norm=norm, **kwargs)
        from memnav.models.reachability import load_reachability_net

        g = load_reachability_net(checkpoint, where).g
        net = cls(backbone=g.backbone_name, norm=g.norm, **kwargs)
        net.encoder.load_state_dict(g.state_dict())
        return net

    @property
    def head_inputs(self) -> int:
        """Numbers per alignment that ``joined`` gives: both panoramas' features and the
        match."""
        v, d = self.args["views"], self.encoder.out_dim
        return 2 * v * d + v * v * PAIR

    def forward(self, rgb: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """The head's output for panoramas ``(B, V, ...)`` (uint8 or float,
        ``PanoramaEncoder``) and their goals'."""
        return self.predict(rgb, self.encode(goal))

    def predict(self, rgb: torch.Tensor, goal_features: torch.Tensor) -> torch.Tensor:
        """The head's output from panoramas ``rgb`` and goal features ``(B or 1, V, D)``
        already encoded (``encode``: a goal is fixed for an episode; one row serves every
        frame)."""
        a = self.encode(rgb)
        return self.head(a, goal_features.expand(len(a), *goal_features.shape[1:]))

    def encode(self, pano: torch.Tensor) -> torch.Tensor:
        """Per-view features ``(B, V, D)`` (no gradient into a frozen encoder)."""
        with torch.set_grad_enabled(torch.is_grad_enabled() and not self.frozen):
            return self.encoder(self.prepare(pano))

    def prepare(self, pano: torch.Tensor) -> torch.Tensor:
        """Float views ``(B, V, 3, h, w)`` in [0, 1], downsampled to ``input_size`` (what the
        CNN reads)."""
        x = PanoramaEncoder.to_float(pano) if pano.dtype == torch.uint8 else pano
        if self.input_size is not None and x.shape[-1] > self.input_size:
            b, v = x.shape[:2]
            x = nn.functional.interpolate(x.flatten(0, 1), size=self.input_size, mode="area")
            x = x.view(b, v, *x.shape[1:])
        return x

    def match(self, a: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        """``(B, V, V, PAIR)``: the learned match of current view i with goal view j."""
        an, gn = (nn.functional.normalize(x, dim=-1) for x in (a, g))
        # unit vectors' products are ~1/D per entry: scaled by D, the FC sees O(1) inputs
        return self.pair(an.unsqueeze(2) * gn.unsqueeze(1) * a.shape[-1])

    def joined(self, a: torch.Tensor, g: torch.Tensor, rolled: bool) -> torch.Tensor:
        """A head's input from per-view features ``(B, V, D)`` of both panoramas: ``(B,
        head_inputs)`` as the views are, or ``(B, V, head_inputs)`` with the current views
        (and their rows of the match) rolled to start at view k, for every k."""
        pairs = self.match(a, g)
        if not rolled:
            return torch.cat([a.flatten(1), g.flatten(1), pairs.flatten(1)], -1)
        return torch.stack([torch.cat([a.roll(-k, 1).flatten(1), g.flatten(1),
                                       pairs.roll(-k, 1).flatten(1)], -1)
                            for k in range(a.shape[1])], 1)

    def head(self, a: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def train(self, mode: bool = True) -> "SiameseViews":
        super().train(mode)
        if self.frozen:
            self.encoder.eval()
        return self
