"""A goal-bearing network: where the goal lies, from a panorama and the goal's panorama.

Not in the paper. A siamese per-view CNN and a learned match of every current view with
every goal view regress the goal's straight-line bearing relative to the heading (cos, sin)
and its distance / 3 m (``memnav.lit.imitation.goal_vectors``' labels). It is trained on
expert frames by the goal-bearing stage (``memnav.lit.bearing.BearingModule``, configs/bearing/)
or ``scripts/probe_goal_bearing.py --save``; a policy can read its frozen prediction
(``AgentConfig.bearing_checkpoint``), as it reads stage 1's R(x_t, goal).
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
OUTPUTS = 3
"""cos and sin of the goal's bearing, distance / 3 m."""
DISTANCE_SCALE = 3.0
"""Metres per unit of the distance output."""
HEADS = ("flat", "rolled")
"""``BearingNet``'s heads."""
PREFIX = "bearing."
"""The network's weights in a goal-bearing stage checkpoint (``BearingModule.bearing``)."""


class BearingNet(nn.Module):
    """Per-view CNN -> (current views, goal views, their pairwise match) -> MLP -> 3.

    Args:
        backbone, norm: the per-view encoder's (``PanoramaEncoder``).
        views: views per panorama.
        frozen: keep the encoder fixed (only the head trains).
        head: ``"flat"``: one MLP on every view's features and match; ``"rolled"``: the same
            MLP once per current view k, on the views rolled to start at k, scoring "the goal
            lies in view k's quarter" (a softmax over k) and giving its bearing in that view's
            frame and its distance. Rolling the current views then turns the prediction by
            exactly a quarter turn, so no step is spent learning the four rolls apart.
        input_size: area-downsample views larger than this many pixels a side before the
            CNN (None: as given). At 32 instead of 64 a training step costs ~2.6x less.
    """

    def __init__(self, backbone: str = "small", norm: str = "batch", views: int = 4,
                 frozen: bool = False, input_size: int | None = None, head: str = "flat"):
        super().__init__()
        if head not in HEADS:
            raise ValueError(f"head: expected one of {HEADS}, got {head!r}")
        self.args = {"backbone": backbone, "norm": norm, "views": views}
        if head != "flat":
            self.args["head"] = head
        self.head_kind = head
        if input_size is not None:
            check_view_size(input_size, "input_size")
            self.args["input_size"] = input_size
        self.input_size = input_size
        self.encoder = PanoramaEncoder(backbone, norm, aggregation="none", views=views)
        self.frozen = frozen
        if frozen:
            self.encoder.requires_grad_(False).eval()
        d = self.encoder.out_dim
        self.pair = nn.Sequential(nn.Linear(d, PAIR), nn.ReLU())
        self.mlp = nn.Sequential(nn.Linear(2 * views * d + views * views * PAIR, 512),
                                 nn.ReLU(), nn.Linear(512, 256), nn.ReLU(),
                                 nn.Linear(256, OUTPUTS if head == "flat" else 4))
        # view k faces -k quarter turns from the heading (a roll by r adds r quarter turns)
        angle = -2 * math.pi * torch.arange(views) / views
        self.register_buffer("view_rot", torch.stack([torch.stack([angle.cos(), -angle.sin()], -1),
                                                      torch.stack([angle.sin(), angle.cos()], -1)],
                                                     -2), persistent=False)  # (V, 2, 2)

    def forward(self, rgb: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """``(B, 3)`` from panoramas ``(B, V, ...)`` (uint8 or float, ``PanoramaEncoder``)."""
        return self.predict(rgb, self.encode(goal))

    def predict(self, rgb: torch.Tensor, goal_features: torch.Tensor) -> torch.Tensor:
        """``(B, 3)`` from panoramas ``rgb`` and goal features ``(B or 1, V, D)`` already
        encoded (``encode``: a goal is fixed for an episode; one row serves every frame)."""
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

    def head(self, a: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        """The prediction from per-view features ``(B, V, D)`` of both panoramas."""
        an, gn = (nn.functional.normalize(x, dim=-1) for x in (a, g))
        # unit vectors' products are ~1/D per entry: scaled by D, the FC sees O(1) inputs
        pairs = self.pair(an.unsqueeze(2) * gn.unsqueeze(1) * a.shape[-1])  # (B, V, V, PAIR)
        if self.head_kind == "flat":
            return self.mlp(torch.cat([a.flatten(1), g.flatten(1), pairs.flatten(1)], -1))
        v = a.shape[1]
        rolls = [torch.cat([a.roll(-k, 1).flatten(1), g.flatten(1),
                            pairs.roll(-k, 1).flatten(1)], -1) for k in range(v)]
        out = self.mlp(torch.stack(rolls, 1))  # (B, V, 4): logit, local cos, sin, distance
        w = out[..., 0].softmax(-1)
        vec = (self.view_rot @ out[..., 1:3].unsqueeze(-1)).squeeze(-1)  # heading frame
        return torch.cat([(w.unsqueeze(-1) * vec).sum(1), (w * out[..., 3]).sum(1, True)], -1)

    def train(self, mode: bool = True) -> "BearingNet":
        super().train(mode)
        if self.frozen:
            self.encoder.eval()
        return self


def save_bearing_net(net: BearingNet, path: str | Path, **info) -> None:
    """Writes ``net`` (and ``info``, e.g. how it was trained) atomically, for
    ``load_bearing_net``."""
    buf = io.BytesIO()
    torch.save({"state_dict": net.state_dict(), "args": dict(net.args), **info}, buf)
    write_bytes_atomic(path, buf.getvalue())


def load_bearing_net(path: str | Path, map_location="cpu") -> BearingNet:
    """The network a goal-bearing stage checkpoint (``bearing.*`` weights) or a
    ``save_bearing_net`` file holds, frozen, in eval mode."""
    try:
        ckpt = torch.load(path, map_location=map_location, weights_only=False)
    except (OSError, RuntimeError, EOFError) as e:
        raise ValueError(f"bearing_checkpoint {path}: cannot be read ({e})") from e
    if not isinstance(ckpt, dict) or "state_dict" not in ckpt or "args" not in ckpt:
        raise ValueError(f"bearing_checkpoint {path}: expected a goal-bearing network (a "
                         f"checkpoint of `python -m memnav.lit fit --config "
                         f"configs/bearing/cpu.yaml`, or a scripts/probe_goal_bearing.py "
                         f"--save file: keys 'state_dict', 'args')")
    sd = ckpt["state_dict"]
    if any(k.startswith(PREFIX) for k in sd):  # the stage's checkpoint: its module's weights
        sd = {k.removeprefix(PREFIX): v for k, v in sd.items() if k.startswith(PREFIX)}
    net = BearingNet(**ckpt["args"])
    try:
        net.load_state_dict(sd)
    except RuntimeError as e:
        raise ValueError(f"bearing_checkpoint {path}: weights do not fit {ckpt['args']} "
                         f"({e})") from e
    return net.requires_grad_(False).eval()
