"""Stage 2: PPO for the memory-augmented policy, as a LightningModule (manual optimisation).

One training step = one rollout of ``ppo.rollout_steps`` steps in ``ppo.num_envs`` envs
(``memnav.lit.rollout``: the ``MemoryAgent`` acts, a preallocated buffer stores what it saw),
then ``ppo.ppo_epochs`` passes over minibatches split *by environment*, so every minibatch
holds whole sequences: the LSTM is recomputed from the stored initial state with the stored
done masks, and attention from the memory contents stored at act time, so the update sees
exactly what the agent saw. Augmentation is drawn at act time and independently again at
update time (paper §V-A). Under DDP every rank runs its own envs and the same number of
backward passes; Lightning all-reduces the gradients (DD-PPO). Lightning's ``global_step``
(and so ``max_steps``) counts optimiser steps: ``ppo_epochs * num_minibatches`` per update.
Logged per update: the means over all its minibatches of the losses, entropy, ratio, clip
fraction and ``approx_kl`` (CleanRL's ``(ratio - 1) - log ratio``), and the actor side's
learning rate ``actor_lr``.

Fine-tuning (PIRLNav, Ramrakhya et al. 2023): ``init_checkpoint`` starts the policy from an
imitation (or any stage-2) checkpoint; ``ppo.critic_warmup_updates`` then train the critic
head alone on the frozen actor's rollouts, and ``ppo.actor_warmup_updates`` ramp the learning
rate of everything else up from 0, so an untrained critic's first advantages do not wreck the
imitation policy.
"""

from __future__ import annotations

import math
import random
import sys
import time
from dataclasses import asdict

import lightning as L
import numpy as np
import torch
from torch import nn
from torch.distributions import Categorical
from torch.utils.data import DataLoader, IterableDataset

from memnav.atomic import write_json_atomic
from memnav.envs import gl
from memnav.envs.imagenav import ImageNavConfig
from memnav.envs.render import CameraConfig
from memnav.envs.vector import make_env_groups
from memnav.lit.callbacks import RunSummary, StopOnSignal, run_dir
from memnav.lit.options import EvalConfig, PPOConfig, TaskConfig, WorkerConfig, coerce
from memnav.lit.policy_eval import PolicyEvaluation
from memnav.lit.rollout import Collector, RolloutBuffer, RolloutShape, new_stats
from memnav.lit.sampler import LaggedSampler
from memnav.models.agent import AgentConfig, MemoryAgent
from memnav.models.checkpoints import RefusedPickle, kind_of, safe_load


def _np_state_to_list() -> list:
    name, keys, pos, has_gauss, cached = np.random.get_state()
    return [name, keys.tolist(), int(pos), int(has_gauss), float(cached)]


ARCHITECTURE = ("backbone", "size", "views", "hidden", "head_hidden", "memory",
                "goal_reachability", "view_similarity", "goal_fusion", "aux_head")
"""The ``AgentConfig`` fields an ``init_checkpoint`` must share with the agent it initialises."""


def init_policy_weights(path: str, config: AgentConfig) -> dict[str, torch.Tensor]:
    """The ``ActorCritic`` weights (``agent.policy.*``, prefix removed) of the Lightning
    checkpoint ``path`` (stage 2's or imitation's), after checking that its
    ``hyper_parameters["model"]`` (where present) has ``config``'s ``ARCHITECTURE``."""
    expected = ("expected a stage-2 (PPO) or imitation checkpoint: a Lightning checkpoint whose "
                "state_dict holds agent.* weights")
    try:
        ckpt = safe_load(path, "cpu", f"init_checkpoint {path}")
    except RefusedPickle as e:
        raise RefusedPickle(f"{e}; {expected}") from None
    except OSError as e:
        raise ValueError(f"init_checkpoint {path}: {e.strerror or e}; {expected}") from e
    except Exception as e:  # noqa: BLE001 - whatever torch raises on a file it cannot parse
        # not torch's message: its advice to load with weights_only=False does not apply
        raise ValueError(f"init_checkpoint {path}: not a readable checkpoint "
                         f"({type(e).__name__}); {expected}") from None
    sd = ckpt.get("state_dict") if isinstance(ckpt, dict) else None
    if not isinstance(sd, dict) or not any(k.startswith("agent.policy.") for k in sd):
        kind = kind_of(ckpt)
        what = f"this is {kind}, " if kind else ""
        raise ValueError(f"init_checkpoint {path}: {what}no agent.policy.* weights; {expected}")
    hp = ckpt.get("hyper_parameters")
    model = hp.get("model") if isinstance(hp, dict) else None
    if isinstance(model, dict):
        for name in ARCHITECTURE:
            if name in model and model[name] != getattr(config, name):
                raise ValueError(f"init_checkpoint {path}: its model.{name} is {model[name]!r}, "
                                 f"this agent's {getattr(config, name)!r} (the architectures "
                                 "must match)")
    return {k.removeprefix("agent.policy."): v for k, v in sd.items()
            if k.startswith("agent.policy.")}


