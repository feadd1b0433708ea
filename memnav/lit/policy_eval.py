"""``validate``/``test`` for PPO policies: the trained policy on held-out houses.

``python -m memnav.lit test --config <policy config> --ckpt_path <ckpt>`` runs the policy on
the test split (``validate``: the val split) through ``memnav.eval.harness`` — one batch per
episode, so the progress bar counts episodes — and writes, in the run directory,
``<stage>/episodes.json`` (per-episode results with trajectories and memory positions),
``<stage>/table.md`` (paper Table 1 layout), ``<stage>/trajectories.png`` (best and worst
SPL) and, with memory, ``<stage>/memory.png``, and the aggregate, with 95 % intervals, into
``summary.json``. Logged: ``<stage>/<group>/<metric>`` for easy/medium/hard/extra/overall.
Evaluation runs in one process (the episode stream is sequential); ``evaluation.shard`` /
``num_shards`` split it into whole houses for several processes, pooled by
``memnav.eval table``. The ``eval_*`` options come from the config and command line even
with ``--ckpt_path`` (``MemnavCLI``). The policy acts through ``memnav.eval.agents.PolicyAgent``
over the module's ``MemoryAgent``, built and written by the same functions as ``python -m
memnav.eval run --agent policy:CKPT`` (``memnav.eval.run``); ``evaluation.protocol`` names a
protocol of ``configs/eval/`` instead of the episode fields.
"""

from __future__ import annotations

import random

import numpy as np
import torch
from torch.utils.data import DataLoader

from memnav.envs.imagenav import ImageNavEnv
from memnav.envs.render import CameraConfig
from memnav.eval.harness import eval_config, run_episode, shard_range
from memnav.eval.metrics import aggregate, as_json
from memnav.eval.pictures import best_and_worst, memory_over_episodes
from memnav.eval.run import policy_agent, policy_name, write_results
from memnav.eval.stop_rule import DistanceSignal, NearProbability
from memnav.lit.callbacks import RunSummary, run_dir


