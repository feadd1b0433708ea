"""Printing and saving benchmark results the same way for every benchmark."""

from __future__ import annotations

import time
from collections.abc import Callable

from memnav.atomic import write_json_atomic


def alternating(calls: dict[str, Callable[[], object]], rounds: int
                ) -> tuple[dict[str, list[float]], dict[str, float]]:
    """Seconds of one call of each of ``calls``, in turn for ``rounds`` rounds (this
    machine's speed drifts: alternating puts every side under the same drift), and each
    one's best."""
    times: dict[str, list[float]] = {k: [] for k in calls}
    for _ in range(rounds):
        for k, fn in calls.items():
            t0 = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t0)
    return times, {k: min(v) for k, v in times.items()}


def report(rows: list[tuple[str, str]], result: dict, path: str) -> None:
    """Prints ``rows`` as a two-column table and writes ``result`` as JSON to ``path``."""
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"{k:<{width}}  {v}")
    write_json_atomic(path, result)
    print(f"wrote {path}")
