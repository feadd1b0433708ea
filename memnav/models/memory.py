"""Episodic and long-term memories filled by novelty (paper §IV-C.2).

Both are batched per environment on the policy's device: ``(num_envs, capacity, dim)``
embeddings with a validity mask. At each step the frozen stage-1 reachability network
scores the current embedding against every stored one; the observation is stored iff the
best score r is below the threshold τ (nothing stored is judged reachable from it). A full
buffer replaces its oldest entry (FIFO). The episodic buffer is cleared when an episode
starts; the long-term buffer persists over consecutive episodes of one scene and is cleared
when the scene changes.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from memnav.models.reachability import ReachabilityNet


class MemoryBuffer:
    """Fixed-capacity FIFO buffers, one per environment.

    Args:
        num_envs: number of environments (rows).
        capacity: slots per environment.
        dim: embedding size.
        device: where the buffers live.
    """

    def __init__(self, num_envs: int, capacity: int, dim: int, device: torch.device | str = "cpu"):
        if capacity < 1:
            raise ValueError(f"capacity: must be >= 1, got {capacity}")
        self.capacity = capacity
        self.data = torch.zeros(num_envs, capacity, dim, device=device)
        self.valid = torch.zeros(num_envs, capacity, dtype=torch.bool, device=device)
        self.count = torch.zeros(num_envs, dtype=torch.long, device=device)  # writes so far

    def reset(self, mask: torch.Tensor) -> None:
        """Empties the buffers of environments where ``mask`` (num_envs,) is true."""
        self.valid[mask] = False
        self.count[mask] = 0

    def add(self, emb: torch.Tensor, mask: torch.Tensor) -> None:
        """Writes ``emb[i]`` into env i's next slot (the oldest once full) where ``mask[i]``."""
        rows = mask.nonzero(as_tuple=True)[0]
        if rows.numel() == 0:
            return
        slots = self.count[rows] % self.capacity
        self.data[rows, slots] = emb[rows].to(self.data.dtype)
        self.valid[rows, slots] = True
        self.count[rows] += 1

    def size(self) -> torch.Tensor:
        return self.valid.sum(1)

    def state(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Copies of (embeddings, valid mask), e.g. to store per step for the PPO update."""
        return self.data.clone(), self.valid.clone()


@dataclass(frozen=True)
class MemoryConfig:
    """Memory options."""

    episodic_capacity: int = 20
    """Slots of the episodic memory (paper: 20)."""
    long_term_capacity: int = 100
    """Slots of the long-term memory; 0 disables it."""
    threshold: float = 0.5
    """τ: store an observation iff R(x_t, m) < τ for every stored m. 0.5 is where the BCE-
    trained R separates reachable from unreachable (its accuracy-optimal cut); stage 1 reports
    precision/recall there (``val_precision``, ``val_recall``)."""


class NoveltyMemory:
    """Episodic (+ optional long-term) memory driven by a frozen reachability network."""

    def __init__(self, reach: ReachabilityNet, num_envs: int, config: MemoryConfig | None = None,
                 device: torch.device | str = "cpu"):
        self.config = config or MemoryConfig()
        self.reach = reach.eval().requires_grad_(False)
        d = reach.embed_dim
        self.episodic = MemoryBuffer(num_envs, self.config.episodic_capacity, d, device)
        self.long_term = (MemoryBuffer(num_envs, self.config.long_term_capacity, d, device)
                          if self.config.long_term_capacity > 0 else None)

    @torch.no_grad()
    def novelty(self, emb: torch.Tensor, buf: MemoryBuffer) -> torch.Tensor:
        """r = max over env i's valid slots of R(emb_i, m) (0 where the buffer is empty)."""
        scores = self.reach.compare(emb, buf.data)  # (N, C)
        return scores.masked_fill(~buf.valid, 0.0).max(1).values

    @torch.no_grad()
    def step(self, pano: torch.Tensor, episode_start: torch.Tensor,
             scene_switch: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        """Updates the memories with the current panoramas ``(N, V, H, W, 3)``.

        ``episode_start`` (N,) clears episodic memories before the write; ``scene_switch``
        (N,) clears long-term ones. Returns the embeddings and what was stored.
        """
        emb = self.reach.embed(pano)
        self.episodic.reset(episode_start)
        r = self.novelty(emb, self.episodic)
        store = r < self.config.threshold
        self.episodic.add(emb, store)
        out = {"embedding": emb, "episodic_score": r, "episodic_stored": store}
        if self.long_term is not None:
            if scene_switch is not None:
                self.long_term.reset(scene_switch)
            r_lt = self.novelty(emb, self.long_term)
            store_lt = r_lt < self.config.threshold
            self.long_term.add(emb, store_lt)
            out.update(long_term_score=r_lt, long_term_stored=store_lt)
        return out

    def contents(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """All slots the policy attends to: (embeddings (N, S, D), valid (N, S), type (N, S))
        with type 0 for episodic and 1 for long-term slots."""
        data, valid = self.episodic.state()
        kind = torch.zeros_like(valid, dtype=torch.long)
        if self.long_term is not None:
            d2, v2 = self.long_term.state()
            data, valid = torch.cat([data, d2], 1), torch.cat([valid, v2], 1)
            kind = torch.cat([kind, torch.ones_like(v2, dtype=torch.long)], 1)
        return data, valid, kind
