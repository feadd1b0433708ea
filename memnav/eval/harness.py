"""Running an agent over a deterministic stream of held-out episodes.

Every method (the trained policy and the baselines) goes through ``run_episodes``, so all
are scored on the same episodes with the same metrics. The stream is the env's own: scenes
of a split in order (not shuffled), ``episodes_per_scene`` consecutive episodes of each
(the long-term memory persists over them), difficulty bins round robin, seeded.
``shard_range`` splits that stream into whole houses for several processes (one per core):
pooled, the shards' episodes are exactly the whole stream's.
"""

from __future__ import annotations

import time
from typing import Any, Protocol

import numpy as np

from memnav.envs.assets.sources import resolve_scenes
from memnav.envs.imagenav import ImageNavConfig, ImageNavEnv
from memnav.envs.motion import MotionConfig
from memnav.envs.render import CameraConfig
from memnav.envs.scene_ids import SceneSplits

EVAL_DIFFICULTIES = ("easy", "medium", "hard", "extra")


class Agent(Protocol):
    """What the harness drives. ``reset`` starts an episode (``info`` names its scene: an
    agent with long-term memory keeps it within a scene); ``act`` returns an action id."""

    name: str

    def reset(self, env: ImageNavEnv, obs: dict, info: dict) -> None: ...

    def act(self, env: ImageNavEnv, obs: dict, info: dict) -> int: ...


def eval_config(split: str = "test", num_scenes: int | None = None, episodes_per_scene: int = 20,
                difficulties: tuple[str, ...] = EVAL_DIFFICULTIES, camera: CameraConfig | None = None,
                splits: SceneSplits | None = None, max_steps: int = 500,
                render_observations: bool = True, source=None,
                allow_sliding: bool = True) -> ImageNavConfig:
    """The env config of an evaluation: the first ``num_scenes`` houses of ``split``, or of
    ``source`` (any scene source: your scans, a directory, ``memnav.envs.assets.sources``);
    ``allow_sliding=False``: blocked moves do not slide (``MotionConfig.allow_sliding``)."""
    ids = list(resolve_scenes(source)) if source else (splits or SceneSplits()).scene_ids(split)
    ids = ids[:num_scenes] if num_scenes else ids
    return ImageNavConfig(scenes=tuple(ids), episodes_per_scene=episodes_per_scene,
                          difficulties=tuple(difficulties), max_steps=max_steps,
                          camera=camera or CameraConfig(), shuffle_scenes=False,
                          render_observations=render_observations,
                          motion=MotionConfig(allow_sliding=allow_sliding))


def run_episode(agent: Agent, env: ImageNavEnv, obs: dict, info: dict, trajectories: bool = True,
                on_step=None) -> dict[str, Any]:
    """Runs the episode ``env`` has just been reset to (``obs``, ``info``) to its end.

    Returns its ids, difficulty, success, spl, soft_spl, distance_to_goal, episode_length,
    ``stopped`` (it ended by STOP, not the step limit), path_length, collisions, seconds,
    start/goal poses, the trajectory of poses (``trajectories``) and whatever the agent's ``episode_extras()`` adds (memory positions).
    ``on_step(env, obs, info, agent)`` is called at the start and after every step (videos).
    """
    ep = env.episode
    agent.reset(env, obs, info)
    poses = [tuple(info["pose"])]
    steps, t0, done = 0, time.perf_counter(), False
    if on_step is not None:
        on_step(env, obs, info, agent)
    while not done:
        obs, _, terminated, truncated, info = env.step(agent.act(env, obs, info))
        done = terminated or truncated
        steps += 1
        poses.append(tuple(info["pose"]))
        if on_step is not None:
            on_step(env, obs, info, agent)
    row = {k: info[k] for k in ("episode_id", "scene_id", "difficulty", "success", "spl",
                                "soft_spl", "distance_to_goal", "path_length", "collisions")}
    row.update(success=bool(row["success"]), episode_length=steps, stopped=bool(terminated),
               seconds=time.perf_counter() - t0, geodesic_distance=ep.geodesic_distance,
               start=list(ep.start), goal=list(ep.goal))
    if trajectories:
        row["trajectory"] = [list(p) for p in poses]
    extras = getattr(agent, "episode_extras", None)
    if extras is not None:
        row.update(extras())
    return row


def shard_range(num_scenes: int, episodes_per_scene: int, shard: int = 0,
                num_shards: int = 1) -> range:
    """The stream positions that shard ``shard`` of ``num_shards`` runs: contiguous whole
    houses (the long-term memory persists within a house), the first shards one house more
    when they don't divide evenly."""
    if num_shards < 1 or not 0 <= shard < num_shards:
        raise ValueError(f"shard {shard} of {num_shards}: expected 0 <= shard < num_shards")
    if num_shards > num_scenes:
        raise ValueError(f"num_shards {num_shards}: more shards than houses ({num_scenes}); "
                         "a shard runs whole houses")
    base, extra = divmod(num_scenes, num_shards)
    first = shard * base + min(shard, extra)
    return range(first * episodes_per_scene,
                 (first + base + (shard < extra)) * episodes_per_scene)


def run_episodes(agent: Agent, env: ImageNavEnv, num_episodes: int, seed: int = 0,
                 trajectories: bool = True, on_step=None, first: int = 0) -> list[dict[str, Any]]:
    """``run_episode`` over ``num_episodes`` episodes of ``env``'s stream, restarted with
    ``seed``, from stream position ``first`` on (the earlier episodes are drawn, not run)."""
    results = []
    obs, info = env.reset(seed=seed, options={"skip": first} if first else None)
    for k in range(num_episodes):
        if k:
            obs, info = env.reset()
        results.append(run_episode(agent, env, obs, info, trajectories, on_step))
    return results


def summary_rows(results: list[dict]) -> dict[str, float]:
    """Plain means over episodes (for logging)."""
    keys = ("success", "spl", "soft_spl", "distance_to_goal", "episode_length")
    return {k: float(np.mean([r[k] for r in results])) for k in keys}
