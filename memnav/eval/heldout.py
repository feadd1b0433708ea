"""The held-out check of the main job: a policy against the best blind walker on the same
test-split episodes, both with 95 % intervals.

The policy acts greedily on the first ``episodes`` episodes of the test split's stream (its
first houses, consecutive episodes, the bins round robin, seeded); the blind walkers
(``memnav.eval.blind``) are tuned on those very episodes, which flatters them. The policy
"navigates" when its success interval lies wholly above the best walker's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from memnav.envs.imagenav import ImageNavEnv
from memnav.envs.render import CameraConfig
from memnav.eval.agents import PolicyAgent
from memnav.eval.blind import blind_references
from memnav.eval.harness import eval_config, run_episodes
from memnav.eval.metrics import aggregate, as_json, wilson
from memnav.models.agent import MemoryAgent


def heldout_check(agent: MemoryAgent, scenes: int = 6, episodes_per_scene: int = 8,
                  difficulties: tuple[str, ...] = ("easy", "medium"), max_steps: int = 80,
                  seed: int = 0, split: str = "test", greedy: bool = True,
                  pictures: str | Path | None = None) -> dict:
    """Runs the check; returns the summary fields: ``heldout_success`` (and ``_ci``,
    ``heldout_spl``), ``heldout_reached`` (share of episodes that came within the success
    distance at some step), ``heldout_stopped`` (share ended by STOP, not by the step
    limit), ``blind_success`` (and ``_ci``, ``blind_walker``),
    ``heldout_episodes``, ``heldout_above_blind`` and the per-bin table
    (``heldout_results``). ``greedy=False`` samples the policy's actions (seeded): the
    stochastic policy itself, which does not get stuck in the loops a greedy one can.
    ``pictures``: a folder for ``trajectories.png`` (the top-down maps of the busiest house's
    best and worst episodes) and ``panoramas.png`` (the start panorama and the goal of the
    best and the worst episode); their paths go into ``heldout_pictures``."""
    c = agent.config
    cfg = eval_config(split, scenes, episodes_per_scene, tuple(difficulties),
                      CameraConfig(views=c.views, height=c.size, width=c.size),
                      max_steps=max_steps)
    n = scenes * episodes_per_scene
    env = ImageNavEnv(cfg)
    dist: list[float] = []  # on_step runs after each reset and each step
    starts: list[tuple[np.ndarray, np.ndarray]] = []  # each episode's first panorama, goal
    episode: list = [None]

    def on_step(env, obs, info, agent) -> None:
        dist.append(float(info["distance_to_goal"]))
        if pictures is not None and env.episode is not episode[0]:
            episode[0] = env.episode
            starts.append((np.array(obs["rgb"]), np.array(obs["goal"])))

    try:
        results = run_episodes(PolicyAgent(agent, greedy=greedy, seed=seed), env, n, seed=seed,
                               trajectories=pictures is not None, on_step=on_step)
    finally:
        env.close()
    ends = np.cumsum([r["episode_length"] + 1 for r in results])
    reached = [min(d) <= cfg.success_distance for d in np.split(np.array(dist), ends[:-1])]
    stopped = [r["stopped"] for r in results]
    wins = sum(bool(r["success"]) for r in results)
    policy = wilson(wins, len(results))
    blind = blind_references(cfg, n, seed=seed)[0]
    walker = wilson(int(round(blind["success"] * blind["episodes"])), blind["episodes"])
    drawn = {} if pictures is None else _pictures(results, starts, Path(pictures))
    return {**drawn, "heldout_success": policy.mean, "heldout_success_ci": [policy.low, policy.high],
            "heldout_spl": float(np.mean([r["spl"] for r in results])),
            "heldout_episode_length": float(np.mean([r["episode_length"] for r in results])),
            "heldout_episodes": len(results), "heldout_split": split,
            # where a policy fails: never near the goal, or there without stopping
            "heldout_reached": float(np.mean(reached)), "heldout_stopped": float(np.mean(stopped)),
            "heldout_difficulties": list(difficulties),
            "blind_success": walker.mean, "blind_success_ci": [walker.low, walker.high],
            "blind_walker": blind["walker"],
            "heldout_above_blind": bool(policy.low > walker.high),
            "heldout_results": as_json(aggregate(results))}


def _pictures(results: list[dict], starts: list, out: Path) -> dict:
    """The check's pictures (see ``heldout_check``); -> ``{"heldout_pictures": {...}}``."""
    import cv2

    from memnav.eval.pictures import best_and_worst, ranked

    out.mkdir(parents=True, exist_ok=True)
    # both pictures show the same two episodes, chosen over every house
    paths = {"trajectories": str(best_and_worst(results, out / "trajectories.png",
                                                every_scene=True))}
    rows = []
    for label, k in zip(("best", "worst"), ranked(results)):
        r, (rgb, goal) = results[k], starts[k]
        strip = np.concatenate([np.concatenate(list(rgb), 1), np.full((rgb.shape[1], 8, 3), 255,
                                np.uint8), np.concatenate(list(goal), 1)], 1)
        strip = cv2.resize(strip, None, fx=2, fy=2, interpolation=cv2.INTER_NEAREST)
        bar = np.full((28, strip.shape[1], 3), 255, np.uint8)
        cv2.putText(bar, f"{label}: {r['episode_id']} ({r['difficulty']}), SPL {r['spl']:.2f}; "
                    "start panorama | goal", (6, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1)
        rows += [bar, strip]
    image = np.concatenate(rows, 0)
    cv2.imwrite(str(out / "panoramas.png"), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    paths["panoramas"] = str(out / "panoramas.png")
    return {"heldout_pictures": paths}


def describe(check: dict) -> str:
    """One paragraph for the console."""
    lo, hi = check["heldout_success_ci"]
    blo, bhi = check["blind_success_ci"]
    verdict = ("above" if check["heldout_above_blind"] else "NOT wholly above")
    return (f"held-out check ({check['heldout_episodes']} {'/'.join(check['heldout_difficulties'])}"
            f" episodes of the {check['heldout_split']} split): policy success "
            f"{100 * check['heldout_success']:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}], SPL "
            f"{100 * check['heldout_spl']:.1f} %; best blind walker ({check['blind_walker']}) "
            f"{100 * check['blind_success']:.1f} % [{100 * blo:.1f}, {100 * bhi:.1f}]: the "
            f"policy's interval is {verdict} the blind walker's"
            + "".join(f"\n  {k}: {v}" for k, v in check.get("heldout_pictures", {}).items()))
