"""A STOP rule: end the episode where a network says the goal is near.

Not in the paper. The fine-tuned policies walk past goals: 44–63 % of their failed easy
episodes pass within 1 m of the goal and end later elsewhere (``memnav.eval failures``).
``NearGoalStop`` wraps any harness agent and STOPs at the first step where a *signal* fires,
else lets the agent act. Two signals:

- ``DistanceSignal``: the goal-bearing network the policies already read
  (``memnav.models.bearing``) predicts the goal's distance; it fires under ``threshold`` m;
- ``NearProbability``: the near-goal detector (``memnav.models.near_goal``, trained for
  "within the success radius" on poses rendered around goals of many houses) gives a
  probability; it fires above ``threshold``.

The rule only ever ends an episode earlier, so the wrapped agent's episode is the stored one
cut at the first pose where the signal fires. ``replay`` re-renders the poses of a stored
trajectory (an ``episodes.json`` of ``memnav.lit test`` or ``memnav.eval baselines``), scores
each pose once, and scores any number of thresholds from that: exactly what running the
wrapped agent gives (tests/test_stop_rule.py), without running the policy again — which makes
tuning the threshold on the val split cheap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from memnav.envs.episodes import Episode
from memnav.envs.imagenav import ImageNavEnv, soft_spl, spl
from memnav.envs.motion import Action
from memnav.models.bearing import DISTANCE_SCALE, BearingNet
from memnav.models.near_goal import NearGoalNet

CUT_DROPS = ("trajectory", "collisions")
"""Keys a cut episode does not keep as stored: its trajectory is cut (and re-stored), and
which steps collided is not in the file. Memory positions (``memory_*``) are dropped too."""


@torch.no_grad()
def predicted_distance(net: BearingNet, rgb: torch.Tensor, goal_features: torch.Tensor
                       ) -> np.ndarray:
    """``(B,)`` metres to the goal the network predicts for panoramas ``rgb`` ``(B, V, ...)``
    and the goal's features ``(1, V, D)`` (``net.encode``)."""
    return DISTANCE_SCALE * net.predict(rgb, goal_features)[:, 2].numpy()


class DistanceSignal:
    """The goal-bearing network's predicted distance (m); fires under the threshold."""

    never = -math.inf
    """A threshold at which it never fires."""

    def __init__(self, net: BearingNet):
        self.net = net.eval()

    @torch.no_grad()
    def encode(self, goal: torch.Tensor) -> torch.Tensor:
        return self.net.encode(goal)

    def score(self, rgb: torch.Tensor, goal_features: torch.Tensor) -> np.ndarray:
        return predicted_distance(self.net, rgb, goal_features)

    @staticmethod
    def fires(score: np.ndarray, threshold: float) -> np.ndarray:
        return np.asarray(score) < threshold

    @staticmethod
    def describe(threshold: float) -> str:
        return f"STOP under {threshold:g} m"


class NearProbability:
    """The near-goal detector's probability that the goal is within the success radius;
    fires above the threshold."""

    never = math.inf
    """A threshold at which it never fires."""

    def __init__(self, net: NearGoalNet):
        self.net = net.eval()

    @torch.no_grad()
    def encode(self, goal: torch.Tensor) -> torch.Tensor:
        return self.net.encode(goal)

    @torch.no_grad()
    def score(self, rgb: torch.Tensor, goal_features: torch.Tensor) -> np.ndarray:
        return torch.sigmoid(self.net.predict(rgb, goal_features).double()).numpy()

    @staticmethod
    def fires(score: np.ndarray, threshold: float) -> np.ndarray:
        return np.asarray(score) > threshold

    @staticmethod
    def describe(threshold: float) -> str:
        return f"STOP at p(near) > {threshold:g}"


def as_signal(net):
    """A goal-bearing network or a near-goal detector as its signal (a signal: itself)."""
    if isinstance(net, BearingNet):
        return DistanceSignal(net)
    if isinstance(net, NearGoalNet):
        return NearProbability(net)
    if all(hasattr(net, k) for k in ("encode", "score", "fires", "describe", "never")):
        return net
    raise TypeError(f"a STOP rule needs a BearingNet, a NearGoalNet or a signal, got "
                    f"{type(net).__name__}")


def _score_here(wrapper, obs) -> np.ndarray:
    """``wrapper.signal``'s score of the observation, the goal encoded once per episode into
    ``wrapper.goal_features`` (its ``reset`` clears it)."""
    if wrapper.goal_features is None:
        wrapper.goal_features = wrapper.signal.encode(torch.as_tensor(obs["goal"])[None])
    return wrapper.signal.score(torch.as_tensor(obs["rgb"])[None], wrapper.goal_features)


