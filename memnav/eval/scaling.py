"""A data-scaling curve: success (95 % Wilson intervals) against the training data's size, per
difficulty bin and for hard + extra, from one episodes file per size (``python -m memnav.eval
scaling --episodes 1200=A.json 4800=B.json ... --out curve.png``)."""

from __future__ import annotations

import json
from pathlib import Path

from memnav.eval.metrics import Estimate, aggregate, wilson

GROUPS = ("overall", "easy", "medium", "hard", "extra", "hard + extra")


def scaling_points(runs: dict[float, list[dict]]) -> dict[float, dict[str, Estimate]]:
    """``{size: {group: success}}``: each size's episodes scored per bin, overall and on
    hard + extra pooled (groups with no episode are left out)."""
    out = {}
    for size, episodes in sorted(runs.items()):
        table = aggregate(episodes)
        row = {g: table[g]["success"] for g in GROUPS if g in table}
        far = [e for e in episodes if e["difficulty"] in ("hard", "extra")]
        if far:
            row["hard + extra"] = wilson(sum(bool(e["success"]) for e in far), len(far))
        out[size] = row
    return out


def markdown(points: dict[float, dict[str, Estimate]], x_label: str) -> str:
    groups = [g for g in GROUPS if any(g in row for row in points.values())]
    lines = [f"| {x_label} | " + " | ".join(groups) + " |",
             "| ---: |" + " --- |" * len(groups)]
    for size, row in points.items():
        cells = [f"{row[g].mean:.3f} [{row[g].low:.3f}, {row[g].high:.3f}]" if g in row else ""
                 for g in groups]
        lines.append(f"| {size:g} (n={row['overall'].n}) | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot(points: dict[float, dict[str, Estimate]], out: str | Path, x_label: str,
         title: str = "") -> Path:
    """Success against size (log axis), one line per group with its interval as a band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    xs = list(points)
    for g in GROUPS:
        have = [x for x in xs if g in points[x]]
        if not have:
            continue
        est = [points[x][g] for x in have]
        width = 2.5 if g in ("overall", "hard + extra") else 1.2
        line, = ax.plot(have, [e.mean for e in est], marker="o", lw=width, label=g)
        ax.fill_between(have, [e.low for e in est], [e.high for e in est],
                        color=line.get_color(), alpha=0.12)
    ax.set_xscale("log")
    ax.set_xticks(xs, [f"{x:,.0f}" for x in xs])
    ax.minorticks_off()
    ax.set_ylim(0, 1)
    ax.set_xlabel(x_label)
    ax.set_ylabel("success (95 % interval)")
    ax.set_title(title or "success against training data")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def as_json(points: dict[float, dict[str, Estimate]]) -> dict:
    return {f"{size:g}": {g: e.as_dict() for g, e in row.items()}
            for size, row in points.items()}


def write_json(points: dict[float, dict[str, Estimate]], path: str | Path) -> None:
    Path(path).write_text(json.dumps(as_json(points), indent=1) + "\n")
