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

from memnav.atomic import staged_directory
from memnav.envs.house import validate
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
    """Generates each seed's house with ``config`` into ``out/house_<seed>.json``; written
    only once every house has generated and validated (staged beside ``out``, then moved
    in: a failure leaves ``out`` as it was; an existing ``out`` keeps its other files)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out}: is a file; generate writes a directory of "
                         "house_<seed>.json files")
    specs = []
    for seed in seeds:
        spec = generate_house(seed, config)
        validate(spec, f"house {seed}")  # a house that will not load is not written
        specs.append((f"{procedural_scene_id(seed)}.json", spec))
    with staged_directory(out) as tmp:
        for name, spec in specs:
            spec.to_json(tmp / name, base=out)
    return [out / name for name, _ in specs]
