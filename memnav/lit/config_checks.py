"""Checks of a parsed ``python -m memnav.lit`` config before anything is built, in the words
of its flags.

jsonargparse validates a module's arguments by instantiating them inside a Union
(``LightningModule | None``), so a dataclass's own ``ValueError`` reaches the user as a
"Does not validate against any of the Union subtypes" dump of every option. Here the
stage-2 modules' inputs are checked first, each error naming its flag: a missing stage-1
checkpoint (with the command that makes one), a file of the wrong kind, a view size the
encoders cannot use; then each option group (``--model.ppo``, ``--model.task``, ...) is
built once, so its own check fails under its flag. A ``MUJOCO_GL`` that cannot render here
is refused too, before a run directory is made.
"""

from __future__ import annotations

import dataclasses
import importlib
import typing
from typing import Any

from memnav.envs import gl
from memnav.models.checkpoints import (IMITATION, MAKES, STAGE1, STAGE2, read_checkpoint,
                                       require_kind)
from memnav.models.encoder import check_view_size

STAGE2_MODULES = ("memnav.lit.ppo.PPOModule", "memnav.lit.imitation.ImitationModule")
STAGE1_DATA = "memnav.lit.reach_data.ReachabilityData"
BEARING_MODULE = "memnav.lit.bearing.BearingModule"
NEAR_GOAL_MODULE = "memnav.lit.near_goal.NearGoalModule"


def _as_dict(value: Any) -> dict:
    if value is None:
        return {}
    if hasattr(value, "as_dict"):  # a jsonargparse Namespace
        return value.as_dict()
    return dict(value) if hasattr(value, "items") else {}


def _class_and_args(value: Any) -> tuple[str | None, dict]:
    d = _as_dict(value)
    return d.get("class_path"), _as_dict(d.get("init_args"))


def check_config(cfg: Any) -> None:
    """Raises ``ValueError`` naming the flag of the first bad input in the subcommand's
    config ``cfg`` (``model``, ``data``), or a ``MUJOCO_GL`` that cannot render here."""
    gl.requested_backend()  # every stage renders (walks, episodes, pictures)
    class_path, init = _class_and_args(cfg.get("model") if hasattr(cfg, "get") else None)
    if class_path in STAGE2_MODULES:
        check_stage2(class_path, init)
    if class_path == BEARING_MODULE:
        check_bearing_stage(class_path, init)
    if class_path == NEAR_GOAL_MODULE:
        check_near_goal_stage(init)
    data_path, data = _class_and_args(cfg.get("data") if hasattr(cfg, "get") else None)
    if data_path == STAGE1_DATA and "size" in data:
        check_view_size(data["size"], "--data.size")


def check_stage1_file(path: str, label: str) -> None:
    """``path`` is a readable stage-1 checkpoint (errors start with ``label``, the flag)."""
    require_kind(read_checkpoint(path, STAGE1, label), path, (STAGE1,), label)


def _check_stage1_group(init: dict, group: str) -> dict:
    """A side stage's group ``--model.<group>`` (the goal-bearing and near-goal stages): its
    view size and its stage-1 checkpoint; returns the group's options."""
    opts = _as_dict(init.get(group))
    flag = f"--model.{group}"
    if "size" in opts:
        check_view_size(opts["size"], f"{flag}.size")
    if opts.get("stage1_checkpoint"):
        check_stage1_file(opts["stage1_checkpoint"], f"{flag}.stage1_checkpoint")
    return opts


def check_bearing_stage(class_path: str, init: dict) -> None:
    """The goal-bearing stage's (``BearingModule``) arguments: its stage-1 checkpoint, its
    view size, then its option groups."""
    _check_stage1_group(init, "bearing")
    check_groups(class_path, init)


def check_near_goal_stage(init: dict) -> None:
    """The near-goal stage's (``NearGoalModule``) stage-1 checkpoint and view size, then its
    options (``NearGoalConfig`` names a bad value)."""
    from memnav.lit.near_goal import NearGoalConfig
    from memnav.lit.options import coerce

    coerce(NearGoalConfig, _check_stage1_group(init, "near_goal"))


def check_stage2(class_path: str, init: dict) -> None:
    """A stage-2 module's (``PPOModule``, ``ImitationModule``) arguments."""
    from memnav.models.agent import AgentConfig

    agent = {f.name: f.default for f in dataclasses.fields(AgentConfig)}
    agent.update(_as_dict(init.get("model")))
    flag = "--model.model"
    check_view_size(agent["size"], f"{flag}.size")
    reach = agent.get("reachability_checkpoint")
    needs = agent.get("memory", "none") != "none" or agent.get("goal_reachability")
    if needs and not reach:
        why = (f"the {agent['memory']!r} memory variant" if agent.get("memory") != "none"
               else "goal_reachability")
        raise ValueError(f"{flag}.reachability_checkpoint: {why} needs a stage-1 "
                         f"checkpoint and none was given; `{MAKES[STAGE1]}` makes one (it "
                         f"prints its best checkpoint), then pass its path here")
    for key in ("reachability_checkpoint", "encoder_checkpoint"):
        if agent.get(key):
            check_stage1_file(agent[key], f"{flag}.{key}")
    if agent.get("bearing_checkpoint"):
        from memnav.models.bearing import load_bearing_net
        try:
            load_bearing_net(agent["bearing_checkpoint"])
        except ValueError as e:
            raise ValueError(f"{flag}.bearing_checkpoint: {e}") from e
    if agent.get("near_goal_checkpoint"):
        from memnav.models.near_goal import check_detector, load_near_goal_net
        where = f"{flag}.near_goal_checkpoint"
        try:
            net = load_near_goal_net(agent["near_goal_checkpoint"])
        except ValueError as e:
            raise ValueError(f"{where}: {e}") from e
        check_detector(net, agent.get("views", 4), agent["size"], None, where)
    init_ckpt = init.get("init_checkpoint")
    if init_ckpt:
        label = "--model.init_checkpoint"
        require_kind(read_checkpoint(init_ckpt, STAGE2, label), init_ckpt,
                     (STAGE2, IMITATION), label)
    check_groups(class_path, init)


def check_groups(class_path: str, init: dict) -> None:
    """Builds each dataclass-typed argument of ``class_path``'s ``__init__`` from ``init``
    once, so that its own validation fails under its flag (``--model.<group>: ...``)."""
    from memnav.lit.options import coerce

    module, _, name = class_path.rpartition(".")
    cls = getattr(importlib.import_module(module), name)
    hints = typing.get_type_hints(cls.__init__)
    for group, value in init.items():
        types = typing.get_args(hints.get(group)) or (hints.get(group),)
        dc = next((t for t in types if dataclasses.is_dataclass(t)), None)
        if dc is None or value is None:
            continue
        try:
            coerce(dc, value)
        except (ValueError, TypeError) as e:
            raise ValueError(f"--model.{group}: {e}") from e
