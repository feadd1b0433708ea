"""Imitation stage (not in the paper): behaviour cloning of the shortest-path expert with
DAgger rounds, for the same agent PPO trains (``python -m memnav.lit fit --config
configs/il/...``; fine-tune it with PPO from its checkpoint, ``--model.init_checkpoint``).

Per round: collect (``memnav.lit.dagger``: round 0 the expert's episodes, round ``r`` the
learner acting with the expert's action taken with probability ``beta ** r``) into the
on-disk dataset (``memnav.lit.expert_data``), then ``epochs_per_round`` passes of
cross-entropy against the oracle's action at every visited state over all of this run's
rounds (DAgger aggregates). The policy reads what it would have read acting: each column of
a batch is one whole episode, so the LSTM runs from the episode's start with the actions
actually taken as its previous actions, and the memories are rebuilt by the frozen stage-1
network exactly as at act time (``NoveltyMemory.step`` over each worker stream in order:
episodic memory per episode, long-term memory over a scene's consecutive episodes). Steps
where the expert's action changes weigh ``inflection_weight`` times more (VLN-CE: otherwise
"forward" dominates); augmentation is drawn per view as in PPO (a goal's once per episode);
previous actions can be hidden at random (``prev_action_dropout``: the copycat problem); an
optional entropy floor keeps the policy from collapsing onto one action.

Checkpoints have PPO's layout (``agent.*`` weights, ``hyper_parameters["model"]``), so
``MemoryAgent.from_checkpoint``, ``python -m memnav.eval`` and ``test`` read them as they
read stage-2 checkpoints.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import asdict, dataclass

import lightning as L
import numpy as np
import torch
from lightning.pytorch.utilities import rank_zero_warn
from torch.utils.data import DataLoader, IterableDataset

from memnav.envs.imagenav import ImageNavConfig, ImageNavEnv
from memnav.envs.motion import Action
from memnav.envs.render import CameraConfig
from memnav.eval.agents import PolicyAgent
from memnav.eval.harness import run_episodes
from memnav.lit.callbacks import RunSummary
from memnav.lit.dagger import beta_schedule, collect_round
from memnav.lit.expert_data import CODECS, EpisodeRecord, ExpertDataset, collection_settings
from memnav.lit.options import EvalConfig, TaskConfig, WorkerConfig, coerce
from memnav.lit.policy_eval import PolicyEvaluation
from memnav.models.agent import AgentConfig, MemoryAgent, join_goal_signals
from memnav.models.memory import NoveltyMemory
from memnav.models.policy import SlotTable


@dataclass(frozen=True)
class ImitationConfig:
    """Behaviour cloning + DAgger (not in the paper; VLN-CE's and VGM's recipes)."""

    episodes: int = 1200
    """Round 0: the expert's episodes (VGM: about 200 per training scene)."""
    dagger_rounds: int = 2
    """DAgger rounds after round 0 (0: plain behaviour cloning)."""
    dagger_episodes: int = 400
    """Episodes per DAgger round."""
    beta: float = 0.75
    """The expert acts with probability ``beta ** r`` in round ``r`` (VLN-CE: 0.75)."""
    learner_greedy: bool = False
    """DAgger's learner takes its most likely action (else it samples)."""
    epochs_per_round: int = 2
    """Passes over the aggregated data after each round's collection."""
    steps_per_round: int = 0
    """Optimiser steps after each round's collection, split over its ``epochs_per_round``
    epochs, each taking as many shuffled passes as it needs (0: whole passes, however many
    steps the data makes). Fixes the training budget where datasets of different sizes are
    compared."""
    batch_size: int = 32
    """Episodes per optimiser step (whole episodes, one per column)."""
    lr: float = 1e-3
    """Adam learning rate."""
    inflection_weight: float = 3.2
    """Loss weight of steps where the expert's action differs from its previous one (and
    of each episode's first step; VLN-CE: 3.2)."""
    stop_weight: float = 1.0
    """Loss weight of steps labelled STOP, times the inflection weight (not in VLN-CE: STOP
    is one step of an expert episode, ~4 % of the labels, and a clone that never stops
    fails every episode it reaches)."""
    prev_action_dropout: float = 0.0
    """Probability that a step's previous action is hidden from the policy (the "no
    action" token) in training: the expert's next action is usually its last one, and a
    policy that learns to copy its previous action drifts (the copycat problem of
    behaviour cloning with action history)."""
    entropy_floor: float = 0.0
    """Penalise the mean entropy of the policy below this (nats; 0: off)."""
    entropy_coef: float = 0.1
    """Weight of the entropy-floor penalty."""
    collect_workers: int = 4
    """Env worker processes of the collection."""
    data_root: str = "runs/expert_data"
    """Where datasets live (one directory per collection setting, reused by later runs)."""
    max_frames: int = 100_000
    """Dataset bound in rows (``frame_storage`` raw: a row is a frame, 48 KiB at 4 x 64^2;
    png: a quarter of that, ~1.8 per frame; the oldest DAgger episodes go first)."""
    frame_storage: str = "raw"
    """``raw`` (uint8 frames) or ``png`` (lossless PNG, ~0.45 of raw on disk; decoding costs
    ~0.4 ms a frame when the cache is built). Part of the dataset: the perception stage that
    shares it must say the same."""
    seed: int = 0
    """Episode streams, DAgger's coin flips and sampled actions."""
    val_episodes: int = 0
    """After each round: greedy success on this many val-split episodes (the evaluation
    options' houses and bins), the learning curve's points (0: off)."""
    aux_coef: float = 0.0
    """Weight of a regression of the agent's ``aux_head`` onto where the goal lies
    (``goal_vectors``, from the dataset's exact poses; privileged, training only; 0: off;
    needs ``model.aux_head``). Not in the paper."""
    augment_copies: int = 0
    """Where augmentation meets a frozen encoder: per-view features of this many augmented
    draws of every frame (and goal), computed once and kept; each batch takes one draw per
    frame, a goal's one per episode (0: augment and encode afresh every batch; ignored where
    nothing augments or the encoder trains). Not in the paper: K draws instead of one per
    epoch, K times the feature memory (4 KiB per frame and draw at 4 x 256 floats)."""

    def __post_init__(self):
        for name in ("episodes", "epochs_per_round", "batch_size",
                     "collect_workers", "max_frames"):
            if getattr(self, name) < 1:
                raise ValueError(f"imitation.{name}: must be >= 1, got {getattr(self, name)}")
        if self.steps_per_round < 0:
            raise ValueError(f"imitation.steps_per_round: must be >= 0, got "
                             f"{self.steps_per_round}")
        if self.dagger_rounds < 0 or self.dagger_episodes < 0 or self.val_episodes < 0:
            raise ValueError("imitation.dagger_rounds, dagger_episodes, val_episodes: >= 0")
        if self.frame_storage not in CODECS:
            raise ValueError(f"imitation.frame_storage: one of {CODECS}, got "
                             f"{self.frame_storage!r}")
        if self.augment_copies < 0:
            raise ValueError(f"imitation.augment_copies: must be >= 0, got {self.augment_copies}")
        beta_schedule(1, self.beta)
        if not 0.0 <= self.prev_action_dropout < 1.0:
            raise ValueError(f"imitation.prev_action_dropout: expected [0, 1), got "
                             f"{self.prev_action_dropout}")
        for name in ("inflection_weight", "stop_weight"):
            if getattr(self, name) <= 0:
                raise ValueError(f"imitation.{name}: must be > 0, got {getattr(self, name)}")
        if not self.aux_coef >= 0:
            raise ValueError(f"imitation.aux_coef: must be >= 0, got {self.aux_coef}")


