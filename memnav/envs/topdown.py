"""Top-down maps (like Habitat's ``top_down_map``): grid, walls, start, goal, trajectory.

``draw_map`` returns an RGB image reusable by later pictures (heat maps, memory positions);
``python -m memnav.envs.topdown --seed 3 --out map.png`` samples an episode, runs the oracle
and draws its trajectory.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import cv2
import numpy as np

from memnav.cli_errors import one_line_errors
from memnav.envs.imagenav import ImageNavConfig, ImageNavEnv
from memnav.envs.navgrid import NavGrid
from memnav.envs.oracle import follower_for
from memnav.envs.scene_ids import procedural_scene_id

COLOURS = {
    "obstacle": (60, 60, 70), "free": (200, 200, 200), "island": (245, 245, 240),
    "success": (255, 220, 170), "path": (40, 160, 60), "start": (40, 90, 230),
    "goal": (220, 40, 40), "outside": (255, 255, 255),
}


class TopDownMap:
    """An RGB map of a grid plus the world -> pixel transform for drawing on it."""

    def __init__(self, grid: NavGrid, scale: int = 4):
        self.grid, self.scale = grid, scale
        h, w = grid.free.shape
        img = np.empty((h, w, 3), np.uint8)
        img[:] = COLOURS["outside"]
        img[grid.free] = COLOURS["free"]
        img[grid.island] = COLOURS["island"]
        img[grid.occupied] = COLOURS["obstacle"]
        self.image = cv2.resize(img[::-1], (w * scale, h * scale), interpolation=cv2.INTER_NEAREST)

    def px(self, x: float, y: float) -> tuple[int, int]:
        """Pixel (column, row) of a world point; north is up."""
        g = self.grid
        u = (x - g.origin[0]) / g.res * self.scale
        v = (g.free.shape[0] - (y - g.origin[1]) / g.res) * self.scale
        return int(round(u)), int(round(v))

    def shade(self, mask: np.ndarray, colour: tuple[int, int, int], alpha: float = 0.6) -> None:
        """Tints grid cells where ``mask`` is true."""
        big = cv2.resize(mask[::-1].astype(np.uint8), self.image.shape[1::-1],
                         interpolation=cv2.INTER_NEAREST).astype(bool)
        self.image[big] = (alpha * np.array(colour) + (1 - alpha) * self.image[big]).astype(np.uint8)

    def heat(self, values: np.ndarray, mask: np.ndarray, cmap: int = cv2.COLORMAP_JET) -> None:
        """Colours cells in ``mask`` by ``values`` scaled to [0, 1] (e.g. reachability)."""
        v = np.clip(np.nan_to_num(values), 0, 1)
        rgb = cv2.applyColorMap((v * 255).astype(np.uint8), cmap)[..., ::-1]
        big_rgb = cv2.resize(rgb[::-1], self.image.shape[1::-1], interpolation=cv2.INTER_NEAREST)
        big = cv2.resize(mask[::-1].astype(np.uint8), self.image.shape[1::-1],
                         interpolation=cv2.INTER_NEAREST).astype(bool)
        self.image[big] = big_rgb[big]

    def trajectory(self, points, colour=COLOURS["path"], thickness: int = 2) -> None:
        pts = np.array([self.px(x, y) for x, y in points], np.int32).reshape(-1, 1, 2)
        if len(pts) > 1:
            cv2.polylines(self.image, [pts], False, colour, thickness, cv2.LINE_AA)

    def agent(self, x: float, y: float, yaw: float, colour, radius: int = 6) -> None:
        u, v = self.px(x, y)
        cv2.circle(self.image, (u, v), radius, colour, -1, cv2.LINE_AA)
        tip = (int(u + 2.2 * radius * math.cos(yaw)), int(v - 2.2 * radius * math.sin(yaw)))
        cv2.arrowedLine(self.image, (u, v), tip, colour, 2, cv2.LINE_AA, tipLength=0.4)


def draw_map(grid: NavGrid, trajectory=None, start=None, goal=None,
             goal_field: np.ndarray | None = None, success_radius: float = 1.0,
             scale: int = 4) -> np.ndarray:
    """An RGB top-down map: walls, navigable island, the success region (cells within
    ``success_radius`` geodesic of the goal, given ``goal_field``), the trajectory, start
    (blue) and goal (red) as (x, y, yaw)."""
    m = TopDownMap(grid, scale)
    if goal_field is not None:
        m.shade(np.asarray(goal_field) < success_radius, COLOURS["success"])
    if trajectory is not None:
        m.trajectory([(p[0], p[1]) for p in trajectory])
    if start is not None:
        m.agent(*start, COLOURS["start"])
    if goal is not None:
        m.agent(*goal, COLOURS["goal"])
    return m.image


def expert_episode(env: ImageNavEnv, seed: int) -> tuple[dict, list, dict]:
    """Resets ``env`` with ``seed`` and lets the shortest-path follower run the episode:
    (the first observation, the poses visited, the last info)."""
    obs, info = env.reset(seed=seed)
    follower, trail, done = follower_for(env), [info["pose"]], False
    while not done:
        _, _, term, trunc, info = env.step(follower.act(env.pose))
        trail.append(info["pose"])
        done = term or trunc
    return obs, trail, info


@one_line_errors
def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--seed", type=int, default=3, help="procedural house seed")
    p.add_argument("--scene", help="a scene id or house JSON (instead of --seed)")
    p.add_argument("--difficulty", default="hard")
    p.add_argument("--episode-seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("runs/topdown.png"))
    args = p.parse_args(argv)
    scene = args.scene or procedural_scene_id(args.seed)
    env = ImageNavEnv(ImageNavConfig(scenes=(scene,), episodes_per_scene=1,
                                     difficulties=(args.difficulty,), render_observations=False))
    _, trail, info = expert_episode(env, args.episode_seed)
    ep = env.episode
    img = draw_map(env.scene.grid, trail, ep.start, ep.goal, env.goal_field,
                   env.config.success_distance)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(args.out), img[..., ::-1])
    print(f"{ep.episode_id} ({ep.difficulty}, {ep.geodesic_distance:.1f} m): "
          f"success={info['success']} spl={info['spl']:.2f} -> {args.out}")
    env.close()


if __name__ == "__main__":
    main()
