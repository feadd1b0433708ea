"""Parallel ImageNav workers: ``gymnasium.vector.AsyncVectorEnv`` over shared memory.

Each worker builds its own env (and so its own GL context) inside its process; the parent
never renders, so both ``fork`` and ``spawn`` are safe. Episode streams are disjoint: with
at least as many scenes as workers, the scenes are dealt out round-robin; with fewer, workers
share scenes but draw episodes from differently seeded streams (and tag episode ids).
"""

from __future__ import annotations

from dataclasses import replace

import gymnasium as gym

from memnav.envs.imagenav import ImageNavConfig, ImageNavEnv


class _Make:
    """A picklable env factory (spawn needs one)."""

    def __init__(self, config: ImageNavConfig):
        self.config = config

    def __call__(self) -> ImageNavEnv:
        return ImageNavEnv(self.config)


def worker_configs(config: ImageNavConfig, num_envs: int) -> list[ImageNavConfig]:
    """One config per worker: its scene shard (if there are enough scenes) and its index."""
    if num_envs < 1:
        raise ValueError(f"num_envs: must be >= 1, got {num_envs}")
    scenes = tuple(config.scenes)
    shard = config.episodes_file is None and len(scenes) >= num_envs
    return [replace(config, worker_index=k, scenes=scenes[k::num_envs] if shard else scenes)
            for k in range(num_envs)]


def make_vector_env(num_envs: int, config: ImageNavConfig | None = None,
                    context: str | None = None, shared_memory: bool = True
                    ) -> gym.vector.AsyncVectorEnv:
    """``num_envs`` ImageNav workers; ``context`` is 'fork', 'spawn' or None (default).

    Reset it with ``seed=s`` to give worker ``k`` the seed ``s + k``.
    """
    configs = worker_configs(config or ImageNavConfig(), num_envs)
    return gym.vector.AsyncVectorEnv([_Make(c) for c in configs], shared_memory=shared_memory,
                                     context=context)
