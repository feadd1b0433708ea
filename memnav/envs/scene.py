"""A loaded scene: scene id -> MuJoCo model -> navigation grid -> mover, built once.

Any scene id of ``memnav.envs.scene_ids`` works: procedural houses and HouseSpec files
(rooms known), MJCF worlds, mesh scenes and manifests (``spec`` is None there).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from memnav.envs.builder import make_data
from memnav.envs.house import HouseSpec
from memnav.envs.motion import MotionConfig, Mover
from memnav.envs.navgrid import GridConfig, NavGrid
from memnav.envs.scene_ids import load_model


@dataclass
class Scene:
    """Everything the task needs about one house except the renderer (one per process)."""

    scene_id: str
    spec: HouseSpec | None
    model: mujoco.MjModel
    data: mujoco.MjData
    grid: NavGrid
    mover: Mover
    floor_z: float = 0.0

    @classmethod
    def load(cls, scene_id: str, grid: GridConfig | None = None,
             motion: MotionConfig | None = None) -> "Scene":
        loaded = load_model(scene_id)
        data = make_data(loaded.model)
        try:
            navgrid = NavGrid.from_model(loaded.model, data, grid, floor_z=loaded.floor_z,
                                         floor_support=loaded.floor_support)
        except ValueError as e:
            raise ValueError(f"scene {scene_id}: {e}") from e
        return cls(scene_id, loaded.spec, loaded.model, data, navgrid, Mover(navgrid, motion),
                   loaded.floor_z)

    def room_of(self, x: float, y: float) -> int | None:
        """Index of the room containing (x, y), if any (None for scenes without rooms)."""
        if self.spec is None:
            return None
        for i, r in enumerate(self.spec.rooms):
            if r.x0 <= x < r.x1 and r.y0 <= y < r.y1:
                return i
        return None
