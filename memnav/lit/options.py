"""Stage 2's options, grouped: PPO, the training task, the env workers, the evaluation.

With ``memnav.models.agent.AgentConfig`` (what the agent is) these are ``PPOModule``'s
arguments; in YAML each is a mapping under ``model.init_args`` (``ppo:``, ``task:``,
``workers:``, ``evaluation:``, and ``model:`` for the agent), on the command line
``--model.ppo.lr 1e-4``. Checkpoints store them as plain dicts.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, fields
from typing import Any

from memnav.envs.imagenav import ImageNavConfig
from memnav.envs.render import CameraConfig
from memnav.envs.scene_ids import SceneSplits

Sources = list[str] | str | None


@dataclass(frozen=True)
class PPOConfig:
    """The PPO algorithm (paper values where the paper gives them)."""

    num_envs: int = 16
    """Envs per rank."""
    rollout_steps: int = 64
    """Steps per env per rollout (paper: 64)."""
    ppo_epochs: int = 2
    """Passes over each rollout (paper: 2)."""
    num_minibatches: int = 2
    """Minibatches per pass, split by env (whole sequences)."""
    lr: float = 9e-5
    """Adam learning rate (paper: 9e-5)."""
    gamma: float = 0.99
    """Discount."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    clip: float = 0.2
    """PPO ratio clip."""
    value_coef: float = 0.5
    """Weight of the value loss."""
    entropy_coef: float = 0.01
    """Weight of the entropy bonus."""
    max_grad_norm: float = 0.5
    """Gradient norm clip."""
    aux_coef: float = 0.0
    """Weight of the auxiliary loss of the agent's ``aux_head`` (0: none; not in the paper)."""
    max_env_steps: int | None = None
    """Stop after this many env steps over all ranks (paper: 500M)."""
    critic_warmup_updates: int = 0
    """First updates training only the critic head, on the value loss (PIRLNav; 0: none)."""
    actor_warmup_updates: int = 0
    """Then updates over which the lr of all but the critic ramps from 0 to ``lr`` (PIRLNav)."""
    reinit_critic: bool = False
    """Redraw the critic head after loading ``init_checkpoint`` (PIRLNav's fresh critic)."""
    env_seed: int = 0
    """Seed of the training envs' episode streams (rank ``r``: ``env_seed + 1000 r``).
    Fine-tuning an imitation run needs one its collection did not use (its rounds: the
    imitation seed + 7919 per round), or its first pass replays the cloned episodes."""
    policy_lag: int = 0
    """0: collect a rollout, then learn from it. 1: collect the next rollout (in a thread)
    while learning from this one, with the policy one update behind (Sample Factory's policy
    lag; the ratio is taken against the behaviour policy's stored log-probabilities;
    ``memnav.lit.sampler``). The CPU configs set 1 (measured faster and no worse,
    docs/log/2026-12-24-main-job.md); the dataclass keeps 0, paper scale's DD-PPO setting."""

    def __post_init__(self):
        if self.policy_lag not in (0, 1):
            raise ValueError(f"ppo.policy_lag: expected 0 or 1, got {self.policy_lag!r}")
        if self.aux_coef < 0:
            raise ValueError(f"aux_coef must be >= 0, got {self.aux_coef}")
        for name in ("critic_warmup_updates", "actor_warmup_updates"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.num_envs % self.num_minibatches:
            raise ValueError(f"num_envs={self.num_envs} must be divisible by "
                             f"num_minibatches={self.num_minibatches}")

    def actor_lr_scale(self, update: int) -> float:
        """The lr of all but the critic in update ``update`` (0-based), as a fraction of
        ``lr``: 0 in the critic warm-up, k / ``actor_warmup_updates`` in the actor warm-up's
        k-th update (k = 1, 2, ...), then 1."""
        k = update - self.critic_warmup_updates + 1
        if k <= 0:
            return 0.0
        return min(1.0, k / self.actor_warmup_updates) if self.actor_warmup_updates else 1.0


@dataclass(frozen=True)
class TaskConfig:
    """The training episodes and their reward."""

    train_scenes: int = 72
    """Houses of the train split."""
    scenes: Sources = None
    """Train on these scenes instead (any scene source: ids, files, directories,
    'procedural:A-B', 'split:NAME[:N]')."""
    episodes_per_scene: int = 100
    """Consecutive episodes per house."""
    difficulties: tuple[str, ...] = ("easy", "medium", "hard")
    """Episode bins."""
    goals_per_start: int = 1
    """Episodes that share one start (``ImageNavConfig.goals_per_start``)."""
    max_steps: int = 500
    """Episode step limit (a truncation, bootstrapped)."""
    slack_reward: float = -0.01
    """Reward per step (paper and Habitat: -0.01)."""
    progress_reward: float = 1.0
    """Weight of the geodesic-progress reward (paper: 1)."""
    progress_mode: str = "delta"
    """'delta' (paper) or 'best': only new closest approaches pay (not in the paper)."""
    success_reward: float = 2.5
    """Bonus of a successful STOP."""
    failed_stop_reward: float = 0.0
    """Reward of a STOP outside the success radius (paper: 0)."""
    expert_stop_fraction: float = 0.8
    """The expert STOPs under this fraction of the success distance
    (``ImageNavConfig.expert_stop_fraction``; imitation's labels, not PPO's reward)."""

    def env_config(self, camera: CameraConfig, goal_direction_info: bool = False
                   ) -> ImageNavConfig:
        scenes = self.scenes or SceneSplits(train=self.train_scenes).scene_ids("train")
        return ImageNavConfig(scenes=scenes, episodes_per_scene=self.episodes_per_scene,
                              difficulties=tuple(self.difficulties), max_steps=self.max_steps,
                              goals_per_start=self.goals_per_start,
                              slack_reward=self.slack_reward,
                              progress_reward=self.progress_reward,
                              progress_mode=self.progress_mode,
                              success_reward=self.success_reward,
                              failed_stop_reward=self.failed_stop_reward,
                              expert_stop_fraction=self.expert_stop_fraction,
                              goal_direction_info=goal_direction_info, camera=camera)


@dataclass(frozen=True)
class WorkerConfig:
    """The env worker processes."""

    vector_context: str | None = None
    """Multiprocessing context ('fork', 'spawn'; None: platform default); 'sync' runs the
    envs in this process."""
    env_step_timeout: float = 300.0
    """Seconds an env step may take before its workers count as hung."""
    max_env_restarts: int = 3
    """Rebuilds of crashed env workers before the run stops with an error naming the scene
    and episode."""
    env_groups: int = 1
    """Groups the envs are split into and stepped in turn, so the policy acts for one while
    the others render (1: the sequential sampler). Where it does not divide
    ``ppo.num_envs``, their greatest common divisor (one env: one group). On two CPU cores
    two groups hide the wait for the workers but not the CPU they share: 1 measured best
    (``bench train --grid``, docs/benchmarks.md)."""
    torch_threads: int | None = None
    """``torch.set_num_threads`` of the trainer process (None: torch's default, one per
    core; on two cores 2 beat 1 by 1.3x: the update is the bound)."""
    render_threads: int | None = 1
    """``LP_NUM_THREADS`` of the env workers: llvmpipe's rasteriser threads per worker (0:
    it rasterises on the worker's own thread; None: Mesa's default, one per core). Set in
    the trainer's environment, so its own renderers (evaluation pictures) use it too; no
    effect on GPU rendering."""

    def apply_render_threads(self) -> None:
        """Sets ``LP_NUM_THREADS`` (``render_threads``) for the workers started after this
        and this process's renderers made after it (PPO's envs, expert and DAgger
        collections). The pixels do not depend on it. On two cores a collection alone ran
        1.2x faster with 2 workers at 0 or 1 thread each than with 4 at Mesa's default;
        inside the main job it was no faster (docs/log/2026-12-24-main-job-3000.md)."""
        if self.render_threads is not None:
            os.environ["LP_NUM_THREADS"] = str(self.render_threads)

    def vector_options(self) -> dict[str, Any]:
        """``context``, ``asynchronous`` and ``step_timeout`` as ``make_vector_env`` (and
        ``collect_round``) take them: 'sync' runs the envs in this process."""
        sync = self.vector_context == "sync"
        return {"context": None if sync else self.vector_context, "asynchronous": not sync,
                "step_timeout": self.env_step_timeout}

    def __post_init__(self):
        if self.env_groups < 1:
            raise ValueError(f"workers.env_groups: must be >= 1, got {self.env_groups}")
        for name in ("torch_threads", "render_threads"):
            v = getattr(self, name)
            if v is not None and v < (1 if name == "torch_threads" else 0):
                raise ValueError(f"workers.{name}: got {v}")


@dataclass(frozen=True)
class EvalConfig:
    """``validate``/``test`` (their values come from the config and command line even with
    ``--ckpt_path``: they say how to test, not what was trained)."""

    scenes: int | None = None
    """Houses of the val/test split evaluated (None: all)."""
    episodes_per_scene: int = 20
    """Consecutive episodes per house (paper: 100; the long-term memory persists over them)."""
    difficulties: tuple[str, ...] = ("easy", "medium", "hard", "extra")
    """Bins, round robin."""
    greedy: bool = True
    """Argmax actions (else sampled)."""
    seed: int = 0
    """Episode stream and sampling."""
    max_steps: int | None = None
    """Episode step limit (None: the task's)."""
    allow_sliding: bool = True
    """Blocked moves slide along obstacles (paper, Habitat); False: they do not happen."""
    source: Sources = None
    """Evaluate on these scenes instead of the val/test split (any scene source)."""
    during_fit: bool = False
    """Also evaluate on the val split when fit ends an epoch (minutes on a CPU)."""
    shard: int = 0
    """Evaluate only this shard of the houses (0 .. num_shards - 1)."""
    num_shards: int = 1
    """Contiguous groups of whole houses, e.g. one ``test`` process per core; the shards'
    ``episodes.json`` pooled (``memnav.eval table``) are exactly one process's episodes."""
    stop_below: float | None = None
    """STOP wherever the policy's goal-bearing network predicts the goal within this many
    metres (``memnav.eval.stop_rule``; not in the paper). None: the policy alone decides."""
    stop_detector: str | None = None
    """A near-goal detector checkpoint (``configs/near_goal/``): STOP wherever its probability
    that the goal is within the success radius is above ``stop_above`` (not in the paper)."""
    stop_above: float = 0.5
    """The detector's probability above which it STOPs (with ``stop_detector``)."""
    protocol: str | None = None
    """A protocol of ``configs/eval/`` (or a path): its houses, episodes per house, bins, step
    limit and seed replace the fields above (``python -m memnav.lit test
    --model.evaluation.protocol test400``: the episodes ``memnav.eval run`` scores)."""

    def __post_init__(self):
        if self.protocol is not None:
            from memnav.eval.protocol import load_protocol

            p = load_protocol(self.protocol)
            for name in ("scenes", "episodes_per_scene", "difficulties", "max_steps", "seed",
                         "allow_sliding"):
                object.__setattr__(self, name, getattr(p, name))
        if self.stop_detector is not None and self.stop_below is not None:
            raise ValueError("evaluation: stop_below (the goal-bearing network's rule) and "
                             "stop_detector (the near-goal detector's) are two STOP rules; "
                             "pick one")
        if not 0.0 <= self.stop_above <= 1.0:
            raise ValueError(f"evaluation.stop_above: a probability in [0, 1], got "
                             f"{self.stop_above}")


def coerce(cls: type, value: Any):
    """``value`` as a ``cls`` dataclass: an instance, a mapping (YAML, a checkpoint's
    hyperparameters) or None (the defaults). Unknown keys are an error naming them."""
    if value is None:
        return cls()
    if isinstance(value, cls):
        return value
    if hasattr(value, "items"):
        known = {f.name for f in fields(cls)}
        unknown = set(value) - known
        if unknown:
            raise ValueError(f"{cls.__name__}: unknown option(s) {sorted(unknown)}; expected "
                             f"{sorted(known)}")
        return cls(**dict(value))
    raise TypeError(f"{cls.__name__}: expected a mapping, got {type(value).__name__}")
