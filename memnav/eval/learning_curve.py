"""Val success against env steps through imitation and fine-tuning, from the runs' summaries.

The imitation stage scores its first ``imitation.val_episodes`` val episodes after each
DAgger round (``imitation_curve`` of its ``summary.json``; its env steps are the expert's
and the DAgger rounds' frames so far); PPO scores the val episodes every
``trainer.val_check_interval`` updates with ``evaluation.during_fit`` (``val_curve``; its env
steps follow the imitation's). The stages of one run are drawn as one line, each stage's
steps after the previous stage's last; their evaluation options must name the same episodes.
"""

from __future__ import annotations

import json
from pathlib import Path

import yaml

# the evaluation options that pick the val episodes (and how they end)
EPISODE_FIELDS = ("scenes", "episodes_per_scene", "difficulties", "seed", "max_steps",
                  "source", "allow_sliding")


def run_summary(path: str | Path) -> Path:
    """The ``summary.json`` of a run: the file, a run directory, or a recipe stage's directory
    (the attempt its manifest names as finished; without a manifest, its last attempt)."""
    from memnav.recipes.manifest import read_manifest

    p = Path(path)
    if p.is_file():
        return p
    if (p / "summary.json").is_file():
        return p / "summary.json"
    run = (read_manifest(p) or {}).get("run")
    if run and (p / Path(run).name / "summary.json").is_file():  # by name: the stage may move
        return p / Path(run).name / "summary.json"
    attempts = sorted(p.glob("attempt*/summary.json"), key=lambda q: int(q.parent.name[7:]))
    if not attempts:
        raise SystemExit(f"{p}: no summary.json (a finished run's directory, or a recipe "
                         "stage's)")
    return attempts[-1]


def _evaluation(summary: Path) -> dict:
    """The run's evaluation options (``config.yaml`` beside its summary)."""
    cfg = summary.parent / "config.yaml"
    try:
        data = yaml.safe_load(cfg.read_text())
    except OSError as e:
        raise SystemExit(f"{cfg}: cannot read the run's config ({e})")
    ev = ((data.get("model") or {}).get("init_args") or {}).get("evaluation") or {}
    return {k: ev.get(k) for k in EPISODE_FIELDS}


def stage_points(path: str | Path) -> tuple[str, list[tuple[float, float]], dict]:
    """(stage name, [(env steps within the stage, val success)], evaluation options) of one
    run: imitation's per-round points or PPO's points inside fit."""
    summary = run_summary(path)
    data = json.loads(summary.read_text())
    if data.get("val_curve"):
        pts = [(float(p["env_steps"]), float(p["val_success"])) for p in data["val_curve"]]
        return "fine-tuning", pts, _evaluation(summary)
    rounds = [p for p in data.get("imitation_curve") or [] if p.get("val_success") is not None]
    if rounds:
        return ("imitation", [(float(p["frames"]), float(p["val_success"])) for p in rounds],
                _evaluation(summary))
    raise SystemExit(f"{summary}: no val points (imitation.val_episodes > 0 for a clone, "
                     "evaluation.during_fit with trainer.val_check_interval for PPO)")


def stitch(paths: list) -> list[tuple[str, list[tuple[float, float]]]]:
    """The stages of one run in order, each stage's env steps after the previous stage's
    last point; refused where two stages score different val episodes."""
    out, offset, first = [], 0.0, None
    for path in paths:
        name, pts, ev = stage_points(path)
        if first is None:
            first = (path, ev)
        else:
            diff = [k for k in EPISODE_FIELDS if ev[k] != first[1][k]]
            if diff:
                k = diff[0]
                raise SystemExit(f"{path}: evaluation.{k} is {ev[k]!r}, {first[0]} has "
                                 f"{first[1][k]!r}: the stages score different val episodes")
        out.append((name, [(offset + s, v) for s, v in pts]))
        offset = out[-1][1][-1][0]
    return out


def plot_learning_curves(runs: dict[str, list], out: str | Path,
                         title: str = "success on val houses") -> Path:
    """One line per run (``{label: [stage paths in order]}``): imitation rounds as circles,
    fine-tuning points as squares; the points also to ``out`` with ``.json``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    kept = {}
    marker = {"imitation": "o", "fine-tuning": "s"}
    for k, (label, paths) in enumerate(runs.items()):
        stages = stitch(list(paths))
        xs = [x for _, pts in stages for x, _ in pts]
        ys = [y for _, pts in stages for _, y in pts]
        ax.plot(xs, ys, color=f"C{k}", label=label)
        for name, pts in stages:
            ax.scatter([x for x, _ in pts], [y for _, y in pts], color=f"C{k}", s=22,
                       marker=marker[name], zorder=3)
        kept[label] = [{"stage": name, "points": pts} for name, pts in stages]
    ax.set(xlabel="env steps (expert and DAgger frames, then PPO)", ylabel="val success",
           ylim=(0, 1), title=title)
    ax.legend(loc="upper left", fontsize=7, title="o imitation rounds, s fine-tuning",
              title_fontsize=7)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    out.with_suffix(".json").write_text(json.dumps(kept, indent=1))
    return out
