"""Where a plan's stages run: here, in order (``local``), or as SLURM jobs with dependencies
through submitit (``slurm``). Both run each stage as ``python -m memnav.recipes exec``, so a
stage does the same thing wherever it runs; a finished stage is never submitted again.
"""

from __future__ import annotations

import json
import shlex
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from memnav.recipes.compose import get_dotted
from memnav.recipes.plan import Plan, PlannedStage
from memnav.recipes.stages import execute


def exec_command(plan: Plan, stage: PlannedStage) -> list[str]:
    """The command that runs ``stage`` of ``plan`` (re-resolved there; the key must match)."""
    given = [a for k, v in plan.given.items() for a in ("--var", f"{k}={json.dumps(v)}")]
    return [sys.executable, "-m", "memnav.recipes", "exec", str(plan.recipe.path), "--seed",
            str(plan.seed), "--out", str(plan.out), *given, "--stage", stage.name,
            "--key", stage.key]


def run_local(plan: Plan, echo: bool = True) -> dict[str, str]:
    """Every stage in order, here; -> stage name: cached / ran / resumed."""
    plan.write()
    return {s.name: execute(plan, s, echo) for s in plan.stages}


@dataclass
class SlurmOptions:
    """What the cluster needs beyond the plan (nodes and devices come from each fit's
    ``trainer.num_nodes`` and ``trainer.devices``: the config that runs is the one asked for)."""

    partition: str | None = None
    """SLURM partition (None: the cluster's default)."""
    timeout_min: int = 72 * 60
    """Wall-time limit of each job."""
    cpus_per_task: int = 8
    extra: dict[str, Any] = field(default_factory=dict)
    """More submitit parameters (``slurm_account``, ``slurm_qos``, ...)."""


def _resources(plan: Plan, stage: PlannedStage, opts: SlurmOptions) -> dict[str, Any]:
    """One task per device (Lightning's SLURM launch); tests and baselines: one node, one
    device (their shards are processes), on a GPU where the tested fit used one."""
    fit = stage if stage.kind == "fit" else plan.stage(stage.inputs["ckpt_path"][0]) \
        if "ckpt_path" in stage.inputs else None
    config = fit.spec["config"] if fit is not None else {}
    on_gpu = [get_dotted(s.spec["config"], "trainer.accelerator", "cpu") in ("gpu", "cuda")
              for s in ([fit] if fit is not None else plan.stages) if s.kind == "fit"]
    gpu = any(on_gpu)  # baselines: where the recipe's fits are (EGL renders on the GPU)
    nodes, devices = 1, 1
    if stage.kind == "fit":
        nodes = int(get_dotted(config, "trainer.num_nodes", 1) or 1)
        devices = get_dotted(config, "trainer.devices", 1)
        if not (isinstance(devices, int) and devices > 0):
            raise ValueError(f"stage {stage.name}: trainer.devices {devices!r}: give SLURM a "
                             "number of devices per node (e.g. --var gpus=8)")
    return {"slurm_partition": opts.partition, "timeout_min": opts.timeout_min, "nodes": nodes,
            "tasks_per_node": devices, "cpus_per_task": opts.cpus_per_task,
            **({"gpus_per_node": devices} if gpu else {}), **opts.extra}


def submit_slurm(plan: Plan, opts: SlurmOptions, executor_factory=None) -> dict[str, str]:
    """Submits every stage not done as one job, after the jobs of the stages it needs
    (``afterok``); -> stage name: job id (or ``cached``). ``executor_factory(folder)`` makes
    the submitit executor (default ``submitit.AutoExecutor(folder, cluster="slurm")``)."""
    import submitit

    plan.write()
    folder = plan.run_dir / "slurm"
    if executor_factory is None:
        def executor_factory(f):
            return submitit.AutoExecutor(folder=f, cluster="slurm")
    jobs: dict[str, str] = {}
    for stage in plan.stages:
        if stage.status() == "done":
            jobs[stage.name] = "cached"
            continue
        after = [jobs[n] for n in stage.needs if jobs.get(n, "cached") != "cached"]
        ex = executor_factory(folder)
        params = {k: v for k, v in _resources(plan, stage, opts).items() if v is not None}
        ex.update_parameters(name=f"memnav-{plan.recipe.name}-{stage.name}", **params,
                             **({"slurm_additional_parameters": {
                                 "dependency": "afterok:" + ":".join(after)}} if after else {}))
        job = ex.submit(submitit.helpers.CommandFunction(exec_command(plan, stage)))
        jobs[stage.name] = str(job.job_id)
    return jobs


def describe(plan: Plan) -> str:
    """The plan in a few lines per stage: what ``show`` and ``--dry-run`` print."""
    lines = [f"recipe {plan.recipe.name} (seed {plan.seed}): {plan.recipe.description}",
             f"  additions (not in the paper): {', '.join(plan.recipe.additions) or 'none'}",
             f"  out: {plan.out}  run record: {plan.run_dir}"]
    for s in plan.stages:
        lines.append(f"- {s.name} [{s.kind}] key {s.key}: {s.status()}  {s.dir}")
        raw = s.written
        if s.kind == "fit":
            lines.append(f"    configs: {' '.join(raw.get('defaults') or [])}")
            if raw.get("overrides"):
                lines.append("    overrides: " + " ".join(
                    f"{k}={v}" for k, v in raw["overrides"].items()))
        else:
            lines.append(f"    protocol: {s.spec['protocol']['name']}")
        for option, (name, output) in s.inputs.items():
            lines.append(f"    {option} <- {name}.{output}")
        lines.append(f"    $ python {shlex.join(exec_command(plan, s)[1:])}")
    return "\n".join(lines)


def report(plan: Plan) -> Path | None:
    """The recipe's table (``report.table``: NAME -> STAGE.OUTPUT) as markdown in the run
    record, from the done stages' outputs; None when the recipe has none."""
    from memnav.recipes.stages import StageFailed, _run, output_path

    if not plan.table:
        return None
    paths = {name: output_path(plan, stage, output, f"report of {plan.recipe.name}")
             for name, (stage, output) in plan.table.items()}
    out = plan.run_dir / "table.md"
    log = plan.run_dir / "report.log"
    try:
        _run([[sys.executable, "-m", "memnav.eval", "table", "--episodes",
               *[f"{n}={p}" for n, p in paths.items()], "--out", str(out)]], log, echo=False)
    except StageFailed as e:
        raise StageFailed(f"report of {plan.recipe.name}: {e}") from None
    return out
