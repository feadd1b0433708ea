"""Scene ids: what names a scene, the house splits, and an id -> HouseSpec or compiled model.

A scene id is a string of one of these forms:

* ``house_<seed>`` (``procedural_scene_id(seed)``, recognised by ``is_procedural``): the
  procedural house of that seed, ``layout.generate_house(seed)`` with the default
  ``HouseConfig``;
* the path of a HouseSpec ``.json`` (``"format": "memnav.house/1"``, or none): a house written
  by hand or by ``python -m memnav.envs.assets generate``;
* the path of a scene file that ``memnav.envs.assets`` reads: an MJCF world ``.xml``, a mesh
  (``.glb .gltf .obj .ply .stl``), or a manifest ``.json`` (``"format": "memnav.scene/1"``)
  naming a mesh or MJCF file and its options (``up_axis``, ``scale``, ``floor_z``).

The first two are houses (rooms known): ``load_scene`` returns their HouseSpec. ``load_model``
compiles any id into a ``LoadedModel``. ``SceneSplits`` names the procedural houses of the
train / val / test splits. Lists of scenes (directories, seed ranges, splits) are *sources*:
``memnav.envs.assets.sources``.

Layers: this module uses ``layout`` and ``builder`` (houses) and the ``memnav.envs.assets``
file formats, and is used by ``scene``, ``episodes`` and ``assets.sources``; nothing it
imports imports it back.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from memnav.envs.assets import LoadedModel, is_asset_file, load_file
from memnav.envs.assets.mesh_scene import MeshSceneConfig
from memnav.envs.builder import build_model
from memnav.envs.house import HouseSpec
from memnav.envs.layout import generate_house

_PROCEDURAL = re.compile(r"^house_(\d+)$")


def procedural_scene_id(seed: int) -> str:
    """The id of the procedural house of ``seed``: ``house_<seed>``, six digits at least."""
    return f"house_{seed:06d}"


def is_procedural(scene_id: str) -> bool:
    """Whether ``scene_id`` names a procedural house (``house_<seed>``)."""
    return bool(_PROCEDURAL.match(scene_id))


@dataclass(frozen=True)
class SceneSplits:
    """Disjoint procedural house seeds per split (Gibson's standard split is 72 / 14)."""

    train: int = 72
    val: int = 14
    test: int = 14
    base_seed: int = 0
    """Train seeds start here; val and test follow in disjoint blocks."""

    def seeds(self, split: str) -> list[int]:
        counts = {"train": self.train, "val": self.val, "test": self.test}
        if split not in counts:
            raise ValueError(f"split: expected one of {sorted(counts)}, got {split!r}")
        start = self.base_seed + {"train": 0, "val": 100_000, "test": 200_000}[split]
        return list(range(start, start + counts[split]))

    def scene_ids(self, split: str) -> list[str]:
        return [procedural_scene_id(s) for s in self.seeds(split)]


def load_scene(scene_id: str) -> HouseSpec:
    """A house's scene id -> HouseSpec: ``house_<seed>`` (procedural) or a path to a house
    JSON. Other ids raise ``ValueError`` naming the id."""
    m = _PROCEDURAL.match(scene_id)
    if m:
        return generate_house(int(m.group(1)))
    path = Path(scene_id)
    if path.suffix == ".json" and path.exists():
        return HouseSpec.load(path)
    raise ValueError(f"unknown scene id {scene_id!r}: expected 'house_<seed>' or an existing "
                     "scene file (HouseSpec or manifest .json, MJCF .xml, mesh .glb .gltf .obj "
                     ".ply .stl)")


def load_model(scene_id: str, mesh_config: MeshSceneConfig | None = None) -> LoadedModel:
    """Any scene id -> ``LoadedModel`` (errors name the file). Houses are built by
    ``builder`` and keep their HouseSpec; scene files (mesh, MJCF, manifest) are read by
    ``memnav.envs.assets.load_file``, with ``mesh_config`` for a mesh."""
    if is_asset_file(Path(scene_id)):
        return load_file(scene_id, mesh_config)
    spec = load_scene(scene_id)  # procedural or HouseSpec JSON (its own errors)
    return LoadedModel(build_model(spec), spec, 0.0, scene_id)
