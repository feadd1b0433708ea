"""The README's first picture: a house's panorama and goal beside the top-down map of the
shortest-path expert's episode between them.

    python scripts/readme_figure.py --seed 3 --out docs/img/readme_house.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

from memnav.envs.imagenav import ImageNavConfig, ImageNavEnv
from memnav.envs.preview import label
from memnav.envs.render import CameraConfig
from memnav.envs.scene_ids import procedural_scene_id
from memnav.envs.topdown import draw_map, expert_episode


def figure(seed: int, difficulty: str, episode_seed: int) -> np.ndarray:
    cam = CameraConfig(views=4, height=128, width=128)
    env = ImageNavEnv(ImageNavConfig(scenes=(procedural_scene_id(seed),), episodes_per_scene=1,
                                     difficulties=(difficulty,), camera=cam))
    try:
        obs, trail, _ = expert_episode(env, episode_seed)
        start_pano, goal_pano = obs["rgb"], obs["goal"]
        ep = env.episode
        top = draw_map(env.scene.grid, trail, ep.start, ep.goal, env.goal_field,
                       env.config.success_distance)
    finally:
        env.close()
    strips = [label(np.concatenate(list(start_pano), axis=1), "observation: 4 views at the start"),
              label(np.concatenate(list(goal_pano), axis=1), "goal image")]
    left = np.concatenate(strips, axis=0)
    h = left.shape[0]
    top = cv2.resize(top, (int(top.shape[1] * h / top.shape[0]), h), interpolation=cv2.INTER_AREA)
    cv2.putText(top, f"{ep.difficulty}, {ep.geodesic_distance:.1f} m", (4, h - 8),
                cv2.FONT_HERSHEY_SIMPLEX, 0.4, (40, 40, 40), 1, cv2.LINE_AA)
    gap = np.full((h, 8, 3), 255, np.uint8)
    return np.concatenate([left, gap, top], axis=1)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--seed", type=int, default=3, help="procedural house seed")
    p.add_argument("--difficulty", default="hard")
    p.add_argument("--episode-seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("docs/img/readme_house.png"))
    args = p.parse_args()
    img = figure(args.seed, args.difficulty, args.episode_seed)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(args.out), img[..., ::-1])
    print(args.out)


if __name__ == "__main__":
    main()
