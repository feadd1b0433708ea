"""The ImageNav task (paper §III) as a gymnasium env, ``memnav/ImageNav-v0``.

The agent sees its panorama and the goal panorama (taken once per episode at the goal pose)
and must STOP within ``success_distance`` metres (geodesic) of the goal. Reward: the decrease
in geodesic distance, a slack penalty per step, and a success bonus on a successful STOP.
Episodes come grouped by scene, ``episodes_per_scene`` in a row (the long-term memory needs
consecutive episodes of a house); the house model, grid and renderer are kept within a scene
and rebuilt only on a switch. Episodes from a file are checked against a scene's grid when
it is built (``check_navigable``): one off the navigable island is an error naming the file
before any episode of that scene is served. A closed env refuses reset, step and render.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace
from typing import Any

import gymnasium as gym
import numpy as np

from memnav.envs.assets.sources import resolve_scenes
from memnav.envs.episodes import (DIFFICULTIES, Episode, check_navigable, generate_episodes,
                                  load_episodes, off_island)
from memnav.envs.motion import Action, MotionConfig, Pose
from memnav.envs.navgrid import GridConfig
from memnav.envs.oracle import follower_for
from memnav.envs.render import CameraConfig, PanoramaRenderer
from memnav.envs.scene import Scene
from memnav.envs.scene_ids import SceneSplits
from memnav.lru import LRU


@dataclass(frozen=True)
class ImageNavConfig:
    """Task options (paper defaults)."""

    scenes: tuple[str, ...] = field(default_factory=lambda: tuple(SceneSplits().scene_ids("train")))
    """Scenes to draw episodes from: ids ('house_<seed>', scene files), directories,
    'procedural:A-B' or 'split:NAME[:N]' (``memnav.envs.assets.sources``), expanded here."""
    episodes_file: str | None = None
    """Serve these episodes (dataset format) instead of sampling; their scenes are used.
    Each scene's episodes are checked on its grid when the scene is built."""
    episodes_per_scene: int = 100
    """Consecutive episodes served from one scene before switching."""
    difficulties: tuple[str, ...] = ("easy", "medium", "hard")
    """Bins sampled (round robin) when generating episodes on the fly: each house's
    ``episodes_per_scene`` are split over them in order, the first bins taking the
    remainder (5 over easy, medium: 3 easy and 2 medium in every house)."""
    goals_per_start: int = 1
    """Episodes generated on the fly that share one start (``generate_episodes``). More
    saves fast-marching solves (~13 ms each) but correlates episodes: at 10, the 8
    consecutive episodes of a house share one start, and 96 held-out episodes hold 12."""
    success_distance: float = 1.0
    """STOP within this geodesic distance (m) of the goal succeeds."""
    success_reward: float = 2.5
    slack_reward: float = -0.01
    progress_reward: float = 1.0
    """Weight of the progress term (decrease of geodesic distance, m) in the reward."""
    progress_mode: str = "delta"
    """'delta': the decrease of the geodesic distance each step (paper, Habitat; telescopes to
    d0 - d_final, so wandering away costs). 'best': only a new closest approach pays
    (max(0, d_best - d); sums to d0 - d_min), so exploring never costs — for short budgets,
    where a policy that cannot yet navigate otherwise learns that moving loses reward."""
    failed_stop_reward: float = 0.0
    """Reward of a STOP outside the success radius (paper and Habitat: 0)."""
    max_steps: int = 500
    """Episodes are truncated after this many steps."""
    camera: CameraConfig = CameraConfig()
    motion: MotionConfig = MotionConfig()
    grid: GridConfig = GridConfig()
    goal_direction_info: bool = False
    """Add ``info["goal_cos"]``, ``info["goal_sin"]``: the direction of the shortest path
    (the oracle's next waypoint) relative to the agent's heading. Privileged: for auxiliary
    losses at training time, never for the policy's input."""
    expert_stop_fraction: float = 0.8
    """The shortest-path follower (the expert of imitation and DAgger, the oracle) STOPs once
    the geodesic distance is under this fraction of ``success_distance``. 0.8 stops just
    inside the radius; a smaller one teaches a clone to walk closer before it stops (not in
    the paper)."""
    expert_action: bool = False
    """Add ``info["expert_action"]``: the shortest-path follower's next action from the
    returned observation's state (``memnav.envs.oracle``), and ``info["goal_pose"]``.
    Privileged: the label of imitation and DAgger, collected in the env workers; never the
    policy's input."""
    scene_cache: int = 2
    """Built scenes an env keeps (least recently used dropped): returning to one skips its
    build. Memory grows by one MuJoCo model per scene kept."""
    render_observations: bool = True
    """False serves black frames: for oracles and task-logic benchmarks that ignore pixels."""
    shuffle_scenes: bool = True
    worker_index: int = 0
    """Vector-env worker: tags episode ids so parallel streams stay distinguishable."""

    def __post_init__(self):
        object.__setattr__(self, "scenes", resolve_scenes(self.scenes) if self.scenes else ())
        if not self.scenes and not self.episodes_file:
            raise ValueError("ImageNavConfig.scenes: no scenes and no episodes_file")
        for d in self.difficulties:
            if d not in DIFFICULTIES:
                raise ValueError(f"ImageNavConfig.difficulties: unknown {d!r}; one of "
                                 f"{sorted(DIFFICULTIES)}")
        if self.progress_mode not in ("delta", "best"):
            raise ValueError(f"ImageNavConfig.progress_mode: expected 'delta' or 'best', got "
                             f"{self.progress_mode!r}")
        if not 0.0 < self.expert_stop_fraction <= 1.0:
            raise ValueError("ImageNavConfig.expert_stop_fraction: expected a fraction of the "
                             f"success distance in (0, 1], got {self.expert_stop_fraction!r}")
        if self.episodes_per_scene < 1 or self.max_steps < 1 or self.goals_per_start < 1:
            raise ValueError("ImageNavConfig: episodes_per_scene, max_steps and goals_per_start "
                             f"must be >= 1, got {self.episodes_per_scene}, {self.max_steps}, "
                             f"{self.goals_per_start}")
        n, bins = self.episodes_per_scene, tuple(self.difficulties)
        if not self.episodes_file and n < len(bins):
            # the bins fill in order per house: the last ones would never be drawn
            warnings.warn(f"ImageNavConfig.episodes_per_scene {n} < {len(bins)} difficulties "
                          f"{list(bins)}: every house's episodes are {list(bins[:n])} only; "
                          f"give each house at least one episode per bin", stacklevel=3)