class _Updates(IterableDataset):
    def __iter__(self):
        while True:
            yield 0


class PPOModule(PolicyEvaluation, L.LightningModule):
    """Args (each a dataclass, or a mapping of its fields as YAML gives it):
        model: the agent (``memnav.models.agent.AgentConfig``).
        ppo: the algorithm (``memnav.lit.options.PPOConfig``).
        task: training episodes and reward (``TaskConfig``).
        workers: env worker processes (``WorkerConfig``).
        evaluation: ``validate``/``test`` (``EvalConfig``).
        init_checkpoint: a Lightning checkpoint whose ``state_dict`` holds ``agent.*``
            weights (stage 2's ``PPOModule`` or imitation's) to start the policy from (its
            ``ARCHITECTURE`` fields must match ``model``); the frozen reachability network
            still comes from ``model.reachability_checkpoint``, and ``ppo.reinit_critic``
            then redraws the critic head. Initialisation only: ``--ckpt_path`` (resuming)
            restores every weight after it.
    """

    def __init__(self, model: AgentConfig | None = None, ppo: PPOConfig | None = None,
                 task: TaskConfig | None = None, workers: WorkerConfig | None = None,
                 evaluation: EvalConfig | None = None, init_checkpoint: str | None = None):
        super().__init__()
        self.agent_config = coerce(AgentConfig, model)
        self.ppo = coerce(PPOConfig, ppo)
        self.task = coerce(TaskConfig, task)
        self.workers = coerce(WorkerConfig, workers)
        self.evaluation = coerce(EvalConfig, evaluation)
        if (self.ppo.aux_coef > 0) != self.agent_config.aux_head:
            raise ValueError("ppo.aux_coef > 0 and model.aux_head go together (the loss and the "
                             f"head it trains): got aux_coef={self.ppo.aux_coef}, "
                             f"aux_head={self.agent_config.aux_head}")
        init = None if init_checkpoint is None else str(init_checkpoint)
        # plain dicts: checkpoints load with torch.load(weights_only=True)
        self.save_hyperparameters({"model": asdict(self.agent_config), "ppo": asdict(self.ppo),
                                   "task": asdict(self.task), "workers": asdict(self.workers),
                                   "evaluation": asdict(self.evaluation),
                                   "init_checkpoint": init})
        self.automatic_optimization = False
        # read (and checked) before the agent is built: a wrong file fails fast
        weights = None if init is None else init_policy_weights(init, self.agent_config)
        self.agent = MemoryAgent(self.agent_config)
        if weights is not None:
            try:
                self.policy.load_state_dict(weights)
            except RuntimeError as e:  # missing, unexpected or misshapen keys
                raise ValueError(f"init_checkpoint {init}: its policy weights do not fit this "
                                 f"agent: {e}") from e
            if self.ppo.reinit_critic:
                for layer in self.policy.critic.modules():
                    if isinstance(layer, nn.Linear):
                        layer.reset_parameters()
        self.updates = 0
        """PPO updates done (checkpointed: the warm-up schedule goes on after a resume)."""
        self.env_steps = 0
        self.stats = new_stats()
        """Rolling episode metrics (last 100 episodes) of the training envs."""
        self.val_curve: list[dict] = []
        """Validation passes inside fit (``evaluation.during_fit``): the learning curve on
        held-out houses, in ``val_curve.json`` and ``summary.json`` (checkpointed)."""
        self._envs = self._collector = self._buffer = self._sampler = None

    @property
    def policy(self):
        return self.agent.policy

    # ------------------------------------------------------------------ environments

    def env_config(self) -> ImageNavConfig:
        c = self.agent_config
        return self.task.env_config(CameraConfig(views=c.views, height=c.size, width=c.size),
                                    goal_direction_info=self.ppo.aux_coef > 0)

    def _start_envs(self) -> None:
        w, n = self.workers, self.ppo.num_envs
        rank, world = self.global_rank, max(1, self.trainer.world_size if self._trainer else 1)
        vector = w.vector_options()
        if vector["context"] is None and gl.has_context_here():
            vector["context"] = "spawn"  # forking after this process rendered hangs workers
        if w.torch_threads is not None:
            torch.set_num_threads(w.torch_threads)
        w.apply_render_threads()  # read by Mesa when a worker makes its context
        groups = math.gcd(n, w.env_groups)
        config = self.env_config()
        if rank == 0 and n * world > len(config.scenes):
            print(f"warning: ppo.num_envs {n} x {world} rank(s) > {len(config.scenes)} training "
                  "scenes: envs share scenes (on different episode streams); task.train_scenes "
                  "or task.scenes gives more", file=sys.stderr)
        self._envs = make_env_groups(n, groups, config, rank=rank, world_size=world,
                                     max_restarts=w.max_env_restarts, **vector)
        aux, seed = self.ppo.aux_coef > 0, self.ppo.env_seed + 1000 * rank
        shape = RolloutShape.of(self.agent, self.ppo.rollout_steps, n, aux=aux)
        if self.ppo.policy_lag:  # the next rollout is collected while this one is learnt
            # its own action generator: the thread must not draw from the learner's
            actions = torch.Generator().manual_seed(seed)  # acting samples on the CPU
            self._sampler = LaggedSampler(self.agent, self._envs, shape, self.ppo.policy_lag,
                                          self.ppo.gamma, aux=aux, seed=seed, stats=self.stats,
                                          generator=actions)
            self._collector = self._sampler.collector
            return
        self._collector = Collector(self.agent, self._envs, self.ppo.gamma, aux=aux, seed=seed,
                                    stats=self.stats)
        self._buffer = RolloutBuffer(shape, self.device)

    def teardown(self, stage: str) -> None:
        if self._sampler is not None:  # a rollout in flight finishes; the envs close there
            self._sampler.close(self._envs or ())
            self._sampler = None
        if self._envs is not None:
            for envs in self._envs:
                envs.close()
            self._envs = None

    def train_dataloader(self):
        # each item is one update; the data themselves come from the envs. An endless
        # IterableDataset: Lightning adds no DistributedSampler (which would materialise
        # an index list per rank) and the length is set by max_steps / max_env_steps.
        return DataLoader(_Updates(), batch_size=None)

    def collect(self) -> RolloutBuffer:
        """The next rollout (starting the envs on first use)."""
        if self._envs is None:
            self._start_envs()
        # a stop mid-rollout (``memnav.interrupt``) checkpoints the last finished update
        self._stats_before = {k: list(q) for k, q in self.stats.items()}
        if self._sampler is not None:
            buf = self._sampler.next()
        else:
            self._collector.collect(self._buffer)
            buf = self._buffer
        self.env_steps += self.ppo.rollout_steps * self.ppo.num_envs
        return buf

    # ------------------------------------------------------------------ learning

    def evaluate(self, ro: RolloutBuffer, envs: torch.Tensor):
        """Log-probs, entropy, values and auxiliary predictions (None without an aux head)
        of the stored actions of ``envs``, recomputed over their whole sequences (fresh
        augmentation)."""
        pick = lambda x: x[:, envs]  # noqa: E731
        memory = None if ro.memory is None else tuple(pick(m) for m in ro.memory)
        state = tuple(s[:, envs] for s in ro.state0)
        score = None if ro.goal_score is None else pick(ro.goal_score)
        if ro.obs_feats is None:
            rgb, goal, feats = self.agent.policy_inputs(pick(ro.rgb), pick(ro.goal))
        else:  # the act-time features (the panoramas only give the shapes)
            rgb, goal = pick(ro.rgb), pick(ro.goal)
            feats = pick(ro.obs_feats), pick(ro.goal_feats)
        logits, values, _, _, joint = self.policy(
            rgb, goal, pick(ro.prev_action), state, pick(ro.not_done), memory, score,
            return_joint=True, features=feats)
        aux = None if self.policy.aux is None else self.policy.aux(joint)
        dist = Categorical(logits=logits)
        return dist.log_prob(pick(ro.actions)), dist.entropy(), values, aux

    def ppo_loss(self, ro: RolloutBuffer, envs: torch.Tensor, adv: torch.Tensor,
                 ret: torch.Tensor):
        p = self.ppo
        logprob, entropy, value, aux = self.evaluate(ro, envs)
        log_ratio = logprob - ro.logprobs[:, envs]
        ratio = torch.exp(log_ratio)
        a = adv[:, envs]
        a = (a - a.mean()) / (a.std() + 1e-8)
        policy_loss = -torch.min(ratio * a, ratio.clamp(1 - p.clip, 1 + p.clip) * a).mean()
        value_loss = 0.5 * (value - ret[:, envs]).pow(2).mean()
        entropy = entropy.mean()
        loss = policy_loss + p.value_coef * value_loss - p.entropy_coef * entropy
        with torch.no_grad():
            approx_kl = ((ratio - 1) - log_ratio).mean()
            clip_frac = ((ratio - 1).abs() > p.clip).float().mean()
        stats = {"policy_loss": policy_loss, "value_loss": value_loss, "entropy": entropy,
                 "ratio": ratio.mean(), "clip_frac": clip_frac, "approx_kl": approx_kl}
        if aux is not None:
            stats["aux_loss"] = (aux - ro.aux_target[:, envs]).pow(2).mean()
            loss = loss + p.aux_coef * stats["aux_loss"]
        for k, v in stats.items():
            if not torch.isfinite(v):
                raise FloatingPointError(
                    f"PPO {k} is {v.item()}: advantages {a.min().item():.3g}..{a.max().item():.3g}"
                    f", ratio {ratio.min().item():.3g}..{ratio.max().item():.3g}, values "
                    f"{value.min().item():.3g}..{value.max().item():.3g}")
        return loss, stats

    def update(self, ro: RolloutBuffer) -> dict[str, float]:
        """The PPO epochs over one rollout; the means of every minibatch's statistics and the
        actor side's learning rate. In the critic warm-up only ``policy.critic`` moves."""
        p = self.ppo
        adv, ret = ro.compute_returns_and_advantage(p.gamma, p.gae_lambda)
        opt = self.optimizers()
        groups = opt.optimizer.param_groups
        if len(groups) == 2:  # (actor side, critic): the warm-ups' schedule
            groups[0]["lr"] = p.lr * p.actor_lr_scale(self.updates)
        frozen = groups[0]["params"] if self.updates < p.critic_warmup_updates else []
        sums: dict[str, float] = {}
        count = 0
        for _ in range(p.ppo_epochs):
            for envs in torch.randperm(p.num_envs, device=self.device).chunk(p.num_minibatches):
                loss, stats = self.ppo_loss(ro, envs, adv, ret)
                opt.zero_grad()
                # the whole loss (under DDP every parameter takes part in each backward); the
                # critic head's gradient is the value loss's alone
                self.manual_backward(loss)
                for q in frozen:  # no gradient: Adam skips the parameter, its moments too
                    q.grad = None
                self.clip_gradients(opt, gradient_clip_val=p.max_grad_norm,
                                    gradient_clip_algorithm="norm")
                opt.step()
                for k, v in stats.items():
                    sums[k] = sums.get(k, 0.0) + float(v.detach())
                count += 1
        self.updates += 1
        return {**{k: v / count for k, v in sums.items()}, "actor_lr": float(groups[0]["lr"])}

    def training_step(self, batch, batch_idx):
        p = self.ppo
        if self._envs is None:
            self._start_envs()  # not timed: worker start-up and scene loading
        t0 = time.perf_counter()
        ro = self.collect()
        t_collect = time.perf_counter() - t0
        stats = self.update(ro)
        dt = time.perf_counter() - t0
        world = max(1, self.trainer.world_size)
        if p.max_env_steps and self.env_steps * world >= p.max_env_steps:
            self.trainer.should_stop = True
        for k, v in stats.items():
            self.log(f"train/{k}", v)
        # how the policy acts (a collapse onto STOP or onto turning shows here first)
        freq = torch.bincount(ro.actions.flatten(), minlength=4).float() / ro.actions.numel()
        for k, name in enumerate(("stop", "forward", "left", "right")):
            self.log(f"actions/{name}", freq[k])
        self.log("env_steps", float(self.env_steps * world))
        self.log("env_steps_per_s", p.rollout_steps * p.num_envs / dt, prog_bar=True)
        # where the time goes: env workers, acting (policy + memory), the PPO update; with a
        # policy lag the rollout was collected during the last update (the shares then add
        # up to more than 1) and wait_share is how long this step waited for it
        if self._sampler is not None:
            sim, act = self._sampler.sim_seconds, self._sampler.act_seconds
            self.log("wait_share", t_collect / dt)
        else:
            sim = self._collector.sim_seconds
            act = t_collect - sim
        self.log("sim_share", sim / dt)
        self.log("forward_share", act / dt)
        self.log("update_share", (dt - t_collect) / dt)
        for k, q in self.stats.items():
            if q:
                self.log(f"train_{k}", float(np.mean(q)), prog_bar=k in ("success", "spl"))

    # ------------------------------------------------------------------ checkpoints

    def fit_val_point(self, table: dict) -> None:
        """The learning curve on val houses: success and SPL of this pass against the env
        steps so far, appended to ``val_curve.json`` (written atomically) and summary.json."""
        overall = table["overall"]
        self.val_curve.append({"env_steps": self.env_steps * max(1, self.trainer.world_size),
                               "updates": self.updates, "val_success": overall["success"].mean,
                               "val_spl": overall["spl"].mean,
                               "val_episodes": overall["success"].n})
        write_json_atomic(run_dir(self.trainer) / "val_curve.json", self.val_curve)
        for cb in self.trainer.callbacks:
            if isinstance(cb, RunSummary):
                cb.extra["val_curve"] = list(self.val_curve)

    def on_save_checkpoint(self, checkpoint: dict) -> None:
        """Step counters, rolling episode statistics, RNG states and the stage-1 network's
        architecture (the optimiser, loops and weights are Lightning's)."""
        checkpoint["memnav"] = {
            **self.agent.checkpoint_extras(),
            "env_steps": self.env_steps, "updates": self.updates,
            "stats": {k: list(q) for k, q in self.stats.items()},
            "val_curve": list(self.val_curve),
            # plain types only: checkpoints must load with torch.load(weights_only=True)
            "rng": {"torch": torch.get_rng_state(), "numpy": _np_state_to_list(),
                    "python": random.getstate()}}

    def on_load_checkpoint(self, checkpoint: dict) -> None:
        extra = checkpoint.get("memnav")
        if not extra:
            return
        self.env_steps = int(extra["env_steps"])
        per_update = self.ppo.ppo_epochs * self.ppo.num_minibatches  # checkpoints before "updates"
        self.updates = int(extra.get("updates", checkpoint.get("global_step", 0) // per_update))
        for k, values in extra["stats"].items():
            self.stats[k].extend(values)
        self.val_curve = list(extra.get("val_curve", []))
        torch.set_rng_state(extra["rng"]["torch"])
        name, keys, pos, has_gauss, cached = extra["rng"]["numpy"]
        np.random.set_state((name, np.asarray(keys, np.uint32), pos, has_gauss, cached))
        random.setstate(extra["rng"]["python"])

    def on_interrupt(self) -> None:
        """A rollout cut short by a signal: its episodes leave the rolling statistics, so
        the checkpoint holds the state after the last finished update."""
        for k, q in getattr(self, "_stats_before", {}).items():
            self.stats[k].clear()
            self.stats[k].extend(q)

    def configure_callbacks(self):
        return [StopOnSignal()]

    def configure_optimizers(self):
        p = self.ppo
        params = [q for q in self.policy.parameters() if q.requires_grad]
        if not (p.critic_warmup_updates or p.actor_warmup_updates):
            return torch.optim.Adam(params, lr=p.lr, eps=1e-5)
        # two groups, (actor side, critic), so the warm-ups can set the actor side's lr alone
        critic = {id(q) for q in self.policy.critic.parameters()}
        groups = [[q for q in params if id(q) not in critic],
                  [q for q in params if id(q) in critic]]
        return torch.optim.Adam([{"params": g} for g in groups], lr=p.lr, eps=1e-5)

    @property
    def rolling(self) -> dict[str, float]:
        return {k: float(np.mean(q)) if q else math.nan for k, q in self.stats.items()}
