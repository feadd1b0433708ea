"""What produced a stage's outputs: ``manifest.json`` in every stage directory.

It holds the stage's resolved config and key, its inputs and outputs with their SHA-256,
the git commit (and whether the tree had uncommitted changes), the package versions, the
machine, and the start, end and wall time. It is written atomically when the stage starts
(``status: running``) and when it ends (``done`` or ``failed``); only a ``done`` manifest
whose key is the stage's own makes the stage's outputs readable by another stage.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import socket
import subprocess
import time
from importlib import metadata
from pathlib import Path
from typing import Any

from memnav.atomic import write_json_atomic
from memnav.config_files import ROOT

FORMAT = "memnav.stage/1"
PACKAGES = ("memnav", "torch", "lightning", "mujoco", "numpy", "kornia", "gymnasium",
            "trimesh", "jsonargparse", "submitit")


def digest(obj: Any) -> str:
    """SHA-256 of ``obj`` as canonical JSON (sorted keys): a stage's key."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()


def file_digest(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def git_state(root: Path = ROOT) -> dict[str, Any]:
    """The checkout's commit and whether it has uncommitted changes (None outside git)."""
    def git(*args: str) -> str | None:
        try:
            r = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True,
                               timeout=20)
        except (OSError, subprocess.TimeoutExpired):
            return None
        return r.stdout.strip() if r.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    status = git("status", "--porcelain", "--untracked-files=no")
    return {"commit": commit, "dirty": None if status is None else bool(status)}


def packages() -> dict[str, str | None]:
    out = {}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def machine() -> dict[str, Any]:
    info: dict[str, Any] = {"host": socket.gethostname(), "platform": platform.platform(),
                            "python": platform.python_version(), "cpus": os.cpu_count()}
    try:
        import torch

        if torch.cuda.is_available():
            info["gpus"] = [torch.cuda.get_device_name(i) for i in range(torch.cuda.device_count())]
    except Exception:  # noqa: BLE001 - a manifest never fails for want of a GPU query
        pass
    return info


def read_manifest(stage_dir: Path) -> dict | None:
    """The stage's manifest, or None if it has none (or an unreadable one)."""
    try:
        data = json.loads((stage_dir / "manifest.json").read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return data if isinstance(data, dict) and data.get("format") == FORMAT else None


def write_manifest(stage_dir: Path, data: dict) -> None:
    write_json_atomic(stage_dir / "manifest.json", {"format": FORMAT, **data})


def started(base: dict) -> dict:
    """``base`` (stage, key, config, inputs, ...) with the provenance of a start now."""
    return {**base, "status": "running", "git": git_state(), "packages": packages(),
            "machine": machine(), "start": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "start_unix": time.time()}


def ended(record: dict, status: str, outputs: dict[str, str] | None = None,
          error: str | None = None) -> dict:
    out = {**record, "status": status, "end": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
           "wall_s": round(time.time() - record["start_unix"], 1)}
    if outputs is not None:
        out["outputs"] = {k: {"path": str(p), "sha256": file_digest(p)}
                          for k, p in outputs.items()}
    if error is not None:
        out["error"] = error
    return out
