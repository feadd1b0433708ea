"""Collecting imitation data: the expert's episodes (round 0) and DAgger rounds.

Round 0 rolls out the shortest-path expert. Round ``r >= 1`` lets the learner act, taking
the expert's action instead with probability ``beta_r`` at each step (Ross et al. 2011;
VLN-CE's schedule ``beta_r = beta ** r``), and the oracle labels every visited state
(``info["expert_action"]``, computed in the env workers). So the learner's own mistakes —
states the expert never visits — get labels. STOP is labelled where the oracle stops
(inside the success radius); an episode ends at a STOP (whoever chose it) or at the step
limit.

Everything runs through the project's vector-env workers (``make_vector_env``) and is
deterministic by seed: each worker's episode stream is seeded by (seed, round), each
episode's coin flips and sampled learner actions by (seed, round, worker, position), so a
resumed round (``ExpertDataset.committed``: each worker skips what it already committed)
continues the same episodes. Every finished episode is committed at once: a kill loses the
episodes in flight only.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import torch

from memnav import interrupt
from memnav.envs import gl
from memnav.envs.imagenav import ImageNavConfig
from memnav.envs.vector import make_env_groups, make_vector_env
from memnav.envs.workers import first_ready
from memnav.lit.expert_data import ExpertDataset, quotas
from memnav.models.agent import MemoryAgent

ROUND_SEED = 7919
"""Round ``r``'s worker streams are seeded ``seed + ROUND_SEED * r`` (disjoint episodes)."""


def beta_schedule(round_: int, beta: float) -> float:
    """Probability that the expert acts in DAgger round ``round_``: 1 in round 0, then
    ``beta ** round_``."""
    if not 0.0 <= beta <= 1.0:
        raise ValueError(f"beta: expected a probability in [0, 1], got {beta}")
    if round_ < 0:
        raise ValueError(f"round: expected >= 0, got {round_}")
    return 1.0 if round_ == 0 else beta ** round_


class _Stream:
    """One worker's episode in flight."""

    def __init__(self, seed: int, round_: int, worker: int, seq: int):
        self.worker, self.seq = worker, seq
        self.seed, self.round = seed, round_
        self.start_episode(seq)

    def start_episode(self, seq: int) -> None:
        self.seq = seq
        self.rng = np.random.default_rng([self.seed, self.round, self.worker, seq])
        self.frames: list[np.ndarray] = []
        self.labels: list[int] = []
        self.taken: list[int] = []
        self.poses: list[tuple[float, float, float]] = []
        self.goal: np.ndarray | None = None
        self.expert_steps = 0

    def record(self, frame: np.ndarray, label: int, taken: int, pose, expert: bool) -> None:
        """One step: the frame (copied out of the workers' memory), the oracle's label, the
        action taken, the pose, whether the expert chose it."""
        self.frames.append(np.array(frame))
        self.labels.append(int(label))
        self.taken.append(int(taken))
        self.poses.append(tuple(pose))
        self.expert_steps += int(expert)


