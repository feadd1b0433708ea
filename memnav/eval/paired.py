"""Two methods on the same episodes, compared episode by episode.

Pooled success rates hide that both methods ran the very same episodes. Pairing them takes the
episodes' own difficulty out of the comparison: only the *discordant* episodes (one method
succeeds, the other fails) carry evidence, and McNemar's exact test asks whether they split
more unevenly than a fair coin would. Runs come per training seed (``memnav.eval paired``:
``METHOD@SEED=PATH``, a seed's test shards pooled); seed ``k`` of one method is paired with
seed ``k`` of the other (the recipes, ``configs/recipes/``, give both the same stage 1
and bearing network). The row over all seeds sums the seeds' counts; its test treats
the seeds' repeats of one episode as independent pairs.
"""

from __future__ import annotations

from scipy.stats import binomtest

from memnav.envs.episodes import DIFFICULTIES

GROUPS = {**{d: (d,) for d in DIFFICULTIES}, "hard + extra": ("hard", "extra"),
          "easy + medium + hard": ("easy", "medium", "hard"), "overall": DIFFICULTIES}
"""The bins of a comparison: each difficulty, the memory question's hard + extra, the issue's
easy + medium + hard, all."""

COLUMNS = ("episodes", "A success", "B success", "A only", "B only", "p")


def mcnemar_p(a_only: int, b_only: int) -> float:
    """McNemar's exact two-sided p-value: the probability, were both methods equally good,
    of discordant pairs splitting at least this unevenly (a binomial test at 1/2; 1.0 without
    discordant pairs)."""
    n = a_only + b_only
    return 1.0 if n == 0 else float(binomtest(a_only, n, 0.5).pvalue)


def pair_episodes(a: list[dict], b: list[dict]) -> list[tuple[dict, dict]]:
    """``a``'s and ``b``'s rows of the same episodes (by ``episode_id``), in ``a``'s order.
    Both must hold exactly the same episodes, each once: else a ``ValueError`` naming some."""
    def by_id(rows: list[dict], which: str) -> dict[str, dict]:
        out: dict[str, dict] = {}
        for r in rows:
            if r["episode_id"] in out:
                raise ValueError(f"{which}: episode {r['episode_id']} appears twice")
            out[r["episode_id"]] = r
        return out

    ia, ib = by_id(a, "A"), by_id(b, "B")
    for x, y, name in ((ia, ib, "B"), (ib, ia, "A")):
        missing = [k for k in x if k not in y]
        if missing:
            raise ValueError(f"{name} lacks {len(missing)} of the other's episodes, e.g. "
                             f"{', '.join(missing[:3])}: pair runs of the same test episodes")
    return [(ra, ib[k]) for k, ra in ia.items()]


def paired_counts(pairs: list[tuple[dict, dict]]) -> dict[str, dict[str, float]]:
    """Per group of ``GROUPS`` present: the episode count, each method's successes, the
    episodes only A / only B succeeded on, and ``mcnemar_p`` of those two."""
    out = {}
    every = {ra["difficulty"] for ra, _ in pairs}
    for group, bins in GROUPS.items():
        rows = [(ra, rb) for ra, rb in pairs if ra["difficulty"] in bins]
        present = {ra["difficulty"] for ra, _ in rows}
        if not rows or (len(bins) > 1 and len(present) < 2):
            continue  # a union of bins with only one of them present would repeat that bin
        if group != "overall" and len(bins) > 1 and present == every:
            continue  # it would repeat "overall" under the name of bins that are absent
        a_only = sum(bool(ra["success"]) and not rb["success"] for ra, rb in rows)
        b_only = sum(bool(rb["success"]) and not ra["success"] for ra, rb in rows)
        out[group] = {"episodes": len(rows),
                      "A success": sum(bool(ra["success"]) for ra, _ in rows),
                      "B success": sum(bool(rb["success"]) for _, rb in rows),
                      "A only": a_only, "B only": b_only, "p": mcnemar_p(a_only, b_only)}
    return out


def compare(a_runs: dict[str, list[dict]], b_runs: dict[str, list[dict]]
            ) -> dict[str, dict[str, dict[str, float]]]:
    """Per seed (the keys both share, each must be in both) and ``"all seeds"`` (the seeds'
    counts summed, p recomputed): ``paired_counts``."""
    if set(a_runs) != set(b_runs):
        raise ValueError(f"seeds differ: A has {sorted(a_runs)}, B has {sorted(b_runs)}")
    out = {seed: paired_counts(pair_episodes(a_runs[seed], b_runs[seed]))
           for seed in sorted(a_runs)}
    total: dict[str, dict[str, float]] = {}
    for counts in out.values():
        for group, row in counts.items():
            t = total.setdefault(group, {k: 0 for k in COLUMNS[:-1]})
            for k in COLUMNS[:-1]:
                t[k] += row[k]
    for row in total.values():
        row["p"] = mcnemar_p(row["A only"], row["B only"])
    if len(out) > 1:
        out["all seeds"] = total
    return out


def paired_markdown(result: dict[str, dict[str, dict[str, float]]], a: str, b: str) -> str:
    """One row per seed and group: the counts, both success rates in percent, McNemar's p."""
    lines = [f"A = {a}, B = {b}.", "",
             "| seed | bin | episodes | A success | B success | A only | B only | p |",
             "|---|---|---|---|---|---|---|---|"]
    for seed, counts in result.items():
        for group, r in counts.items():
            n = r["episodes"]
            lines.append(f"| {seed} | {group} | {n} | {100 * r['A success'] / n:.1f} % | "
                         f"{100 * r['B success'] / n:.1f} % | {r['A only']} | {r['B only']} | "
                         f"{r['p']:.3f} |")
    lines += ["", "A only / B only: the episodes one method succeeded on and the other did not "
              "(the same episode, the same seed). p: McNemar's exact two-sided test on them."]
    return "\n".join(lines) + "\n"
