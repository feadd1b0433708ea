"""Habitat stage configs (``*.stage_config.json``) read as scene manifests.

habitat-sim describes a scene's static geometry ("stage") by a JSON file beside it::

    {"render_asset": "van-gogh-room.glb", "up": [0, 0, 1], "front": [0, 1, 0],
     "scale": [1, 1, 1], "units_to_meters": 1.0, ...}

memnav reads what places the geometry: ``render_asset`` (a mesh, relative to the config),
``up`` and ``front`` (the file's axes that become Habitat's up +y and front -z, i.e.
memnav's +z and +y: ``MeshSceneConfig.up_axis`` / ``front_axis``; axis-aligned only),
``scale`` (a number or three) times ``units_to_meters``, and ``origin`` (where Habitat puts
the stage's own origin, in its world frame: ``MeshSceneConfig.offset``). habitat-sim's
defaults apply to what the file leaves out (``StageAttributesManager``'s by render-asset
name): a ``.glb`` is taken as a Matterport-style z-up mesh, up ``[0, 0, 1]`` and front
``[0, 1, 0]``; any other mesh up ``[0, 1, 0]`` and front ``[0, 0, -1]``; scale 1, origin 0.
Other keys (collision and semantic assets, lighting, friction, margins, ...) are ignored
with one warning listing them.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

from memnav.envs.assets.mesh_scene import MeshSceneConfig
from memnav.values import is_positive, is_vector

log = logging.getLogger(__name__)

READ = ("render_asset", "up", "front", "scale", "units_to_meters", "origin")
_MESHES = (".glb", ".gltf", ".obj", ".ply", ".stl")


def _axis(v, path: Path, key: str) -> str:
    """An axis-aligned vector as an axis name ('z', '-y', ...)."""
    ok = isinstance(v, list) and is_vector(v, 3)
    big = [k for k, x in enumerate(v) if abs(x) > 1e-6] if ok else []
    if len(big) != 1:
        raise ValueError(f"{path}: {key}: expected an axis-aligned vector such as [0, 0, 1], "
                         f"got {v!r}")
    k = big[0]
    return ("-" if v[k] < 0 else "") + "xyz"[k]


def read_stage_config(path: str | Path) -> tuple[Path, MeshSceneConfig]:
    """(the render asset's path, how to read it) from a stage config; errors name the file
    and the key."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"{path}: no such stage config") from None
    except (ValueError, UnicodeDecodeError) as e:
        raise ValueError(f"{path}: not valid JSON ({e})") from None
    if not isinstance(doc, dict):
        raise ValueError(f"{path}: a stage config is a JSON object, got {type(doc).__name__}")
    asset = doc.get("render_asset")
    if not isinstance(asset, str) or not asset:
        raise ValueError(f"{path}: render_asset: expected the stage's mesh file, got {asset!r}")
    target = path.parent / asset
    if target.suffix.lower() not in _MESHES:
        raise ValueError(f"{path}: render_asset {asset!r}: expected a mesh "
                         f"({' '.join(_MESHES)})")
    if not target.exists():
        raise ValueError(f"{path}: render_asset {asset!r}: no such file ({target})")
    ignored = sorted(set(doc) - set(READ))
    if ignored:
        log.warning("%s: ignoring stage-config keys %s (memnav reads %s)", path, ignored,
                    ", ".join(READ))
    glb = target.suffix.lower() == ".glb"
    defaults = {"up": [0, 0, 1] if glb else [0, 1, 0], "front": [0, 1, 0] if glb else [0, 0, -1]}
    given = {k: doc[k] for k in ("up", "front") if k in doc}
    up, front = (_axis(given.get(k, defaults[k]), path, k) for k in ("up", "front"))
    if up[-1] == front[-1]:
        parts = [f"{k} {given[k]!r}" if k in given else
                 f"{k} {defaults[k]!r} (habitat-sim's default for a {target.suffix} mesh)"
                 for k in ("up", "front")]
        raise ValueError(f"{path}: {' and '.join(parts)} must be perpendicular; give both "
                         "'up' and 'front'")
    scale = doc.get("scale", 1.0)
    scale = [scale] * 3 if is_positive(scale) else scale
    if not (isinstance(scale, list) and len(scale) == 3 and all(is_positive(v) for v in scale)):
        raise ValueError(f"{path}: scale: expected a positive number or three, got "
                         f"{doc.get('scale')!r}")
    units = doc.get("units_to_meters", 1.0)
    if not is_positive(units):
        raise ValueError(f"{path}: units_to_meters: expected a positive number, got {units!r}")
    origin = doc.get("origin", [0, 0, 0])
    if not (isinstance(origin, list) and is_vector(origin, 3)):
        raise ValueError(f"{path}: origin: expected three numbers, got {origin!r}")
    x, y, z = (float(v) for v in origin)  # Habitat's world (y up) -> memnav's (z up)
    return target, MeshSceneConfig(up_axis=up, front_axis=front,
                                   scale=tuple(float(v) * units for v in scale),
                                   offset=(x, -z, y))
