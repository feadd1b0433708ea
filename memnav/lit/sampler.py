"""Collecting the next rollout while the learner updates (Sample Factory's policy lag).

``LaggedSampler`` owns a *behaviour* copy of the agent, a ``Collector`` acting with it and two
rollout buffers. With ``lag`` 1, ``next()`` hands the caller the rollout collected during its
previous update and starts collecting the following one in a thread, with the weights the
learner has now; so each rollout comes from the policy one update behind the one that learns
from it, and PPO's ratio is taken against the behaviour policy's log-probabilities stored in
the buffer (Sample Factory bounds the lag the same way). With ``lag`` 0 the collection runs in
the same thread machinery but is waited for at once: the rollouts are the sequential
sampler's, bit for bit (the test of the machinery).

Torch releases the GIL in its kernels, so the learner's convolutions, the thread's acting and
the env workers' rendering proceed together. Episode statistics are gathered apart and
merged into the caller's when a rollout is handed over, so a rollout cut short by a signal
(``memnav.interrupt``: raised in the thread, re-raised by ``next()``) adds nothing.
"""

from __future__ import annotations

import copy
import time
from concurrent.futures import Future, ThreadPoolExecutor

import torch

from memnav.lit.rollout import Collector, RolloutBuffer, RolloutShape, new_stats
from memnav.models.agent import MemoryAgent


class LaggedSampler:
    """Rollouts of ``envs`` acted by a copy of ``agent`` that is ``lag`` updates behind.

    Args:
        agent: the learner's agent (read: its weights are copied into the behaviour agent
            when a collection starts; never written).
        envs: the vector env groups (``Collector``'s ``envs``).
        shape: one rollout (``RolloutShape``).
        lag: 0 (collect, then learn) or 1 (collect the next rollout while learning).
        gamma, aux, seed: the ``Collector``'s.
        stats: the caller's rolling episode statistics, extended when a rollout is handed over.
        generator: of the action sampling (None: torch's global one; with ``lag`` 1 the thread
            would then draw from it while the learner does, in an order that varies).
    """

    def __init__(self, agent: MemoryAgent, envs, shape: RolloutShape, lag: int, gamma: float,
                 aux: bool = False, seed: int = 0, stats: dict | None = None,
                 generator: torch.Generator | None = None):
        if lag not in (0, 1):
            raise ValueError(f"ppo.policy_lag: expected 0 or 1, got {lag!r}")
        self.learner, self.lag = agent, lag
        self.behaviour = copy.deepcopy(agent)
        self.behaviour.requires_grad_(False)
        self._own = new_stats()  # the thread's episodes, until their rollout is handed over
        self.stats = new_stats() if stats is None else stats
        # one thread does everything with the envs, resets included: in-process envs render
        # with a GL context that can be current in one thread only
        self._thread = ThreadPoolExecutor(1, thread_name_prefix="memnav-sampler")
        self.collector: Collector = self._thread.submit(
            Collector, self.behaviour, envs, gamma, aux=aux, seed=seed, generator=generator,
            stats=self._own).result()
        device = agent.device
        self._buffers = [RolloutBuffer(shape, device), RolloutBuffer(shape, device)]
        self._next = 0  # the buffer the next collection fills
        self._flight: Future | None = None
        self.sim_seconds = self.act_seconds = 0.0
        """Of the rollout last handed over: waiting for the envs, and the rest of collecting."""

    def _sync(self) -> None:
        """The behaviour agent takes the learner's weights (and train/eval mode)."""
        with torch.no_grad():
            for b, a in zip(self.behaviour.parameters(), self.learner.parameters()):
                b.copy_(a)
            for b, a in zip(self.behaviour.buffers(), self.learner.buffers()):
                b.copy_(a)
        self.behaviour.train(self.learner.training)

    def _collect(self, buf: RolloutBuffer) -> tuple[RolloutBuffer, float, float]:
        t0 = time.perf_counter()
        self.collector.collect(buf)
        return buf, self.collector.sim_seconds, time.perf_counter() - t0

    def _start(self) -> None:
        self._sync()
        buf, self._next = self._buffers[self._next], 1 - self._next
        self._flight = self._thread.submit(self._collect, buf)

    def _join(self) -> RolloutBuffer:
        flight, self._flight = self._flight, None
        try:
            buf, sim, total = flight.result()
        except BaseException:
            for q in self._own.values():  # a cut rollout's episodes are not counted
                q.clear()
            raise
        self.sim_seconds, self.act_seconds = sim, total - sim
        for k, q in self._own.items():
            self.stats[k].extend(q)
            q.clear()
        return buf

    def next(self) -> RolloutBuffer:
        """The rollout to learn from now. With ``lag`` 1 the following one is being collected
        when this returns: the caller must not read the buffer after its next call."""
        if self._flight is None:  # the first rollout (or lag 0): nothing is in flight
            self._start()
        buf = self._join()
        if self.lag:
            self._start()
        return buf

    def close(self, envs=()) -> None:
        """Waits for a rollout in flight (its outcome is dropped), closes ``envs`` (vector
        envs, e.g. the ones it steps) in its thread, where in-process envs' GL contexts are
        current, and ends the thread."""
        if self._flight is not None:
            self._flight.exception()
            self._flight = None
        for e in envs:
            self._thread.submit(e.close).result()
        self._thread.shutdown(wait=True)
