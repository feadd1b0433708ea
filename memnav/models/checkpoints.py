"""Reading memnav's checkpoints with errors a user can act on.

Four kinds of Lightning checkpoint feed each other: stage 1 (``ReachabilityModule``:
``net.*`` weights), the goal-bearing stage (``BearingModule``: ``bearing.*``; not in the
paper), imitation (``ImitationModule``) and stage 2 (``PPOModule``), the last two with
``agent.*`` weights. Given the wrong file — garbage, truncated, another kind — the
loaders say which path, what kind it is and what kind was expected, and which command makes
one; never torch's advice to load with ``weights_only=False``, which would not help (and
would run the file's pickled code). Every file is read by ``safe_load``
(``weights_only=True``): a pickle that would call code is refused, saying so.
"""

from __future__ import annotations

import io
import pickle
import re
import warnings
from pathlib import Path
from typing import Any

import torch
from torch import nn

STAGE1 = "a stage-1 (reachability) checkpoint"
IMITATION = "an imitation checkpoint"
STAGE2 = "a stage-2 (PPO) checkpoint"
BEARING = "a goal-bearing checkpoint"
PERCEPTION = "a goal-perception checkpoint"
MAKES = {
    STAGE1: "python -m memnav.lit fit --config configs/reachability_cpu.yaml",
    IMITATION: "python -m memnav.lit fit --config configs/il/cpu.yaml "
               "--model.model.reachability_checkpoint STAGE1.ckpt",
    STAGE2: "python -m memnav.lit fit --config configs/ppo/cpu.yaml",
    BEARING: "python -m memnav.lit fit --config configs/bearing/cpu.yaml "
             "--model.bearing.stage1_checkpoint STAGE1.ckpt",
    PERCEPTION: "python -m memnav.lit fit --config configs/perception/cpu.yaml "
                "--model.perception.stage1_checkpoint STAGE1.ckpt",
}
"""The command that makes each kind (its checkpoint paths are printed at the end)."""


_GLOBAL = re.compile(r"GLOBAL ([\w.]+)")


class RefusedPickle(ValueError):
    """A file whose pickle would call code (or build a class) to load: never run."""


def safe_load(path: str | Path | io.BytesIO, map_location: Any = "cpu", where: str = "") -> Any:
    """``torch.load(path, weights_only=True)``: tensors and plain types only, so a file from
    elsewhere cannot run code as it loads. A file that needs more is a ``RefusedPickle``
    naming ``where`` (default: the path) and what its pickle asked for; any other unreadable
    file raises what torch raises (callers word it)."""
    where = where or str(path)
    with warnings.catch_warnings():  # e.g. the pickle-protocol warning of a foreign file
        warnings.simplefilter("ignore")
        try:
            return torch.load(path, map_location=map_location, weights_only=True)
        except pickle.UnpicklingError as e:
            found = _GLOBAL.search(str(e))
            if found is None:  # garbage or truncated: not a pickle that asks for code
                raise
            raise RefusedPickle(
                f"{where}: refused: its pickle calls {found.group(1)}, which would run code as "
                "it loads; memnav reads checkpoints as tensors and plain types only; re-save "
                "its state_dict from a trusted copy") from None


def how_to_make(kind: str) -> str:
    return f"`{MAKES[kind]}` makes one" if kind in MAKES else ""


def kind_of(ckpt: Any) -> str | None:
    """Which of memnav's checkpoints ``ckpt`` (a loaded dict) is, or None."""
    sd = ckpt.get("state_dict") if isinstance(ckpt, dict) else None
    if not isinstance(sd, dict):
        return None
    hp = ckpt.get("hyper_parameters")
    hp = hp if isinstance(hp, dict) else {}
    if any(k.startswith("agent.") for k in sd):
        return IMITATION if "imitation" in hp else STAGE2
    if any(k.startswith("net.") for k in sd):
        return STAGE1
    if any(k.startswith("bearing.") for k in sd):
        return BEARING
    if any(k.startswith("perception.") for k in sd):
        return PERCEPTION
    return None


