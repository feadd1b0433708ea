"""A recipe and a seed resolved into a plan: every stage's resolved config, key and
directory, before anything runs (``show`` and ``--dry-run`` print it; ``run`` executes it;
the SLURM backend submits it).

A stage's key is a digest of what decides its outputs: its kind, its resolved config (for a
fit: the merged fragments and overrides, ``seed_everything`` included; for a test: the
protocol and the tested stage), and the keys of the stages it reads. Where it runs
(``--out``, the logger's directory) is not in the key. Stages with equal keys are one
stage: a finished one is reused by every recipe and seed that needs it (``OUT/stages/``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from memnav.eval.protocol import load_protocol
from memnav.recipes.compose import compose, set_dotted
from memnav.recipes.manifest import digest, read_manifest
from memnav.recipes.recipe import Recipe, fill, load_recipe

PLAN_VERSION = 2  # 2: test and baselines stages run `memnav.eval run`
"""Bumped when a stage kind's execution changes what its outputs are."""
OUTPUTS = {"fit": ("best", "last"), "test": ("episodes",), "blind": ("blind",),
           "check": ("check",)}
"""Each kind's outputs (a baselines stage's are its methods)."""


@dataclass
class PlannedStage:
    name: str
    kind: str
    key: str
    dir: Path
    spec: dict[str, Any]
    """The stage's resolved description (hashed with the inputs' keys into ``key``)."""
    inputs: dict[str, tuple[str, str]] = field(default_factory=dict)
    """Option (a dotted config key, or a flag) -> (stage name, output)."""
    needs: list[str] = field(default_factory=list)
    written: dict[str, Any] = field(default_factory=dict)
    """The recipe's stage as written, ``${...}`` filled but ``${out}`` (what ``show`` prints)."""

    def outputs(self) -> tuple[str, ...]:
        if self.kind == "baselines":
            return tuple(self.spec["methods"])
        return OUTPUTS[self.kind]

    def status(self) -> str:
        """done, partial (a started copy: it resumes), or missing."""
        m = read_manifest(self.dir)
        if m is not None and m.get("key") == self.key and m.get("status") == "done":
            return "done"
        return "partial" if self.dir.exists() else "missing"


@dataclass
class Plan:
    recipe: Recipe
    seed: int
    out: Path
    stages: list[PlannedStage]
    given: dict[str, Any] = field(default_factory=dict)
    """Recipe vars given on the command line (``--var k=v``), over the recipe's."""
    table: dict[str, tuple[str, str]] = field(default_factory=dict)
    """The report's rows: name -> (stage, output), ``${...}`` filled in names and refs."""

    @property
    def run_dir(self) -> Path:
        """Where this recipe and seed keep their plan, links and report."""
        return self.out / self.recipe.name / f"seed{self.seed}"

    def stage(self, name: str) -> PlannedStage:
        for s in self.stages:
            if s.name == name:
                return s
        raise KeyError(name)

    def to_json(self) -> dict:
        return {"recipe": self.recipe.name, "recipe_file": str(self.recipe.path),
                "seed": self.seed, "out": str(self.out), "vars": self.given,
                "stages": [{"name": s.name, "kind": s.kind, "key": s.key, "dir": str(s.dir),
                            "needs": s.needs, "inputs": {k: list(v) for k, v in s.inputs.items()},
                            "spec": s.spec} for s in self.stages]}

    def write(self) -> Path:
        from memnav.atomic import write_json_atomic

        path = self.run_dir / "plan.json"
        write_json_atomic(path, self.to_json())
        return path


def _inputs(raw: dict[str, str], where: str, stages: dict[str, PlannedStage]
            ) -> dict[str, tuple[str, str]]:
    out = {}
    for option, ref in (raw or {}).items():
        if not (isinstance(ref, str) and "." in ref):
            raise ValueError(f"{where}.inputs.{option}: expected STAGE.OUTPUT, got {ref!r}")
        stage, output = ref.split(".", 1)
        if output not in stages[stage].outputs():
            raise ValueError(f"{where}.inputs.{option}: stage {stage} ({stages[stage].kind}) has "
                             f"no output {output!r} (it has: "
                             f"{', '.join(stages[stage].outputs())})")
        out[option] = (stage, output)
    return out


