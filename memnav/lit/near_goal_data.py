"""Poses rendered around goals, labelled by geodesic distance: the near-goal detector's data.

Not in the paper. For each house, ``goals`` episodes of the env's own stream (the goals a
task would pose, rendered as the env renders them), and around each goal ``positives`` poses
within the success radius, ``hard`` poses between the radius and ``hard_max`` metres and
``far`` poses beyond: navigation-grid cells drawn uniformly in each band, at a uniform
heading (the agent may arrive from anywhere, facing anywhere). No expert is run: a house
costs its build and ``goals * (1 + positives + hard + far)`` renders, so thousands of
procedural houses are affordable — what no Gibson user has.

On disk (``NearGoalData``): one ``chunk_NNNNN.npz`` per ``houses_per_chunk`` houses, written
atomically, under a directory named by the settings' hash; a killed run loses at most the
chunks in flight and resumes by rendering only the missing ones. Chunk k's draws depend only
on (seed, k): the data are the same whatever the number of worker processes.
"""

from __future__ import annotations

import io
import math
import multiprocessing as mp
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from memnav.atomic import write_bytes_atomic, write_json_atomic
from memnav.envs.imagenav import ImageNavConfig, ImageNavEnv
from memnav.envs.render import CameraConfig
from memnav.lit.expert_data import settings_key

FORMAT = 1
"""Version of the chunk layout (a change makes a new directory)."""


@dataclass(frozen=True)
class PoseBands:
    """How many poses of each band are drawn around a goal."""

    positives: int = 4
    """Poses within the success radius."""
    hard: int = 3
    """Poses from the radius to ``hard_max`` m: the look-alikes a detector must reject."""
    far: int = 1
    """Poses beyond ``hard_max`` m (where a trajectory spends most of its steps)."""
    hard_max: float = 3.0
    """Outer edge of the hard band (m)."""
    radius: float = 1.0
    """The success radius (m): the label is "geodesic distance < radius"."""

    def __post_init__(self):
        if self.positives < 1 or self.hard < 0 or self.far < 0 or self.hard + self.far < 1:
            raise ValueError(f"near_goal bands: need positives >= 1 and some negatives (hard "
                             f"+ far >= 1), got {self.positives}, {self.hard}, {self.far}")
        if not 0 < self.radius < self.hard_max:
            raise ValueError(f"near_goal bands: need 0 < radius < hard_max, got {self.radius}, "
                             f"{self.hard_max}")

    @property
    def per_goal(self) -> int:
        return self.positives + self.hard + self.far


def draw_cells(field: np.ndarray, bands: PoseBands, rng: np.random.Generator) -> np.ndarray:
    """Flat indices of navigable cells of ``field`` (geodesic metres, inf off the island):
    ``positives`` within the radius, then ``hard``, then ``far`` (a band with no cells lends
    its draws to the other negative band; with no negative cell at all, an error)."""
    d = field.ravel()
    pos = np.flatnonzero(d < bands.radius)
    hard = np.flatnonzero((d >= bands.radius) & (d < bands.hard_max))
    far = np.flatnonzero((d >= bands.hard_max) & np.isfinite(d))
    n_hard, n_far = bands.hard, bands.far
    if not hard.size:
        n_hard, n_far = 0, n_hard + n_far
    if not far.size:
        n_hard, n_far = n_hard + n_far, 0
    if not pos.size or not (hard.size or far.size):
        raise ValueError("no navigable cell inside or outside the radius around this goal")
    return np.concatenate([rng.choice(pos, bands.positives), rng.choice(hard, n_hard)
                           if n_hard else [], rng.choice(far, n_far) if n_far else []]
                          ).astype(int)


