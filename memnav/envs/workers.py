"""Supervised env workers: a crashed or hung worker is named with its scene and episode.

``AsyncVectorEnv`` re-raises a worker's Python exception, but a worker that dies (segfault
in a GL driver, the OOM killer) surfaces as a bare ``EOFError``, and one that hangs blocks
the trainer forever. ``SupervisedVectorEnv`` waits at most ``step_timeout`` seconds per
call, turns all three into an ``EnvWorkerError`` naming the worker, its exit code and the
scene and episode it was running, and — while ``max_restarts`` allows — rebuilds the
workers instead: the in-flight episodes of *all* workers are then cut short (returned as
truncated, with no metrics, ``info["restarted"] = True``) and fresh episode streams start.
"""

from __future__ import annotations

import logging
import multiprocessing
import multiprocessing.connection
from typing import Any, Callable

import gymnasium as gym
import numpy as np
from gymnasium.vector.async_vector_env import AsyncState

from memnav import interrupt

log = logging.getLogger(__name__)


class EnvWorkerError(RuntimeError):
    """An env worker crashed, hung or raised; ``worker``, ``scene_id`` and ``episode_id``
    say where (``exitcode``: the process's, None while it is alive)."""

    def __init__(self, message: str, worker: int | None, scene_id: str | None,
                 episode_id: str | None, exitcode: int | None):
        super().__init__(message)
        self.worker, self.scene_id, self.episode_id, self.exitcode = (worker, scene_id,
                                                                      episode_id, exitcode)


def first_ready(groups: list["SupervisedVectorEnv"], pending: list[int],
                timeout: float) -> list[int]:
    """The ``pending`` groups (indices into ``groups``, each with a step in flight) whose
    every worker has answered, waiting up to ``timeout`` s for the first: groups of workers
    stepped on their own are served as they finish, not in turn. A worker that died counts
    as answered (its pipe reads EOF), so ``step_wait`` reports it. None answered in time:
    the first pending group, whose ``step_wait`` then names the hung worker."""
    dropped = [g for g in pending if None in groups[g].env.parent_pipes]
    if dropped:  # gymnasium drops the pipe of a worker that raised: step_wait says why
        return dropped
    multiprocessing.connection.wait([p for g in pending for p in groups[g].env.parent_pipes],
                                    timeout=timeout)
    ready = [g for g in pending if all(p.poll() for p in groups[g].env.parent_pipes)]
    return ready or pending[:1]


