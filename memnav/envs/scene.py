"""A loaded scene: house spec -> MuJoCo model -> navigation grid -> mover, built once."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from memnav.envs.builder import build_model, make_data
from memnav.envs.episodes import load_scene
from memnav.envs.house import HouseSpec
from memnav.envs.motion import MotionConfig, Mover
from memnav.envs.navgrid import GridConfig, NavGrid


@dataclass
class Scene:
    """Everything the task needs about one house except the renderer (one per process)."""

    scene_id: str
    spec: HouseSpec
    model: mujoco.MjModel
    data: mujoco.MjData
    grid: NavGrid
    mover: Mover

    @classmethod
    def load(cls, scene_id: str, grid: GridConfig | None = None,
             motion: MotionConfig | None = None) -> "Scene":
        spec = load_scene(scene_id)
        model = build_model(spec)
        data = make_data(model)
        navgrid = NavGrid.from_model(model, data, grid)
        return cls(scene_id, spec, model, data, navgrid, Mover(navgrid, motion))

    def room_of(self, x: float, y: float) -> int | None:
        """Index of the room containing (x, y), if any."""
        for i, r in enumerate(self.spec.rooms):
            if r.x0 <= x < r.x1 and r.y0 <= y < r.y1:
                return i
        return None
