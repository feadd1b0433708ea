"""One fit per run directory: a second one into a live run is refused, naming its owner.

Two fits into one directory at once (the same ``--trainer.logger.init_args.version``, or
two runs that picked the same next version) overwrite each other's ``metrics.csv`` and
checkpoints. ``RunLock`` takes an exclusive ``flock`` on ``<run dir>/.fit.lock`` (which
holds the owner's pid) for the fit's life; the kernel drops it when the process dies, so
a killed run never leaves a stale lock.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import ClassVar

from memnav.file_lock import LockHeld, lock_file

LOCK_NAME = ".fit.lock"


class RunLock:
    """Holds ``run_dir``'s lock until ``release`` (or the process's end); a ``ValueError``
    naming the directory and the owner's pid when another process holds it."""

    held: ClassVar[list["RunLock"]] = []

    def __init__(self, run_dir: str | Path):
        self.path = Path(run_dir) / LOCK_NAME
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            fd = lock_file(self.path)
        except LockHeld as e:
            raise ValueError(f"{self.path.parent}: another fit (pid {e.holder}) is writing to "
                             "this run directory; wait for it, or give this one another "
                             "--trainer.logger.init_args.version (or name)") from None
        self._fd: int | None = fd
        RunLock.held.append(self)

    def release(self) -> None:
        if self._fd is None:
            return
        fd, self._fd = self._fd, None
        os.ftruncate(fd, 0)
        os.close(fd)  # closing drops the flock
        if self in RunLock.held:
            RunLock.held.remove(self)

    @classmethod
    def release_all(cls) -> None:
        """Every lock this process holds (a fit that failed before releasing its own)."""
        for lock in list(cls.held):
            lock.release()
