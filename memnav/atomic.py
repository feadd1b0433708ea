"""Atomic file writes: write a temporary file beside the target, then rename over it, so a
reader (or a crash) never sees a half-written file; ``staged_directory`` does the same for a
folder of outputs."""

from __future__ import annotations

import errno
import json
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterable, Iterator


_FULL = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EFBIG}
"""The errors of a write that no retry fixes: a full disk or quota, a read-only or too-small
file system."""


class OutputWriteError(OSError):
    """An output that could not be written (a full disk, a read-only folder); the message
    names the path and says that what was there is unchanged."""

    def __str__(self) -> str:
        return str(self.args[0])


def check_output_file(path: str | Path, flag: str = "--out") -> Path:
    """``path`` as a file to write later: a ``ValueError`` now, before any work, if it is an
    existing directory or lies under an existing file."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{flag} {path}: is a directory; give a file name")
    for parent in path.absolute().parents:
        if parent.exists():
            if not parent.is_dir():
                raise ValueError(f"{flag} {path}: {parent} is a file, not a folder")
            break
    return path


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_bytes(data)
        os.replace(tmp, path)
    except OSError as e:
        kept = "the previous file is intact" if path.exists() else "nothing was written"
        raise OutputWriteError(f"{path}: cannot write it ({e.strerror or e}); {kept}") from None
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
        try:
            yield tmp
            if out.is_dir():
                _merge(tmp, out, frozenset(replaces))
            else:
                os.replace(tmp, out)
        except OutputWriteError:
            raise
        except OSError as e:  # a write that failed: named by the user's path, not the tmp's
            if e.errno not in _FULL:
                raise
            raise OutputWriteError(f"{out}: cannot write its outputs ({e.strerror}); "
                                   f"{out} is as it was") from None
        ok = True
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        if not ok:
            for p in made:  # nearest first: each is empty once its child is gone
                try:
                    p.rmdir()
                except OSError:
                    break
