"""An episodes file as memnav writes it for keeping (``pool``, the recipes): its header keys
(``split``, ``method``, ``provenance``, ...) on the first line, then one episode per line, so
that a diff of two versions stays as small as what changed."""

from __future__ import annotations

import json
from pathlib import Path

from memnav.atomic import write_bytes_atomic


def write_episodes(path: str | Path, header: dict, episodes: list[dict]) -> Path:
    """Writes ``header`` and ``episodes`` atomically; returns the path."""
    head = json.dumps({k: v for k, v in header.items() if k != "episodes"})[:-1]
    sep = ", " if header.keys() - {"episodes"} else ""
    text = head + sep + '"episodes": [\n' + ",\n".join(json.dumps(r) for r in episodes) + "\n]}\n"
    return write_bytes_atomic(path, text.encode())
