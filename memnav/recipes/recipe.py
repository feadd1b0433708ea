"""Recipe files (``configs/recipes/*.yaml``): the stages of one experiment, in order.

A recipe is a mapping::

    description: one line          # what it is, and what in it is not in the paper
    additions: [imitation, ...]    # the parts that are not the paper's (empty: the paper's)
    defaults: [base_recipe]        # recipes this one extends (merged first, in order)
    vars: {variant: data_aug}      # ${name} in any string below; ${seed} and ${out} are given
    seeds: [0, 1, 2]               # the seeds `run` runs without --seed
    stages:                        # in order; a stage may read the outputs of earlier ones
      stage1:
        kind: fit                  # fit | test | baselines | blind | check
        defaults: [configs/reachability_cpu.yaml]   # config fragments, merged in order
        overrides: {trainer.max_epochs: 2}          # dotted keys after them
        seeded: false              # shared by every seed (seed_everything 0), else per seed
      imitation:
        kind: fit
        defaults: [configs/il/cpu.yaml, "configs/ppo/variants/${variant}.yaml"]
        inputs: {model.model.reachability_checkpoint: stage1.best}   # KEY: STAGE.OUTPUT
    report: {table: {ours: test.episodes, sptm: baselines.sptm}}     # NAME: STAGE.OUTPUT

A stage of an extending recipe merges key by key into the base's stage of that name (lists
are replaced; ``null`` removes the stage); so do the report's table rows (``null`` removes
the row). What each kind takes and gives:
``memnav.recipes.stages``.
"""

from __future__ import annotations

import copy
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from memnav.config_files import ROOT, read_yaml
from memnav.recipes.compose import merge

RECIPES = ROOT / "configs" / "recipes"
TOP_KEYS = {"description", "additions", "defaults", "vars", "seeds", "stages", "report"}
KINDS = ("fit", "test", "baselines", "blind", "check")
STAGE_KEYS = {
    "fit": {"kind", "defaults", "overrides", "inputs", "seeded"},
    "test": {"kind", "of", "protocol", "shards", "options", "inputs"},
    "baselines": {"kind", "protocol", "methods", "inputs", "shards", "options"},
    "blind": {"kind", "protocol"},
    "check": {"kind", "of", "protocol", "sample"},
}
_VAR = re.compile(r"\$\{(\w+)\}")


@dataclass
class StageSpec:
    """One stage of a recipe, as written (``${...}`` not yet filled)."""

    name: str
    kind: str
    spec: dict[str, Any]
    """The stage's mapping (``defaults``, ``overrides``, ``inputs``, ... by kind)."""

    def refs(self) -> list[str]:
        """The stages this one reads."""
        out = [v.split(".")[0] for v in (self.spec.get("inputs") or {}).values()]
        return out + ([self.spec["of"]] if self.spec.get("of") else [])


@dataclass
class Recipe:
    name: str
    path: Path
    description: str
    additions: list[str]
    seeds: list[int]
    vars: dict[str, Any]
    stages: list[StageSpec]
    report: dict[str, Any] = field(default_factory=dict)

    def stage(self, name: str) -> StageSpec:
        for s in self.stages:
            if s.name == name:
                return s
        raise KeyError(name)


def recipe_path(name: str | Path) -> Path:
    """A recipe by name (``configs/recipes/NAME.yaml``) or by path."""
    p = Path(name)
    if p.suffix in (".yaml", ".yml") and p.is_file():
        return p
    candidate = RECIPES / f"{name}.yaml"
    if candidate.is_file():
        return candidate
    known = ", ".join(list_recipes()) or "none"
    raise ValueError(f"recipe {name}: no such recipe (configs/recipes/: {known})")


def list_recipes() -> list[str]:
    return sorted(p.stem for p in RECIPES.glob("*.yaml"))


def _raw(path: Path, chain: tuple[Path, ...] = ()) -> dict:
    """The recipe file merged over its ``defaults`` recipes."""
    if path in chain:
        raise ValueError(f"{path}: defaults loop: {' -> '.join(p.stem for p in (*chain, path))}")
    data = read_yaml(path, "a recipe")
    unknown = set(data) - TOP_KEYS
    if unknown:
        raise ValueError(f"{path}: unknown field(s) {sorted(unknown)}; expected {sorted(TOP_KEYS)}")
    bases = data.get("defaults") or []
    if not isinstance(bases, list):
        raise ValueError(f"{path}: defaults: expected a list of recipe names")
    out: dict = {}
    for base in bases:
        out = _merge_recipe(out, _raw(recipe_path(base), (*chain, path)))
    return _merge_recipe(out, {k: v for k, v in data.items() if k != "defaults"})