def render_houses(scene_ids: list[str], camera: CameraConfig, goals: int, bands: PoseBands,
                  seed: int) -> dict[str, np.ndarray]:
    """Renders every house's ``goals`` goals and the poses around them (``PoseBands``).

    Returns ``rgb`` ``(N, V, H, W, 3)`` uint8, ``goal`` ``(G, V, H, W, 3)`` uint8,
    ``goal_index`` ``(N,)`` (the row of ``goal``), ``distance`` ``(N,)`` geodesic metres,
    ``pose`` ``(N, 3)`` and ``goal_pose`` ``(G, 3)``; deterministic in ``seed``.
    """
    rng = np.random.default_rng(seed)
    rgb, goal, goal_index, distance, pose, goal_pose = [], [], [], [], [], []
    for sid in scene_ids:
        # the bins fill in order per house: fewer goals than bins draw from the first ones
        cfg = ImageNavConfig(scenes=(sid,), episodes_per_scene=goals,
                             difficulties=("easy", "medium", "hard")[:goals], camera=camera,
                             success_distance=bands.radius, shuffle_scenes=False,
                             scene_cache=1)
        env = ImageNavEnv(cfg)
        try:
            obs, _ = env.reset(seed=int(rng.integers(2**31)))
            for k in range(goals):
                if k:
                    obs, _ = env.reset()
                grid, field = env.scene.grid, env.goal_field
                cells = draw_cells(field, bands, rng)
                i, j = np.unravel_index(cells, field.shape)
                # anywhere in the cell: its distance is the cell's, as the env measures it
                x = grid.origin[0] + (j + rng.uniform(0, 1, len(j))) * grid.res
                y = grid.origin[1] + (i + rng.uniform(0, 1, len(i))) * grid.res
                yaw = rng.uniform(-math.pi, math.pi, len(j))
                for p in zip(x, y, yaw):
                    rgb.append(env.panorama_at(*p))
                    distance.append(env.distance_at(p[0], p[1]))
                    pose.append(p)
                    goal_index.append(len(goal))
                goal.append(obs["goal"])
                goal_pose.append(env.episode.goal)
        finally:
            env.close()
    return {"rgb": np.stack(rgb), "goal": np.stack(goal),
            "goal_index": np.asarray(goal_index, np.int64),
            "distance": np.asarray(distance, np.float32),
            "pose": np.asarray(pose, np.float32), "goal_pose": np.asarray(goal_pose, np.float32)}


@dataclass(frozen=True)
class NearGoalData:
    """One dataset: ``scenes`` (any scene source), ``goals`` per house, ``bands``, the camera
    and the seed; chunks of ``houses_per_chunk`` houses under ``root``."""

    scenes: tuple[str, ...]
    camera: CameraConfig
    goals: int
    bands: PoseBands
    seed: int
    root: str = "runs/near_goal_data"
    houses_per_chunk: int = 8

    @property
    def settings(self) -> dict:
        return {"format": FORMAT, "scenes": list(self.scenes), "camera": asdict(self.camera),
                "goals": self.goals, "bands": asdict(self.bands), "seed": self.seed,
                "houses_per_chunk": self.houses_per_chunk}

    @property
    def path(self) -> Path:
        return Path(self.root) / settings_key(self.settings)

    def chunks(self) -> list[list[str]]:
        h = self.houses_per_chunk
        return [list(self.scenes[i:i + h]) for i in range(0, len(self.scenes), h)]

    def chunk_file(self, k: int) -> Path:
        return self.path / f"chunk_{k:05d}.npz"

    def build(self, workers: int = 2, progress=None) -> Path:
        """Renders the chunks not yet on disk (``workers`` processes), then returns the
        directory. ``progress(done, total)`` after each chunk."""
        self.path.mkdir(parents=True, exist_ok=True)
        write_json_atomic(self.path / "meta.json", self.settings)
        todo = [k for k in range(len(self.chunks())) if not self.chunk_file(k).is_file()]
        total, done = len(self.chunks()), len(self.chunks()) - len(todo)
        jobs = [(self, k) for k in todo]
        if workers > 1 and len(jobs) > 1:
            with mp.get_context("spawn").Pool(min(workers, len(jobs))) as pool:
                for _ in pool.imap_unordered(_render_chunk, jobs):
                    done += 1
                    progress and progress(done, total)
        else:
            for job in jobs:
                _render_chunk(job)
                done += 1
                progress and progress(done, total)
        return self.path

    def load(self) -> dict[str, np.ndarray]:
        """Every chunk, concatenated (goal indices made global); an error names a missing
        or unreadable chunk."""
        parts = []
        for k in range(len(self.chunks())):
            f = self.chunk_file(k)
            try:
                with np.load(f) as z:
                    parts.append({key: z[key] for key in z.files})
            except (OSError, ValueError) as e:
                raise ValueError(f"near-goal data {f}: cannot be read ({e}); delete it to "
                                 "render it again") from e
        offset, out = 0, {key: [] for key in parts[0]}
        for p in parts:
            p["goal_index"] = p["goal_index"] + offset
            offset += len(p["goal"])
            for key in out:
                out[key].append(p[key])
        return {key: np.concatenate(v) for key, v in out.items()}


def _render_chunk(job: tuple[NearGoalData, int]) -> int:
    data, k = job
    arrays = render_houses(data.chunks()[k], data.camera, data.goals, data.bands,
                           seed=int(np.random.default_rng([data.seed, k]).integers(2**31)))
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    write_bytes_atomic(data.chunk_file(k), buf.getvalue())
    return k


def roc_auc(score: np.ndarray, positive: np.ndarray) -> float:
    """The probability that a random positive scores above a random negative (ties: half),
    i.e. the area under the ROC curve; nan without both classes."""
    from scipy.stats import rankdata

    positive = np.asarray(positive, bool)
    n_pos, n_neg = int(positive.sum()), int((~positive).sum())
    if not n_pos or not n_neg:
        return float("nan")
    ranks = rankdata(score)
    return float((ranks[positive].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))
