"""Env benchmark: ImageNav-v0 steps/s against rendering alone, in the same run.

*Env*: ``ImageNavEnv`` on one house with random actions (resets included), so the figure
contains motion, geodesic look-ups, rewards and the per-episode goal panorama and distance
field. *Render-only*: ``PanoramaRenderer.render`` at random island poses of the same house.
Rounds alternate; medians are reported. The vector figures compare N env workers
(``AsyncVectorEnv``, shared memory) with N render-only processes.
"""

from __future__ import annotations

import datetime as _dt
import os
import platform
import statistics
import time

import numpy as np

from memnav.bench.render import _timed, island_poses, multi_process
from memnav.bench.report import report
from memnav.envs.imagenav import ImageNavConfig, ImageNavEnv
from memnav.envs.render import CameraConfig, PanoramaRenderer
from memnav.envs.scene import Scene
from memnav.envs.scene_ids import procedural_scene_id
from memnav.envs.vector import make_vector_env


def _env_rate(env: ImageNavEnv, rng: np.random.Generator, seconds: float) -> float:
    def step(_):
        _, _, term, trunc, _ = env.step(int(rng.integers(1, 4)) if rng.random() > 0.01 else 0)
        if term or trunc:
            env.reset()
    return _timed(step, [None], seconds)


def vector_rate(num_envs: int, config: ImageNavConfig, seconds: float,
                context: str | None = "spawn", first_action: int = 1) -> float:
    """Env steps/s of ``num_envs`` workers under random actions in
    ``first_action..3`` (0 includes STOP, hence resets)."""
    venv = make_vector_env(num_envs, config, context=context)
    try:
        venv.reset(seed=0)
        rng = np.random.default_rng(0)
        venv.step(rng.integers(1, 4, num_envs))
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            venv.step(rng.integers(first_action, 4, num_envs))
            n += num_envs
        return n / (time.perf_counter() - t0)
    finally:
        venv.close()


def task_costs(num_episodes: int) -> dict:
    """Grid and geodesic field of the largest house among a few seeds (~20 x 20 m), and
    generating ``num_episodes`` episodes (easy..extra, equal counts) on it."""
    from memnav.envs.episodes import generate_episodes
    from memnav.envs.layout import generate_house

    seed = max(range(40), key=lambda s: np.prod(generate_house(s).footprint))
    scene = Scene.load(procedural_scene_id(seed))
    t0 = time.perf_counter()
    Scene.load(procedural_scene_id(seed))
    load = time.perf_counter() - t0
    cells = np.argwhere(scene.grid.island)
    times = []
    for k in range(10):
        x, y = scene.grid.to_world(*map(int, cells[(k * 7919) % len(cells)]))
        t0 = time.perf_counter()
        scene.grid.distance_field(x, y)
        times.append(time.perf_counter() - t0)
    per = num_episodes // 4
    t0 = time.perf_counter()
    generate_episodes(scene.grid, scene.scene_id, {d: per for d in ("easy", "medium", "hard",
                                                                    "extra")},
                      np.random.default_rng(0), goals_per_start=20)
    return {"large_house_seed": seed, "large_house_footprint": scene.spec.footprint,
            "grid_cells": int(scene.grid.free.size), "scene_load_s": load,
            "distance_field_ms": 1000 * statistics.median(times),
            "episodes": 4 * per, "episodes_s": time.perf_counter() - t0}


def run(args) -> dict:
    cam = CameraConfig(views=args.views, height=args.size, width=args.size)
    scene_id = procedural_scene_id(args.seed)
    config = ImageNavConfig(scenes=(scene_id,), camera=cam, episodes_per_scene=100)
    env = ImageNavEnv(config)
    env.reset(seed=0)
    scene = Scene.load(scene_id)
    rng = np.random.default_rng(0)
    poses = island_poses(scene.grid, rng)
    renderer = PanoramaRenderer(scene.model, cam, scene.data, scene.spec)
    renderer.render(*poses[0])
    env_rates, render_rates = [], []
    for _ in range(args.rounds):
        env_rates.append(_env_rate(env, rng, args.seconds))
        render_rates.append(_timed(lambda p: renderer.render(*p), poses, args.seconds))
    result = {
        "date": _dt.date.today().isoformat(),
        "machine": f"{platform.node()} {platform.machine()} {os.cpu_count()} CPUs",
        "gl_backend": renderer.backend, "gl_renderer": renderer.gl_renderer,
        "scene_id": scene_id, "views": cam.views, "height": cam.height, "width": cam.width,
        "env_steps_per_s": statistics.median(env_rates),
        "render_only_steps_per_s": statistics.median(render_rates),
    }
    result["ratio"] = result["env_steps_per_s"] / result["render_only_steps_per_s"]
    renderer.close()
    env.close()
    n = args.num_envs
    result["num_envs"] = n
    result["vector_env_steps_per_s"] = vector_rate(n, config, args.seconds * 2)
    result["vector_render_only_steps_per_s"] = multi_process(args.seed, cam, n, args.seconds * 2)[0]
    result["vector_ratio"] = result["vector_env_steps_per_s"] / result["vector_render_only_steps_per_s"]
    result.update(task_costs(args.episodes))
    rows = [("GL renderer", f"{result['gl_backend']}: {result['gl_renderer']}"),
            ("env steps/s (1 process)", f"{result['env_steps_per_s']:.1f}"),
            ("render-only steps/s (1 process)", f"{result['render_only_steps_per_s']:.1f}"),
            ("ratio (target >= 0.85)", f"{result['ratio']:.2f}"),
            (f"vector env steps/s ({n} workers)", f"{result['vector_env_steps_per_s']:.1f}"),
            (f"render-only steps/s ({n} processes)", f"{result['vector_render_only_steps_per_s']:.1f}"),
            ("vector ratio", f"{result['vector_ratio']:.2f}"),
            (f"distance field, {result['large_house_footprint']} m house (target < 100 ms)",
             f"{result['distance_field_ms']:.1f} ms"),
            ("scene load (house, model, grid)", f"{result['scene_load_s'] * 1000:.0f} ms"),
            (f"{result['episodes']} episodes on it (target < 30 s for 9k)",
             f"{result['episodes_s']:.1f} s")]
    report(rows, result, args.json)
    return result