class PolicyEvaluation:
    """Mixin of ``PPOModule``: its ``evaluation`` options (``EvalConfig``) set the evaluation."""

    def method_name(self) -> str:
        e = self.evaluation
        name = policy_name(self.agent_config)
        if e.stop_detector is not None:
            return f"{name} + {NearProbability.describe(e.stop_above)}"
        return name if e.stop_below is None else f"{name} + {DistanceSignal.describe(e.stop_below)}"

    def _eval_config(self, split: str):
        e, c = self.evaluation, self.agent_config
        return eval_config(split, e.scenes, e.episodes_per_scene, tuple(e.difficulties),
                           CameraConfig(views=c.views, height=c.size, width=c.size),
                           max_steps=e.max_steps or self.task.max_steps, source=e.source,
                           allow_sliding=e.allow_sliding)

    def fit_val_point(self, table: dict) -> None:
        """A validation pass inside fit ended (``evaluation.during_fit``) with ``table``
        (``aggregate``'s): a learning-curve point for the module to keep (here: none)."""

    def _eval_loader(self, split: str) -> DataLoader:
        """Batches are stream positions: this shard's houses, ``EvalConfig.shard``."""
        cfg, e = self._eval_config(split), self.evaluation
        try:
            part = shard_range(len(cfg.scenes), cfg.episodes_per_scene, e.shard, e.num_shards)
        except ValueError as err:
            raise ValueError(f"evaluation.shard/num_shards: {err}") from err
        # its own generator: starting its iterator draws a seed, which would otherwise come
        # from (and move) training's random stream before any hook of the pass runs
        return DataLoader(part, batch_size=None, generator=torch.Generator())

    def _val_in_this_run(self) -> bool:
        """Validation runs for ``validate``, and during ``fit`` only with ``eval_during_fit``
        (each pass is a full evaluation, minutes on a CPU)."""
        return self.trainer.state.fn != "fit" or self.evaluation.during_fit

    def _validating(self) -> bool:
        """As ``_val_in_this_run``, and never for the sanity check."""
        return not self.trainer.sanity_checking and self._val_in_this_run()

    def val_dataloader(self):
        if not self._val_in_this_run():
            return DataLoader(range(0), batch_size=None)
        return self._eval_loader("val")

    def test_dataloader(self):
        return self._eval_loader("test")

    # ------------------------------------------------------------------ the episode loop

    def _eval_begin(self, split: str) -> None:
        if self.trainer.world_size > 1:
            raise RuntimeError("policy evaluation runs in one process: use --trainer.devices 1")
        e = self.evaluation
        self._eval_split = split
        # a pass inside fit leaves training's random streams as it found them: a run with
        # evaluation.during_fit trains as the same run without it
        self._rng_outside = (torch.get_rng_state(), np.random.get_state(), random.getstate()) \
            if self.trainer.state.fn == "fit" else None
        self._eval_env = ImageNavEnv(self._eval_config(split))
        self._eval_agent = policy_agent(self.agent, e.greedy, e.seed, e.stop_below,
                                        e.stop_detector, e.stop_above,
                                        self._eval_env.config.success_distance)
        self._eval_results: list[dict] = []

    def _eval_step(self, position: int, batch_idx: int) -> None:
        env = self._eval_env
        if batch_idx == 0:  # the stream restarts, this shard's first episode next
            skip = {"skip": position} if position else None
            obs, info = env.reset(seed=self.evaluation.seed, options=skip)
        else:
            obs, info = env.reset()
        self._eval_results.append(run_episode(self._eval_agent, env, obs, info))

    def _eval_end(self) -> None:
        self._eval_env.close()
        if self._rng_outside is not None:
            torch.set_rng_state(self._rng_outside[0])
            np.random.set_state(self._rng_outside[1])
            random.setstate(self._rng_outside[2])
        split, results = self._eval_split, self._eval_results
        table = aggregate(results)
        if self.trainer.state.fn == "fit":
            self.fit_val_point(table)
        for group, row in table.items():
            for metric, est in row.items():
                self.log(f"{split}/{group}/{metric}", est.mean)
        out = run_dir(self.trainer) / ("test" if self.trainer.testing else "validate")
        e = self.evaluation
        shard = {"shard": [e.shard, e.num_shards]} if e.num_shards > 1 else {}
        write_results(out, split, self.method_name(), results, (e.shard, e.num_shards))
        text = (out / "table.md").read_text()
        pics = {"trajectories_png": str(best_and_worst(results, out / "trajectories.png"))}
        if self.agent_config.memory != "none":
            pics["memory_png"] = str(memory_over_episodes(results, out / "memory.png"))
        source = self.evaluation.source
        where = f"scenes {source} (eval_source)" if source else f"{split} split"
        where += f", shard {e.shard} of {e.num_shards}" if shard else ""
        print(f"\n{where}, {len(results)} episodes:\n{text}")
        for cb in self.trainer.callbacks:
            if isinstance(cb, RunSummary):
                cb.extra.update({"split": split, "eval_source": source, **shard,
                                 "method": self.method_name(),
                                 "results": as_json(table), "episodes_json": str(out / "episodes.json"),
                                 "table_md": str(out / "table.md"), **pics})

    def on_validation_epoch_start(self):
        if self._validating():  # no eval env (and no GL context) otherwise
            self._eval_begin("val")

    def validation_step(self, batch, batch_idx):
        if self._validating():
            self._eval_step(batch, batch_idx)

    def on_validation_epoch_end(self):
        if self._validating():
            self._eval_end()

    def on_test_epoch_start(self):
        self._eval_begin("test")

    def test_step(self, batch, batch_idx):
        self._eval_step(batch, batch_idx)

    def on_test_epoch_end(self):
        self._eval_end()
