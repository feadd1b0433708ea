"""Goal perception: one network for where the goal lies and whether it is here (not in the
paper). It replaces the goal-bearing network and the near-goal detector with one siamese
per-view CNN and one MLP, scored once per quarter-turn roll of the current views, with
heads for the goal's bearing (which quarter, then cos, sin in that view's frame), its
distance / 3 m, and "within the success radius" (a soft maximum over the rolls, as
``NearGoalNet``'s). It is trained on one expert collection (``memnav.lit.perception``),
the one the imitation stage then reuses.

A policy reads it through the two inputs it already has: ``model.bearing_checkpoint`` and
``model.near_goal_checkpoint`` may both name a perception checkpoint (``load_bearing_net``
and ``load_near_goal_net`` then give ``BearingView`` and ``NearView`` over one shared
network).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import torch
from torch import nn

from memnav.models.checkpoints import load_net, safe_load
from memnav.models.view_match import SiameseViews

PREFIX = "perception."
"""The network's weights in a perception stage checkpoint (``PerceptionModule.perception``)."""
OUTPUTS = 4
"""cos and sin of the goal's bearing, distance / 3 m, near-goal logit."""


class GoalPerceptionNet(SiameseViews):
    """Per-view CNN -> (current views rolled to k, goal views, their match) -> MLP -> 5 per k.

    Args:
        backbone, norm, views, frozen, input_size: the siamese base's (``SiameseViews``).
        hidden: the MLP's first width.
    """

    def __init__(self, backbone: str = "small", norm: str = "batch", views: int = 4,
                 frozen: bool = False, input_size: int | None = None, hidden: int = 512):
        super().__init__(backbone, norm, views, frozen, input_size)
        self.args["hidden"] = hidden
        self.mlp = nn.Sequential(nn.Linear(self.head_inputs, hidden), nn.ReLU(),
                                 nn.Linear(hidden, 256), nn.ReLU(), nn.Linear(256, 5))
        # view k faces -k quarter turns from the heading (``BearingNet``'s rolled head)
        angle = -2 * math.pi * torch.arange(views) / views
        self.register_buffer("view_rot", torch.stack([torch.stack([angle.cos(), -angle.sin()], -1),
                                                      torch.stack([angle.sin(), angle.cos()], -1)],
                                                     -2), persistent=False)  # (V, 2, 2)

    def head(self, a: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        """``(B, 4)``: cos, sin of the goal's bearing, distance / 3 m and the near-goal logit,
        from per-view features ``(B, V, D)`` of both panoramas."""
        out = self.mlp(self.joined(a, g, rolled=True))  # (B, V, 5)
        w = out[..., 0].softmax(-1)  # which quarter the goal lies in
        vec = (self.view_rot @ out[..., 1:3].unsqueeze(-1)).squeeze(-1)  # heading frame
        near = out[..., 4].logsumexp(1, keepdim=True) - math.log(a.shape[1])
        return torch.cat([(w.unsqueeze(-1) * vec).sum(1), (w * out[..., 3]).sum(1, True), near],
                         -1)


class _View(nn.Module):
    """One of the network's answers, with the interface of the network it replaces."""

    def __init__(self, net: GoalPerceptionNet):
        super().__init__()
        self.net = net
        self.args = {"perception": dict(net.args)}

    def encode(self, pano: torch.Tensor) -> torch.Tensor:
        return self.net.encode(pano)

    def forward(self, rgb: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return self.predict(rgb, self.encode(goal))


class BearingView(_View):
    """``predict`` -> ``(B, 3)``: cos, sin, distance / 3 m (``BearingNet``'s)."""

    def predict(self, rgb: torch.Tensor, goal_features: torch.Tensor) -> torch.Tensor:
        return self.net.predict(rgb, goal_features)[:, :3]


class NearView(_View):
    """``predict`` -> ``(B,)`` logits of "within the radius" (``NearGoalNet``'s)."""

    def predict(self, rgb: torch.Tensor, goal_features: torch.Tensor) -> torch.Tensor:
        return self.net.predict(rgb, goal_features)[:, 3]


def is_perception_checkpoint(ckpt: dict) -> bool:
    sd = ckpt.get("state_dict") if isinstance(ckpt, dict) else None
    return isinstance(sd, dict) and any(k.startswith(PREFIX) for k in sd)


def load_perception_net(path: str | Path, map_location="cpu") -> tuple[GoalPerceptionNet, dict]:
    """The network a perception stage checkpoint holds, frozen, in eval mode; and the
    checkpoint (its ``trained``: views, size, radius)."""
    return load_net(path, GoalPerceptionNet, PREFIX, "perception checkpoint",
                    "a goal-perception network (a checkpoint of `python -m memnav.lit fit "
                    "--config configs/perception/cpu.yaml`", map_location)


_shared: dict[tuple[str, float, str], GoalPerceptionNet] = {}


def perception_view(path: str | Path, kind: str, map_location="cpu") -> nn.Module | None:
    """``BearingView`` (``kind="bearing"``) or ``NearView`` (``"near"``) over the network of
    a perception checkpoint, None if ``path`` is not one (its own loader then reads it and
    words any error). The bearing and near views of one file share one network."""
    try:
        ckpt = safe_load(path, map_location, f"checkpoint {path}")
    except Exception:  # noqa: BLE001 - the caller's loader reports it in its own words
        return None
    if not is_perception_checkpoint(ckpt):
        return None
    key = (str(Path(path).resolve()), os.path.getmtime(path), str(map_location))
    if key not in _shared:
        _shared[key] = load_perception_net(path, map_location)[0]
    view = (BearingView if kind == "bearing" else NearView)(_shared[key])
    view.trained = dict(ckpt.get("trained") or {})  # what ``check_detector`` compares
    view.source = str(path)
    return view

def view_from_args(args: dict, kind: str) -> nn.Module | None:
    """A ``BearingView``/``NearView`` rebuilt from ``checkpoint_extras`` args (None: the
    args are another network's)."""
    if "perception" not in args:
        return None
    return (BearingView if kind == "bearing" else NearView)(GoalPerceptionNet(**args["perception"]))