def _merge_recipe(base: dict, update: dict) -> dict:
    out = merge({k: v for k, v in base.items() if k != "stages"},
                {k: v for k, v in update.items() if k != "stages"})
    stages = copy.deepcopy(base.get("stages") or {})
    for name, spec in (update.get("stages") or {}).items():
        if spec is None:
            stages.pop(name, None)
        elif isinstance(spec, dict) and isinstance(stages.get(name), dict):
            merged = merge(stages[name], spec)
            for key in ("defaults", "methods"):  # lists: replaced, as the docstring says
                if key in spec:
                    merged[key] = copy.deepcopy(spec[key])
            stages[name] = merged
        else:
            stages[name] = copy.deepcopy(spec)
    out["stages"] = stages
    table = (out.get("report") or {}).get("table")
    if isinstance(table, dict):
        out["report"]["table"] = {k: v for k, v in table.items() if v is not None}
    return out


def load_recipe(name: str | Path) -> Recipe:
    """A recipe by name or path, checked: errors name the file and the field."""
    path = recipe_path(name)
    data = _raw(path)
    stages_raw = data.get("stages") or {}
    if not isinstance(stages_raw, dict) or not stages_raw:
        raise ValueError(f"{path}: stages: expected a mapping of stage names to stages")
    stages: list[StageSpec] = []
    for sname, spec in stages_raw.items():
        where = f"{path}: stages.{sname}"
        if not isinstance(spec, dict):
            raise ValueError(f"{where}: expected a mapping")
        kind = spec.get("kind")
        if kind not in KINDS:
            raise ValueError(f"{where}.kind: expected one of {', '.join(KINDS)}, got {kind!r}")
        unknown = set(spec) - STAGE_KEYS[kind]
        if unknown:
            raise ValueError(f"{where}: unknown field(s) {sorted(unknown)} for a {kind} stage; "
                             f"expected {sorted(STAGE_KEYS[kind])}")
        stage = StageSpec(sname, kind, spec)
        earlier = {s.name for s in stages}
        for ref in stage.refs():
            if ref not in earlier:
                raise ValueError(f"{where}: reads stage {ref!r}, which is not an earlier stage "
                                 f"(earlier: {', '.join(sorted(earlier)) or 'none'})")
        stages.append(stage)
    seeds = data.get("seeds", [0])
    if not (isinstance(seeds, list) and seeds and all(isinstance(s, int) for s in seeds)):
        raise ValueError(f"{path}: seeds: expected a list of integers, got {seeds!r}")
    report = data.get("report") or {}
    for rname, ref in (report.get("table") or {}).items():
        if not isinstance(ref, str) or ref.split(".")[0] not in stages_raw:
            raise ValueError(f"{path}: report.table.{rname}: {ref!r} names no stage")
    return Recipe(path.stem, path, str(data.get("description", "")),
                  list(data.get("additions") or []), seeds, dict(data.get("vars") or {}),
                  stages, report)


def fill(value: Any, variables: dict[str, Any], what: str, keep: tuple[str, ...] = ()) -> Any:
    """``value`` with ``${name}`` replaced from ``variables`` in every string (a string that
    is one ``${name}`` becomes that value itself); names in ``keep`` stay as written."""
    if isinstance(value, dict):
        return {k: fill(v, variables, f"{what}.{k}", keep) for k, v in value.items()}
    if isinstance(value, list):
        return [fill(v, variables, what, keep) for v in value]
    if not isinstance(value, str):
        return value

    def one(m: re.Match) -> str:
        name = m.group(1)
        if name in keep:
            return m.group(0)
        if name not in variables:
            raise ValueError(f"{what}: ${{{name}}} is not set (vars: "
                             f"{', '.join(sorted(variables)) or 'none'})")
        return str(variables[name])

    whole = _VAR.fullmatch(value)
    if whole and whole.group(1) in variables and whole.group(1) not in keep:
        return copy.deepcopy(variables[whole.group(1)])
    return _VAR.sub(one, value)
