"""Agents the harness scores: the trained policy and the simple baselines.

*random*: uniform over the four actions (STOP included), as the paper's random baseline.
*forward*: MOVE_FORWARD ``stop_after`` times, then STOP (blind straight-line walker).
*oracle*: the shortest-path follower with privileged access to the geodesic field — the
upper bound. *bearing* (not in the paper): steered by a goal-bearing network's prediction.
*policy*: a trained ``ActorCritic`` (with its frozen reachability network and memories when
it has them), greedy or sampled. SPTM lives in ``memnav.eval.sptm``.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from memnav.envs.motion import Action
from memnav.envs.oracle import follower_for
from memnav.models.agent import MemoryAgent
from memnav.models.bearing import DISTANCE_SCALE, BearingNet


class RandomAgent:
    """Random actions. Args: ``seed`` of its generator; ``stop_prob``: probability of STOP
    (None: uniform over the four actions); ``forward_prob``: of MOVE_FORWARD (None: an equal
    share of what STOP leaves); the turns share the rest equally."""

    name = "random"

    def __init__(self, seed: int = 0, stop_prob: float | None = None,
                 forward_prob: float | None = None):
        self.rng = np.random.default_rng(seed)
        n = len(Action)
        stop = 1 / n if stop_prob is None else stop_prob
        fwd = (1 - stop) / (n - 1) if forward_prob is None else forward_prob
        if stop < 0 or fwd < 0 or stop + fwd > 1 + 1e-9:
            raise ValueError(f"RandomAgent: stop_prob {stop} and forward_prob {fwd} must be "
                             ">= 0 and sum to at most 1")
        turn = max(0.0, 1 - stop - fwd) / 2
        self.p = np.array([stop, fwd, turn, turn])
        self.p /= self.p.sum()

    def reset(self, env, obs, info) -> None:
        pass

    def act(self, env, obs, info) -> int:
        return int(self.rng.choice(len(self.p), p=self.p))


class ForwardAgent:
    """Walks straight (sliding along walls) ``stop_after`` steps, then stops."""

    name = "forward"

    def __init__(self, stop_after: int = 10):
        self.stop_after, self.t = stop_after, 0

    def reset(self, env, obs, info) -> None:
        self.t = 0

    def act(self, env, obs, info) -> int:
        self.t += 1
        return int(Action.STOP if self.t > self.stop_after else Action.MOVE_FORWARD)


class OracleAgent:
    """The shortest-path follower (privileged: reads the env's geodesic field)."""

    name = "oracle"

    def reset(self, env, obs, info) -> None:
        self.follower = follower_for(env)

    def act(self, env, obs, info) -> int:
        return int(self.follower.act(env.pose))


class BearingAgent:
    """Turns toward where a goal-bearing network says the goal lies, walks when facing it,
    and STOPs where the predicted distance is under ``stop_distance`` (not in the paper: what
    the network alone gives, without a learned policy; it does not avoid obstacles).

    Args:
        net: a ``BearingNet`` (``memnav.models.bearing.load_bearing_net``).
        stop_distance: metres of predicted distance under which it stops.
        turn_threshold: degrees of predicted bearing beyond which it turns (not walks).
    """

    name = "bearing"

    def __init__(self, net: BearingNet, stop_distance: float = 1.0,
                 turn_threshold: float = 15.0):
        self.net = net.eval()
        self.stop_distance, self.turn_threshold = stop_distance, turn_threshold
        self.goal_features: torch.Tensor | None = None

    def reset(self, env, obs, info) -> None:
        self.goal_features = None  # the goal's features, once per episode

    @torch.no_grad()
    def act(self, env, obs, info) -> int:
        rgb, goal = (torch.as_tensor(obs[k])[None] for k in ("rgb", "goal"))
        if self.goal_features is None:
            self.goal_features = self.net.encode(goal)
        cos, sin, dist = self.net.predict(rgb, self.goal_features)[0].tolist()
        if DISTANCE_SCALE * dist < self.stop_distance:
            return int(Action.STOP)
        bearing = math.degrees(math.atan2(sin, cos))  # > 0: to the left (counter-clockwise)
        if abs(bearing) > self.turn_threshold:
            return int(Action.TURN_LEFT if bearing > 0 else Action.TURN_RIGHT)
        return int(Action.MOVE_FORWARD)


class PolicyAgent:
    """A trained policy acting in one env, through its ``MemoryAgent``.

    Args:
        agent: a ``MemoryAgent`` (e.g. ``MemoryAgent.from_checkpoint(path)``, or a
            ``PPOModule``'s ``agent``); put in eval mode.
        greedy: take the most likely action (default) instead of sampling.
        seed: seed of the sampling generator (and of nothing else: no augmentation at test).
    The episodic memory is cleared every episode; the long-term one only when the scene
    changes, so it persists over a scene's consecutive episodes (paper: 100).
    """

    name = "policy"

    def __init__(self, agent: MemoryAgent, greedy: bool = True, seed: int = 0):
        self.agent, self.greedy = agent.eval(), greedy
        self.gen = torch.Generator(device="cpu").manual_seed(seed)
        self.acting = agent.begin(1)
        cfg = agent.config.memory_config()
        self.slot_pose = {"episodic": [None] * cfg.episodic_capacity,
                          "long_term": [None] * cfg.long_term_capacity}
        self.attention: np.ndarray | None = None  # last step's weights over memory slots
        self.scene: str | None = None

    def _observe(self, env, obs, start: bool, scene: str | None) -> None:
        out = self.agent.observe(self.acting, torch.as_tensor(obs["rgb"])[None],
                                 torch.tensor([start]),
                                 None if scene is None else [scene])
        if out is None:
            return
        if start:
            self.slot_pose["episodic"] = [None] * len(self.slot_pose["episodic"])
        if scene is not None and scene != self.scene:  # the long-term memory was cleared
            self.slot_pose["long_term"] = [None] * len(self.slot_pose["long_term"])
            self.scene = scene
        for k in ("episodic", "long_term"):
            if f"{k}_stored" in out and bool(out[f"{k}_stored"][0]):
                self.slot_pose[k][int(out[f"{k}_slot"][0])] = [env.pose.x, env.pose.y]

    def reset(self, env, obs, info) -> None:
        self._observe(env, obs, True, info["scene_id"])
        self.first = True

    def act(self, env, obs, info) -> int:
        if not self.first:  # after the first step: store the observation just reached
            self._observe(env, obs, False, None)
        self.first = False
        step = self.agent.act(self.acting,
                              {k: torch.as_tensor(obs[k])[None] for k in ("rgb", "goal")},
                              greedy=self.greedy, generator=self.gen)
        self.attention = None if step.attention is None else step.attention[0].cpu().numpy()
        self.logits = step.logits[0].detach().cpu()  # what a STOP veto picks the next action by
        return int(step.actions[0])

    def replace_action(self, action: int) -> None:
        """The env is sent ``action`` instead of the one ``act`` just returned: the next step's
        previous-action input is then this one (``NearGoalVeto``)."""
        self.acting.prev_action[0] = int(action)

    def memory_positions(self) -> dict[str, list]:
        """Positions (x, y) where the stored memory slots were taken."""
        if self.acting.memory is None:
            return {}
        return {k: [p for p in v if p is not None] for k, v in self.slot_pose.items() if v}

    def episode_extras(self) -> dict:
        return {f"memory_{k}": v for k, v in self.memory_positions().items()}