def inflection_weights(labels: np.ndarray, episode_start: np.ndarray, weight: float,
                       stop_weight: float = 1.0) -> np.ndarray:
    """``weight`` where ``labels[t]`` differs from ``labels[t - 1]`` or an episode starts
    (``episode_start[t]``), else 1 (VLN-CE's inflection weighting); times ``stop_weight``
    where ``labels[t]`` is STOP."""
    labels = np.asarray(labels)
    change = np.ones(len(labels), bool)
    change[1:] = labels[1:] != labels[:-1]
    change |= np.asarray(episode_start, bool)
    w = np.where(change, weight, 1.0) * np.where(labels == int(Action.STOP), stop_weight, 1.0)
    return w.astype(np.float32)


def goal_vectors(poses: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """``(N, 3)`` float32: where each goal ``(x, y, yaw)`` lies from each pose ``(x, y,
    yaw)``: the cosine and sine of its bearing relative to the heading (0, 0 on the goal)
    and the straight-line distance / 3 m. The auxiliary labels of imitation (PPO's aux head
    regresses the shortest path's direction and the geodesic distance, the same wherever
    the goal is in sight)."""
    poses, goals = np.asarray(poses, np.float64), np.asarray(goals, np.float64)
    dx, dy = goals[:, 0] - poses[:, 0], goals[:, 1] - poses[:, 1]
    d = np.hypot(dx, dy)
    a = np.arctan2(dy, dx) - poses[:, 2]
    on = d < 1e-9
    return np.stack([np.where(on, 0.0, np.cos(a)), np.where(on, 0.0, np.sin(a)), d / 3.0],
                    -1).astype(np.float32)


def weights_hash(module: torch.nn.Module) -> str:
    """A short hash of a module's parameters (which learner collected a DAgger round)."""
    h = hashlib.sha256()
    for k, v in module.state_dict().items():
        h.update(k.encode())
        h.update(v.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()[:16]


BUCKET = 8
"""Batches per run of episodes sorted by length (``ImitationModule._batches``)."""


class _Epochs(IterableDataset):
    """One pass over the module's current data per epoch (collecting a round first when one
    is due): batches are built in this process from the memory-mapped dataset."""

    def __init__(self, module: "ImitationModule"):
        self.module = module

    def __iter__(self):
        return self.module.epoch_batches()


class ImitationModule(PolicyEvaluation, L.LightningModule):
    """Args (dataclasses, or mappings of their fields as YAML gives them):
        model: the agent (``memnav.models.agent.AgentConfig``), as PPO's.
        imitation: the imitation stage (``ImitationConfig``).
        task: the training episodes (``memnav.lit.options.TaskConfig``; its rewards unused).
        workers: the env workers' options (``WorkerConfig``: context, step timeout).
        evaluation: ``validate``/``test`` and the per-round val points (``EvalConfig``).
    """

    def __init__(self, model: AgentConfig | None = None,
                 imitation: ImitationConfig | None = None, task: TaskConfig | None = None,
                 workers: WorkerConfig | None = None, evaluation: EvalConfig | None = None):
        super().__init__()
        self.agent_config = coerce(AgentConfig, model)
        self.il = coerce(ImitationConfig, imitation)
        self.task = coerce(TaskConfig, task)
        self.workers = coerce(WorkerConfig, workers)
        self.evaluation = coerce(EvalConfig, evaluation)
        if (self.il.aux_coef > 0) != self.agent_config.aux_head:
            raise ValueError("imitation.aux_coef > 0 and model.aux_head go together (the loss "
                             f"and the head it trains): got aux_coef={self.il.aux_coef}, "
                             f"aux_head={self.agent_config.aux_head}")
        self.save_hyperparameters({"model": asdict(self.agent_config),
                                   "imitation": asdict(self.il), "task": asdict(self.task),
                                   "workers": asdict(self.workers),
                                   "evaluation": asdict(self.evaluation)})
        self.agent = MemoryAgent(self.agent_config)
        # cloning trains no value: the critic stays as initialised (PPO's critic warm-up
        # trains it), and a parameter without a gradient would stop DDP's all-reduce
        self.policy.critic.requires_grad_(False)
        self.rounds: dict[int, str] = {}
        """Rounds collected so far: {round: learner tag} (the data this run trains on)."""
        self.curve: list[dict] = []
        """Per round: frames so far, val success/SPL (``val_episodes``), train accuracy."""
        self._dataset: ExpertDataset | None = None
        self._cache: dict | None = None
        self._encodings: dict[int, dict[str, torch.Tensor]] = {}

    @property
    def policy(self):
        return self.agent.policy

    @property
    def _copies(self) -> int:
        """Cached augmented draws per frame: ``augment_copies`` where it applies, else 0."""
        a = self.agent
        applies = a.augment.enabled and a.policy.config.freeze_encoder
        return self.il.augment_copies if applies else 0

    def method_name(self) -> str:
        return super().method_name() + " [imitation]"

    # ------------------------------------------------------------------ data

    def env_config(self) -> ImageNavConfig:
        c = self.agent_config
        return self.task.env_config(CameraConfig(views=c.views, height=c.size, width=c.size))

    def data_settings(self) -> dict:
        """What decides the collected episodes (``collection_settings``: the dataset
        directory is named by it)."""
        return collection_settings(self.env_config(), self.il.collect_workers, self.il.seed,
                                   self.global_rank, self._world())

    def _world(self) -> int:
        return max(1, self.trainer.world_size) if self._trainer is not None else 1

    @property
    def dataset(self) -> ExpertDataset:
        if self._dataset is None:
            c = self.agent_config
            self._dataset = ExpertDataset.open(self.il.data_root, self.data_settings(),
                                               (c.views, c.size, c.size, 3), self.il.max_frames,
                                               codec=self.il.frame_storage)
        return self._dataset

    def collect(self, round_: int) -> dict:
        """Collects (or completes) round ``round_`` with the current weights."""
        learner = "" if round_ == 0 else self.rounds.get(round_) or weights_hash(self.policy)
        beta = beta_schedule(round_, self.il.beta)
        n = self.il.episodes if round_ == 0 else self.il.dagger_episodes
        training = self.agent.training
        self.workers.apply_render_threads()
        stats = collect_round(self.dataset, self.env_config(), n, round_, beta,
                              agent=None if round_ == 0 else self.agent, learner=learner,
                              num_workers=self.il.collect_workers,
                              seed=self.il.seed, greedy=self.il.learner_greedy,
                              rank=self.global_rank, world_size=self._world(),
                              **self.workers.vector_options())
        self.agent.train(training)
        self.rounds[round_] = learner
        self._cache = None
        print(f"imitation round {round_} (beta {beta:.2f}): {stats['episodes']} episodes, "
              f"{stats['frames']} frames in {stats['seconds']:.0f} s "
              f"({stats['frames_per_s']:.0f} frames/s), success {stats['success']:.2f}"
              + (f", {stats['resumed']} resumed from disk" if stats["resumed"] else ""))
        return stats

    def episodes(self) -> list[EpisodeRecord]:
        """This run's episodes (the first ``episodes`` of round 0 where the directory holds
        more, and ``dagger_episodes`` of each DAgger round), by round, worker stream and
        position in the stream."""
        counts = {r: self.il.episodes if r == 0 else self.il.dagger_episodes
                  for r in self.rounds}
        eps = self.dataset.episodes(self.rounds, counts, self.il.collect_workers)
        return sorted(eps, key=lambda r: (r.round, r.stream, r.seq))

    @torch.no_grad()
    def _build_cache(self) -> dict:
        """Per-frame inputs that do not change during training: a global frame order, the
        frozen stage-1 embeddings and the memory contents as frame indices (replayed in
        stream order), frozen features where the encoder is frozen and nothing augments (or
        ``augment_copies`` augmented draws of them).
        Each episode's frames are encoded once per run (``_encoded``), not once per round."""
        eps = self.episodes()
        offsets = np.cumsum([0] + [r.length for r in eps])
        pos = np.concatenate([np.arange(r.start, r.stop) for r in eps])
        cache = {"episodes": eps, "offsets": offsets, "pos": pos}
        per = [self._encoded(r) for r in eps]
        for key in ("emb", "feats"):
            if key in per[0]:
                cache[key] = torch.cat([p[key] for p in per])
                cache["goal_" + key] = torch.stack([p["goal_" + key] for p in per])
        for key in ("bearing", "near"):
            if key in per[0]:
                cache[key] = torch.cat([p[key] for p in per])
        if self.agent.config.memory != "none":
            cache["memory"] = self._replay_memories(eps, offsets, cache["emb"])
        return cache

    @torch.no_grad()
    def _encoded(self, rec: EpisodeRecord) -> dict[str, torch.Tensor]:
        """One episode's frozen encodings (computed on first use, kept for the run): stage-1
        embeddings of its frames and goal (``emb``, ``goal_emb``) where the agent has a
        stage-1 network, per-view features (``feats``, ``goal_feats``) where it caches them
        (``(L, K, V, D)`` and ``(K, V, D)`` for ``augment_copies`` K), the goal-bearing
        network's prediction (``bearing``) and the near-goal probability (``near``) at every
        frame where the agent reads them."""
        store = self._encodings
        if rec.n in store:
            return store[rec.n]
        agent, dev = self.agent, self.device
        training = agent.training
        agent.eval()
        frames = torch.from_numpy(np.asarray(self.dataset.frames[rec.start:rec.stop])).to(dev)
        goal = torch.from_numpy(np.asarray(self.dataset.goal(rec)))[None].to(dev)
        out: dict[str, torch.Tensor] = {}
        if agent.caches_features:
            out["feats"] = agent.policy.encode_views(frames).cpu()
            out["goal_feats"] = agent.policy.encode_views(goal)[0].cpu()
        elif self._copies:  # the memories still read un-augmented frames, as acting does
            draws = [(agent.policy.encode_views(agent._augmented(frames)).cpu(),
                      agent.policy.encode_views(agent._augmented(goal))[0].cpu())
                     for _ in range(self._copies)]
            out["feats"] = torch.stack([f for f, _ in draws], 1)
            out["goal_feats"] = torch.stack([g for _, g in draws])
        if agent.reach is not None:
            # g(x) is the sum of x's per-view features (un-augmented ones)
            if "feats" in out and not self._copies and agent._shares_g():
                out["emb"], out["goal_emb"] = out["feats"].sum(1), out["goal_feats"].sum(0)
            else:
                out["emb"] = agent.reach.embed(frames).cpu()
                out["goal_emb"] = agent.reach.embed(goal)[0].cpu()
        bearing, near = agent.bearing_and_near(frames, goal)  # as acting reads them
        if bearing is not None:
            out["bearing"] = bearing.cpu()
        if near is not None:
            out["near"] = near.cpu()
        agent.train(training)
        store[rec.n] = out
        return out

    def _replay_memories(self, eps: list[EpisodeRecord], offsets: np.ndarray,
                         emb: torch.Tensor) -> np.ndarray:
        """``(frames, slots)`` global indices of the frames each memory slot holds after
        observing each frame (-1: empty), from ``NoveltyMemory.step`` over every worker
        stream in order. A stream's memories start empty at each scene switch (long-term)
        or episode (episodic only), so its stretches from one to the next are independent:
        all of them are stepped together, one column each."""
        streams: dict[tuple[int, int], list[int]] = {}
        for k, r in enumerate(eps):
            streams.setdefault((r.round, r.stream), []).append(k)
        cfg = self.agent.config.memory_config()
        cols: list[list[int]] = []
        for stream in streams.values():
            for j, k in enumerate(stream):
                if j == 0 or not cfg.long_term_capacity \
                        or eps[k].scene_id != eps[stream[j - 1]].scene_id:
                    cols.append([])
                cols[-1].append(k)
        n = len(cols)
        mem = NoveltyMemory(self.agent.reach, n, cfg, "cpu")
        bufs = [mem.episodic] + ([mem.long_term] if mem.long_term is not None else [])
        names = ("episodic", "long_term")
        held = [np.full((n, b.capacity), -1, np.int64) for b in bufs]
        out = np.full((int(offsets[-1]), sum(b.capacity for b in bufs)), -1, np.int64)
        # per column: the global frame ids in stream order, the episode starts and scenes
        frames = [np.concatenate([np.arange(offsets[k], offsets[k + 1]) for k in c]) for c in cols]
        starts = [np.concatenate([np.arange(eps[k].length) == 0 for k in c]) for c in cols]
        scenes = [[eps[k].scene_id for k in c for _ in range(eps[k].length)] for c in cols]
        last_scene: list[str | None] = [None] * n
        for t in range(max(len(f) for f in frames)):
            live = np.array([t < len(f) for f in frames])
            g = np.array([f[t] if t < len(f) else 0 for f in frames])
            start = torch.tensor([bool(s[t]) if t < len(s) else False for s in starts])
            switch = torch.zeros(n, dtype=torch.bool)
            for i in np.flatnonzero(live):
                switch[i] = scenes[i][t] != last_scene[i]
                last_scene[i] = scenes[i][t]
            res = mem.step(None, start, switch, embedding=emb[torch.as_tensor(g)])
            held[0][start.numpy()] = -1
            if len(held) > 1:
                held[1][switch.numpy()] = -1
            for h, name in zip(held, names):
                rows = np.flatnonzero(res[f"{name}_stored"].numpy())
                h[rows, res[f"{name}_slot"].numpy()[rows]] = g[rows]
            row = np.concatenate(held, 1)
            out[g[live]] = row[live]
        return out

    def epoch_batches(self):
        """Collects the round this epoch starts (if any), then yields its batches."""
        e = self.il.epochs_per_round
        # epochs finished: ``current_epoch`` lags by one when a run resumes from a checkpoint
        # saved at an epoch's end (Lightning counts it processed, not completed), and the
        # round that epoch starts would go uncollected
        epoch = self.trainer.fit_loop.epoch_progress.current.processed
        round_ = epoch // e
        if epoch % e == 0 and round_ <= self.il.dagger_rounds \
                and round_ not in self.rounds:  # a resumed run has its rounds recorded
            self.collect(round_)
        if self._cache is None:
            self._cache = self._build_cache()
        rng = np.random.default_rng([self.il.seed, self.global_rank, epoch])
        batches = self._batches(rng)
        if self.il.steps_per_round:  # a fixed budget: passes until the epoch's share of it
            want = -(-self.il.steps_per_round // e)
            while len(batches) < want:
                batches += self._batches(rng)
            batches = batches[:want]
        n = len(batches)
        if self._world() > 1:  # every rank takes as many optimiser steps (DDP's all-reduce)
            count = torch.tensor([n], device=self.device)
            torch.distributed.all_reduce(count, op=torch.distributed.ReduceOp.MIN)
            n = int(count)
        for episodes in batches[:n]:
            yield self._batch(episodes)

    def _batches(self, rng: np.random.Generator) -> list[list[int]]:
        """Episodes in batches of ``batch_size``, one per column, shuffled; within each run of
        ``BUCKET`` batches sorted by length, so a batch pads little and its LSTM runs in one
        call (every column starts an episode at t = 0)."""
        order = rng.permutation(len(self._cache["episodes"]))
        lengths = np.array([r.length for r in self._cache["episodes"]])
        b = self.il.batch_size
        batches = []
        for k in range(0, len(order), b * BUCKET):
            run = order[k:k + b * BUCKET]
            run = run[np.argsort(lengths[run], kind="stable")]
            batches += [run[i:i + b].tolist() for i in range(0, len(run), b)]
        return [batches[i] for i in rng.permutation(len(batches))]

    def _batch(self, episodes: list[int]) -> dict[str, torch.Tensor]:
        """Tensors ``(T, B, ...)`` of one episode per column, ``T`` the longest (padding
        after an episode's end: weight 0, and causal, so it changes nothing before)."""
        c, ds = self._cache, self.dataset
        recs = [c["episodes"][k] for k in episodes]
        T, B, A = max(r.length for r in recs), len(recs), self.policy.config.num_actions
        g = np.full((T, B), -1, np.int64)  # global frame ids
        for b, (k, r) in enumerate(zip(episodes, recs)):
            g[:r.length, b] = np.arange(c["offsets"][k], c["offsets"][k] + r.length)
        ep = np.broadcast_to(np.arange(B), (T, B))  # column b's goal: its episode's
        valid = g >= 0
        gv = g[valid]
        pos = c["pos"][gv]
        labels = np.zeros((T, B), np.int64)
        taken = np.zeros((T, B), np.int64)
        labels[valid] = ds.labels[pos]
        taken[valid] = ds.taken[pos]
        prev = np.full((T, B), A, np.int64)
        prev[1:] = taken[:-1]
        if self.il.prev_action_dropout > 0:  # torch's generator: seeded by seed_everything
            hide = torch.rand(T, B).numpy() < self.il.prev_action_dropout
            prev[hide] = A
        start = np.zeros((T, B), bool)
        start[0] = True
        weight = np.stack([inflection_weights(labels[:, b], start[:, b],
                                              self.il.inflection_weight, self.il.stop_weight)
                           for b in range(B)], 1)
        weight[~valid] = 0.0
        out = {"valid": torch.from_numpy(valid), "global": torch.from_numpy(g),
               "goal_index": torch.from_numpy(np.ascontiguousarray(ep)),
               "episodes": torch.as_tensor(episodes), "labels": torch.from_numpy(labels),
               "prev_action": torch.from_numpy(prev),
               "not_done": torch.from_numpy((~start).astype(np.float32)),
               "weight": torch.from_numpy(weight)}
        if self.il.aux_coef > 0:
            goals = np.broadcast_to(np.array([r.goal for r in recs]), (T, B, 3))
            aux = np.zeros((T, B, 3), np.float32)
            aux[valid] = goal_vectors(ds.poses[pos], goals[valid])
            out["aux_target"] = torch.from_numpy(aux)
        if "feats" not in c:
            order = np.argsort(pos)
            rgb = np.empty((len(pos), *ds.pano), np.uint8)
            rgb[order] = ds.frames[pos[order]]  # read in disk order, kept in ``gv``'s
            out["rgb"] = torch.from_numpy(rgb)
            out["goal"] = torch.from_numpy(np.stack([ds.goal(r) for r in recs]))
        if "memory" in c:
            idx = np.full((T, B, c["memory"].shape[1]), -1, np.int64)
            idx[valid] = c["memory"][gv]
            out["memory_index"] = torch.from_numpy(idx)
        return out

    # ------------------------------------------------------------------ learning

    def forward_batch(self, batch: dict[str, torch.Tensor], joint: bool = False):
        """Logits ``(T, B, A)`` of a batch, the policy reading what it read acting (and the
        heads' input ``(T, B, J)`` if ``joint``)."""
        c, agent, pol = self._cache, self.agent, self.policy
        valid, dev = batch["valid"], self.device
        T, B = valid.shape
        gv = batch["global"][valid].cpu()
        eps = batch["episodes"].cpu()
        col = batch["goal_index"]  # (T, B): the column's episode, for its goal
        if "feats" in c and self._copies:  # one of the cached augmented draws each
            fv = c["feats"][gv, torch.randint(self._copies, (len(gv),))].to(dev)
            gf = c["goal_feats"][eps, torch.randint(self._copies, (len(eps),))].to(dev)
        elif "feats" in c:
            fv = c["feats"][gv].to(dev)
            gf = c["goal_feats"][eps].to(dev)
        else:
            fv = pol.encode_views(agent._augmented(batch["rgb"]))
            gf = pol.encode_views(agent._augmented(batch["goal"]))  # one draw per episode
        feats = torch.zeros(T, B, *fv.shape[1:], device=dev, dtype=fv.dtype)
        feats[valid] = fv
        goal_feats = gf[col]
        memory = score = None
        if "memory_index" in batch:  # each distinct (frame, slot kind) projected once
            idx = batch["memory_index"]
            kind = torch.zeros_like(idx)
            kind[..., agent.config.memory_config().episodic_capacity:] = 1
            rows, index = torch.unique(idx.clamp(min=0) * 2 + kind, return_inverse=True)
            memory = SlotTable(c["emb"][(rows // 2).cpu()].to(dev), rows % 2, index, idx >= 0)
        if agent.config.goal_reachability:
            e_obs = torch.zeros(T, B, c["emb"].shape[1], device=dev)
            e_obs[valid] = c["emb"][gv].to(dev)
            e_goal = c["goal_emb"][eps].to(dev)[col]
            score = torch.sigmoid(agent.reach.logits(e_obs, e_goal))
        bearing = near = None
        if "bearing" in c:
            bearing = torch.zeros(T, B, c["bearing"].shape[1], device=dev)
            bearing[valid] = c["bearing"][gv].to(dev)
        if "near" in c:
            near = torch.zeros(T, B, device=dev)
            near[valid] = c["near"][gv].to(dev)
        score = join_goal_signals(score, bearing, near)
        shape = feats.new_zeros(1).expand(T, B, 1, 1, 1, 1)  # features given: shapes only
        out = pol(shape, shape, batch["prev_action"], pol.initial_state(B, dev),
                  batch["not_done"], memory, score, features=(feats, goal_feats),
                  return_joint=joint)
        return (out[0], out[4]) if joint else out[0]

    def training_step(self, batch, batch_idx):
        logits, joint = self.forward_batch(batch, joint=True)  # the heads' input: no extra work
        w = batch["weight"]
        ce = torch.nn.functional.cross_entropy(logits.flatten(0, 1), batch["labels"].flatten(),
                                               reduction="none").view_as(w)
        loss = (w * ce).sum() / w.sum()
        valid = batch["valid"]
        if self.il.aux_coef > 0:
            aux_loss = (self.policy.aux(joint[valid]) - batch["aux_target"][valid]).pow(2).mean()
            self.log("train/aux_loss", aux_loss, batch_size=int(valid.sum()))
            loss = loss + self.il.aux_coef * aux_loss
        logp = torch.log_softmax(logits, -1)
        entropy = -(logp.exp() * logp).sum(-1)[valid].mean()
        if self.il.entropy_floor > 0:
            loss = loss + self.il.entropy_coef * torch.relu(self.il.entropy_floor - entropy)
        acc = (logits.argmax(-1) == batch["labels"])[valid].float().mean()
        n = int(valid.sum())
        self.log("train/loss", loss, prog_bar=True, batch_size=n)
        self.log("train/accuracy", acc, prog_bar=True, batch_size=n)
        self.log("train/entropy", entropy, batch_size=n)
        self.log("frames", float(self.dataset_frames()), batch_size=n)
        return loss

    def dataset_frames(self) -> int:
        return int(self._cache["offsets"][-1]) if self._cache else 0

    def on_train_epoch_end(self):
        e = self.il.epochs_per_round
        if (self.current_epoch + 1) % e:
            return
        round_ = self.current_epoch // e
        point = {"round": round_, "frames": self.dataset_frames(),
                 "train_accuracy": _float(self.trainer.callback_metrics.get("train/accuracy"))}
        if self.il.val_episodes:
            point.update(self.val_point())
            self.log("val/success", point["val_success"])
            self.log("val/spl", point["val_spl"])
        # a resumed run finishes the round an earlier, cut-short run recorded as incomplete
        self.curve = [p for p in self.curve if p["round"] != round_]
        self.curve.append(point)
        print(f"imitation round {round_} trained: {point}")
        self._publish_curve()
        if round_ >= self.il.dagger_rounds:
            self.trainer.should_stop = True

    def on_train_end(self):
        """A fit stopped inside a round (``trainer.max_time``, ``max_steps``) records that
        round marked incomplete, with the epochs it had, and warns: the curve in summary.json
        never drops a round silently while ``frames_total`` counts its data."""
        recorded = {p["round"] for p in self.curve}
        missing = [r for r in sorted(self.rounds) if r not in recorded]
        if not missing:
            return
        round_, e = missing[-1], self.il.epochs_per_round
        done = self.trainer.fit_loop.epoch_progress.current.completed - round_ * e
        point = {"round": round_, "frames": self.dataset_frames(),
                 "train_accuracy": _float(self.trainer.callback_metrics.get("train/accuracy")),
                 "complete": False, "epochs_trained": max(0, min(e, done)),
                 "epochs_per_round": e}
        self.curve.append(point)
        rank_zero_warn(f"imitation: fit stopped inside DAgger round {round_} after "
                       f"{point['epochs_trained']} of its {e} epochs (trainer.max_time or "
                       "max_steps?); its curve point is marked complete=false")
        self._publish_curve()

    def _publish_curve(self) -> None:
        for cb in self.trainer.callbacks:  # into summary.json (written when fit ends)
            if isinstance(cb, RunSummary):
                cb.extra.update({"imitation_curve": list(self.curve),
                                 "frames_total": self.dataset_frames(),
                                 "dataset": str(self.dataset.path)})

    def val_point(self) -> dict[str, float]:
        """Greedy success and SPL on the first ``val_episodes`` val-split episodes."""
        cfg = self._eval_config("val")
        env = ImageNavEnv(cfg)
        training = self.agent.training
        try:
            res = run_episodes(PolicyAgent(self.agent, greedy=True, seed=0), env,
                               self.il.val_episodes, seed=self.evaluation.seed,
                               trajectories=False)
        finally:
            env.close()
            self.agent.train(training)
        return {"val_success": float(np.mean([r["success"] for r in res])),
                "val_spl": float(np.mean([r["spl"] for r in res])),
                "val_episodes": len(res)}

    def train_dataloader(self):
        return DataLoader(_Epochs(self), batch_size=None)

    def configure_optimizers(self):
        params = [p for p in self.policy.parameters() if p.requires_grad]
        return torch.optim.Adam(params, lr=self.il.lr)

    # ------------------------------------------------------------------ checkpoints

    def on_save_checkpoint(self, checkpoint: dict) -> None:
        """What ``MemoryAgent.from_checkpoint`` needs (as PPO's) and the rounds collected."""
        checkpoint["memnav"] = {
            **self.agent.checkpoint_extras(), "env_steps": 0,
            "imitation_rounds": {str(k): v for k, v in self.rounds.items()},
            "imitation_curve": self.curve}

    def on_load_checkpoint(self, checkpoint: dict) -> None:
        extra = checkpoint.get("memnav") or {}
        self.rounds = {int(k): v for k, v in extra.get("imitation_rounds", {}).items()}
        self.curve = list(extra.get("imitation_curve", []))


def _float(v) -> float:
    return float(v) if v is not None else math.nan
