"""Siamese reachability network R(x_i, x_j) = f(g(x_i), g(x_j)) (paper §IV-C.1, appendix A).

g embeds a panorama (encoder with ``sum`` aggregation); f is an MLP with two hidden layers of
512 and ReLU on the concatenated embeddings, giving the probability that x_j is reachable
from x_i within k steps. Memory look-ups embed the current observation once and compare it
against every stored embedding with ``compare``.
"""

from __future__ import annotations

import inspect
from pathlib import Path

import torch
from torch import nn

from memnav.models.checkpoints import STAGE1, read_checkpoint, require_kind
from memnav.models.encoder import Norm, PanoramaEncoder


class ReachabilityNet(nn.Module):
    """Args:
        backbone: ``"resnet18"`` (paper) or ``"small"`` (CPU configs).
        norm: encoder normalisation (``"batch"`` allowed here, ``"group"`` for RL reuse).
        views: views per panorama.
        hidden: width of f's two hidden layers (paper: 512).
        pair_features: f's input: ``"cat"`` = [g_i, g_j] (paper), or ``"symmetric"`` =
            [g_i, g_j, |g_i - g_j|, g_i * g_j], which makes similarity easier to learn
            from little data (used by the CPU-sized configs).
    """

    def __init__(self, backbone: str = "resnet18", norm: Norm = "batch", views: int = 4,
                 hidden: int = 512, pair_features: str = "cat"):
        super().__init__()
        if pair_features not in ("cat", "symmetric"):
            raise ValueError(f"pair_features: expected 'cat' or 'symmetric', got {pair_features!r}")
        self.pair_features = pair_features
        self.args = dict(backbone=backbone, norm=norm, views=views, hidden=hidden,
                         pair_features=pair_features)
        """The constructor's arguments: a stage-2 checkpoint records them to rebuild the net."""
        self.g = PanoramaEncoder(backbone, norm, aggregation="sum", views=views)
        d = self.g.out_dim
        n_in = 2 * d if pair_features == "cat" else 4 * d
        self.f = nn.Sequential(nn.Linear(n_in, hidden), nn.ReLU(inplace=True),
                               nn.Linear(hidden, hidden), nn.ReLU(inplace=True),
                               nn.Linear(hidden, 1))
        self.embed_dim = d

    def embed(self, pano: torch.Tensor) -> torch.Tensor:
        """g(x): ``(B, V, ...)`` panoramas -> ``(B, D)`` embeddings."""
        return self.g(pano)

    def logits(self, e1: torch.Tensor, e2: torch.Tensor) -> torch.Tensor:
        """f's logit for embedding pairs ``(N, D)`` x ``(N, D)`` -> ``(N,)``."""
        feats = [e1, e2] if self.pair_features == "cat" else [e1, e2, (e1 - e2).abs(), e1 * e2]
        return self.f(torch.cat(feats, -1)).squeeze(-1)

    def forward(self, x1: torch.Tensor, x2: torch.Tensor) -> torch.Tensor:
        """Logits of R(x1, x2) for two batches of panoramas."""
        return self.logits(self.embed(x1), self.embed(x2))

    @torch.no_grad()
    def compare(self, query: torch.Tensor, memory: torch.Tensor) -> torch.Tensor:
        """R(query, m) for each row of ``memory``: ``(D,)`` x ``(N, D)`` -> ``(N,)`` in [0, 1].

        With a batch of queries ``(B, D)`` and memories ``(B, N, D)``, returns ``(B, N)``.
        """
        if query.dim() == 1:
            return torch.sigmoid(self.logits(query.expand_as(memory), memory))
        q = query.unsqueeze(1).expand_as(memory)
        return torch.sigmoid(self.logits(q, memory))


def load_reachability_net(path: str | Path, label: str = "") -> ReachabilityNet:
    """The network of a stage-1 checkpoint (``ReachabilityModule``'s, written by Lightning),
    read without Lightning: its hyperparameters give the architecture, ``net.*`` the weights.
    Errors name the file (after ``label``, e.g. the option that gave it), what it is and
    that a stage-1 checkpoint was expected."""
    ckpt = read_checkpoint(path, STAGE1, label)
    require_kind(ckpt, path, (STAGE1,), label)
    hp, sd = ckpt.get("hyper_parameters"), ckpt["state_dict"]
    if not isinstance(hp, dict):
        raise ValueError(f"{label} {path}: no hyper_parameters (the architecture); expected "
                         f"{STAGE1}".strip())
    names = inspect.signature(ReachabilityNet).parameters
    net = ReachabilityNet(**{k: hp[k] for k in names if k in hp})
    weights = {k.removeprefix("net."): v for k, v in sd.items() if k.startswith("net.")}
    try:
        net.load_state_dict(weights)
    except RuntimeError as e:  # missing, unexpected or misshapen keys
        raise ValueError(f"{label} {path}: its net.* weights do not fit the architecture its "
                         f"hyper_parameters give: {e}".strip()) from e
    return net.eval()
