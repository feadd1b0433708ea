"""A near-goal detector: is the goal within the success radius, from a panorama and the goal's?

Not in the paper. The fine-tuned policies walk past goals (44-63 % of their failed easy
episodes pass within 1 m), and neither the goal-bearing network's distance nor stage 1's
R(x_t, goal) says "here" sharply enough to STOP on (docs/log/2026-12-20-data-aug-stop-rule.md).
This network is trained for exactly that question (``memnav.lit.near_goal``) on poses rendered
around goals of many procedural houses, at any heading; ``memnav.eval.stop_rule`` STOPs on its
probability.

A siamese per-view CNN, a learned match of every current view with every goal view, and an
MLP scored once per quarter-turn roll of the current views; the logit is the soft maximum of
the four, so the answer does not depend on which way the agent faces (up to the views'
discretisation).
"""

from __future__ import annotations

import math
from pathlib import Path

import torch
from torch import nn

from memnav.models.checkpoints import load_net, save_net
from memnav.models.view_match import SiameseViews

PREFIX = "net."
"""The network's weights in a near-goal stage checkpoint (``NearGoalModule.net``)."""


class NearGoalNet(SiameseViews):
    """Per-view CNN -> (current views, goal views, their match) per roll -> MLP -> 1 logit.

    Args:
        backbone, norm, views, input_size: the siamese base's (``SiameseViews``); its
            ``forward(rgb, goal)`` and ``predict(rgb, goal_features)`` give ``(B,)`` logits of
            "within the radius".
    """

    def __init__(self, backbone: str = "small", norm: str = "batch", views: int = 4,
                 input_size: int | None = None):
        super().__init__(backbone, norm, views, input_size=input_size)
        self.mlp = nn.Sequential(nn.Linear(self.head_inputs, 256),
                                 nn.ReLU(), nn.Linear(256, 64), nn.ReLU(), nn.Linear(64, 1))

    def head(self, a: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        """``(B,)`` logits from per-view features ``(B, V, D)`` of both panoramas."""
        # a soft maximum over the rolls: near if the views match the goal's in some alignment
        rolls = self.mlp(self.joined(a, g, rolled=True)).squeeze(-1)  # (B, V)
        return rolls.logsumexp(1) - math.log(a.shape[1])


def save_near_goal_net(net: NearGoalNet, path: str | Path, **info) -> None:
    """Writes ``net`` (and ``info``) atomically, for ``load_near_goal_net``."""
    save_net(net, path, **info)


def load_near_goal_net(path: str | Path, map_location="cpu") -> NearGoalNet:
    """The network a near-goal stage checkpoint (``net.*`` weights) or a
    ``save_near_goal_net`` file holds, frozen, in eval mode; a goal-perception checkpoint
    gives its near-goal answer (``memnav.models.goal_perception.NearView``)."""
    from memnav.models.goal_perception import perception_view

    view = perception_view(path, "near", map_location)
    if view is not None:
        return view
    net, ckpt = load_net(path, NearGoalNet, PREFIX, "near-goal checkpoint",
                         "a near-goal detector (a checkpoint of `python -m memnav.lit fit "
                         "--config configs/near_goal/cpu.yaml`", map_location)
    net.trained = dict(ckpt.get("trained") or {})  # views, size, radius (the stage's)
    net.source = str(path)
    return net


def check_detector(net: NearGoalNet, views: int, size: int, radius: float | None,
                   where: str) -> None:
    """Errors naming ``where`` when the detector was trained for another camera or success
    radius (None: not checked) than the one it is used with (what its checkpoint records,
    if anything)."""
    want = {"views": views, "size": size, "radius": radius}
    bad = {k: (v, want[k]) for k, v in getattr(net, "trained", {}).items()
           if want.get(k) is not None and v != want[k]}
    if bad:
        said = ", ".join(f"{k} {v} (here {w})" for k, (v, w) in bad.items())
        raise ValueError(f"{where}: the near-goal detector {getattr(net, 'source', '')} was "
                         f"trained for {said}")
