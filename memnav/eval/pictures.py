"""Evaluation pictures from per-episode results (``episodes.json``).

*Trajectories* (paper Fig. 6): the best- and worst-SPL episodes of one scene on its top-down
map. *Memory* (paper Fig. 10): for consecutive episodes of one scene, the positions where
episodic (orange) and long-term (purple) memory slots were written, over the trajectory.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import cv2
import numpy as np

from memnav.envs.scene import Scene
from memnav.envs.topdown import COLOURS, TopDownMap

MEMORY_COLOURS = {"episodic": (240, 140, 20), "long_term": (140, 60, 200)}


def _panel(scene: Scene, row: dict, title: str) -> np.ndarray:
    m = TopDownMap(scene.grid, scale=3)
    goal_field = scene.grid.distance_field(*row["goal"][:2]).filled(np.inf)
    m.shade(goal_field < 1.0, COLOURS["success"])
    if row.get("trajectory"):
        m.trajectory([(p[0], p[1]) for p in row["trajectory"]])
    for kind, colour in MEMORY_COLOURS.items():
        for x, y in row.get(f"memory_{kind}", []):
            cv2.circle(m.image, m.px(x, y), 5 if kind == "episodic" else 4, colour, -1,
                       cv2.LINE_AA)
    m.agent(*row["start"], COLOURS["start"])
    m.agent(*row["goal"], COLOURS["goal"])
    img = np.full((m.image.shape[0] + 34, m.image.shape[1], 3), 255, np.uint8)
    img[34:] = m.image
    cv2.putText(img, title, (6, 23), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (20, 20, 20), 1, cv2.LINE_AA)
    return img


def _save(panels: list[np.ndarray], out: Path) -> Path:
    h = max(p.shape[0] for p in panels)
    padded = [np.pad(p, ((0, h - p.shape[0]), (0, 8), (0, 0)), constant_values=255) for p in panels]
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(out), np.concatenate(padded, 1)[..., ::-1]):
        raise OSError(f"could not write {out}")
    return out


def busiest_scene(results: list[dict]) -> str:
    """The scene with the most episodes (first such in order)."""
    return Counter(r["scene_id"] for r in results).most_common(1)[0][0]


def ranked(results: list[dict]) -> tuple[int, int]:
    """(best, worst): the indices of the highest- and lowest-SPL episodes; among equal SPL
    the worst ended farthest from its goal."""
    order = sorted(range(len(results)), key=lambda k: (results[k]["spl"],
                                                       -results[k]["distance_to_goal"]))
    return order[-1], order[0]


def best_and_worst(results: list[dict], out: Path, scene_id: str | None = None,
                   every_scene: bool = False) -> Path:
    """Side-by-side maps of the best- and worst-SPL episodes of ``scene_id`` (default: the
    busiest house), or of all episodes with ``every_scene`` (each on its own house)."""
    if not every_scene:
        scene_id = scene_id or busiest_scene(results)
        results = [r for r in results if r["scene_id"] == scene_id]
        if not results:
            raise ValueError(f"no episodes of scene {scene_id!r} in the results")
    scenes: dict[str, Scene] = {}
    panels = []
    for label, k in zip(("best", "worst"), ranked(results)):
        r = results[k]
        if r["scene_id"] not in scenes:
            scenes[r["scene_id"]] = Scene.load(r["scene_id"])
        where = f"{r['episode_id']}, " if every_scene else ""
        panels.append(_panel(scenes[r["scene_id"]], r, f"{label}: {where}SPL {r['spl']:.2f}, "
                             f"{r['difficulty']}, {r['episode_length']} steps"))
    return _save(panels, out)


def memory_over_episodes(results: list[dict], out: Path, scene_id: str | None = None,
                         episodes: int = 4) -> Path:
    """The first ``episodes`` consecutive episodes of a scene with their memory positions."""
    scene_id = scene_id or busiest_scene(results)
    rows = [r for r in results if r["scene_id"] == scene_id][:episodes]
    if not rows:
        raise ValueError(f"no episodes of scene {scene_id!r} in the results")
    scene = Scene.load(scene_id)
    panels = []
    for k, r in enumerate(rows):
        n_ep, n_lt = len(r.get("memory_episodic", [])), len(r.get("memory_long_term", []))
        panels.append(_panel(scene, r, f"episode {k + 1}: {n_ep} episodic, {n_lt} long-term"))
    return _save(panels, out)
