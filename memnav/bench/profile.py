"""Where the time goes: ``python -m memnav.bench profile {train,expert} --json PATH``.

Samples a workload with py-spy (every process: the trainer and its env workers; idle frames
too, so waiting shows) and sorts each sample into one component by the first rule, in order,
that one of its frames matches: start-up (imports), backward/optimiser, augmentation, memory
look-ups, stage-1 scoring, policy forward, rendering, env logic, inter-process copies,
waiting, other. Workloads:

* ``train``: PPO updates of a config (``--config``, composed like ``bench train``'s), under a
  Lightning Trainer, as ``python -m memnav.lit fit`` runs them;
* ``expert``: one env process following the shortest-path expert over easy/medium episodes
  of train houses at 4 x 64^2 (what the imitation stage's collection does).

``--no-cull`` renders without culling (the renderer before issue 15). py-spy is an optional
dependency (``pip install -e ".[bench]"``).
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
from collections import Counter
from dataclasses import replace
from pathlib import Path

from memnav.bench.report import report
from memnav.bench.train import stage1_checkpoint

RULES: tuple[tuple[str, str], ...] = (
    ("start-up", r"_find_and_load|_bootstrap_external"),
    ("backward/optimiser", r"backward|torch/optim/|clip_grad|_engine_run_backward"),
    ("augmentation", r"augment\.py|kornia/"),
    ("memory look-ups", r"models/memory\.py"),
    ("stage-1 scoring", r"goal_score|goal_cache\.py|models/reachability\.py"),
    ("policy forward", r"models/policy\.py|models/encoder\.py|torch/nn/"),
    ("rendering", r"envs/render\.py|mjr_"),
    ("env logic", r"envs/(imagenav|motion|navgrid|episodes|oracle|scene|scene_ids|layout|"
                  r"builder|visibility)\.py|skfmm"),
    ("inter-process copies", r"shared_memory|_write_to_shared|read_from_shared|pickle"),
    ("waiting", r"\b(recv|recv_bytes|_recv|poll|select|wait|sleep|acquire|_wait_for_tstate)\b"),
)
COMPONENTS = tuple(name for name, _ in RULES) + ("other",)


def classify(stack: str) -> str:
    """The component of one sampled stack (frames ``fn (file:line)`` joined by ``;``)."""
    for name, pattern in RULES:
        if re.search(pattern, stack):
            return name
    return "other"


def breakdown(raw: str) -> dict:
    """Shares per component of py-spy's raw (collapsed) samples, of all samples and of the
    busy ones (without waiting), and the number of samples."""
    counts: Counter = Counter()
    for line in raw.splitlines():
        stack, _, n = line.rpartition(" ")
        if stack and n.isdigit():
            counts[classify(stack)] += int(n)
    total = sum(counts.values())
    busy = total - counts["waiting"]
    return {"samples": total,
            "share": {c: counts[c] / total if total else 0.0 for c in COMPONENTS},
            "busy_share": {c: counts[c] / busy if busy else 0.0
                           for c in COMPONENTS if c != "waiting"}}


# ----------------------------------------------------------------------------- workloads


def _train(configs: list[str], updates: int, cull: bool, reach: str | None) -> None:
    import lightning as L

    from memnav.bench.train import load_module

    module = load_module(configs, reach)
    if not cull:
        make = module.env_config

        def unculled():
            config = make()
            return replace(config, camera=replace(config.camera, cull=False))

        module.env_config = unculled
    p = module.ppo
    L.Trainer(accelerator="cpu", devices=1, logger=False, enable_checkpointing=False,
              enable_progress_bar=False, enable_model_summary=False,
              max_steps=updates * p.ppo_epochs * p.num_minibatches).fit(module)


def _expert(episodes: int, scenes: int, cull: bool) -> None:
    from memnav.envs.imagenav import ImageNavConfig, ImageNavEnv
    from memnav.envs.render import CameraConfig
    from memnav.envs.scene_ids import SceneSplits
    from memnav.eval.oracle_run import run_oracle

    ids = tuple(SceneSplits().scene_ids("train")[:scenes])
    env = ImageNavEnv(ImageNavConfig(scenes=ids, episodes_per_scene=max(1, episodes // scenes),
                                     difficulties=("easy", "medium"),
                                     camera=CameraConfig(views=4, height=64, width=64,
                                                         cull=cull)))
    try:
        run_oracle(env, episodes)
    finally:
        env.close()


def _workload(spec: dict) -> None:
    """The profiled child, given the workload as a dict (``run`` writes it)."""
    from memnav.envs import gl

    gl.select_backend()
    if spec["what"] == "train":
        _train(spec["config"], spec["updates"], spec["cull"], spec["reach"])
    else:
        _expert(spec["episodes"], spec["scenes"], spec["cull"])


def run(args) -> dict:
    spy = shutil.which("py-spy") or str(Path(sys.executable).with_name("py-spy"))
    if not Path(spy).exists():
        raise SystemExit("bench profile needs py-spy: pip install py-spy (or -e \".[bench]\")")
    with tempfile.TemporaryDirectory() as tmp:
        child = {"what": args.what, "cull": not args.no_cull}
        if args.what == "train":
            child.update(config=list(args.config), updates=args.updates,
                         reach=args.reachability_checkpoint
                         or stage1_checkpoint(Path(tmp) / "stage1.ckpt"))
        else:
            child.update(episodes=args.episodes, scenes=args.scenes)
        raw = Path(tmp) / "samples.txt"
        cmd = [spy, "record", "--format", "raw", "--subprocesses", "--idle", "--nonblocking",
               "--rate", str(args.rate), "-o", str(raw), "--", sys.executable, "-m",
               "memnav.bench.profile", json.dumps(child)]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0 or not raw.exists():
            raise RuntimeError(f"py-spy failed ({proc.returncode}): {proc.stderr[-2000:]}")
        samples = raw.read_text()
        result = breakdown(samples)
    kept = Path(args.json).with_suffix(".samples.txt")  # to re-sort with other rules later
    kept.parent.mkdir(parents=True, exist_ok=True)
    kept.write_text(samples)
    result.update({
        "date": _dt.date.today().isoformat(),
        "machine": f"{platform.node()} {platform.machine()} {os.cpu_count()} CPUs",
        "rate_hz": args.rate, "samples_file": str(kept),
        "workload": {k: v for k, v in child.items() if k != "reach"}})
    rows = [("workload", json.dumps(result["workload"])),
            ("samples (all processes)", str(result["samples"]))]
    rows += [(f"{c}", f"{result['share'][c]:.3f}  (busy {result['busy_share'].get(c, 0):.3f})")
             for c in COMPONENTS]
    report(rows, result, args.json)
    return result


if __name__ == "__main__":
    _workload(json.loads(sys.argv[1]))
