"""Blind walkers tuned on the very episodes a policy is scored on: the bar for "it learned".

A policy that beats uniform random actions may only have learned action *frequencies* —
walk forward more, stop after a while — which need no vision. This grid searches those
frequencies (random walkers over STOP and MOVE_FORWARD probabilities; forward-only walkers
over the number of steps before STOP) on the same episodes, and reports the best. Choosing
the best on the evaluation episodes themselves flatters the blind walkers: a policy above
that level uses what it sees.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from memnav.envs.imagenav import ImageNavConfig, ImageNavEnv
from memnav.eval.agents import ForwardAgent, RandomAgent
from memnav.eval.harness import run_episodes


@dataclass(frozen=True)
class BlindGrid:
    """The walkers tried."""

    stop_probs: tuple[float, ...] = (0.01, 0.02, 0.03, 0.05, 0.08, 0.12, 0.25)
    """STOP probabilities of the random walkers."""
    forward_probs: tuple[float | None, ...] = (None, 0.5, 0.7, 0.85)
    """MOVE_FORWARD probabilities (None: the same share as each turn)."""
    forward_steps: tuple[int, ...] = (2, 4, 6, 8, 10, 12, 16)
    """Steps before STOP of the forward-only walkers."""


def blind_references(config: ImageNavConfig, num_episodes: int, grid: BlindGrid = BlindGrid(),
                     seed: int = 0) -> list[dict]:
    """Success/SPL of every walker of ``grid`` on the first ``num_episodes`` episodes of
    ``config``'s stream (restarted with ``seed``), best success first. Rows: ``walker``,
    ``success``, ``spl``, ``episode_length``, ``episodes``."""
    return [row for _, row in _scored(config, num_episodes, grid, seed)]


def best_walker(config: ImageNavConfig, num_episodes: int, grid: BlindGrid = BlindGrid(),
                seed: int = 0) -> tuple[RandomAgent | ForwardAgent, dict]:
    """The best walker of ``blind_references``, built afresh (its random draws start over, so
    run on the same stream it scores its row again), and its row."""
    make, row = _scored(config, num_episodes, grid, seed)[0]
    return make(), row


def _scored(config: ImageNavConfig, num_episodes: int, grid: BlindGrid, seed: int
            ) -> list[tuple]:
    from dataclasses import replace

    # the walkers never look; every house stays built: each walker replays the same stream
    env = ImageNavEnv(replace(config, render_observations=False,
                              scene_cache=max(config.scene_cache, len(config.scenes))))
    makers = [lambda s=s, f=f: RandomAgent(seed, stop_prob=s, forward_prob=f)
              for s in grid.stop_probs for f in grid.forward_probs
              if f is None or s + f <= 1]
    makers += [lambda k=k: ForwardAgent(k) for k in grid.forward_steps]
    rows = []
    try:
        for make in makers:
            agent = make()
            res = run_episodes(agent, env, num_episodes, seed=seed, trajectories=False)
            rows.append((make, {"walker": walker_name(agent), "episodes": len(res),
                                 **{k: float(np.mean([r[k] for r in res]))
                                    for k in ("success", "spl", "episode_length")}}))
    finally:
        env.close()
    return sorted(rows, key=lambda r: (-r[1]["success"], -r[1]["spl"]))


def walker_name(agent: RandomAgent | ForwardAgent) -> str:
    """The label of a walker in ``blind_references``' rows."""
    if isinstance(agent, ForwardAgent):
        return f"forward x{agent.stop_after}, then STOP"
    stop, fwd = agent.p[0], agent.p[1]
    return f"random, STOP {stop:.2f}, forward {fwd:.2f}"
