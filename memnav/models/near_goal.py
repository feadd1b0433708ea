"""A near-goal detector: is the goal within the success radius, from a panorama and the goal's?

Not in the paper. The fine-tuned policies walk past goals (44-63 % of their failed easy
episodes pass within 1 m), and neither the goal-bearing network's distance nor stage 1's
R(x_t, goal) says "here" sharply enough to STOP on (docs/results.md). This network is trained
for exactly that question (``memnav.lit.near_goal``) on poses rendered around goals of many
procedural houses, at any heading; ``memnav.eval.stop_rule`` STOPs on its probability.

A siamese per-view CNN, a learned match of every current view with every goal view, and an
MLP scored once per quarter-turn roll of the current views; the logit is the soft maximum of
the four, so the answer does not depend on which way the agent faces (up to the views'
discretisation).
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import torch
from torch import nn

from memnav.atomic import write_bytes_atomic
from memnav.models.encoder import PanoramaEncoder, check_view_size

PAIR = 16
"""Features per (current view, goal view) pair."""
PREFIX = "net."
"""The network's weights in a near-goal stage checkpoint (``NearGoalModule.net``)."""


class NearGoalNet(nn.Module):
    """Per-view CNN -> (current views, goal views, their match) per roll -> MLP -> 1 logit.

    Args:
        backbone, norm: the per-view encoder's (``PanoramaEncoder``).
        views: views per panorama.
        input_size: area-downsample views larger than this many pixels a side before the
            CNN (None: as given).
    """

    def __init__(self, backbone: str = "small", norm: str = "batch", views: int = 4,
                 input_size: int | None = None):
        super().__init__()
        self.args = {"backbone": backbone, "norm": norm, "views": views}
        if input_size is not None:
            check_view_size(input_size, "input_size")
            self.args["input_size"] = input_size
        self.input_size = input_size
        self.encoder = PanoramaEncoder(backbone, norm, aggregation="none", views=views)
        d = self.encoder.out_dim
        self.pair = nn.Sequential(nn.Linear(d, PAIR), nn.ReLU())
        self.mlp = nn.Sequential(nn.Linear(2 * views * d + views * views * PAIR, 256),
                                 nn.ReLU(), nn.Linear(256, 64), nn.ReLU(), nn.Linear(64, 1))

    def forward(self, rgb: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """``(B,)`` logits of "within the radius" for panoramas ``(B, V, ...)`` (uint8 or
        float, ``PanoramaEncoder``) and their goals'."""
        return self.predict(rgb, self.encode(goal))

    def predict(self, rgb: torch.Tensor, goal_features: torch.Tensor) -> torch.Tensor:
        """``(B,)`` logits from panoramas and goal features ``(B or 1, V, D)`` (``encode``)."""
        a = self.encode(rgb)
        return self.head(a, goal_features.expand(len(a), *goal_features.shape[1:]))

    def encode(self, pano: torch.Tensor) -> torch.Tensor:
        """Per-view features ``(B, V, D)``."""
        x = PanoramaEncoder.to_float(pano) if pano.dtype == torch.uint8 else pano
        if self.input_size is not None and x.shape[-1] > self.input_size:
            b, v = x.shape[:2]
            x = nn.functional.interpolate(x.flatten(0, 1), size=self.input_size, mode="area")
            x = x.view(b, v, *x.shape[1:])
        return self.encoder(x)

    def head(self, a: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        """Logits from per-view features ``(B, V, D)`` of both panoramas."""
        an, gn = (nn.functional.normalize(x, dim=-1) for x in (a, g))
        # unit vectors' products are ~1/D per entry: scaled by D, the FC sees O(1) inputs
        pairs = self.pair(an.unsqueeze(2) * gn.unsqueeze(1) * a.shape[-1])  # (B, V, V, PAIR)
        v = a.shape[1]
        rolls = torch.stack([torch.cat([a.roll(-k, 1).flatten(1), g.flatten(1),
                                        pairs.roll(-k, 1).flatten(1)], -1) for k in range(v)], 1)
        # a soft maximum over the rolls: near if the views match the goal's in some alignment
        return self.mlp(rolls).squeeze(-1).logsumexp(1) - math.log(v)


def save_near_goal_net(net: NearGoalNet, path: str | Path, **info) -> None:
    """Writes ``net`` (and ``info``) atomically, for ``load_near_goal_net``."""
    buf = io.BytesIO()
    torch.save({"state_dict": net.state_dict(), "args": dict(net.args), **info}, buf)
    write_bytes_atomic(path, buf.getvalue())


def load_near_goal_net(path: str | Path, map_location="cpu") -> NearGoalNet:
    """The network a near-goal stage checkpoint (``net.*`` weights) or a
    ``save_near_goal_net`` file holds, frozen, in eval mode."""
    try:
        ckpt = torch.load(path, map_location=map_location, weights_only=False)
    except (OSError, RuntimeError, EOFError) as e:
        raise ValueError(f"near-goal checkpoint {path}: cannot be read ({e})") from e
    if not isinstance(ckpt, dict) or "state_dict" not in ckpt or "args" not in ckpt:
        raise ValueError(f"near-goal checkpoint {path}: expected a near-goal detector (a "
                         f"checkpoint of `python -m memnav.lit fit --config "
                         f"configs/near_goal/cpu.yaml`: keys 'state_dict', 'args')")
    sd = ckpt["state_dict"]
    if any(k.startswith(PREFIX) for k in sd):
        sd = {k.removeprefix(PREFIX): v for k, v in sd.items() if k.startswith(PREFIX)}
    net = NearGoalNet(**ckpt["args"])
    try:
        net.load_state_dict(sd)
    except RuntimeError as e:
        raise ValueError(f"near-goal checkpoint {path}: weights do not fit {ckpt['args']} "
                         f"({e})") from e
    net.trained = dict(ckpt.get("trained") or {})  # views, size, radius (the stage's)
    net.source = str(path)
    return net.requires_grad_(False).eval()


def check_detector(net: NearGoalNet, views: int, size: int, radius: float, where: str) -> None:
    """Errors naming ``where`` when the detector was trained for another camera or success
    radius than the one it is used with (what its checkpoint records, if anything)."""
    want = {"views": views, "size": size, "radius": radius}
    bad = {k: (v, want[k]) for k, v in getattr(net, "trained", {}).items()
           if k in want and v != want[k]}
    if bad:
        said = ", ".join(f"{k} {v} (here {w})" for k, (v, w) in bad.items())
        raise ValueError(f"{where}: the near-goal detector {getattr(net, 'source', '')} was "
                         f"trained for {said}")
