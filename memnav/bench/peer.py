"""A peer simulator timed in the same run as ours: Miniworld (Farama's pure-Python 3D room
simulator), ``MiniWorld-FourRooms-v0`` at the same image size, random actions, headless.

Miniworld renders through pyglet's own GL context, so it runs in a spawned process of its own
(no GL state shared with MuJoCo's); ``MiniworldPeer.rate(seconds)`` has it step for that long
and returns its frames/s, so rounds can alternate with ours. Miniworld is optional:
``pip install miniworld`` (or ``pip install -e ".[bench]"``).
"""

from __future__ import annotations

import importlib.util
import multiprocessing as mp
import time

INSTALL = 'pip install miniworld (or pip install -e ".[bench]")'


def available() -> bool:
    return importlib.util.find_spec("miniworld") is not None


def _serve(conn, width: int, height: int) -> None:
    import pyglet

    pyglet.options["headless"] = True  # EGL, no display
    import gymnasium as gym
    import miniworld  # noqa: F401  (registers the envs)

    env = gym.make("MiniWorld-FourRooms-v0", obs_width=width, obs_height=height)
    env.reset(seed=0)
    env.action_space.seed(0)
    conn.send("ready")
    while (seconds := conn.recv()) is not None:
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            _, _, term, trunc, _ = env.step(env.action_space.sample())
            n += 1
            if term or trunc:
                env.reset()
        conn.send(n / (time.perf_counter() - t0))
    env.close()


class MiniworldPeer:
    """Miniworld's FourRooms in a process of its own, stepped on request."""

    def __init__(self, width: int = 128, height: int = 128, timeout: float = 120.0):
        if not available():
            raise SystemExit(f"--peer miniworld needs Miniworld: {INSTALL}")
        ctx = mp.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, width, height), daemon=True)
        self._proc.start()
        self.timeout = timeout
        if not self._conn.poll(timeout) or self._conn.recv() != "ready":
            self.close()
            raise RuntimeError(f"Miniworld peer did not start within {timeout:.0f} s")

    def rate(self, seconds: float) -> float:
        """Frames/s (one observation per step) over ``seconds`` of random actions."""
        self._conn.send(seconds)
        if not self._conn.poll(seconds + self.timeout):
            raise RuntimeError("Miniworld peer stopped answering")
        return float(self._conn.recv())

    def close(self) -> None:
        if self._proc.is_alive():
            try:
                self._conn.send(None)
            except (BrokenPipeError, OSError):
                pass
            self._proc.join(timeout=10)
        if self._proc.is_alive():
            self._proc.kill()