@torch.no_grad()
def collect_round(dataset: ExpertDataset, config: ImageNavConfig, episodes: int,
                  round_: int = 0, beta: float = 1.0, agent: MemoryAgent | None = None,
                  learner: str = "", num_workers: int = 4, seed: int = 0,
                  greedy: bool = False, context: str | None = None,
                  asynchronous: bool = True, step_timeout: float = 300.0,
                  rank: int = 0, world_size: int = 1, lockstep: bool = False,
                  log=print) -> dict[str, float]:
    """Collects ``episodes`` episodes of one round into ``dataset`` (those already committed
    for this round and ``learner`` count: a resumed round goes on where it stopped).

    Args:
        dataset: where episodes are committed.
        config: the training episodes (``expert_action`` is switched on here).
        episodes: the round's episodes over all workers.
        round_: 0 for the expert's demonstrations, >= 1 for DAgger rounds.
        beta: the probability that the expert acts at a step (``beta_schedule``).
        agent: the learner (needed when ``beta < 1``); it acts in eval mode.
        learner: a tag of the learner's weights, stored with each episode.
        num_workers: env worker processes.
        seed: of the episode streams, coin flips and sampled actions.
        greedy: the learner's most likely action (else sampled from its policy).
        context, asynchronous, step_timeout, rank, world_size: as ``make_vector_env``
            (under DDP each rank collects ``episodes`` from its own scenes and streams).
        lockstep: step every worker together also where the expert alone acts (round 0,
            ``beta == 1``); by default each is served as it answers (the same episodes per
            worker, committed in another order). A learner always acts in lockstep.
        log: progress messages (None: quiet).
    Returns: episodes, frames, seconds, frames/s, the expert's share of steps, and the
    success rate of the round's episodes.
    """
    if beta < 1.0 and agent is None:
        raise ValueError(f"round {round_}: beta={beta} < 1 needs a learner (agent)")
    quota = quotas(episodes, num_workers)
    done_before = dataset.committed(round_, learner)
    if lost := dataset.lost(round_, learner):
        warnings.warn(f"{dataset.path}: {lost} of round {round_}'s committed episodes were "
                      f"dropped by the bound (max_frames={dataset.max_frames}) and are not "
                      "collected again; delete the directory (or use another data_root) for "
                      "the whole round", stacklevel=2)
    todo = [max(0, q - done_before.get(w, 0)) for w, q in enumerate(quota)]
    stats = {"episodes": 0, "frames": 0, "successes": 0, "expert_steps": 0}
    t0 = time.perf_counter()
    if sum(todo) == 0:
        return _summary(stats, t0, resumed=sum(quota))
    if log and done_before:
        log(f"round {round_}: resuming, {sum(done_before.values())} of {episodes} episodes "
            "already on disk")
    cfg = replace(config, expert_action=True)
    if context is None and asynchronous and gl.has_context_here():
        context = "spawn"  # forking after this process rendered would hang the workers
    use_agent = agent is not None and beta < 1.0
    options = dict(context=context, asynchronous=asynchronous, step_timeout=step_timeout,
                   rank=rank, world_size=world_size)
    streams = [_Stream(seed, round_, w, done_before.get(w, 0)) for w in range(num_workers)]
    # the envs read their skip by their global worker index (rank * num_workers + w)
    skip = {rank * num_workers + w: s.seq for w, s in enumerate(streams)}
    r = _Round(dataset, round_, learner, stats, t0, log)
    remaining, seed = list(todo), seed + ROUND_SEED * round_
    if use_agent or lockstep:
        _lockstep(r, cfg, streams, remaining, seed, skip, options,
                  agent if use_agent else None, beta, greedy)
    else:
        _independent(r, cfg, streams, remaining, seed, skip, options)
    return _summary(stats, t0, resumed=sum(quota) - sum(todo))


@dataclass
class _Round:
    """Where a round's finished episodes go and what it counts."""

    dataset: ExpertDataset
    round: int
    learner: str
    stats: dict
    t0: float
    log: Any

    def commit(self, s: _Stream, final: dict, k: int) -> None:
        """Commits stream ``s``'s finished episode (``final``: the vector env's final infos,
        the episode's at index ``k``)."""
        rec = self.dataset.append(
            np.stack(s.frames), np.asarray(s.labels), np.asarray(s.taken),
            np.asarray(s.poses, np.float64), s.goal,
            scene_id=str(final["scene_id"][k]), episode_id=str(final["episode_id"][k]),
            difficulty=str(final["difficulty"][k]), goal=final["goal_pose"][k],
            round=self.round, learner=self.learner, stream=s.worker, seq=s.seq,
            success=bool(final["success"][k]), expert_share=s.expert_steps / len(s.frames))
        st = self.stats
        st["episodes"] += 1
        st["frames"] += rec.length
        st["successes"] += int(rec.success)
        st["expert_steps"] += s.expert_steps

    def progress(self, left: int, just: int) -> None:
        """Every hundredth committed episode: a line with the round's frame rate."""
        st = self.stats
        if self.log and st["episodes"] and st["episodes"] % 100 < just:
            self.log(f"round {self.round}: {st['episodes']}/{st['episodes'] + left} episodes, "
                     f"{st['frames'] / (time.perf_counter() - self.t0):.0f} frames/s")