def read_checkpoint(path: str | Path, expected: str, label: str = "",
                    map_location: Any = "cpu") -> dict:
    """``torch.load(path, weights_only=True)`` of a file that must be ``expected`` (one of
    ``STAGE1``, ``IMITATION``, ``STAGE2``, or a phrase such as "a stage-2 (PPO) or imitation
    checkpoint"). A missing, unreadable or foreign file is a ``ValueError`` starting with
    ``label`` (e.g. the flag) and the path; the kind itself is the caller's to check
    (``require_kind``)."""
    where = f"{label} {path}".strip()
    make = how_to_make(expected)
    tail = f"; expected {expected}" + (f" ({make})" if make else "")
    p = Path(path)
    if not p.exists():
        raise ValueError(f"{where}: no such file{tail}")
    if p.is_dir():
        raise ValueError(f"{where}: a directory, not a file{tail}")
    try:
        ckpt = safe_load(p, map_location, where)
    except RefusedPickle as e:
        raise RefusedPickle(f"{e}{tail}") from None
    except OSError as e:
        raise ValueError(f"{where}: cannot read it ({e.strerror or e}){tail}") from None
    except Exception as e:  # noqa: BLE001 - whatever torch raises on a file it cannot parse
        # not torch's message: its advice to load with weights_only=False does not apply
        raise ValueError(f"{where}: not a readable checkpoint (garbage or truncated: "
                         f"{type(e).__name__}){tail}") from None
    if not isinstance(ckpt, dict) or not isinstance(ckpt.get("state_dict"), dict):
        raise ValueError(f"{where}: a torch file but not a Lightning checkpoint (no "
                         f"state_dict){tail}")
    return ckpt


def require_kind(ckpt: dict, path: str | Path, expected: tuple[str, ...], label: str = ""
                 ) -> str:
    """The kind of ``ckpt``, which must be one of ``expected``: else a ``ValueError`` naming
    the path, what it is and what was wanted."""
    kind = kind_of(ckpt)
    if kind in expected:
        return kind
    where = f"{label} {path}".strip()
    want = " or ".join(expected)
    make = how_to_make(expected[0])
    what = f"this is {kind}" if kind else "not one of memnav's checkpoints"
    raise ValueError(f"{where}: {what}; expected {want}" + (f" ({make})" if make else ""))


def save_net(net: nn.Module, path: str | Path, **info) -> None:
    """Writes a frozen side network (its weights, its constructor's ``net.args`` and
    ``info``, e.g. how it was trained) atomically, for ``load_net``."""
    from memnav.atomic import write_bytes_atomic

    buf = io.BytesIO()
    torch.save({"state_dict": net.state_dict(), "args": dict(net.args), **info}, buf)
    write_bytes_atomic(path, buf.getvalue())


def load_net(path: str | Path, cls: type[nn.Module], prefix: str, label: str, expected: str,
             map_location="cpu") -> tuple[nn.Module, dict]:
    """(the ``cls`` network, frozen and in eval mode; the file's dict) of a side stage's
    checkpoint (weights under ``prefix``) or a ``save_net`` file. Errors start with
    ``label path:``; ``expected`` says what the file should have been."""
    try:
        ckpt = safe_load(path, map_location, f"{label} {path}")
    except RefusedPickle:
        raise
    except OSError as e:
        raise ValueError(f"{label} {path}: cannot be read ({e.strerror or e})") from None
    except Exception as e:  # noqa: BLE001 - whatever torch raises on a file it cannot parse
        raise ValueError(f"{label} {path}: not a readable checkpoint (garbage or truncated: "
                         f"{type(e).__name__}); expected {expected}") from None
    if not isinstance(ckpt, dict) or "state_dict" not in ckpt or "args" not in ckpt:
        raise ValueError(f"{label} {path}: expected {expected}: keys 'state_dict', 'args')")
    sd = ckpt["state_dict"]
    if any(k.startswith(prefix) for k in sd):  # the stage's checkpoint: its module's weights
        sd = {k.removeprefix(prefix): v for k, v in sd.items() if k.startswith(prefix)}
    net = cls(**ckpt["args"])
    try:
        net.load_state_dict(sd)
    except RuntimeError as e:
        raise ValueError(f"{label} {path}: weights do not fit {ckpt['args']} ({e})") from e
    return net.requires_grad_(False).eval(), ckpt
