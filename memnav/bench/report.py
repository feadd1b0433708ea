"""Printing and saving benchmark results the same way for every benchmark."""

from __future__ import annotations

from memnav.atomic import write_json_atomic


def report(rows: list[tuple[str, str]], result: dict, path: str) -> None:
    """Prints ``rows`` as a two-column table and writes ``result`` as JSON to ``path``."""
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"{k:<{width}}  {v}")
    write_json_atomic(path, result)
    print(f"wrote {path}")
