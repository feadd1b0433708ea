"""The acting agent of stage 2: one home for the step from observations to actions.

``MemoryAgent`` owns the ``ActorCritic``, the frozen stage-1 reachability network, the
per-view augmentation, and — for a batch of envs — the recurrent state, the novelty memories
and the goal caches. PPO collection (``memnav.lit.rollout``) and evaluation
(``memnav.eval.agents.PolicyAgent``) both act through it, so they see the same inputs.

A batch is driven as: ``begin(n)`` → for every new observation ``observe(rgb,
episode_start, scene_ids)`` (episode starts reset the LSTM and the episodic memory, a scene
change the long-term memory; the memories always include the current observation) →
``act(obs)``. ``MemoryAgent.from_checkpoint`` loads a stage-2 checkpoint without Lightning.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path
from typing import NamedTuple, Sequence

import torch
from torch import nn

from memnav.models.augment import PanoramaAugment
from memnav.models.bearing import BearingNet, load_bearing_net
from memnav.models.goal_perception import view_from_args
from memnav.models.checkpoints import (IMITATION, STAGE1, STAGE2, kind_of, read_checkpoint,
                                       require_kind)
from memnav.models.encoder import PanoramaEncoder, check_view_size
from memnav.models.goal_cache import GoalCache, GoalCaches, weights_stamp
from memnav.models.memory import MemoryConfig, NoveltyMemory
from memnav.models.near_goal import NearGoalNet, check_detector, load_near_goal_net
from memnav.models.policy import ActorCritic, PolicyConfig
from memnav.models.reachability import ReachabilityNet, load_reachability_net

MEMORY_KINDS = ("none", "episodic", "long_term")
AUX_OUTPUTS = 3
"""The auxiliary head's outputs: the shortest path's direction (cos, sin) and distance / 3 m."""


@dataclass(frozen=True)
class AgentConfig:
    """What the agent is: the policy's architecture, its inputs and its memories."""

    backbone: str = "resnet18"
    """Per-view encoder: 'resnet18' (paper) or 'small' (CPU)."""
    size: int = 128
    """Pixels per view side."""
    views: int = 4
    """Views per panorama."""
    hidden: int = 512
    """Width of the observation FC layer and of the LSTM (paper: 512)."""
    head_hidden: int = 512
    """Hidden width of the actor and critic heads (0: linear heads)."""
    memory: str = "none"
    """'none', 'episodic' or 'long_term' (episodic + long-term), the paper's variants."""
    reachability_checkpoint: str | None = None
    """Stage-1 checkpoint whose frozen network fills the memories (and scores the goal)."""
    threshold: float = 0.5
    """Memory novelty threshold tau."""
    augment: bool = True
    """Per-view augmentation (random crop + colour jitter) at act and update time in training."""
    augment_replay: bool = False
    """With ``augment`` and ``freeze_encoder``: the update reuses the per-view features of the
    draw the agent acted on, so PPO's probability ratio compares the same inputs; a fresh
    draw moves it before any weight does (approx. KL 0.10, 39 % of samples clipped at actor
    learning rate 0; docs/log/2026-12-25-augmentation-replay.md). Not in the paper."""
    goal_reachability: bool = False
    """Also feed the policy R(x_t, goal) of the frozen stage-1 network (not in the paper)."""
    view_similarity: bool = False
    """Also feed the policy the cosine similarities of each current view with each goal view
    (not in the paper; ``PolicyConfig.view_similarity``)."""
    goal_fusion: bool = False
    """Also feed the LSTM the goal and a learned view-by-view match with it (not in the
    paper; ``PolicyConfig.goal_fusion``)."""
    encoder_checkpoint: str | None = None
    """Stage-1 checkpoint whose g initialises the per-view encoder (not in the paper)."""
    freeze_encoder: bool = False
    """Keep the per-view encoder fixed (paper: trained end to end)."""
    stop_bias: float = 0.0
    """Initial STOP logit offset (paper: 0)."""
    bearing_checkpoint: str | None = None
    """A goal-bearing network (``scripts/probe_goal_bearing.py --save``) whose frozen
    prediction of the goal's bearing and distance the policy reads (not in the paper)."""
    near_goal_checkpoint: str | None = None
    """A near-goal detector (``configs/near_goal/cpu.yaml``) whose frozen probability that
    the goal is within the success radius the policy reads (not in the paper)."""
    aux_head: bool = False
    """A head predicting the shortest path's direction and distance, trained by PPO's
    ``aux_coef`` from privileged labels (not in the paper; the actor never reads it)."""

    def __post_init__(self):
        check_view_size(self.size, "model.size")
        if self.memory not in MEMORY_KINDS:
            raise ValueError(f"memory: expected one of {MEMORY_KINDS}, got {self.memory!r}")
        if self.memory != "none" and not self.reachability_checkpoint:
            raise ValueError("memory needs reachability_checkpoint (a stage-1 checkpoint)")
        if self.augment_replay and not self.freeze_encoder:
            raise ValueError("augment_replay needs freeze_encoder: a training encoder's "
                             "features of the act-time draw go stale at the first update")
        if self.goal_reachability and not self.reachability_checkpoint:
            raise ValueError("goal_reachability needs reachability_checkpoint (a stage-1 "
                             "checkpoint)")

    @property
    def needs_reachability(self) -> bool:
        return self.memory != "none" or self.goal_reachability

    def memory_config(self) -> MemoryConfig:
        """The memories' options (act time, update time and evaluation alike)."""
        return MemoryConfig(threshold=self.threshold,
                            long_term_capacity=100 if self.memory == "long_term" else 0)


