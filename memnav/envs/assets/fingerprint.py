"""The files a scene id reads, and a digest of their content (cache keys).

A cache keyed by the scene id alone (random walks) would serve an edited house, a replaced
scan or a re-textured mesh stale. ``scene_files`` follows what loading follows: a manifest's
scene, a HouseSpec's mesh furniture, an MJCF's ``file*=`` assets and ``<include>``s (every
place MuJoCo may look for each: ``memnav.envs.assets.mjcf``), an OBJ's material libraries
and their texture maps, a glTF's buffers and images.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from memnav.envs.assets import manifest_target
from memnav.envs.assets.mjcf import mjcf_refs

READING_VERSION = "2"
"""How memnav reads scene files; bumped when that changes what a file becomes (2: stage
configs, up axes judged by what hangs below the floor, open scenes), so caches keyed by a
fingerprint are not served from an older reading."""


def scene_files(scene_id: str) -> list[Path]:
    """Every existing file the scene reads, the scene's own file first (none for a
    procedural house); each once, however often it is referenced."""
    seen: dict[Path, Path] = {}
    _follow(Path(scene_id), seen)
    return list(seen.values())


def scene_fingerprint(scene_id: str) -> str:
    """A digest of the scene id and the content of every file it reads; empty for a
    procedural house (it reads none: its id says everything)."""
    files = scene_files(scene_id)
    if not files:
        return ""
    h = hashlib.sha1(scene_id.encode())
    h.update(READING_VERSION.encode())
    for f in files:
        h.update(f.name.encode())
        with open(f, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
    return h.hexdigest()[:16]


def _follow(path: Path, seen: dict[Path, Path]) -> None:
    if not path.is_file() or path.resolve() in seen:
        return
    seen[path.resolve()] = path
    suffix = path.suffix.lower()
    refs: list[Path] = []
    if suffix == ".json":
        refs = _json_refs(path)
    elif suffix == ".xml":
        refs = [p for ref in mjcf_refs(path) for p in ref.paths]  # where MuJoCo may look
    elif suffix in (".obj", ".mtl"):  # mtllib in OBJ; map_Kd, map_Bump, ... in MTL
        key = "mtllib" if suffix == ".obj" else "map_"
        for line in path.read_text(errors="replace").splitlines():
            words = line.split()
            if words and words[0].startswith(key) and len(words) > 1:
                refs.append(path.parent / words[-1])
    elif suffix == ".gltf":
        try:
            d = json.loads(path.read_text())
        except ValueError:
            d = {}
        for item in d.get("buffers", []) + d.get("images", []):
            uri = item.get("uri", "") if isinstance(item, dict) else ""
            if uri and not uri.startswith("data:"):
                refs.append(path.parent / uri)
    for ref in refs:
        _follow(ref, seen)


def _json_refs(path: Path) -> list[Path]:
    try:
        d = json.loads(path.read_text())
    except ValueError:
        return []  # loading the scene names the error
    if not isinstance(d, dict):
        return []
    target = manifest_target(d, path)
    refs = [] if target is None else [target]
    for f in d.get("furniture", []) if isinstance(d.get("furniture"), list) else []:
        mesh = f.get("mesh") if isinstance(f, dict) else None
        if isinstance(mesh, dict) and isinstance(mesh.get("path"), str) and mesh["path"]:
            refs.append(path.parent / mesh["path"])  # absolute paths stay absolute
    return refs