class NearGoalStop:
    """Any harness agent, but STOP wherever the signal of ``net`` fires at ``threshold``.

    Args:
        agent: the agent that acts otherwise (``reset``/``act``, e.g. ``PolicyAgent``).
        net: a goal-bearing network (``load_bearing_net``: STOP where its predicted distance
            is under ``threshold`` m) or a near-goal detector (``load_near_goal_net``: STOP
            where its probability is above ``threshold``), or a signal (``as_signal``).
        threshold: where it fires (the signal's ``never``, -inf or inf: never).
    """

    def __init__(self, agent, net, threshold: float):
        self.signal = as_signal(net)
        if not math.isfinite(threshold) and threshold != self.signal.never:
            raise ValueError(f"NearGoalStop: threshold must be a finite number (or "
                             f"{self.signal.never}: never), got {threshold}")
        self.agent, self.threshold = agent, float(threshold)
        self.name = f"{getattr(agent, 'name', 'agent')} + {self.signal.describe(threshold)}"
        self.goal_features: torch.Tensor | None = None

    def reset(self, env, obs, info) -> None:
        self.goal_features = None  # the goal's features, once per episode
        self.agent.reset(env, obs, info)

    @torch.no_grad()
    def act(self, env, obs, info) -> int:
        if self.signal.fires(_score_here(self, obs), self.threshold)[0]:
            return int(Action.STOP)
        return self.agent.act(env, obs, info)

    @property
    def episode_extras(self):
        """The wrapped agent's (``run_episode`` calls it when there is one)."""
        return getattr(self.agent, "episode_extras", None)


class NearGoalVeto:
    """A ``PolicyAgent`` whose STOP is refused where the near-goal detector's probability
    that the goal is within the success radius is under ``threshold``: the policy's most
    likely other action is taken instead (not in the paper). The opposite of
    ``NearGoalStop``: the policies stop short where the detector is unsure
    (``memnav.eval failures --detector-checkpoint``). It changes what the policy sees next,
    so it runs the agent again (no replay).

    Args:
        agent: a ``PolicyAgent`` (it needs the step's ``logits`` and ``replace_action``).
        net: a near-goal detector (``load_near_goal_net``) or a signal of one.
        threshold: the probability under which a STOP is refused (0: never refused).
    """

    def __init__(self, agent, net, threshold: float):
        self.signal = as_signal(net)
        if not isinstance(self.signal, NearProbability):
            raise TypeError("NearGoalVeto: a STOP veto reads a near-goal detector's "
                            f"probability, got {type(net).__name__}")
        if not 0.0 <= threshold <= 1.0:
            raise ValueError(f"NearGoalVeto: threshold must be a probability in [0, 1], got "
                             f"{threshold}")
        if not hasattr(agent, "replace_action"):
            raise TypeError(f"NearGoalVeto: {type(agent).__name__} cannot replace its action "
                            "(a PolicyAgent can)")
        self.agent, self.threshold = agent, float(threshold)
        self.name = f"{getattr(agent, 'name', 'agent')} + no STOP at p(near) < {threshold:g}"
        self.goal_features: torch.Tensor | None = None
        self.vetoed = 0

    def reset(self, env, obs, info) -> None:
        self.goal_features, self.vetoed = None, 0
        self.agent.reset(env, obs, info)

    @torch.no_grad()
    def act(self, env, obs, info) -> int:
        action = self.agent.act(env, obs, info)
        if action != int(Action.STOP):
            return action
        if _score_here(self, obs)[0] >= self.threshold:
            return action
        logits = self.agent.logits.clone()
        logits[int(Action.STOP)] = -math.inf
        other = int(logits.argmax())
        self.agent.replace_action(other)
        self.vetoed += 1
        return other

    def episode_extras(self) -> dict:
        """The wrapped agent's, and how many STOPs were refused this episode."""
        extras = getattr(self.agent, "episode_extras", None)
        return {**(extras() if extras else {}), "vetoed_stops": self.vetoed}


@dataclass
class Replayed:
    """One stored episode's poses, as ``replay_episode`` measured them.

    ``predicted[t]`` / ``true[t]``: the signal's score and the geodesic distance (m) at the
    pose where the agent took its t-th action (t < episode_length); ``path[t]``: metres
    walked to reach it.
    """

    row: dict
    predicted: np.ndarray
    true: np.ndarray
    path: np.ndarray
    radius: float
    signal: object = DistanceSignal

    def cut(self, threshold: float) -> dict:
        """The episode as ``NearGoalStop(threshold)`` around the same agent would have run
        it."""
        hits = np.flatnonzero(self.signal.fires(self.predicted, threshold))
        if not hits.size:
            return dict(self.row)
        t = int(hits[0])
        d, d0, walked = float(self.true[t]), float(self.true[0]), float(self.path[t])
        ok = bool(d < self.radius)
        row = {k: v for k, v in self.row.items()
               if k not in CUT_DROPS and not k.startswith("memory_")}
        traj = self.row["trajectory"][:t + 1]
        row.update(success=ok, spl=spl(ok, d0, walked), soft_spl=soft_spl(d, d0, d0, walked),
                   distance_to_goal=d, path_length=walked, episode_length=t + 1, stopped=True,
                   trajectory=traj + [traj[-1]], stop_rule=threshold)
        return row