def join_goal_signals(score: torch.Tensor | None, bearing: torch.Tensor | None,
                      near: torch.Tensor | None = None) -> torch.Tensor | None:
    """The policy's ``goal_score`` input, in ``PolicyConfig.goal_signals`` order: R(x_t, goal)
    ``(...)``, the bearing network's ``(..., 3)``, the near-goal probability ``(...)``, those
    given concatenated on the last axis (one number alone stays ``(...)``); None without any."""
    parts = [x.unsqueeze(-1) if scalar else x
             for x, scalar in ((score, True), (bearing, False), (near, True)) if x is not None]
    if not parts:
        return None
    out = torch.cat(parts, -1)
    return out.squeeze(-1) if out.shape[-1] == 1 else out


class ActResult(NamedTuple):
    """One act step for a batch of envs (habitat-lab's ``PolicyActionData``, typed)."""

    actions: torch.Tensor
    """``(N,)`` long."""
    log_probs: torch.Tensor
    """``(N,)`` log-probabilities of ``actions``."""
    values: torch.Tensor
    """``(N,)`` critic values."""
    logits: torch.Tensor
    """``(N, A)``."""
    state: tuple[torch.Tensor, torch.Tensor]
    """The LSTM state after this step."""
    prev_action: torch.Tensor
    """``(N,)`` the previous action the policy read (``num_actions``: episode start)."""
    not_done: torch.Tensor
    """``(N,)`` float, 0 where this step starts an episode (the LSTM was reset)."""
    memory: tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None
    """(embeddings, valid, kind) the policy attended to."""
    goal_score: torch.Tensor | None
    """What the policy read of the goal from frozen networks (``MemoryAgent.goal_score``:
    R(x_t, goal), the goal's bearing, the near-goal probability), None if nothing."""
    features: tuple[torch.Tensor, torch.Tensor] | None
    """Per-view features of rgb and goal ``(N, V, D)`` when ``caches_features``."""
    attention: torch.Tensor | None
    """``(N, S)`` the last attention layer's weights over memory slots."""


@dataclass
class AgentState:
    """The acting state of one batch of envs (``MemoryAgent.begin``); several batches can
    act through one agent (e.g. env groups that alternate)."""

    state: tuple[torch.Tensor, torch.Tensor]
    """LSTM (h, c), each ``(layers, N, hidden)``."""
    prev_action: torch.Tensor
    """``(N,)`` the last action (``num_actions`` before an episode's first)."""
    not_done: torch.Tensor
    """``(N,)`` float, 0 where the next step starts an episode."""
    scenes: list[str | None]
    """Each env's current scene (a change clears its long-term memory)."""
    memory: NoveltyMemory | None
    """The episodic (+ long-term) memories, None for the memory-less variants."""
    goal_caches: GoalCaches
    """What the frozen networks compute from each env's goal, once per episode."""
    encoded: tuple[torch.Tensor, torch.Tensor | None, torch.Tensor | None] | None = None
    """(rgb, g(rgb), per-view features or None) of the last observation encoded, so that
    ``observe`` and ``act`` on the same panoramas encode them once."""


