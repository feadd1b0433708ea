"""Procedural houses with options -> a directory of HouseSpec files (itself a scene source).

``house_<seed>`` ids always use the default ``HouseConfig``. To train on houses generated
differently (say, with a mesh-furniture library), write them once:
``python -m memnav.envs.assets generate --seeds 0-71 --mesh-furniture assets/furniture
--out scenes/furnished`` and pass ``scenes/furnished`` wherever a scene source goes. The
files are self-contained and reproducible (mesh paths relative to the directory).
"""

from __future__ import annotations

import json
import re
from dataclasses import fields
from pathlib import Path

from memnav.envs.layout import HouseConfig, generate_house
from memnav.envs.scene_ids import procedural_scene_id


def parse_seeds(text: str) -> list[int]:
    """``"0-71"``, ``"3,5,8"`` or ``"4"`` -> seeds (ranges inclusive)."""
    seeds: list[int] = []
    for part in text.split(","):
        m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not m:
            raise ValueError(f"--seeds: expected A-B, a comma list or one seed, got {part!r}")
        a, b = int(m.group(1)), int(m.group(2) or m.group(1))
        if b < a:
            raise ValueError(f"--seeds: empty range {part.strip()!r}")
        seeds += range(a, b + 1)
    return list(dict.fromkeys(seeds))


def house_config(path: str | Path | None = None, **overrides) -> HouseConfig:
    """A ``HouseConfig`` from a JSON object of its fields (lists for ranges), then
    ``overrides`` (None values ignored); unknown fields are named."""
    values: dict = {}
    if path is not None:
        try:
            values = json.loads(Path(path).read_text())
        except (OSError, ValueError) as e:
            raise ValueError(f"{path}: cannot read a HouseConfig JSON ({e})") from e
        if not isinstance(values, dict):
            raise ValueError(f"{path}: expected a JSON object of HouseConfig fields")
    values.update({k: v for k, v in overrides.items() if v is not None})
    known = {f.name for f in fields(HouseConfig)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"{path or 'house config'}: unknown field(s) {unknown}; "
                         f"HouseConfig has {sorted(known)}")
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
    return HouseConfig(**values)


def write_houses(seeds: list[int], out: str | Path, config: HouseConfig | None = None
                 ) -> list[Path]:
    """Generates each seed's house with ``config`` into ``out/house_<seed>.json``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for seed in seeds:
        path = out / f"{procedural_scene_id(seed)}.json"
        generate_house(seed, config).to_json(path)
        paths.append(path)
    return paths
