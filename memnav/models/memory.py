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
        slots = self.next_slot()[rows]
        self.data[rows, slots] = emb[rows].to(self.data.dtype)
        self.valid[rows, slots] = True
        self.count[rows] += 1

    def next_slot(self) -> torch.Tensor:
        """The slot each env's next write goes to ``(num_envs,)``."""
        return self.count % self.capacity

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

    def _buffers(self) -> list[MemoryBuffer]:
        return [self.episodic] + ([self.long_term] if self.long_term is not None else [])

    @torch.no_grad()
    def step(self, pano: torch.Tensor | None, episode_start: torch.Tensor,
             scene_switch: torch.Tensor | None = None, embedding: torch.Tensor | None = None
             ) -> dict[str, torch.Tensor]:
        """Updates the memories with the current panoramas ``(N, V, H, W, 3)``.

        ``episode_start`` (N,) clears episodic memories before the write; ``scene_switch``
        (N,) clears long-term ones; ``embedding`` gives g(pano) already computed (then
        ``pano`` is not read). Returns the embeddings, each buffer's score, what it stored
        (``<buffer>_stored``) and the slot it wrote (``<buffer>_slot``).
        """
        emb = self.reach.embed(pano) if embedding is None else embedding
        self.episodic.reset(episode_start)
        if self.long_term is not None and scene_switch is not None:
            self.long_term.reset(scene_switch)
        out = {"embedding": emb}
        for name, buf in zip(("episodic", "long_term"), self._buffers()):
            r = self.novelty(emb, buf)
            store = r < self.config.threshold
            out.update({f"{name}_score": r, f"{name}_stored": store,
                        f"{name}_slot": buf.next_slot()})
            buf.add(emb, store)
        return out

    @torch.no_grad()
    def peek(self, pano: torch.Tensor, rows: torch.Tensor
             ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``contents()`` of envs ``rows`` as ``step`` with panoramas ``pano`` ``(len(rows), V,
        H, W, 3)`` (no episode start) would leave them, the memories untouched: what the
        policy would attend to at an episode's final observation, which the envs replace by
        the next episode's first (the value bootstrapped at a time-limit truncation)."""
        emb = self.reach.embed(pano)
        parts = []
        for buf in self._buffers():
            data, valid = buf.data[rows].clone(), buf.valid[rows].clone()
            r = self.reach.compare(emb, data).masked_fill(~valid, 0.0).max(1).values
            at = (r < self.config.threshold).nonzero(as_tuple=True)[0]
            slot = buf.next_slot()[rows][at]
            data[at, slot], valid[at, slot] = emb[at], True
            parts.append((data, valid))
        return self._join(parts)

    def contents(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """All slots the policy attends to: (embeddings (N, S, D), valid (N, S), type (N, S))
        with type 0 for episodic and 1 for long-term slots."""
        return self._join([buf.state() for buf in self._buffers()])

    @staticmethod
    def _join(parts: list[tuple[torch.Tensor, torch.Tensor]]
              ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        data = torch.cat([d for d, _ in parts], 1)
        valid = torch.cat([v for _, v in parts], 1)
        kind = torch.cat([torch.full_like(v, k, dtype=torch.long)
                          for k, (_, v) in enumerate(parts)], 1)
        return data, valid, kind
