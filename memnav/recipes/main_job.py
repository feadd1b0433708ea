"""The main job: ``python -m memnav.lit fit`` with no arguments runs recipe ``main``
(``configs/recipes/main.yaml``) here, reusing its finished stages, and ends with the
held-out check: ``summary.json`` in the run record holds the check's figures
(``heldout_success``, ``heldout_success_ci``, ``blind_success``, ``blind_success_ci``,
``heldout_episodes``, ...) and where every stage's outputs are.
"""

from __future__ import annotations

import json
from pathlib import Path

from memnav.atomic import write_json_atomic
from memnav.recipes.backends import run_local
from memnav.recipes.manifest import read_manifest
from memnav.recipes.plan import resolve

MAIN_RECIPE = "main"
MAIN_OUT = "runs/recipes"


def main_job(recipe: str | Path = MAIN_RECIPE, out: str | Path = MAIN_OUT, seed: int = 0,
             echo: bool = True) -> dict:
    """Runs the main job's recipe; returns (and writes) its summary."""
    from memnav.eval.heldout import describe

    plan = resolve(recipe, seed, out)
    statuses = run_local(plan, echo=echo)
    summary: dict = {"recipe": plan.recipe.name, "seed": seed, "stages": {}}
    lines = []
    for stage in plan.stages:
        m = read_manifest(stage.dir)
        outputs = {k: v["path"] for k, v in m["outputs"].items()}
        summary["stages"][stage.name] = {"status": statuses[stage.name], "dir": str(stage.dir),
                                         "key": stage.key, **outputs}
        run = m.get("run")
        logs = f"; logs {Path(run) / 'metrics.csv'}" if run else ""
        lines.append(f"{stage.name} ({statuses[stage.name]}): {stage.dir}{logs}")
        if stage.kind == "check":
            summary.update(json.loads(Path(outputs["check"]).read_text()))
    path = plan.run_dir / "summary.json"
    write_json_atomic(path, summary)
    print("\n" + "\n".join(lines))
    if "heldout_success" in summary:
        print(describe(summary))
    print(f"  summary: {path}")
    return summary
