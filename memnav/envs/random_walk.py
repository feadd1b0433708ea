"""Random-walk trajectories for self-supervised reachability (paper appendix A).

A walk starts at a random island point and takes uniformly random actions among
MOVE_FORWARD, TURN_LEFT and TURN_RIGHT (never STOP), with the reachability step sizes (1 m,
30 degrees). Observations are stored as uint8 ``.npy`` files (memory-mapped when read) next
to the poses, in a cache directory keyed by every parameter, written atomically.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from memnav.envs.assets.fingerprint import scene_fingerprint
from memnav.envs.motion import Action, MotionConfig, Pose
from memnav.envs.render import CameraConfig, PanoramaRenderer
from memnav.envs.scene import Scene

# 2: the headlight counted right (render.py); 3: furniture boxes batched (builder.py)
FORMAT_VERSION = 3


@dataclass(frozen=True)
class WalkConfig:
    """One random walk per scene."""

    steps: int = 5000
    """Actions per trajectory (the trajectory holds steps + 1 observations)."""
    forward_step: float = 1.0
    turn_angle: float = 30.0
    seed: int = 0


@dataclass
class Trajectory:
    scene_id: str
    observations: np.ndarray  # (T + 1, V, H, W, 3) uint8, usually a memmap
    poses: np.ndarray  # (T + 1, 3) float64: x, y, yaw


def _key(scene_id: str, walk: WalkConfig, camera: CameraConfig) -> str:
    parts = [FORMAT_VERSION, scene_id, asdict(walk), asdict(camera)]
    if fingerprint := scene_fingerprint(scene_id):  # a file scene: its content too
        parts.append(fingerprint)
    blob = json.dumps(parts, sort_keys=True)
    return hashlib.sha1(blob.encode()).hexdigest()[:12]


def collect(scene_id: str, walk: WalkConfig, camera: CameraConfig, cache: Path,
            renderer: PanoramaRenderer | None = None, progress: bool = True) -> Path:
    """Renders (or finds in ``cache``) the walk of one scene; returns its directory."""
    name = scene_id.replace("/", "_").replace(".json", "")
    out = Path(cache) / f"{name}-{_key(scene_id, walk, camera)}"
    if (out / "meta.json").exists():
        return out
    scene = Scene.load(scene_id, motion=MotionConfig(walk.forward_step, walk.turn_angle))
    own = renderer is None
    if own:
        renderer = PanoramaRenderer(scene.model, camera, scene.data, scene.spec)
    else:
        renderer.set_model(scene.model, scene.data, scene.spec)
    seed = [walk.seed, int(hashlib.sha1(scene_id.encode()).hexdigest()[:8], 16)]
    rng = np.random.default_rng(seed)
    cells = np.argwhere(scene.grid.island)
    i, j = cells[rng.integers(len(cells))]
    pose = Pose(*scene.grid.to_world(int(i), int(j)), float(rng.uniform(-np.pi, np.pi)))
    tmp = out.with_name(out.name + f".tmp{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    shape = (walk.steps + 1, camera.views, camera.height, camera.width, 3)
    obs = np.lib.format.open_memmap(tmp / "observations.npy", "w+", np.uint8, shape)
    poses = np.empty((walk.steps + 1, 3))
    actions = rng.choice([Action.MOVE_FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT],
                         size=walk.steps)
    for t in tqdm(range(walk.steps + 1), desc=f"random walk {scene_id}", disable=not progress,
                  leave=False):
        renderer.render(pose.x, pose.y, pose.yaw, out=obs[t])
        poses[t] = (pose.x, pose.y, pose.yaw)
        if t < walk.steps:
            pose, _ = scene.mover.step(pose, int(actions[t]))
    obs.flush()
    del obs
    np.save(tmp / "poses.npy", poses)
    (tmp / "meta.json").write_text(json.dumps({"scene_id": scene_id, "walk": asdict(walk),
                                               "camera": asdict(camera)}))
    if own:
        renderer.close()
    if out.exists():  # another process finished first
        shutil.rmtree(tmp)
    else:
        os.replace(tmp, out)
    return out


def load(path: Path) -> Trajectory:
    meta = json.loads((Path(path) / "meta.json").read_text())
    return Trajectory(meta["scene_id"], np.load(Path(path) / "observations.npy", mmap_mode="r"),
                      np.load(Path(path) / "poses.npy"))
