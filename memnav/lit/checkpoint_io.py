"""Checkpoints written atomically: to a temporary file beside the target, then renamed, so a
run killed while writing still has its previous checkpoint intact and loadable; a write that
fails (a full disk) is one line naming the path; and read as weights and plain types only
(``--ckpt_path`` too: a checkpoint from elsewhere cannot run code as it loads)."""

from __future__ import annotations

import io
import os
import shutil
from pathlib import Path
from typing import Any

import torch
from lightning.pytorch.plugins.io import TorchCheckpointIO

from memnav.cli_errors import MemnavError, one_line
from memnav.models.checkpoints import safe_load


class CheckpointWriteError(MemnavError):
    """A checkpoint that could not be written (the previous one, if any, is intact)."""


class AtomicCheckpointIO(TorchCheckpointIO):
    def save_checkpoint(self, checkpoint: dict[str, Any], path, storage_options=None) -> None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        sink = None
        try:
            with open(tmp, "wb") as f:
                sink = _Sink(f)
                torch.save(checkpoint, sink)
                f.flush()
                os.fsync(f.fileno())  # on disk before the rename makes it the checkpoint
            os.replace(tmp, path)
        except (OSError, RuntimeError) as e:  # torch words a failed write as a RuntimeError
            kept = f"the previous {path.name} is intact" if path.exists() else "none was kept"
            cause = sink.error if sink is not None and sink.error is not None else e
            raise CheckpointWriteError(f"{path}: the checkpoint could not be written "
                                       f"({_why(cause, path.parent)}); {kept}") from None
        finally:
            if tmp.exists():
                tmp.unlink()

    def load_checkpoint(self, path, map_location=None, weights_only=None) -> dict[str, Any]:
        # never weights_only=False, whatever the caller asks: a checkpoint is data
        return safe_load(path, map_location, f"--ckpt_path {path}")


class _Sink(io.RawIOBase):
    """A file torch writes through, keeping the OS error of a failed write (torch reports
    only "unexpected pos ..."), so the user reads "No space left on device"."""

    def __init__(self, file):
        super().__init__()
        self.file, self.error = file, None

    def writable(self) -> bool:
        return True

    def write(self, data) -> int:
        try:
            return self.file.write(data)
        except OSError as e:
            self.error = e
            raise


def _why(error: BaseException, folder: Path) -> str:
    """The cause in a few words: the OS's (``No space left on device``), or, for torch's
    wording of a failed write, how much room the disk has left."""
    if isinstance(error, OSError) and error.strerror:
        return error.strerror
    try:
        free = shutil.disk_usage(folder).free
    except OSError:
        return one_line(str(error))[:200]
    return f"{one_line(str(error))[:120]}; {free / 2**20:.1f} MiB free on its disk"
