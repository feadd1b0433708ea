"""Scene sources: how configs name the scenes they use.

A source is a scene id (``house_000003``, a file), a directory (every scene file in it,
sorted), ``procedural:A-B`` (houses with seeds A..B inclusive), ``split:NAME[:N]`` (the first N
houses of the train/val/test split), or a list of any of these. ``resolve_scenes`` expands a
source into scene ids, so ``ImageNavConfig.scenes``, ``PPOModule(scenes=...)``,
``ReachabilityData(train_scenes=...)`` and ``python -m memnav.envs.episodes --scenes`` all
take the same forms.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from memnav.envs.assets import MESH_SUFFIXES, manifest_target
from memnav.envs.scene_ids import SceneSplits, procedural_scene_id

SCENE_SUFFIXES = (".json", ".xml", *MESH_SUFFIXES)
_RANGE = re.compile(r"^procedural:(\d+)-(\d+)$")
_SPLIT = re.compile(r"^split:(train|val|test)(?::(\d+))?$")


def resolve_scenes(source) -> tuple[str, ...]:
    """Scene ids of ``source`` (see the module docstring); errors name the bad entry."""
    if isinstance(source, (list, tuple)):
        out: list[str] = []
        for s in source:
            out += resolve_scenes(s)
        return tuple(dict.fromkeys(out))
    s = str(source).strip()
    if m := _RANGE.match(s):
        a, b = int(m.group(1)), int(m.group(2))
        if b < a:
            raise ValueError(f"scene source {s!r}: empty seed range")
        return tuple(procedural_scene_id(k) for k in range(a, b + 1))
    if m := _SPLIT.match(s):
        ids = SceneSplits().scene_ids(m.group(1))
        return tuple(ids[:int(m.group(2))] if m.group(2) else ids)
    path = Path(s)
    if path.is_dir():
        files = _scene_files(path)
        if not files:
            raise ValueError(f"scene source {s!r}: no scene files ({', '.join(SCENE_SUFFIXES)}) "
                             "in this directory")
        return tuple(str(p) for p in files)
    if path.suffix.lower() in SCENE_SUFFIXES and not path.exists():
        raise ValueError(f"scene source {s!r}: no such file")
    if not s:
        raise ValueError("scene source: empty string")
    return (s,)


def _scene_files(directory: Path) -> list[Path]:
    """A directory's scene files, sorted; a file that a manifest there names is listed once,
    through its manifest (its options apply), and furniture sidecars (``x.obj.json`` that
    are not manifests) not at all."""
    files = sorted(p for p in directory.iterdir() if p.suffix.lower() in SCENE_SUFFIXES
                   and p.is_file())
    named, sidecars = set(), set()
    for p in files:
        if p.suffix.lower() != ".json":
            continue
        try:
            d = json.loads(p.read_text())
        except ValueError as e:
            raise ValueError(f"{p}: not valid JSON ({e})") from e
        if (target := manifest_target(d, p)) is not None:
            named.add(target.resolve())
        elif Path(p.stem).suffix.lower() in SCENE_SUFFIXES:
            sidecars.add(p)
    return [p for p in files if p.resolve() not in named and p not in sidecars]

