"""PPO rollouts: preallocated storage and the collector that fills it.

``RolloutBuffer`` holds one rollout, ``(T, N, ...)`` per step, allocated once with shapes
fixed at construction and filled in place (Stable-Baselines3's ``RolloutBuffer``): the
inputs the agent saw at act time (uint8 panoramas, previous action, episode-start masks,
memory contents, R(x_t, goal), reused encoder features), its outputs, rewards, dones, and the
LSTM state at the rollout's start, so the update can recompute every step exactly.

``Collector`` steps a vector env with a ``MemoryAgent`` for ``T`` steps. Time limits are not
terminations: a truncated step's reward gets ``gamma * V(s_T)`` of the final observation (the
one before the autoreset), as SB3's ``collect_rollouts`` does; terminated steps (and steps cut
by an env-worker restart) get none.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass

import numpy as np
import torch

from memnav import interrupt
from memnav.lit.gae import gae
from memnav.models.agent import AUX_OUTPUTS, ActResult, MemoryAgent

EPISODE_METRICS = ("success", "spl", "soft_spl", "distance_to_goal")


def new_stats() -> dict[str, deque]:
    """Rolling metrics of the last 100 finished episodes, and their lengths."""
    return {k: deque(maxlen=100) for k in (*EPISODE_METRICS, "episode_length")}


@dataclass(frozen=True)
class RolloutShape:
    """What one rollout stores, beyond the ``(T, N)`` steps."""

    steps: int
    """T, env steps per rollout."""
    envs: int
    """N, envs stepped together."""
    pano: tuple[int, ...]
    """One panorama ``(V, H, W, 3)``."""
    lstm: tuple[int, int]
    """LSTM (layers, hidden)."""
    memory: tuple[int, int] | None = None
    """Memory (slots, embedding size), None without memory."""
    goal_score: int = 0
    """Numbers the policy reads of the goal from frozen networks (``PolicyConfig.goal_signals``:
    1 is R(x_t, goal) alone; 0: none)."""
    aux: int = 0
    """Auxiliary label size (0: none)."""
    features: tuple[int, int] | None = None
    """Per-view features (V, D) reused by the update, None when it re-encodes."""

    @classmethod
    def of(cls, agent: MemoryAgent, steps: int, envs: int, aux: bool = False) -> "RolloutShape":
        c, p = agent.config, agent.policy.config
        memory = None
        if c.memory != "none":
            m = c.memory_config()
            memory = (m.episodic_capacity + m.long_term_capacity, agent.reach.embed_dim)
        return cls(steps, envs, (c.views, c.size, c.size, 3), (p.lstm_layers, p.hidden), memory,
                   p.goal_signals, AUX_OUTPUTS if aux else 0,
                   (c.views, agent.policy.encoder.out_dim) if agent.keeps_features else None)


class RolloutBuffer:
    """One rollout, preallocated (``RolloutShape``) on ``device`` and filled in place."""

    def __init__(self, shape: RolloutShape, device: torch.device | str = "cpu"):
        self.shape = sh = shape
        t, n, dev = sh.steps, sh.envs, device
        f32 = dict(dtype=torch.float32, device=dev)
        self.rgb = torch.zeros(t, n, *sh.pano, dtype=torch.uint8, device=dev)
        self.goal = torch.zeros_like(self.rgb)
        self.prev_action = torch.zeros(t, n, dtype=torch.long, device=dev)
        self.actions = torch.zeros_like(self.prev_action)
        self.not_done, self.logprobs, self.values, self.rewards, self.dones = (
            torch.zeros(t, n, **f32) for _ in range(5))
        layers, hidden = sh.lstm
        self.state0 = (torch.zeros(layers, n, hidden, **f32), torch.zeros(layers, n, hidden, **f32))
        self.last_value = torch.zeros(n, **f32)
        self.memory = None
        if sh.memory is not None:
            slots, dim = sh.memory
            self.memory = (torch.zeros(t, n, slots, dim, **f32),
                           torch.zeros(t, n, slots, dtype=torch.bool, device=dev),
                           torch.zeros(t, n, slots, dtype=torch.long, device=dev))
        k = sh.goal_score
        self.goal_score = None if not k else torch.zeros(t, n, *([k] if k > 1 else []), **f32)
        self.aux_target = torch.zeros(t, n, sh.aux, **f32) if sh.aux else None
        self.obs_feats = self.goal_feats = None
        if sh.features is not None:
            self.obs_feats = torch.zeros(t, n, *sh.features, **f32)
            self.goal_feats = torch.zeros_like(self.obs_feats)

    def add(self, t: int, obs: dict[str, torch.Tensor], step: ActResult,
            aux_target: torch.Tensor | None = None, envs: slice = slice(None)) -> None:
        """Step ``t``'s observations and what the agent did with them, for the columns
        ``envs`` (one group of envs; all by default)."""
        c = (t, envs)
        self.rgb[c], self.goal[c] = obs["rgb"], obs["goal"]
        self.prev_action[c], self.not_done[c] = step.prev_action, step.not_done
        self.actions[c], self.logprobs[c] = step.actions, step.log_probs
        self.values[c] = step.values
        if self.memory is not None:
            for buf, m in zip(self.memory, step.memory):
                buf[c] = m
        if self.goal_score is not None:
            self.goal_score[c] = step.goal_score
        if self.aux_target is not None:
            self.aux_target[c] = aux_target
        if self.obs_feats is not None:
            self.obs_feats[c], self.goal_feats[c] = step.features

    def compute_returns_and_advantage(self, gamma: float, lam: float
                                      ) -> tuple[torch.Tensor, torch.Tensor]:
        """GAE advantages and returns ``(T, N)`` (``memnav.lit.gae``)."""
        return gae(self.rewards, self.values, self.dones, self.last_value, gamma, lam)


class _Group:
    """One vector env of a ``Collector``: its columns of the rollout, acting state, current
    observations and the actions in flight."""

    def __init__(self, envs, cols: slice):
        self.envs, self.cols, self.num_envs = envs, cols, envs.num_envs
        self.acting = self.obs = self.aux_target = None
        self.episode_length = np.zeros(self.num_envs, int)
        self.actions: np.ndarray | None = None  # sent with step_async (or held: sync envs)

    def send(self, actions: np.ndarray) -> None:
        if hasattr(self.envs, "step_async"):
            self.envs.step_async(actions)
        self.actions = actions

    def receive(self):
        if hasattr(self.envs, "step_async"):
            return self.envs.step_wait()
        return self.envs.step(self.actions)  # SyncVectorEnv: steps now, in this process


class Collector:
    """Steps vector envs (SAME_STEP autoreset) with ``agent`` into rollouts.

    With one vector env the loop is act → step → act. Given several (``groups``, from
    ``memnav.envs.vector.make_env_groups``), it overlaps them: it acts for one group while the
    others render, then waits for the next group in turn (Sample Factory's double-buffered
    sampling). Each group has its own acting state, so the trajectories are the sequential
    sampler's (a greedy policy takes exactly the same actions; sampled ones draw from the
    same distributions in another order).

    Args:
        agent: the acting agent (its acting state for these envs is the collector's).
        envs: a vector env, or a list of them (the groups: columns of the rollout in order);
            ``reset`` is called here.
        gamma: discount of the truncation bootstrap.
        aux: also store the auxiliary labels (needs the envs' ``goal_direction_info``).
        seed: of the envs' first reset (group ``g`` gets ``seed`` + its first column, the
            seeds the single vector env would give its workers).
        generator: of the action sampling (None: torch's global generator).
        stats: where finished episodes' metrics go (``new_stats()``; None: a fresh one).
        greedy: act with the most likely action (tests, evaluation-like collection).
    """

    def __init__(self, agent: MemoryAgent, envs, gamma: float, aux: bool = False, seed: int = 0,
                 generator: torch.Generator | None = None, stats: dict | None = None,
                 greedy: bool = False):
        self.agent, self.gamma, self.aux = agent, gamma, aux
        self.generator, self.greedy = generator, greedy
        self.device = agent.device
        self.groups: list[_Group] = []
        start = 0
        for e in envs if isinstance(envs, (list, tuple)) else [envs]:
            self.groups.append(_Group(e, slice(start, start + e.num_envs)))
            start += e.num_envs
        self.num_envs = start
        for g in self.groups:
            obs, info = g.envs.reset(seed=seed + g.cols.start)
            g.obs = self._tensor(obs)
            g.acting = agent.begin(g.num_envs)
            # the memories always include the current observation
            agent.observe(g.acting, g.obs["rgb"], torch.ones(g.num_envs, dtype=torch.bool),
                          list(info["scene_id"]))
            g.aux_target = self._aux_target(info)
        self.stats = new_stats() if stats is None else stats
        self.sim_seconds = 0.0
        """Time spent waiting for the envs in the last ``collect``."""

    def _tensor(self, obs: dict) -> dict[str, torch.Tensor]:
        return {k: torch.as_tensor(v, device=self.device) for k, v in obs.items()}

    def _aux_target(self, info: dict) -> torch.Tensor | None:
        """(N, 3) auxiliary labels of the observations ``info`` came with: the shortest
        path's direction (cos, sin) and the geodesic distance / 3 m."""
        if not self.aux:
            return None
        cols = [info["goal_cos"], info["goal_sin"], np.asarray(info["distance_to_goal"]) / 3.0]
        return torch.as_tensor(np.stack(cols, -1), dtype=torch.float32, device=self.device)

    @torch.no_grad()
    def collect(self, buf: RolloutBuffer) -> RolloutBuffer:
        """Fills ``buf`` with the next ``buf.shape.steps`` steps of every env."""
        steps = buf.shape.steps
        self.sim_seconds = 0.0
        for g in self.groups:
            for h, h0 in zip(buf.state0, g.acting.state):
                h[:, g.cols] = h0
            self._act(buf, 0, g)
        for t in range(steps):
            interrupt.check()  # a signal: stop here (the workers finish the step in flight)
            for g in self.groups:  # while this group is received and acted for, others render
                self._receive(buf, t, g)
                if t + 1 < steps:
                    self._act(buf, t + 1, g)
        for g in self.groups:
            buf.last_value[g.cols] = self.agent.value(g.acting, g.obs)
        return buf

    def _act(self, buf: RolloutBuffer, t: int, g: _Group) -> None:
        """Acts for group ``g``'s current observations (step ``t``) and sends the actions."""
        step = self.agent.act(g.acting, g.obs, greedy=self.greedy, generator=self.generator)
        buf.add(t, g.obs, step, g.aux_target, g.cols)
        g.send(step.actions.cpu().numpy())

    def _receive(self, buf: RolloutBuffer, t: int, g: _Group) -> None:
        """Waits for group ``g``'s step ``t`` and stores its outcome."""
        t0 = time.perf_counter()
        obs, reward, term, trunc, info = g.receive()
        self.sim_seconds += time.perf_counter() - t0
        reward = torch.as_tensor(reward, dtype=torch.float32, device=self.device)
        done = np.logical_or(term, trunc)
        if "restarted" not in info:  # cut by a worker restart: no final observation
            self._bootstrap_truncated(g, reward, term, trunc, info)
        buf.rewards[t, g.cols] = reward
        buf.dones[t, g.cols] = torch.as_tensor(done, dtype=torch.float32, device=self.device)
        self._record(g, done, info)
        g.obs = self._tensor(obs)
        g.aux_target = self._aux_target(info)  # SAME_STEP autoreset: labels of obs
        self.agent.observe(g.acting, g.obs["rgb"], torch.as_tensor(done), list(info["scene_id"]))

    def _bootstrap_truncated(self, g: _Group, reward: torch.Tensor, term, trunc,
                             info: dict) -> None:
        """``reward += gamma * V(final observation)`` where the time limit cut the episode."""
        rows = np.flatnonzero(np.logical_and(trunc, np.logical_not(term)))
        if rows.size == 0:
            return
        final = [info["final_obs"][i] for i in rows]
        rgb, goal = (torch.as_tensor(np.stack([o[k] for o in final]), device=self.device)
                     for k in ("rgb", "goal"))
        idx = torch.as_tensor(rows, device=self.device)
        reward[idx] += self.gamma * self.agent.final_values(g.acting, idx, rgb, goal)

    def _record(self, g: _Group, done: np.ndarray, info: dict) -> None:
        g.episode_length += 1
        if "restarted" in info:  # env workers were rebuilt: the cut episodes have no metrics
            g.episode_length[:] = 0
            return
        final = info.get("final_info", {})
        for i in np.flatnonzero(done):
            for k in EPISODE_METRICS:
                if k in final:
                    self.stats[k].append(float(final[k][i]))
            self.stats["episode_length"].append(int(g.episode_length[i]))
            g.episode_length[i] = 0
