"""A goal-bearing network: where the goal lies, from a panorama and the goal's panorama.

Not in the paper. A siamese per-view CNN and a learned match of every current view with
every goal view regress the goal's straight-line bearing relative to the heading (cos, sin)
and its distance / 3 m (``memnav.lit.imitation.goal_vectors``' labels). It is trained on
expert frames by the goal-bearing stage (``memnav.lit.bearing.BearingModule``, configs/bearing/)
or ``scripts/probe_goal_bearing.py --save``; a policy can read its frozen prediction
(``AgentConfig.bearing_checkpoint``), as it reads stage 1's R(x_t, goal).
"""

from __future__ import annotations

import math
from pathlib import Path

import torch
from torch import nn

from memnav.models.checkpoints import load_net, save_net
from memnav.models.view_match import SiameseViews

OUTPUTS = 3
"""cos and sin of the goal's bearing, distance / 3 m."""
DISTANCE_SCALE = 3.0
"""Metres per unit of the distance output."""
HEADS = ("flat", "rolled")
"""``BearingNet``'s heads."""
PREFIX = "bearing."
"""The network's weights in a goal-bearing stage checkpoint (``BearingModule.bearing``)."""


class BearingNet(SiameseViews):
    """Per-view CNN -> (current views, goal views, their pairwise match) -> MLP -> 3.

    Args:
        backbone, norm, views, frozen, input_size: the siamese base's (``SiameseViews``). At
            an ``input_size`` of 32 instead of 64 a training step costs ~2.6x less.
        head: ``"flat"``: one MLP on every view's features and match; ``"rolled"``: the same
            MLP once per current view k, on the views rolled to start at k, scoring "the goal
            lies in view k's quarter" (a softmax over k) and giving its bearing in that view's
            frame and its distance. Rolling the current views then turns the prediction by
            exactly a quarter turn, so no step is spent learning the four rolls apart.
    """

    def __init__(self, backbone: str = "small", norm: str = "batch", views: int = 4,
                 frozen: bool = False, input_size: int | None = None, head: str = "flat"):
        if head not in HEADS:
            raise ValueError(f"head: expected one of {HEADS}, got {head!r}")
        super().__init__(backbone, norm, views, frozen, input_size)
        if head != "flat":
            self.args["head"] = head
        self.head_kind = head
        self.mlp = nn.Sequential(nn.Linear(self.head_inputs, 512),
                                 nn.ReLU(), nn.Linear(512, 256), nn.ReLU(),
                                 nn.Linear(256, OUTPUTS if head == "flat" else 4))
        # view k faces -k quarter turns from the heading (a roll by r adds r quarter turns)
        angle = -2 * math.pi * torch.arange(views) / views
        self.register_buffer("view_rot", torch.stack([torch.stack([angle.cos(), -angle.sin()], -1),
                                                      torch.stack([angle.sin(), angle.cos()], -1)],
                                                     -2), persistent=False)  # (V, 2, 2)

    def head(self, a: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        """``(B, 3)``: cos, sin of the goal's bearing and distance / 3 m, from per-view
        features ``(B, V, D)`` of both panoramas (``forward``, ``predict``: from panoramas)."""
        if self.head_kind == "flat":
            return self.mlp(self.joined(a, g, rolled=False))
        out = self.mlp(self.joined(a, g, rolled=True))  # (B, V, 4): logit, cos, sin, distance
        w = out[..., 0].softmax(-1)
        vec = (self.view_rot @ out[..., 1:3].unsqueeze(-1)).squeeze(-1)  # heading frame
        return torch.cat([(w.unsqueeze(-1) * vec).sum(1), (w * out[..., 3]).sum(1, True)], -1)


def save_bearing_net(net: BearingNet, path: str | Path, **info) -> None:
    """Writes ``net`` (and ``info``, e.g. how it was trained) atomically, for
    ``load_bearing_net``."""
    save_net(net, path, **info)


def load_bearing_net(path: str | Path, map_location="cpu") -> BearingNet:
    """The network a goal-bearing stage checkpoint (``bearing.*`` weights) or a
    ``save_bearing_net`` file holds, frozen, in eval mode; a goal-perception checkpoint
    gives its bearing (``memnav.models.goal_perception.BearingView``)."""
    from memnav.models.goal_perception import perception_view

    view = perception_view(path, "bearing", map_location)
    if view is not None:
        return view
    return load_net(path, BearingNet, PREFIX, "bearing_checkpoint",
                    "a goal-bearing network (a checkpoint of `python -m memnav.lit fit "
                    "--config configs/bearing/cpu.yaml`, or a scripts/probe_goal_bearing.py "
                    "--save file", map_location)[0]
