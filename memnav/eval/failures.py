"""How episodes fail, per difficulty: STOP away from the goal, or the step limit.

From ``episodes.json`` rows (``memnav.eval.harness.run_episode``). A failure is either
*stopped short* (the agent chose STOP beyond the success distance) or ran to the *step
limit*. *Passed near* counts the failures whose trajectory came within ``near`` metres of
the goal in a straight line: the straight line is never longer than the geodesic, so this
bounds from above how often the agent was there and did not stop. A policy that stops
short after about as many steps as its successes take is stopping by the clock, not by
what it sees.
"""

from __future__ import annotations

import numpy as np

from memnav.envs.episodes import DIFFICULTIES

COLUMNS = ("episodes", "success", "stopped short", "step limit", "passed near",
           "steps before stopping short", "metres left at stopping short")
PERCENT = frozenset(("success", "stopped short", "step limit", "passed near"))
"""The columns that are fractions (written in percent)."""


def closest_approach(episode: dict) -> float:
    """The smallest straight-line distance (m) between the trajectory and the goal; without a
    trajectory, the one ``python -m memnav.eval pool`` stored as ``closest_approach``."""
    if "trajectory" not in episode:
        if "closest_approach" not in episode:
            raise ValueError(f"episode {episode.get('episode_id')}: neither a trajectory nor "
                             "a closest_approach to tell how near it passed")
        return float(episode["closest_approach"])
    path = np.asarray([p[:2] for p in episode["trajectory"]], dtype=float)
    return float(np.linalg.norm(path - np.asarray(episode["goal"][:2]), axis=1).min())


def failure_modes(episodes: list[dict], near: float = 1.0) -> dict[str, dict[str, float]]:
    """Per bin (and ``overall``): the episode count; the fractions of all its episodes that
    succeeded, stopped short and hit the step limit (they sum to 1); the fraction of its
    failures that passed within ``near`` m; and the medians, over stopped-short episodes,
    of their length and of the geodesic distance left (nan where there are none)."""
    out = {}
    groups = {d: [e for e in episodes if e["difficulty"] == d] for d in DIFFICULTIES}
    groups = {d: rows for d, rows in groups.items() if rows} | {"overall": list(episodes)}
    for group, rows in groups.items():
        short = [e for e in rows if e["stopped"] and not e["success"]]
        failed = [e for e in rows if not e["success"]]
        n = len(rows)
        out[group] = {
            "episodes": n,
            "success": sum(e["success"] for e in rows) / n,
            "stopped short": len(short) / n,
            "step limit": sum(not e["stopped"] and not e["success"] for e in rows) / n,
            "passed near": (sum(closest_approach(e) <= near for e in failed) / len(failed)
                            if failed else float("nan")),
            "steps before stopping short": (float(np.median([e["episode_length"] for e in short]))
                                            if short else float("nan")),
            "metres left at stopping short": (float(np.median([e["distance_to_goal"]
                                                               for e in short]))
                                              if short else float("nan")),
        }
    return out


def failures_markdown(methods: dict[str, dict[str, dict[str, float]]]) -> str:
    """One row per method and bin; fractions in percent."""
    lines = ["| method | bin | " + " | ".join(COLUMNS) + " |",
             "| --- | --- |" + " --- |" * len(COLUMNS)]
    for name, table in methods.items():
        for group, row in table.items():
            cells = [_cell(c, row[c]) for c in COLUMNS]
            lines.append(f"| {name} | {group} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _cell(column: str, v: float) -> str:
    if column == "episodes":
        return str(int(v))
    if np.isnan(v):
        return "–"
    return f"{100 * v:.1f} %" if column in PERCENT else f"{v:.1f}"