def resolve(recipe: Recipe | str | Path, seed: int, out: str | Path,
            given: dict[str, Any] | None = None) -> Plan:
    """The plan of ``recipe`` for ``seed`` under ``out`` (``given``: vars over the recipe's):
    nothing runs, nothing is written."""
    recipe = recipe if isinstance(recipe, Recipe) else load_recipe(recipe)
    out = Path(out).resolve()  # jobs may start elsewhere
    given = dict(given or {})
    unknown = set(given) - set(recipe.vars)
    if unknown:
        raise ValueError(f"--var {sorted(unknown)[0]}: {recipe.path} has no such var (vars: "
                         f"{', '.join(sorted(recipe.vars)) or 'none'})")
    variables = {**recipe.vars, **given, "seed": seed}
    stages: dict[str, PlannedStage] = {}
    for spec in recipe.stages:
        where = f"{recipe.path}: stages.{spec.name}"
        raw = fill(spec.spec, variables, where, keep=("out",))
        inputs = _inputs(raw.get("inputs"), where, stages)
        if spec.kind == "fit":
            config = compose(list(raw.get("defaults") or []), dict(raw.get("overrides") or {}),
                             f"{where}.defaults")
            if raw.get("seeded", True):
                config["seed_everything"] = seed
            else:
                config.setdefault("seed_everything", 0)
            for option in inputs:
                set_dotted(config, option, None)  # filled with the path when it runs
            resolved = {"config": config}
        elif spec.kind in ("test", "check"):
            of = stages[raw["of"]]
            if of.kind != "fit":
                raise ValueError(f"{where}.of: {raw['of']} is a {of.kind} stage, not a fit")
            inputs = {**inputs, "ckpt_path": (raw["of"], "last")}  # test: more flags of `run`
            resolved = {"protocol": _protocol(raw, where)}
            if spec.kind == "test":
                resolved.update(options=raw.get("options") or {},
                                shards=int(raw.get("shards", 1)))
            else:
                resolved["sample"] = bool(raw.get("sample", False))
        elif spec.kind == "baselines":
            methods = raw.get("methods")
            if not (isinstance(methods, list) and methods):
                raise ValueError(f"{where}.methods: expected a list of methods")
            resolved = {"protocol": _protocol(raw, where), "methods": list(methods),
                        "options": raw.get("options") or {}, "shards": int(raw.get("shards", 1))}
        else:  # blind
            resolved = {"protocol": _protocol(raw, where)}
        needs = sorted({s for s, _ in inputs.values()})
        hashed = {k: v for k, v in resolved.items() if k != "shards"}  # same episodes
        key = digest({"version": PLAN_VERSION, "kind": spec.kind, **hashed,
                      "inputs": {k: [stages[s].key, o] for k, (s, o) in inputs.items()}})[:16]
        stages[spec.name] = PlannedStage(spec.name, spec.kind, key,
                                         out / "stages" / f"{spec.name}-{key}",
                                         resolved, inputs, needs, raw)
    table = {fill(name, variables, f"{recipe.path}: report.table"):
             tuple(fill(ref, variables, f"{recipe.path}: report.table.{name}").split(".", 1))
             for name, ref in (recipe.report.get("table") or {}).items()}
    return Plan(recipe, seed, out, list(stages.values()), given, table)


def _protocol(raw: dict, where: str) -> dict:
    if "protocol" not in raw:
        raise ValueError(f"{where}: protocol: missing (a name in configs/eval/)")
    p = load_protocol(raw["protocol"])
    return {"name": p.name, **p.key()}