class SupervisedVectorEnv(gym.vector.VectorWrapper):
    """Wraps the ``AsyncVectorEnv`` that ``factory()`` builds.

    Args:
        factory: builds a fresh ``AsyncVectorEnv`` (called again on a restart).
        step_timeout: seconds a reset/step may take before the workers count as hung
            (a scene switch builds a house: allow for it).
        max_restarts: rebuilds allowed over this wrapper's life; 0 reports the first crash.
        first_worker: the index errors give the first env (one group of several: its offset).
    """

    def __init__(self, factory: Callable[[], gym.vector.AsyncVectorEnv],
                 step_timeout: float = 300.0, max_restarts: int = 0, first_worker: int = 0):
        super().__init__(factory())
        self.factory, self.step_timeout, self.max_restarts = factory, step_timeout, max_restarts
        self.first_worker = first_worker
        self.restarts = 0
        self._seed = 0
        self._broken = False
        self._pending: EnvWorkerError | None = None  # a failure while sending a step
        self.current: list[tuple[str | None, str | None]] = [(None, None)] * self.num_envs
        """(scene_id, episode_id) each worker is running, from the latest infos."""

    # ------------------------------------------------------------------ calls

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self._seed = 0 if seed is None else seed
        obs, info = self._call("reset", seed=seed, options=options)
        self._track(info)
        return obs, info

    def step(self, actions):
        self.step_async(actions)
        return self.step_wait()

    def step_async(self, actions) -> None:
        """Sends ``actions`` and returns at once: this process can work (act for another
        group of envs) while these render; ``step_wait`` collects the result."""
        try:
            self._send("step", actions)
        except EnvWorkerError as err:
            self._pending = err
        else:
            self._pending = None

    def step_wait(self):
        """The result of the last ``step_async`` (a restart's, if a worker failed)."""
        try:
            if self._pending is not None:
                raise self._pending
            out = self._receive("step")
        except EnvWorkerError as err:
            interrupt.check()  # stopping on a signal (the workers may have had it too)
            if self.restarts >= self.max_restarts:
                raise
            return self._restart(err)
        finally:
            self._pending = None
        self._track(out[-1])
        return out

    def _call(self, name: str, *args, **kwargs):
        self._send(name, *args, **kwargs)
        return self._receive(name)

    def _send(self, name: str, *args, **kwargs) -> None:
        self._guard(name, lambda: getattr(self.env, f"{name}_async")(*args, **kwargs))

    def _receive(self, name: str):
        return self._guard(name, lambda: getattr(self.env, f"{name}_wait")(
            timeout=self.step_timeout))

    def _guard(self, name: str, fn):
        env: gym.vector.AsyncVectorEnv = self.env
        try:
            return fn()
        except (EOFError, BrokenPipeError, ConnectionError, multiprocessing.TimeoutError) as e:
            cause = e
        except Exception as e:  # a worker's own exception, re-raised by gymnasium
            if not any(p is None for p in env.parent_pipes):
                raise  # not from a worker (bad actions, closed env): nothing to add
            cause = e
        # the pending call will never complete: close() must terminate, not wait on it
        env._state = AsyncState.DEFAULT
        self._broken = True
        raise self._error(name, cause) from cause

    def close(self, **kwargs) -> None:
        if not self._broken and self.env._state != AsyncState.DEFAULT:
            try:  # a step in flight (another group failed first): collect it, quietly
                self.env.step_wait(timeout=self.step_timeout)
            except Exception:
                self._broken = True
        if self._broken:
            kwargs["terminate"] = True  # some workers are dead or stuck: do not wait on them
        self.env.close(**kwargs)

    # ------------------------------------------------------------------ diagnosis

    def _track(self, info: dict[str, Any]) -> None:
        scenes, episodes = info.get("scene_id"), info.get("episode_id")
        if scenes is None or episodes is None:
            return
        self.current = [(str(s), str(e)) for s, e in zip(scenes, episodes)]

    def _failed_worker(self) -> int | None:
        env: gym.vector.AsyncVectorEnv = self.env
        for i, pipe in enumerate(env.parent_pipes):
            if pipe is None:
                return i
        # a dying worker's pipe closes before the kernel reaps it (a core dump can take a
        # while): wait for a sentinel, then join that process so its exit code is known
        sentinels = {p.sentinel: i for i, p in enumerate(env.processes)}
        ready = multiprocessing.connection.wait(list(sentinels), timeout=5.0)
        if not ready:
            return None
        i = sentinels[ready[0]]
        env.processes[i].join(timeout=5.0)
        return i

    def _error(self, call: str, cause: BaseException) -> EnvWorkerError:
        env: gym.vector.AsyncVectorEnv = self.env
        i = self._failed_worker()
        if isinstance(cause, multiprocessing.TimeoutError) and i is None:
            where = "; ".join(f"worker {k}: scene {s}, episode {e}"
                              for k, (s, e) in enumerate(self.current))
            return EnvWorkerError(f"env workers hung: {call} took over {self.step_timeout:g} s "
                                  f"({where})", None, None, None, None)
        if i is None:
            return EnvWorkerError(f"env {call} failed: {cause!r}", None, None, None, None)
        if call == "reset":  # the worker died starting an episode: the ids are not known yet
            scene = episode = None
        else:
            scene, episode = self.current[i]
        raised = env.parent_pipes[i] is None  # gymnasium drops the pipe of a worker that raised
        code = env.processes[i].exitcode
        how = (f"raised {type(cause).__name__}: {cause}" if raised else
               f"exited with code {code}" if code is not None else f"failed: {cause!r}")
        w = self.first_worker + i
        return EnvWorkerError(f"env worker {w} {how} during {call} in scene {scene}, episode "
                              f"{episode}", w, scene, episode, code)

    # ------------------------------------------------------------------ restart

    def _restart(self, err: EnvWorkerError):
        self.restarts += 1
        log.warning("%s; restarting the env workers (%d of %d); in-flight episodes are dropped",
                    err, self.restarts, self.max_restarts)
        self.env.close(terminate=True)
        self.env, self._broken = self.factory(), False
        obs, info = self.reset(seed=self._seed + 7919 * self.restarts)  # a fresh stream
        n = self.num_envs
        info = dict(info, restarted=np.ones(n, bool), _restarted=np.ones(n, bool))
        return obs, np.zeros(n), np.zeros(n, bool), np.ones(n, bool), info
