"""Atomic file writes: write a temporary file beside the target, then rename over it, so a
reader (or a crash) never sees a half-written file; ``staged_directory`` does the same for a
folder of outputs."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterable, Iterator


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_bytes(data)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def write_json_atomic(path: str | Path, data, indent: int | None = 1) -> Path:
    return write_bytes_atomic(path, json.dumps(data, indent=indent, default=str).encode())


def _missing_parents(path: Path) -> list[Path]:
    """``path``'s ancestors that do not exist yet, nearest first."""
    missing = []
    for p in path.absolute().parents:
        if p.exists():
            break
        missing.append(p)
    return missing


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _merge(src: Path, dst: Path, replaces: frozenset[str]) -> None:
    """Moves ``src``'s entries into the existing directory ``dst`` (same names replaced,
    sub-folders merged), after removing the files named in ``replaces`` that ``src`` lacks."""
    for name in replaces:
        if not (src / name).exists() and (dst / name).is_file():
            (dst / name).unlink()
    for entry in src.iterdir():
        target = dst / entry.name
        if entry.is_dir() and target.is_dir():
            _merge(entry, target, replaces)
        else:
            if target.is_dir():
                shutil.rmtree(target)
            os.replace(entry, target)


@contextmanager
def staged_directory(out: str | Path, replaces: Iterable[str] = ()) -> Iterator[Path]:
    """A temporary folder beside ``out`` to write a command's outputs into. When the block
    succeeds they move to ``out``: renamed to it if it does not exist, else merged into the
    existing directory (files of the same name replaced; the files named in ``replaces``
    that this run did not write removed, so a folder never mixes two runs' outputs). When
    it fails, the temporary folder and any parent folders made for it are removed and
    ``out`` is as it was. ``out`` naming an existing file is a ``ValueError``."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out}: exists and is not a directory")
    made = _missing_parents(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    tmp.chmod(0o777 & ~_umask())  # mkdtemp's 0o700 would otherwise become out's mode
    ok = False
    try:
        yield tmp
        if out.is_dir():
            _merge(tmp, out, frozenset(replaces))
        else:
            os.replace(tmp, out)
        ok = True
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        if not ok:
            for p in made:  # nearest first: each is empty once its child is gone
                try:
                    p.rmdir()
                except OSError:
                    break