class MemoryAgent(nn.Module):
    """The stage-2 agent.

    Args:
        config: what the agent is (``AgentConfig``).
        reach: the frozen stage-1 network; None loads it from ``config.reachability_checkpoint``
            when the config needs one.
        encoder_norm: the per-view encoder's normalisation; None reads it from
            ``config.encoder_checkpoint`` (given: that file is not read, e.g. when a stage-2
            checkpoint brings the weights).
    """

    def __init__(self, config: AgentConfig, reach: ReachabilityNet | None = None,
                 encoder_norm: str | None = None, bearing: BearingNet | None = None,
                 near: NearGoalNet | None = None):
        super().__init__()
        self.config = c = config
        self.reach = self.bearing = self.near = None
        if c.needs_reachability:
            reach = reach if reach is not None else load_reachability_net(c.reachability_checkpoint)
            self.reach = reach.eval().requires_grad_(False)
        if c.bearing_checkpoint:
            bearing = bearing if bearing is not None else load_bearing_net(c.bearing_checkpoint)
            self.bearing = bearing.eval().requires_grad_(False)
        if c.near_goal_checkpoint:
            if near is None:
                near = load_near_goal_net(c.near_goal_checkpoint)
                check_detector(near, c.views, c.size, None, "model.near_goal_checkpoint")
            self.near = near.eval().requires_grad_(False)
        g, norm = None, encoder_norm or "group"
        if c.encoder_checkpoint and encoder_norm is None:
            g = load_reachability_net(c.encoder_checkpoint).g
            if g.backbone_name != c.backbone:
                raise ValueError(f"encoder_checkpoint {c.encoder_checkpoint}: its backbone is "
                                 f"{g.backbone_name!r}, this policy's {c.backbone!r}")
            norm = g.norm
        self.policy = ActorCritic(PolicyConfig(
            backbone=c.backbone, norm=norm, views=c.views, hidden=c.hidden,
            memory=c.memory != "none",
            memory_dim=self.reach.embed_dim if self.reach is not None else 512,
            stop_bias=c.stop_bias, goal_score=c.goal_reachability,
            goal_bearing=self.bearing is not None, goal_near=self.near is not None,
            aux_outputs=AUX_OUTPUTS if c.aux_head else 0, freeze_encoder=c.freeze_encoder,
            view_similarity=c.view_similarity, goal_fusion=c.goal_fusion,
            head_hidden=c.head_hidden))
        if g is not None:
            self.policy.encoder.load_state_dict(g.state_dict())
        self.augment = PanoramaAugment(enabled=c.augment)
        self._is_g: bool | None = None

    # ------------------------------------------------------------------ loading

    @classmethod
    def from_checkpoint(cls, path: str | Path, map_location="cpu") -> "MemoryAgent":
        """The agent of a stage-2 (``PPOModule``) checkpoint, in eval mode on ``map_location``,
        without Lightning. The stage-1 network and the policy's encoder are rebuilt from the
        checkpoint (the stage-1 files it was trained from are not read)."""
        ckpt = read_checkpoint(path, STAGE2, map_location=map_location)
        if kind_of(ckpt) == STAGE1:  # say what it is, not just which key is missing
            require_kind(ckpt, path, (STAGE2, IMITATION))
        try:
            hp, sd = ckpt["hyper_parameters"], ckpt["state_dict"]
            model = hp["model"]
        except (KeyError, TypeError) as e:
            raise ValueError(f"{path}: expected a stage-2 (PPO) checkpoint with grouped options "
                             f"(hyper_parameters.model; checkpoints written before the options "
                             f"were grouped, issue 14, are not read) ({e})") from e
        known = {f.name for f in fields(AgentConfig)}
        config = AgentConfig(**{k: v for k, v in dict(model).items() if k in known})
        weights = {k.removeprefix("agent."): v for k, v in sd.items() if k.startswith("agent.")}
        reach = bearing = near = None
        extra = ckpt.get("memnav", {})
        if config.needs_reachability and extra.get("reachability_net"):
            reach = ReachabilityNet(**extra["reachability_net"])
        if config.bearing_checkpoint and extra.get("bearing_net"):
            args = extra["bearing_net"]
            bearing = view_from_args(args, "bearing") or BearingNet(**args)
        if config.near_goal_checkpoint and extra.get("near_goal_net"):
            args = extra["near_goal_net"]
            near = view_from_args(args, "near") or NearGoalNet(**args)
        agent = cls(config, reach, encoder_norm=extra.get("encoder_norm"), bearing=bearing,
                    near=near)
        agent.load_state_dict(weights)
        return agent.to(map_location).eval()

    def checkpoint_extras(self) -> dict:
        """What ``from_checkpoint`` reads from a checkpoint's ``memnav`` entry besides the
        weights: the stage-1, goal-bearing and near-goal networks' architectures and the
        policy encoder's norm."""
        reach, bearing, near = self.reach, self.bearing, self.near
        return {"reachability_net": None if reach is None else dict(reach.args),
                "bearing_net": None if bearing is None else dict(bearing.args),
                "near_goal_net": None if near is None else dict(near.args),
                "encoder_norm": self.policy.config.norm}

    def train(self, mode: bool = True) -> "MemoryAgent":
        super().train(mode)
        for frozen in (self.reach, self.bearing, self.near):
            if frozen is not None:
                frozen.eval()  # its BatchNorm keeps the statistics it was trained with
        return self

    # ------------------------------------------------------------------ acting state

    @property
    def caches_features(self) -> bool:
        """A frozen encoder without augmentation: per-view features are computed once at act
        time (the goal's once per episode) and reused by the update."""
        return self.policy.config.freeze_encoder and not self.augment.enabled

    @property
    def replays_draw(self) -> bool:
        """``augment_replay`` with augmentation on: the update reads the features of the
        act-time augmentation draw."""
        return self.config.augment_replay and self.augment.enabled

    @property
    def keeps_features(self) -> bool:
        """The update reads act-time per-view features: un-augmented ones
        (``caches_features``) or the act-time draw's (``replays_draw``)."""
        return self.caches_features or self.replays_draw

    @property
    def device(self) -> torch.device:
        return next(self.policy.parameters()).device

    def begin(self, num_envs: int) -> "AgentState":
        """Fresh acting state for ``num_envs`` envs: zero LSTM state, no previous action,
        empty memories and goal caches. The first ``observe`` starts every episode."""
        dev, n = self.device, num_envs
        memory = None
        if self.config.memory != "none":
            memory = NoveltyMemory(self.reach, n, self.config.memory_config(), dev)
        # a goal is fixed for an episode: its policy features and stage-1 embedding are
        # computed once (valid where nothing augments the goal and no batch statistics
        # normalise it: ``_goal_features_cached``)
        # the policy's encoder may be training: its goal features are kept until its weights
        # change (an update), so within a rollout each goal is encoded once
        encoder = self.policy.encoder
        caches = GoalCaches(GoalCache(self.policy.encode_views, lambda: weights_stamp(encoder)),
                            None if self.reach is None else GoalCache(self.reach.embed),
                            None if self.bearing is None else GoalCache(self.bearing.encode),
                            None if self.near is None else GoalCache(self.near.encode))
        return AgentState(self.policy.initial_state(n, dev),
                          torch.full((n,), self.policy.config.num_actions, device=dev),
                          torch.zeros(n, device=dev), [None] * n, memory, caches)

    @torch.no_grad()
    def observe(self, s: AgentState, rgb: torch.Tensor, episode_start: torch.Tensor,
                scene_ids: Sequence[str] | None = None) -> dict[str, torch.Tensor] | None:
        """A new observation per env, uint8 ``(N, V, H, W, 3)``, before ``act``.

        ``episode_start`` (N,) bool: these envs begin an episode with it (the LSTM state and
        previous action are reset at the next ``act``, the episodic memory now);
        ``scene_ids``: each env's scene (a change clears its long-term memory). Returns the
        memory's step output (what was stored, in which slot), None without memory.
        """
        start = episode_start.to(self.device, torch.bool)
        s.not_done = torch.where(start, torch.zeros_like(s.not_done), s.not_done)
        s.prev_action = torch.where(
            start, torch.full_like(s.prev_action, self.policy.config.num_actions), s.prev_action)
        switch = torch.zeros_like(start)
        if scene_ids is not None:
            switch = torch.tensor([a != b for a, b in zip(scene_ids, s.scenes)],
                                  device=self.device)
            s.scenes = list(scene_ids)
        if s.memory is None:
            return None
        _, emb = self._encode(s, rgb.to(self.device))
        return s.memory.step(None, start, switch, embedding=emb)

    def _shares_g(self) -> bool:
        """Whether the policy's per-view encoder is the frozen stage-1 network's g (both
        frozen, equal weights: ``encoder_checkpoint`` = ``reachability_checkpoint``); then
        g(x) is the sum of x's per-view features and one pass gives both."""
        if self._is_g is None:
            ok = self.reach is not None and self.policy.config.freeze_encoder
            if ok:
                g, enc = self.reach.g.state_dict(), self.policy.encoder.state_dict()
                ok = g.keys() == enc.keys() and all(torch.equal(g[k], enc[k]) for k in g)
            self._is_g = ok
        return self._is_g

    @torch.no_grad()
    def _encode(self, s: AgentState, rgb: torch.Tensor
                ) -> tuple[torch.Tensor | None, torch.Tensor | None]:
        """(per-view features or None, g(rgb) or None) of uint8 panoramas, once per
        observation: the features where they are un-augmented and g is the encoder."""
        if s.encoded is not None and s.encoded[0].shape == rgb.shape \
                and torch.equal(s.encoded[0], rgb):
            return s.encoded[2], s.encoded[1]
        feats = emb = None
        if self.reach is not None:
            if self._uses_cached_features() and self._shares_g():
                feats = self.policy.encode_views(rgb)
                emb = feats.sum(1)
            else:
                emb = self.reach.embed(rgb)
        s.encoded = (rgb.clone(), emb, feats)
        return feats, emb

    # ------------------------------------------------------------------ acting

    def _augmented(self, pano: torch.Tensor) -> torch.Tensor:
        """Float ``(.., V, 3, H, W)`` panoramas, augmented per view when enabled."""
        lead = pano.shape[:-4]
        x = PanoramaEncoder.to_float(pano.reshape(-1, *pano.shape[-4:]))
        return self.augment(x).reshape(*lead, *x.shape[1:])

    def policy_inputs(self, rgb: torch.Tensor, goal: torch.Tensor,
                      goal_caches: GoalCaches | None = None):
        """(rgb, goal, features) for the policy: with ``goal_caches`` the per-view features,
        the goal's from the caches (the panoramas then only give the shapes); else float
        panoramas, augmented when enabled."""
        if goal_caches is not None:
            return rgb, goal, (self.policy.encode_views(rgb), goal_caches.features(goal))
        return self._augmented(rgb), self._augmented(goal), None

    def goal_score(self, rgb: torch.Tensor, goal: torch.Tensor,
                   caches: GoalCaches | None = None, embedding: torch.Tensor | None = None
                   ) -> torch.Tensor | None:
        """What the policy reads of the goal from frozen networks, for uint8 panoramas
        (un-augmented, so acting and updating see the same values; ``caches``: the goal's
        encodings, ``embedding``: g(rgb) already computed): R(x_t, goal) ``(N,)`` of the
        stage-1 network with ``goal_reachability``, the bearing network's ``(N, 3)`` with
        ``bearing_checkpoint``, the near-goal probability ``(N,)`` with
        ``near_goal_checkpoint``, those given joined (``join_goal_signals``); else None."""
        score = None
        with torch.no_grad():
            if self.config.goal_reachability:
                e_goal = self.reach.embed(goal) if caches is None else caches.embedding(goal)
                e_obs = self.reach.embed(rgb) if embedding is None else embedding
                score = torch.sigmoid(self.reach.logits(e_obs, e_goal))
            bearing, near = self.bearing_and_near(rgb, goal, caches)
        return join_goal_signals(score, bearing, near)

    @torch.no_grad()
    def bearing_and_near(self, rgb: torch.Tensor, goal: torch.Tensor,
                         caches: GoalCaches | None = None
                         ) -> tuple[torch.Tensor | None, torch.Tensor | None]:
        """The bearing network's ``(N, 3)`` and the near-goal probability ``(N,)`` (None where
        the agent reads no such network) for uint8 panoramas; one pass where both are heads
        of one goal-perception network. ``caches``: the goal's encodings."""
        bearing = near = None
        if self._one_perception_net():
            g = self.bearing.encode(goal) if caches is None else caches.bearing(goal)
            out = self.bearing.net.predict(rgb, g)
            return out[:, :3], torch.sigmoid(out[:, 3])
        if self.bearing is not None:
            g = self.bearing.encode(goal) if caches is None else caches.bearing(goal)
            bearing = self.bearing.predict(rgb, g)
        if self.near is not None:
            g = self.near.encode(goal) if caches is None else caches.near(goal)
            near = torch.sigmoid(self.near.predict(rgb, g))
        return bearing, near

    def _one_perception_net(self) -> bool:
        """The bearing and near-goal inputs are two heads of one goal-perception network
        (``memnav.models.goal_perception``): its outputs are computed once for both."""
        b, n = self.bearing, self.near
        return b is not None and n is not None and getattr(b, "net", None) is not None \
            and getattr(b, "net", None) is getattr(n, "net", None)

    def _uses_cached_features(self) -> bool:
        """Features from the goal caches: in training with ``caches_features``; in eval mode
        (evaluation: no augmentation, every network in eval mode) always."""
        return self.caches_features or not self.training

    def _inputs(self, s: AgentState, obs: dict[str, torch.Tensor]):
        """What the policy reads at the current observations of ``s``'s envs: (memory
        contents, R(x_t, goal), rgb, goal, features), from the goal caches where they are
        valid (``_uses_cached_features``)."""
        rgb, goal = obs["rgb"].to(self.device), obs["goal"].to(self.device)
        memory = None if s.memory is None else s.memory.contents()
        feats, emb = self._encode(s, rgb) if self.reach is not None else (None, None)
        score = self.goal_score(rgb, goal, s.goal_caches, emb)
        if self.training and self.replays_draw:  # one draw per step, kept for the update
            x, g = self._augmented(rgb), self._augmented(goal)
            return memory, score, rgb, goal, (self.policy.encode_views(x),
                                              self.policy.encode_views(g))
        if feats is not None:  # un-augmented features of g, computed with the embedding
            return memory, score, rgb, goal, (feats, s.goal_caches.features(goal))
        if self._uses_cached_features() or self._goal_features_cached():
            # the observation's encoded now, the goal's from its cache
            return (memory, score, *self.policy_inputs(rgb, goal, s.goal_caches))
        return (memory, score, *self.policy_inputs(rgb, goal))

    def _goal_features_cached(self) -> bool:
        """A trainable encoder's goal features are a function of the goal and the weights
        alone, so cached until the weights change: nothing augments the goal and no batch
        statistics normalise it."""
        return not self.augment.enabled and not self.policy.batch_statistics()

    @torch.no_grad()
    def act(self, s: AgentState, obs: dict[str, torch.Tensor], greedy: bool = False,
            generator: torch.Generator | None = None) -> ActResult:
        """Actions for the current observations (``obs["rgb"]``, ``obs["goal"]``: uint8
        ``(N, V, H, W, 3)``), sampled (with ``generator``, else torch's global one) or the most
        likely (``greedy``). Advances the LSTM state; the next step's previous action is this
        one."""
        memory, score, x, g, feats = self._inputs(s, obs)
        prev, not_done = s.prev_action, s.not_done
        logits, values, state, weights = self.policy(x, g, prev, s.state, not_done, memory,
                                                     score, features=feats)
        if greedy:
            actions = logits.argmax(-1)
        else:
            probs = torch.softmax(logits.cpu(), -1)
            actions = torch.multinomial(probs, 1, generator=generator)[:, 0].to(self.device)
        log_probs = torch.log_softmax(logits, -1).gather(-1, actions[:, None])[:, 0]
        s.state, s.prev_action, s.not_done = state, actions, torch.ones_like(not_done)
        keep = feats if self.keeps_features else None  # what the update can reuse
        return ActResult(actions, log_probs, values, logits, state, prev, not_done, memory,
                         score, keep, weights)

    @torch.no_grad()
    def final_values(self, s: AgentState, rows: torch.Tensor, rgb: torch.Tensor,
                     goal: torch.Tensor) -> torch.Tensor:
        """V of envs ``rows``' final observations (``rgb``, ``goal``: uint8, one per row), the
        ones the envs replaced by the next episode's first: read after the ``act`` that led
        there and before ``observe`` of the new episode (the memories as if the final
        observation had been observed, ``NoveltyMemory.peek``). Nothing changes."""
        rgb, goal = rgb.to(self.device), goal.to(self.device)
        memory = None if s.memory is None else s.memory.peek(rgb, rows)
        score = self.goal_score(rgb, goal)
        x, g, feats = rgb, goal, None
        if self._uses_cached_features():  # as ``act``: features, the goal's encoded here
            feats = (self.policy.encode_views(rgb), self.policy.encode_views(goal))
        else:
            x, g = self._augmented(rgb), self._augmented(goal)
        state = tuple(h[:, rows] for h in s.state)
        _, values, _, _ = self.policy(x, g, s.prev_action[rows], state, s.not_done[rows],
                                      memory, score, features=feats)
        return values

    @torch.no_grad()
    def value(self, s: AgentState, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """V of the current observations (the bootstrap after a rollout's last step), without
        advancing the state."""
        memory, score, x, g, feats = self._inputs(s, obs)
        _, values, _, _ = self.policy(x, g, s.prev_action, s.state, s.not_done, memory, score,
                                      features=feats)
        return values
