"""Per-episode caching of what a network computes from the goal panorama.

A goal is fixed for an episode, yet acting calls the encoders on it at every step. The cache
keeps the last goals and their values and recomputes only the rows whose goal image changed
(an episode started there), so each goal is encoded once per episode."""

from __future__ import annotations

from typing import Callable, Hashable, NamedTuple

import torch
from torch import nn


def weights_stamp(module: nn.Module) -> tuple[int, ...]:
    """Changes whenever ``module``'s parameters or buffers are written in place (an optimiser
    step, ``load_state_dict``: torch counts every in-place write in a tensor's version) or
    replaced (their storage moves)."""
    return tuple((t.data_ptr(), t._version) for t in (*module.parameters(), *module.buffers()))


class GoalCache:
    """``fn`` of the current goals ``(B, ...)``, recomputed only where a goal changed.

    Args:
        fn: a deterministic function of a batch of goals (a network without augmentation or
            batch statistics), returning one row per goal, each row independent of the others.
        stamp: what ``fn``'s values depend on besides the goal (e.g. ``weights_stamp`` of a
            network that is being trained); a changed stamp recomputes every row. None: fixed.
    """

    def __init__(self, fn: Callable[[torch.Tensor], torch.Tensor],
                 stamp: Callable[[], Hashable] | None = None):
        self.fn, self.stamp = fn, stamp
        self._stamp: Hashable = None
        self.reset()

    def reset(self) -> None:
        """Forget the cached goals (the next call computes every row)."""
        self._goal: torch.Tensor | None = None
        self._value: torch.Tensor | None = None

    def __call__(self, goal: torch.Tensor) -> torch.Tensor:
        if self.stamp is not None:
            stamp = self.stamp()
            if stamp != self._stamp:
                self.reset()
                self._stamp = stamp
        if self._goal is None or goal.shape != self._goal.shape:
            self._goal, self._value = goal.clone(), self.fn(goal)
            return self._value
        changed = (goal != self._goal).flatten(1).any(1)
        if changed.any():
            value = self._value.clone()  # earlier callers keep the tensor they were given
            value[changed] = self.fn(goal[changed])
            self._goal, self._value = goal.clone(), value
        return self._value


class GoalCaches(NamedTuple):
    """A policy's goal caches for one batch of envs (``MemoryAgent.begin``)."""

    features: GoalCache
    """Per-view features from the policy's encoder."""
    embedding: GoalCache | None
    """Stage-1 embeddings g(goal) (None without a stage-1 network)."""
    bearing: GoalCache | None = None
    """The goal-bearing network's per-view features (None without one)."""
    near: GoalCache | None = None
    """The near-goal detector's per-view features (None without one)."""
