"""Atomic file writes: write a temporary file beside the target, then rename over it, so a
reader (or a crash) never sees a half-written file."""

from __future__ import annotations

import json
import os
from pathlib import Path


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)
    return path


def write_json_atomic(path: str | Path, data, indent: int | None = 1) -> Path:
    return write_bytes_atomic(path, json.dumps(data, indent=indent, default=str).encode())
