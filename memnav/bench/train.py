"""Stage 2 training throughput: end-to-end PPO env steps/s and where the time goes.

Trains the policy of a PPO config (the module's own ``training_step`` under a Lightning
Trainer: rollout with the vector env, then the PPO epochs) for ``--updates`` updates and
reads the shares the module logs: simulation (waiting for env workers), acting (policy and
memory forward) and update (PPO epochs). The floor is the same vector env stepped with
random actions and no model, in the same run (before and after training): the ratio says
how close training comes to the simulator's own speed.
"""

from __future__ import annotations

import datetime as _dt
import os
import platform
import statistics
import time
from pathlib import Path

import lightning as L
import torch
import yaml

from memnav.bench.env import vector_rate
from memnav.bench.report import report
from memnav.envs import gl
from memnav.lit.ppo import PPOModule

SHARES = ("sim_share", "forward_share", "update_share")


class _Meter(L.Callback):
    """Per-update throughput and time shares, as the module logged them."""

    def __init__(self):
        self.rows: list[dict[str, float]] = []

    def on_train_batch_end(self, trainer, *_):
        m = trainer.callback_metrics
        self.rows.append({k: float(m[k]) for k in ("env_steps_per_s", *SHARES)})


def _floor(module: PPOModule, seconds: float) -> float:
    """Env steps/s of the config's vector env alone, random actions (resets included)."""
    context = "spawn" if gl.has_context_here() else None
    return vector_rate(module.ppo.num_envs, module.env_config(), seconds, context,
                       first_action=0)


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def load_module(configs: str | list[str], reachability_checkpoint: str | None = None
                ) -> PPOModule:
    """A ``PPOModule`` from PPO YAML configs' ``model.init_args``, composed in order as
    ``--config A --config B`` composes them (later files override, mappings merge)."""
    init: dict = {}
    for config in [configs] if isinstance(configs, str) else configs:
        path = Path(config)
        try:
            part = (yaml.safe_load(path.read_text()) or {}).get("model", {}).get("init_args", {})
        except (OSError, AttributeError) as e:
            raise ValueError(f"{path}: expected a PPO config with model.init_args ({e})") from e
        init = _merge(init, part)
    if not init:
        raise ValueError(f"{configs}: no model.init_args in these PPO configs")
    if reachability_checkpoint:
        init = _merge(init, {"model": {"reachability_checkpoint": reachability_checkpoint}})
    return PPOModule(**init)


def run(args) -> dict:
    cuda = args.device == "cuda" or (args.device == "auto" and torch.cuda.is_available())
    configs = [args.config] if isinstance(args.config, str) else list(args.config)
    module = load_module(configs, args.reachability_checkpoint)
    c, p = module.agent_config, module.ppo
    floors = [_floor(module, args.seconds)]
    meter = _Meter()
    trainer = L.Trainer(accelerator="gpu" if cuda else "cpu", devices=1, logger=False,
                        enable_checkpointing=False, enable_progress_bar=False,
                        enable_model_summary=False, callbacks=[meter],
                        max_steps=(args.updates + 1) * p.ppo_epochs * p.num_minibatches)
    t0 = time.perf_counter()
    trainer.fit(module)
    wall = time.perf_counter() - t0
    floors.append(_floor(module, args.seconds))
    rows = meter.rows[1:]  # the first update includes starting the env workers
    if not rows:
        raise RuntimeError("bench train: no update finished after the warm-up one")
    rate = statistics.median(r["env_steps_per_s"] for r in rows)
    shares = {k: statistics.mean(r[k] for r in rows) for k in SHARES}
    floor = statistics.mean(floors)
    result = {
        "date": _dt.date.today().isoformat(),
        "machine": f"{platform.node()} {platform.machine()} {os.cpu_count()} CPUs",
        "device": torch.cuda.get_device_name() if cuda else "cpu",
        "gl_backend": gl.select_backend(), "config": args.config,
        "num_envs": p.num_envs, "rollout_steps": p.rollout_steps, "backbone": c.backbone,
        "views": c.views, "size": c.size, "memory": c.memory, "augment": c.augment,
        "updates_timed": len(rows), "wall_s": wall,
        "env_steps_per_s": rate, "env_only_steps_per_s": floor, "ratio": rate / floor,
        **shares, "bottleneck": max(shares, key=shares.get).removesuffix("_share"),
    }
    table = [("device / GL", f"{result['device']} / {result['gl_backend']}"),
             ("config", f"{' + '.join(configs)} ({p.num_envs} envs x {p.rollout_steps} "
                        f"steps, {c.backbone}, {c.views} x {c.size}^2, memory={c.memory})"),
             ("training env steps/s", f"{rate:.1f}"),
             ("env-only steps/s (floor)", f"{floor:.1f}"),
             ("ratio", f"{rate / floor:.2f}"),
             ("share: simulation", f"{shares['sim_share']:.2f}"),
             ("share: acting (policy + memory)", f"{shares['forward_share']:.2f}"),
             ("share: PPO update", f"{shares['update_share']:.2f}"),
             ("bottleneck", result["bottleneck"])]
    report(table, result, args.json)
    return result
