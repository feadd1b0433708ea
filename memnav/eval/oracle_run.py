"""The shortest-path follower's evaluation, ``python -m memnav.eval oracle``.

``python -m memnav.eval oracle --num-episodes 200 --json PATH`` runs the follower
(``memnav.envs.oracle``) on freshly sampled episodes of the first ``--scenes`` training houses
and writes ``{"success", "spl", "soft_spl", "num_episodes", "episodes", "seconds"}``: the upper
bound baselines are compared with, and a check that episodes, geodesics and motion agree with
each other.
"""

from __future__ import annotations

import math
import time

import numpy as np

from memnav.envs.imagenav import ImageNavConfig, ImageNavEnv
from memnav.envs.oracle import follower_for
from memnav.envs.scene_ids import SceneSplits

ORACLE_DIFFICULTIES = ("easy", "medium", "hard")


def run_oracle(env: ImageNavEnv, num_episodes: int, seed: int = 0) -> dict:
    """Runs the follower for ``num_episodes`` episodes; returns mean metrics and per-episode."""
    results = []
    obs, info = env.reset(seed=seed)
    for _ in range(num_episodes):
        follower = follower_for(env)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(follower.act(env.pose))
            done = terminated or truncated
        results.append({k: info[k] for k in ("episode_id", "scene_id", "difficulty", "success",
                                             "spl", "soft_spl", "path_length", "collisions")})
        if len(results) < num_episodes:
            obs, info = env.reset()
    return {"success": float(np.mean([r["success"] for r in results])),
            "spl": float(np.mean([r["spl"] for r in results])),
            "soft_spl": float(np.mean([r["soft_spl"] for r in results])),
            "num_episodes": len(results), "episodes": results}


def oracle_result(num_episodes: int = 200, num_scenes: int = 4,
                  difficulties: tuple[str, ...] = ORACLE_DIFFICULTIES, seed: int = 0,
                  render: bool = False) -> dict:
    """``run_oracle`` over the first ``num_scenes`` training houses (``num_episodes`` split
    evenly between them), plus ``seconds`` (the episodes' wall time)."""
    scenes = tuple(SceneSplits().scene_ids("train")[:num_scenes])
    per_scene = max(1, math.ceil(num_episodes / len(scenes)))
    env = ImageNavEnv(ImageNavConfig(scenes=scenes, episodes_per_scene=per_scene,
                                     difficulties=tuple(difficulties),
                                     render_observations=render))
    t0 = time.perf_counter()
    try:
        result = run_oracle(env, num_episodes, seed)
    finally:
        env.close()
    result["seconds"] = time.perf_counter() - t0
    return result
