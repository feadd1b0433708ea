"""Scene files beyond houses: mesh scenes (scans, exports), MJCF worlds, scene manifests,
and the GLB exporter. ``load_file(path)`` compiles one into a ``LoadedModel``; every scene id,
houses included, goes through ``memnav.envs.scene_ids.load_model``.

A scene file is an MJCF ``.xml``, a mesh (``.glb .gltf .obj .ply .stl``), a manifest
``.json`` with ``"format": "memnav.scene/1"`` naming a mesh or MJCF file and its options
(``up_axis``, ``scale``, ``floor_z``), or a Habitat stage config ``*.stage_config.json``
(``memnav.envs.assets.stage_config``: its ``render_asset``, ``up``, ``front``, ``scale``,
``units_to_meters``). An MJCF must keep its includes and assets inside its own folder unless
the user allows otherwise (``memnav.envs.assets.mjcf``: ``MEMNAV_ALLOW_OUTSIDE_SCENE=1``).
The file formats (this module, ``mesh_scene``, ``mjcf``, ``gltf``, ``furniture_meshes``,
``fingerprint``) import nothing of scene ids, houses, episodes or scenes:
``memnav.envs.scene_ids``, ``sources`` and ``generate`` build on them.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, fields
from pathlib import Path

import mujoco

from memnav.envs.assets.mesh_scene import MeshSceneConfig, mesh_spec
from memnav.envs.assets.mjcf import check_inside

MESH_SUFFIXES = (".glb", ".gltf", ".obj", ".ply", ".stl")
MANIFEST = "memnav.scene/1"
STAGE_CONFIG = ".stage_config.json"
log = logging.getLogger(__name__)


@dataclass
class LoadedModel:
    """A compiled scene: ``spec`` is the HouseSpec for houses (rooms known), else None."""

    model: mujoco.MjModel
    spec: object | None
    floor_z: float = 0.0
    source: str = ""
    floor_support: bool = False
    """Mesh scenes: navigable only over their floor (scans have openings to nowhere)."""


def is_stage_config(path: Path) -> bool:
    """Whether ``path`` is named as a Habitat stage config (``*.stage_config.json``)."""
    return path.name.lower().endswith(STAGE_CONFIG)


def manifest_target(doc, path: Path) -> Path | None:
    """The scene file that the JSON document ``doc`` read from ``path`` names, if it is a
    manifest or a stage config that names one (relative to it); None otherwise."""
    if not isinstance(doc, dict):
        return None
    if doc.get("format") == MANIFEST and doc.get("scene"):
        return path.parent / doc["scene"]
    if is_stage_config(path) and isinstance(doc.get("render_asset"), str) and \
            doc["render_asset"]:
        return path.parent / doc["render_asset"]
    return None


def is_manifest(path: Path) -> bool:
    """Whether ``path`` is an existing ``.json`` scene manifest (``"format": "memnav.scene/1"``);
    a ``.json`` that is not valid JSON raises ``ValueError`` naming the file."""
    if path.suffix.lower() != ".json" or not path.is_file():
        return False
    try:
        doc = json.loads(path.read_text())
    except ValueError as e:
        raise ValueError(f"{path}: not valid JSON ({e})") from e
    return isinstance(doc, dict) and doc.get("format") == MANIFEST


def is_asset_file(path: Path) -> bool:
    """Whether ``load_file`` reads ``path``: a mesh or MJCF name (it need not exist: loading
    then says so) or an existing manifest. Houses (HouseSpec JSON) are not asset files."""
    return path.suffix.lower() in (*MESH_SUFFIXES, ".xml") or is_stage_config(path) \
        or is_manifest(path)


def _manifest(path: Path, allow_outside: bool | None) -> LoadedModel:
    d = json.loads(path.read_text())
    target = manifest_target(d, path)
    if target is None:
        raise ValueError(f"{path}: a {MANIFEST} manifest needs 'scene' (a mesh or MJCF file)")
    if target.suffix.lower() not in (*MESH_SUFFIXES, ".xml"):
        raise ValueError(f"{path}: a {MANIFEST} manifest names a mesh ({' '.join(MESH_SUFFIXES)}) "
                         f"or MJCF .xml file, not {d['scene']!r}")
    target = target.resolve()
    known = {f.name for f in fields(MeshSceneConfig)}
    unknown = set(d) - known - {"format", "scene", "floor_z", "description"}
    if unknown:
        raise ValueError(f"{path}: unknown field(s) {sorted(unknown)}; expected scene, floor_z, "
                         f"description, {sorted(known)}")
    cfg = MeshSceneConfig(**{k: v for k, v in d.items() if k in known})
    loaded = load_file(target, cfg, allow_outside)
    if d.get("floor_z") is not None:
        loaded.floor_z = float(d["floor_z"])
    return loaded


def load_file(path: str | Path, mesh_config: MeshSceneConfig | None = None,
              allow_outside: bool | None = None) -> LoadedModel:
    """A scene file (mesh, MJCF or manifest; see the module docstring) -> ``LoadedModel``;
    ``mesh_config`` applies to a mesh. An MJCF whose includes or assets lie outside its
    folder is refused unless ``allow_outside`` (None: ``MEMNAV_ALLOW_OUTSIDE_SCENE``, see
    ``memnav.envs.assets.mjcf``). Errors name the file."""
    source, path = str(path), Path(path)
    suffix = path.suffix.lower()
    if suffix in MESH_SUFFIXES:
        spec, floor_z = mesh_spec(path, mesh_config)
        return LoadedModel(spec.compile(), None, floor_z, source, floor_support=True)
    if suffix == ".xml":
        if not path.exists():
            raise ValueError(f"{path}: no such MJCF file")
        check_inside(path, allow_outside)
        try:
            model = mujoco.MjModel.from_xml_path(str(path))
        except ValueError as e:
            raise ValueError(f"{path}: MuJoCo cannot load it: {e}") from e
        return LoadedModel(model, None, 0.0, source)
    if is_stage_config(path):
        from memnav.envs.assets.stage_config import read_stage_config

        target, cfg = read_stage_config(path)
        return load_file(target, cfg, allow_outside)
    if is_manifest(path):
        return _manifest(path, allow_outside)
    raise ValueError(f"{path}: not a scene file: expected a mesh ({' '.join(MESH_SUFFIXES)}), "
                     f"an MJCF .xml or a {MANIFEST} manifest .json")
