"""Recipes: an experiment as a file, run by Python with cached, traceable stages.

``configs/recipes/NAME.yaml`` names the stages of one experiment in order (stage 1, goal
perception, imitation, fine-tuning, tests on a named protocol, baselines), each by its config
fragments (a defaults list) and overrides (``memnav.recipes.recipe``). ``plan.resolve`` turns
a recipe and a seed into stages with keys; ``stages.execute`` runs one, reusing a finished
copy and resuming a cut one; ``backends`` runs a plan here or submits it to SLURM; every
stage directory keeps a ``manifest.json`` (``memnav.recipes.manifest``).

    python -m memnav.recipes list
    python -m memnav.recipes show RECIPE [--seed N] [--out DIR]
    python -m memnav.recipes run RECIPE [--seed N ...] [--out DIR] [--backend local|slurm] [--dry-run]
"""
