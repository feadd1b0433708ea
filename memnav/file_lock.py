"""An exclusive ``flock`` on a lock file that names its holder's pid: what the run lock
(``memnav.lit.run_lock``) and the expert dataset's writer lock (``memnav.lit.expert_data``)
both take. The kernel drops it when the holder closes the fd or dies, so a killed process
never leaves a stale lock; each caller words its own refusal from ``LockHeld.holder``."""

from __future__ import annotations

import fcntl
import os
import time
from pathlib import Path


class LockHeld(Exception):
    """Another process holds the lock; ``holder`` is the pid it wrote (or ``unknown``)."""

    def __init__(self, holder: str):
        super().__init__(holder)
        self.holder = holder


def lock_file(path: str | Path, wait: float = 0.0) -> int:
    """An fd of ``path`` (created if needed) holding its exclusive flock, with this
    process's pid written in it; ``LockHeld`` if it is still held after ``wait`` seconds.
    ``os.open``'s ``OSError`` passes through."""
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    deadline = time.monotonic() + max(0.0, wait)
    while True:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            break
        except BlockingIOError:
            if time.monotonic() >= deadline:
                holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "unknown"
                os.close(fd)
                raise LockHeld(holder) from None
            time.sleep(0.05)
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    return fd
