"""Parallel ImageNav workers: ``gymnasium.vector.AsyncVectorEnv`` over shared memory.

Each worker builds its own env (and so its own GL context) inside its process; the parent
never renders, so both ``fork`` and ``spawn`` are safe. Episode streams are disjoint: with
at least as many scenes as workers, the scenes are dealt out round-robin; with fewer, workers
share scenes but draw episodes from differently seeded streams (and tag episode ids).
"""

from __future__ import annotations

import multiprocessing
from dataclasses import replace

import gymnasium as gym

from memnav import interrupt
from memnav.envs.imagenav import ImageNavConfig, ImageNavEnv
from memnav.envs.workers import SupervisedVectorEnv


class _Make:
    """A picklable env factory (spawn needs one)."""

    def __init__(self, config: ImageNavConfig):
        self.config = config

    def __call__(self) -> ImageNavEnv:
        if multiprocessing.parent_process() is not None:  # a worker process, not a sync env
            interrupt.ignore_sigint()
        return ImageNavEnv(self.config)


def worker_configs(config: ImageNavConfig, num_envs: int, rank: int = 0, world_size: int = 1
                   ) -> list[ImageNavConfig]:
    """One config per worker of this rank: its scene shard (when there are at least as many
    scenes as workers over all ranks) and a globally unique worker index."""
    if num_envs < 1:
        raise ValueError(f"num_envs: must be >= 1, got {num_envs}")
    total = num_envs * world_size
    scenes = tuple(config.scenes)
    shard = config.episodes_file is None and len(scenes) >= total
    out = []
    for k in range(num_envs):
        g = rank * num_envs + k
        out.append(replace(config, worker_index=g, scenes=scenes[g::total] if shard else scenes))
    return out


def make_vector_env(num_envs: int, config: ImageNavConfig | None = None,
                    context: str | None = None, shared_memory: bool = True, rank: int = 0,
                    world_size: int = 1, asynchronous: bool = True, step_timeout: float = 300.0,
                    max_restarts: int = 0, workers: slice = slice(None), copy: bool = True
                    ) -> gym.vector.VectorEnv:
    """``num_envs`` ImageNav workers; ``context`` is 'fork', 'spawn' or None (default).

    Episodes that end are reset in the same step (``SAME_STEP``): the returned observation
    starts the next episode, and ``info["final_info"]`` holds the finished one's metrics.
    ``rank``/``world_size`` give each DDP rank its own scenes and episode streams.
    ``asynchronous=False`` runs the envs in this process (tests, debugging). Workers are
    supervised (``memnav.envs.workers``): a crash or a call slower than ``step_timeout`` s is
    an ``EnvWorkerError`` naming the worker's scene and episode, or a restart of the workers
    while ``max_restarts`` allows. ``workers`` runs only that slice of the ``num_envs``
    workers (one group of ``make_env_groups``); ``copy=False`` returns observations that are
    views of the workers' shared memory, valid until the next step.
    """
    configs = worker_configs(config or ImageNavConfig(), num_envs, rank, world_size)[workers]
    fns = [_Make(c) for c in configs]
    mode = gym.vector.AutoresetMode.SAME_STEP
    if not asynchronous:
        return gym.vector.SyncVectorEnv(fns, autoreset_mode=mode, copy=copy)
    return SupervisedVectorEnv(
        lambda: gym.vector.AsyncVectorEnv(fns, shared_memory=shared_memory, context=context,
                                          autoreset_mode=mode, copy=copy),
        step_timeout=step_timeout, max_restarts=max_restarts,
        first_worker=workers.indices(num_envs)[0])


def make_env_groups(num_envs: int, groups: int, config: ImageNavConfig | None = None,
                    **kwargs) -> list[gym.vector.VectorEnv]:
    """The ``num_envs`` workers of ``make_vector_env`` (same configs, same ``kwargs``) split
    into ``groups`` vector envs of consecutive workers, stepped on their own: group ``g``
    holds workers ``g * num_envs // groups`` onwards, so seeding group ``g``'s reset with
    ``seed + first worker`` reproduces the single vector env's streams exactly.

    Observations are not copied out of the workers' shared memory: a group's observations
    are valid until its next ``step_async`` (``memnav.lit.rollout.Collector`` stores them in
    its rollout before sending the next actions)."""
    if groups < 1 or num_envs % groups:
        raise ValueError(f"groups: {groups} must be >= 1 and divide num_envs={num_envs}")
    k = num_envs // groups
    return [make_vector_env(num_envs, config, workers=slice(g * k, (g + 1) * k), copy=False,
                            **kwargs) for g in range(groups)]