def _lockstep(r: _Round, cfg, streams, remaining, seed, skip, options, agent, beta,
              greedy) -> None:
    """All workers step together: the learner acts for all of them in one batched call."""
    n = len(streams)
    envs = make_vector_env(n, cfg, **options)
    try:
        obs, info = envs.reset(seed=seed, options={"skip": skip})
        for w, s in enumerate(streams):
            s.goal = obs["goal"][w].copy()
        acting = None
        if agent is not None:
            agent.eval()
            acting = agent.begin(n)
            agent.observe(acting, torch.as_tensor(obs["rgb"]), torch.ones(n, dtype=torch.bool),
                          list(info["scene_id"]))
        while any(remaining):
            interrupt.check()  # a signal: stop here; the committed episodes resume the round
            labels = np.asarray(info["expert_action"], np.int64)
            actions = labels.copy()
            expert = np.ones(n, bool)
            if agent is not None:
                step = agent.act(acting, {k: torch.as_tensor(obs[k]) for k in ("rgb", "goal")},
                                 greedy=True)
                probs = torch.softmax(step.logits.float(), -1).cpu().numpy()
                for w, s in enumerate(streams):
                    expert[w] = s.rng.random() < beta
                    learned = (int(probs[w].argmax()) if greedy
                               else int(s.rng.choice(len(probs[w]), p=probs[w] / probs[w].sum())))
                    actions[w] = labels[w] if expert[w] else learned
                # the policy's next input is the action taken, not the one it proposed
                acting.prev_action = torch.as_tensor(actions, device=agent.device)
            for w, s in enumerate(streams):
                s.record(obs["rgb"][w], labels[w], actions[w], info["pose"][w], expert[w])
            obs, _, term, trunc, info = envs.step(actions)
            done = np.logical_or(term, trunc)
            for w in np.flatnonzero(done):
                if remaining[w] > 0:
                    r.commit(streams[w], info["final_info"], w)
                    remaining[w] -= 1
                streams[w].start_episode(streams[w].seq + 1)
                streams[w].goal = obs["goal"][w].copy()
            if agent is not None:
                agent.observe(acting, torch.as_tensor(obs["rgb"]), torch.as_tensor(done),
                              list(info["scene_id"]))
            if done.any():
                r.progress(sum(remaining), int(done.sum()))
    finally:
        envs.close()


def _independent(r: _Round, cfg, streams, remaining, seed, skip, options) -> None:
    """The expert alone acts (its action is computed in the worker): each worker is a
    group of its own, served as soon as it answers, so a worker marching fields or loading
    a house for its next episode holds up no other, and one that has its quota stops. Each
    worker's episodes are those of ``_lockstep`` (its stream depends on its seed and its
    actions only); the commit order differs, and readers sort by (round, stream, seq)."""
    n = len(streams)
    groups = make_env_groups(n, n, cfg, **options)
    obs: list = [None] * n
    info: list = [None] * n
    supervised = options["asynchronous"]
    try:
        for w, g in enumerate(groups):
            obs[w], info[w] = g.reset(seed=seed + w, options={"skip": skip})
            streams[w].goal = obs[w]["goal"][0].copy()
        active = [w for w in range(n) if remaining[w] > 0]
        results: dict[int, list] = {}  # a step's (reward, term, trunc, info), until read

        def send(w: int) -> None:
            s, i = streams[w], info[w]
            label = int(i["expert_action"][0])
            s.record(obs[w]["rgb"][0], label, label, i["pose"][0], True)
            if supervised:
                groups[w].step_async(np.array([label]))
            else:  # in-process envs: the step happens here, collected at once
                obs[w], *out = groups[w].step(np.array([label]))
                results[w] = out

        for w in active:
            send(w)
        while active:
            interrupt.check()
            ready = (first_ready(groups, active, options["step_timeout"]) if supervised
                     else list(active))
            for w in ready:
                if supervised:
                    obs[w], *results[w] = groups[w].step_wait()
                _, term, trunc, info[w] = results.pop(w)
                if term[0] or trunc[0]:
                    r.commit(streams[w], info[w]["final_info"], 0)
                    remaining[w] -= 1
                    streams[w].start_episode(streams[w].seq + 1)
                    streams[w].goal = obs[w]["goal"][0].copy()
                    r.progress(sum(remaining), 1)
                    if not remaining[w]:
                        active.remove(w)
                        continue
                send(w)
    finally:
        for g in groups:
            g.close()


def _summary(stats: dict, t0: float, resumed: int) -> dict[str, float]:
    dt = time.perf_counter() - t0
    n, f = stats["episodes"], stats["frames"]
    return {"episodes": n, "frames": f, "seconds": dt, "frames_per_s": f / dt if dt else 0.0,
            "expert_share": stats["expert_steps"] / f if f else float("nan"),
            "success": stats["successes"] / n if n else float("nan"), "resumed": resumed}


