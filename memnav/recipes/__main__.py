"""``python -m memnav.recipes list | show RECIPE | run RECIPE`` (see ``memnav.recipes``)."""

from __future__ import annotations

import argparse
import json
import signal
import sys

import yaml

from memnav import interrupt
from memnav.cli_errors import one_line_errors
from memnav.recipes.backends import SlurmOptions, describe, report, run_local, submit_slurm
from memnav.recipes.plan import resolve
from memnav.recipes.recipe import list_recipes, load_recipe
from memnav.recipes.stages import execute

DEFAULT_OUT = "runs/recipes"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m memnav.recipes", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="the recipes in configs/recipes/")
    for name, help_ in (("show", "the resolved plan and what is cached"),
                        ("run", "run (or submit) the plan")):
        c = sub.add_parser(name, help=help_)
        c.add_argument("recipe", help="a name in configs/recipes/ or a path")
        c.add_argument("--seed", type=int, nargs="+", default=None,
                       help="seeds (default: the recipe's)")
        c.add_argument("--out", default=DEFAULT_OUT, help="stages and run records go here")
        c.add_argument("--json", action="store_true", help="the plan as JSON")
        c.add_argument("--var", action="append", default=[], metavar="NAME=VALUE",
                       help="a recipe var (YAML value), e.g. --var nodes=2")
    r = sub.choices["run"]
    r.add_argument("--backend", choices=["local", "slurm"], default="local")
    r.add_argument("--dry-run", action="store_true", help="print the plan; run nothing")
    r.add_argument("--quiet", action="store_true", help="stage output to its log only")
    r.add_argument("--partition", default=None, help="slurm: partition")
    r.add_argument("--time-min", type=int, default=72 * 60, help="slurm: minutes per job")
    e = sub.add_parser("exec", help="run one stage of a plan (what each job runs)")
    e.add_argument("recipe")
    e.add_argument("--seed", type=int, required=True)
    e.add_argument("--out", required=True)
    e.add_argument("--var", action="append", default=[], metavar="NAME=VALUE")
    e.add_argument("--stage", required=True)
    e.add_argument("--key", default=None, help="the key the plan had when submitted")
    return p


def _vars(items: list[str]) -> dict:
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise ValueError(f"--var {item}: expected NAME=VALUE")
        out[name] = yaml.safe_load(value)
    return out


@one_line_errors
def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return _main(args)
    except interrupt.Interrupted as e:  # the stage's own checkpoint stays; a rerun resumes it
        name = signal.Signals(e.signum).name
        again = " ".join(["python -m memnav.recipes", *(argv if argv is not None else sys.argv[1:])])
        print(f"{name}: stopped; finished stages are kept and the cut one resumes from its last "
              f"checkpoint: {again}", file=sys.stderr, flush=True)
        raise SystemExit(e.exit_code) from None


def _main(args) -> int:
    if args.command == "list":
        for name in list_recipes():
            r = load_recipe(name)
            print(f"{name:28s} {r.description}")
        return 0
    if args.command == "exec":
        plan = resolve(args.recipe, args.seed, args.out, _vars(args.var))
        stage = plan.stage(args.stage)
        if args.key and stage.key != args.key:
            raise ValueError(f"stage {args.stage}: the recipe changed since it was planned "
                             f"(key {args.key}, now {stage.key}); plan and submit it again")
        print(f"stage {stage.name}: {execute(plan, stage)}")
        return 0
    recipe = load_recipe(args.recipe)
    plans = [resolve(recipe, seed, args.out, _vars(args.var))
             for seed in (args.seed or recipe.seeds)]
    if args.command == "show" or args.dry_run:
        if args.json:
            print(json.dumps([p.to_json() for p in plans], indent=1))
        else:
            print("\n\n".join(describe(p) for p in plans))
        return 0
    for plan in plans:
        if args.backend == "slurm":
            jobs = submit_slurm(plan, SlurmOptions(args.partition, args.time_min))
            print(f"{plan.recipe.name} seed {plan.seed}: submitted "
                  + ", ".join(f"{k}: {v}" for k, v in jobs.items()))
            continue
        done = run_local(plan, echo=not args.quiet)
        print(f"\n{plan.recipe.name} seed {plan.seed}: "
              + ", ".join(f"{k} {v}" for k, v in done.items()))
        table = report(plan)
        if table is not None:
            print(table.read_text())
            print(f"table: {table}")
        print(f"run record: {plan.run_dir / 'plan.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
