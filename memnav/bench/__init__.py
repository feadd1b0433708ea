"""Benchmarks: ``python -m memnav.bench render --json PATH``.

Each benchmark measures our code against a floor in the same run (this machine is noisy),
prints a table and writes JSON. Results are recorded in ``docs/benchmarks.md``.
"""
