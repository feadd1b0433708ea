"""YAML files of the checkout that users name by path (recipes, protocols, fragments): found
from the working directory or the checkout, read with errors naming the file."""

from __future__ import annotations

from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
"""The checkout: fragment paths not found from the working directory are looked up here."""

def find_file(path: str | Path, what: str) -> Path:
    """``path`` from the working directory, else from the checkout; a ValueError naming
    ``what`` (the recipe and field) if neither has it."""
    p = Path(path)
    for candidate in (p, ROOT / p):
        if candidate.is_file():
            return candidate
    raise ValueError(f"{what}: no such file {path}")


def read_yaml(path: Path, what: str) -> dict:
    """A YAML mapping; errors name the file (and ``what`` refers to it)."""
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ValueError(f"{path}: not valid YAML{at}: {e.problem} ({what})") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping at the top, got a "
                         f"{type(data).__name__} ({what})")
    return data
