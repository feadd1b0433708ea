"""How episodes fail, per difficulty: STOP away from the goal, or the step limit.

From ``episodes.json`` rows (``memnav.eval.harness.run_episode``). A failure is either
*stopped short* (the agent chose STOP beyond the success distance) or ran to the *step
limit*. *Passed near* counts the failures whose trajectory came within ``near`` metres of
the goal in a straight line: the straight line is never longer than the geodesic, so this
bounds from above how often the agent was there and did not stop. A policy that stops
short after about as many steps as its successes take is stopping by the clock, not by
what it sees. With a near-goal detector (``stop_scores``), two more columns say what it
gave at the stop poses: a policy that stops short where the detector is as sure as at its
successes is limited by what the detector can tell apart.
"""

from __future__ import annotations

import numpy as np

from memnav.envs.episodes import DIFFICULTIES

COLUMNS = ("episodes", "success", "stopped short", "step limit", "passed near",
           "steps before stopping short", "metres left at stopping short")
STOP_SCORE_COLUMNS = ("p(near) at short stops", "p(near) at successful stops")
"""With stop scores: the near-goal detector's median probability at those stop poses."""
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


def failure_modes(episodes: list[dict], near: float = 1.0,
                  stop_scores: list[float] | None = None) -> dict[str, dict[str, float]]:
    """Per bin (and ``overall``): the episode count; the fractions of all its episodes that
    succeeded, stopped short and hit the step limit (they sum to 1); the fraction of its
    failures that passed within ``near`` m; and the medians, over stopped-short episodes,
    of their length and of the geodesic distance left (nan where there are none). With
    ``stop_scores`` (per episode, the detector's probability at its STOP pose,
    ``memnav.eval.stop_rule.stop_scores``), also their medians over the short stops and over
    the successes (``STOP_SCORE_COLUMNS``)."""
    if stop_scores is not None and len(stop_scores) != len(episodes):
        raise ValueError(f"{len(stop_scores)} stop scores for {len(episodes)} episodes")
    score = {id(e): s for e, s in zip(episodes, stop_scores or ())}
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
            "steps before stopping short": _median([e["episode_length"] for e in short]),
            "metres left at stopping short": _median([e["distance_to_goal"] for e in short]),
        }
        if stop_scores is not None:
            succeeded = [e for e in rows if e["success"]]
            for column, kind in zip(STOP_SCORE_COLUMNS, (short, succeeded)):
                out[group][column] = _median([score[id(e)] for e in kind])
    return out


def _median(values: list[float]) -> float:
    return float(np.median(values)) if values else float("nan")


def failures_markdown(methods: dict[str, dict[str, dict[str, float]]]) -> str:
    """One row per method and bin; fractions in percent (the stop-score columns where every
    method has them)."""
    columns = COLUMNS + tuple(c for c in STOP_SCORE_COLUMNS
                              if all(c in row for t in methods.values() for row in t.values()))
    lines = ["| method | bin | " + " | ".join(columns) + " |",
             "| --- | --- |" + " --- |" * len(columns)]
    for name, table in methods.items():
        for group, row in table.items():
            cells = [_cell(c, row[c]) for c in columns]
            lines.append(f"| {name} | {group} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _cell(column: str, v: float) -> str:
    if column == "episodes":
        return str(int(v))
    if np.isnan(v):
        return "–"
    if column in STOP_SCORE_COLUMNS:
        return f"{v:.2f}"
    return f"{100 * v:.1f} %" if column in PERCENT else f"{v:.1f}"