def _episode(row: dict) -> Episode:
    # the radius is not stored: the replaying env's success_distance (as the eval stream's)
    return Episode(row["episode_id"], row["scene_id"], tuple(row["start"]), tuple(row["goal"]),
                   float(row["geodesic_distance"]), row["difficulty"], goal_radius=None)


def _check_end(env: ImageNavEnv, row: dict, pose, where: str, what: str) -> None:
    """``pose`` (the episode's end) must be as far from the goal in ``env`` as ``row`` says:
    else ``row`` ran in another env (split, scenes, grid), an error naming it."""
    end = env.distance_at(pose[0], pose[1])
    if not math.isclose(end, float(row["distance_to_goal"]), rel_tol=1e-9, abs_tol=1e-9):
        raise ValueError(f"{where}: its {what} is {end:.3f} m from the goal here but "
                         f"{row['distance_to_goal']:.3f} m in the file: not the env it ran in "
                         "(split, scenes, grid)")


def replay_episode(env: ImageNavEnv, net, row: dict, batch: int = 64) -> Replayed:
    """Re-renders ``row``'s trajectory in ``env`` (the camera the agent had) and scores
    every pose the agent acted at with ``net``'s signal (``as_signal``). A row whose
    recomputed end does not match its stored one (another house, grid or episode) is an error
    naming it."""
    where = f"episode {row.get('episode_id')!r} (scene {row.get('scene_id')!r})"
    if "trajectory" not in row:
        raise ValueError(f"{where}: no trajectory (replay the run's episodes.json, not a "
                         "pooled file)")
    obs, _ = env.reset(options={"episode": _episode(row)})
    poses, n = row["trajectory"], int(row["episode_length"])
    if len(poses) != n + 1:
        raise ValueError(f"{where}: {len(poses)} poses for {n} steps (expected steps + 1)")
    signal = as_signal(net)
    goal = signal.encode(torch.as_tensor(obs["goal"])[None])
    pred = []
    for i in range(0, n, batch):
        rgb = np.stack([env.panorama_at(*p) for p in poses[i:min(n, i + batch)]])
        pred.append(signal.score(torch.as_tensor(rgb), goal))
    true = np.array([env.distance_at(p[0], p[1]) for p in poses[:n]])
    walked, path = 0.0, [0.0]
    for a, b in zip(poses[:n - 1], poses[1:n]):  # summed in the env's order: the same floats
        walked += math.hypot(b[0] - a[0], b[1] - a[1])
        path.append(walked)
    _check_end(env, row, poses[-1], where, "last pose")
    return Replayed(row, np.concatenate(pred) if pred else np.zeros(0), true,
                    np.array(path[:n]), env.success_radius, signal)


def replay(env: ImageNavEnv, net, rows: list[dict], batch: int = 64,
           progress=None) -> list[Replayed]:
    """``replay_episode`` on every row (``progress(i, n)`` after each, if given)."""
    out = []
    for i, row in enumerate(rows):
        out.append(replay_episode(env, net, row, batch))
        if progress is not None:
            progress(i + 1, len(rows))
    return out


def stop_pose(row: dict) -> list[float] | None:
    """The pose where ``row``'s agent chose STOP (its last): from the trajectory, or the
    ``end_pose`` a pooled file keeps (``python -m memnav.eval pool``); None if it did not
    stop."""
    if not row["stopped"]:
        return None
    if "trajectory" in row:
        return list(row["trajectory"][-1])
    if "end_pose" in row:
        return list(row["end_pose"])
    raise ValueError(f"episode {row.get('episode_id')!r}: neither a trajectory nor an "
                     "end_pose to find where it stopped (pool it again with this memnav)")


@torch.no_grad()
def stop_scores(env: ImageNavEnv, net, rows: list[dict]) -> list[float]:
    """Per row, the signal's score (``as_signal(net)``) at the pose where the agent chose
    STOP (nan where it did not stop): what the detector said where the policy decided it had
    arrived. A pose whose distance here is not the stored one (another env) is an error
    naming the episode."""
    signal, out = as_signal(net), []
    for row in rows:
        pose = stop_pose(row)
        if pose is None:
            out.append(math.nan)
            continue
        obs, _ = env.reset(options={"episode": _episode(row)})
        _check_end(env, row, pose, f"episode {row['episode_id']!r} (scene {row['scene_id']!r})",
                   "stop pose")
        goal = signal.encode(torch.as_tensor(obs["goal"])[None])
        rgb = torch.as_tensor(env.panorama_at(*pose))[None]
        out.append(float(signal.score(rgb, goal)[0]))
    return out


def fired(replayed: list[Replayed], threshold: float) -> float:
    """The fraction of episodes the rule ends (at or before where they ended)."""
    return float(np.mean([bool(r.signal.fires(r.predicted, threshold).any())
                          for r in replayed]))