def spl(success: bool, shortest: float, path_length: float) -> float:
    """Success weighted by path length (Anderson et al. 2018)."""
    if not success:
        return 0.0
    return shortest / max(shortest, path_length) if shortest > 0 else 1.0


def soft_spl(distance_to_goal: float, start_distance: float, shortest: float,
             path_length: float) -> float:
    """Habitat's SoftSPL: progress toward the goal weighted by path efficiency."""
    if start_distance <= 0:
        return 1.0
    progress = max(0.0, 1.0 - distance_to_goal / start_distance)
    return progress * (shortest / max(shortest, path_length) if shortest > 0 else 1.0)


def _action_index(action: Any, n: int) -> int:
    """An action as an int in 0..n-1: a Python or NumPy integer, or a 0-d integer array.
    Anything else (1.7, 0.5, an array, a string, a bool) is refused rather than truncated:
    ``int(0.5)`` would be STOP."""
    a = np.asarray(action) if not isinstance(action, (str, bytes)) else None
    if a is not None and a.ndim == 0 and a.dtype.kind in "iu" and 0 <= int(a) < n:
        return int(a)
    raise ValueError(f"action: expected an integer in 0..{n - 1}, got {action!r}")


class ImageNavEnv(gym.Env):
    """Image-goal navigation in memnav houses. See the module docstring."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, config: ImageNavConfig | None = None, render_mode: str | None = None,
                 **overrides: Any):
        self.config = replace(config or ImageNavConfig(), **overrides)
        c = self.config.camera
        pano = gym.spaces.Box(0, 255, (c.views, c.height, c.width, 3), np.uint8)
        self.observation_space = gym.spaces.Dict({"rgb": pano, "goal": pano})
        self.action_space = gym.spaces.Discrete(len(Action))
        self.render_mode = render_mode
        self._renderer: PanoramaRenderer | None = None  # created on first reset: no GL here
        self._scene: Scene | None = None
        self._built: LRU[Scene] = LRU(max(1, self.config.scene_cache))
        self._file_episodes: dict[str, list[Episode]] | None = None
        if self.config.episodes_file:
            eps = load_episodes(self.config.episodes_file)
            grouped: dict[str, list[Episode]] = {}
            for e in eps:
                grouped.setdefault(e.scene_id, []).append(e)
            self._file_episodes = grouped
        self._queue: list[Episode] = []
        self._scene_order: list[str] = []
        self._stream_rng = np.random.default_rng(self.config.worker_index)
        self._episode: Episode | None = None
        self._blank = np.zeros(pano.shape, np.uint8)
        self._closed = False

    # ------------------------------------------------------------------ episode stream

    def _scene_ids(self) -> list[str]:
        return list(self._file_episodes) if self._file_episodes is not None \
            else list(self.config.scenes)

    def _refill(self) -> None:
        """Queues ``episodes_per_scene`` episodes of the next scene."""
        if not self._scene_order:
            order = self._scene_ids()
            if self.config.shuffle_scenes:
                self._stream_rng.shuffle(order)
            self._scene_order = order
        scene_id = self._scene_order.pop(0)
        n = self.config.episodes_per_scene
        if self._file_episodes is not None:
            eps = self._file_episodes[scene_id]
            start = int(self._stream_rng.integers(len(eps)))
            self._queue = [eps[(start + k) % len(eps)] for k in range(min(n, len(eps)))]
            return
        scene = self._load_scene(scene_id)
        bins = list(self.config.difficulties)
        counts = {b: n // len(bins) + (k < n % len(bins)) for k, b in enumerate(bins)}
        # a small house may not fill the far bins: those are skipped (with a warning) and
        # the episode count is topped up from the nearest bin
        kwargs = dict(goal_radius=self.config.success_distance, room_of=scene.room_of,
                      floor_height=scene.floor_z, goals_per_start=self.config.goals_per_start)
        eps = generate_episodes(scene.grid, scene_id, counts, self._stream_rng,
                                skip_unfillable=True, **kwargs)
        if len(eps) < n:
            eps += generate_episodes(scene.grid, scene_id, {"easy": n - len(eps)},
                                     self._stream_rng, **kwargs)
            for k, e in enumerate(eps):
                e.episode_id = f"{scene_id}:{k:06d}"
        w = self.config.worker_index
        for e in eps:
            e.episode_id = f"{e.episode_id}:w{w}" if w else e.episode_id
        self._queue = eps

    def _load_scene(self, scene_id: str) -> Scene:
        if self._scene is None or self._scene.scene_id != scene_id:
            scene = self._built.get(scene_id)
            if scene is None:
                try:
                    scene = Scene.load(scene_id, self.config.grid, self.config.motion)
                except (ValueError, OSError) as e:
                    raise ValueError(f"scene {scene_id!r}: {e}") from e
                if self._file_episodes is not None:  # once per build: microseconds
                    check_navigable(self._file_episodes.get(scene_id, []), scene.grid,
                                    self.config.episodes_file)
            self._scene = scene
            self._built.put(scene_id, scene)
            if self._renderer is not None:
                self._renderer.set_model(self._scene.model, self._scene.data, self._scene.spec)
        if self._renderer is None and self.config.render_observations:
            self._renderer = PanoramaRenderer(self._scene.model, self.config.camera,
                                              self._scene.data, self._scene.spec)
        return self._scene

    # ------------------------------------------------------------------ gym API

    def _check_open(self, call: str) -> None:
        if self._closed:
            raise RuntimeError(f"ImageNavEnv.{call}: the env is closed")

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self._check_open("reset")
        super().reset(seed=seed)
        if seed is not None:  # a seeded reset restarts the episode stream deterministically
            self._stream_rng = np.random.default_rng([seed, self.config.worker_index])
            self._queue, self._scene_order = [], []
        if options and "episode" in options:
            episode = options["episode"]
        else:
            for _ in range(self._skip(options)):  # resuming a stream: drop those already run
                if not self._queue:
                    self._refill()
                self._queue.pop(0)
            if not self._queue:
                self._refill()
            episode = self._queue.pop(0)
        self._start_episode(episode)
        return self._observe(), self._info()

    def _skip(self, options: dict | None) -> int:
        """``options["skip"]``: episodes of the stream to pass over before the next, an int
        or ``{worker_index: int}`` (one options dict reaches every vector-env worker)."""
        skip = (options or {}).get("skip", 0)
        if isinstance(skip, dict):
            skip = skip.get(self.config.worker_index, 0)
        if int(skip) != skip or skip < 0:
            raise ValueError(f"reset options 'skip': expected an integer >= 0, got {skip!r}")
        return int(skip)

    def _start_episode(self, ep: Episode) -> None:
        scene = self._load_scene(ep.scene_id)
        grid = scene.grid
        why = off_island(grid, ep)  # file episodes passed at the build: an options["episode"]
        if why:
            raise ValueError(why)
        self._episode = ep
        self._goal_field = grid.distance_field(ep.goal[0], ep.goal[1]).filled(np.inf)
        self.pose = Pose(*ep.start)
        self._d0 = self._distance(self.pose)
        self._prev_d = self._best_d = self._d0
        self._steps = 0
        self._path_length = 0.0
        self._collisions = 0
        self._success = False
        self._done = False
        self._goal_obs = self._panorama(Pose(*ep.goal))
        self._follower = None
        if self.config.goal_direction_info or self.config.expert_action:
            self._follower = follower_for(self)

    def step(self, action):
        self._check_open("step")
        if self._episode is None or self._done:
            raise RuntimeError("step() called before reset() or after the episode ended")
        a = _action_index(action, self.action_space.n)
        cfg = self.config
        reward = cfg.slack_reward
        terminated = False
        if a == Action.STOP:
            terminated = True
            self._success = self._prev_d < self.success_radius
            reward += cfg.success_reward if self._success else cfg.failed_stop_reward
        else:
            new, collided = self._scene.mover.step(self.pose, a)
            self._path_length += math.hypot(new.x - self.pose.x, new.y - self.pose.y)
            self._collisions += int(collided)
            self.pose = new
            d = self._distance(new)
            if cfg.progress_mode == "delta":  # telescopes to d0 - d_final
                reward += cfg.progress_reward * (self._prev_d - d)
            else:  # sums to d0 - d_min
                reward += cfg.progress_reward * max(0.0, self._best_d - d)
            self._prev_d, self._best_d = d, min(self._best_d, d)
        self._steps += 1
        truncated = not terminated and self._steps >= cfg.max_steps
        self._done = terminated or truncated
        return self._observe(), float(reward), terminated, truncated, self._info()

    def render(self):
        """An rgb_array strip: the agent's panorama above the goal's."""
        self._check_open("render")
        if self._episode is None:
            raise RuntimeError("render() called before reset()")
        obs = self._observe()
        return np.concatenate([np.concatenate(list(obs["rgb"]), 1),
                               np.concatenate(list(obs["goal"]), 1)], 0)

    def close(self) -> None:
        """Frees the renderer; reset, step and render then raise ``RuntimeError`` (closing
        again is fine)."""
        self._closed = True
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def panorama_at(self, x: float, y: float, yaw: float) -> np.ndarray:
        """The panorama ``(V, H, W, 3)`` the agent would see at pose (x, y, yaw) in the current
        episode's house (replaying a stored trajectory: ``memnav.eval.stop_rule``)."""
        self._check_open("panorama_at")
        if self._episode is None:
            raise RuntimeError("panorama_at() called before reset()")
        return self._panorama(Pose(x, y, yaw))

    def distance_at(self, x: float, y: float) -> float:
        """Geodesic distance (m) from (x, y) to the current episode's goal, as ``step``
        measures it (the navigation grid's field; inf off the navigable island)."""
        if self._episode is None:
            raise RuntimeError("distance_at() called before reset()")
        return self._distance(Pose(x, y, 0.0))

    # ------------------------------------------------------------------ helpers

    def _distance(self, pose: Pose) -> float:
        i, j = self._scene.grid.to_cell(pose.x, pose.y)
        return float(self._goal_field[i, j])

    def _panorama(self, pose: Pose) -> np.ndarray:
        if not self.config.render_observations:
            return self._blank.copy()
        return self._renderer.render(pose.x, pose.y, pose.yaw)  # a new array every call

    def _observe(self) -> dict[str, np.ndarray]:
        # users keep observations: never hand out the same goal array twice
        return {"rgb": self._panorama(self.pose), "goal": self._goal_obs.copy()}

    def _info(self) -> dict[str, Any]:
        ep = self._episode
        return {
            "distance_to_goal": self._prev_d,
            "success": bool(self._success),
            "spl": spl(self._success, self._d0, self._path_length),
            "soft_spl": soft_spl(self._prev_d, self._d0, self._d0, self._path_length),
            "path_length": self._path_length,
            "collisions": self._collisions,
            "episode_id": ep.episode_id,
            "scene_id": ep.scene_id,
            "difficulty": ep.difficulty,
            "pose": (self.pose.x, self.pose.y, self.pose.yaw),
            **self._goal_direction(),
            **({"expert_action": self._follower.act(self.pose), "goal_pose": tuple(ep.goal)}
               if self.config.expert_action else {}),
        }

    def _goal_direction(self) -> dict[str, float]:
        if not self.config.goal_direction_info:
            return {}
        p, grid = self.pose, self._scene.grid
        tx, ty = self._follower.target(p.x, p.y)
        if (tx, ty) == grid.to_world(*grid.to_cell(p.x, p.y)):  # only on the goal's cell
            return {"goal_cos": 0.0, "goal_sin": 0.0}
        a = math.atan2(ty - p.y, tx - p.x) - p.yaw
        return {"goal_cos": math.cos(a), "goal_sin": math.sin(a)}

    @property
    def scene(self) -> Scene | None:
        return self._scene

    @property
    def episode(self) -> Episode | None:
        return self._episode

    @property
    def success_radius(self) -> float:
        """The current episode's own success distance (its file's ``goals[0].radius``), else
        the config's ``success_distance``."""
        r = self._episode.goal_radius if self._episode is not None else None
        return self.config.success_distance if r is None else float(r)

    @property
    def goal_field(self) -> np.ndarray:
        """Geodesic distance to the current goal per grid cell (inf off the island)."""
        return self._goal_field
