"""The GPU check: every GPU figure of ``docs/benchmarks.md`` in one run of under 9 minutes.

``python -m memnav.bench gpu`` runs, each in its own process with EGL and a time cap: the
render benchmark (128^2 panoramas, 1/4/8 processes), the env benchmark (8 workers), stage-1
throughput (paper and CPU configs on CUDA), stage-2 throughput of the paper config
(``configs/ppo/paper.yaml`` + ``configs/ppo/variants/data_aug.yaml``: ResNet18, 4 x 128^2,
16 envs; with the overlapped sampler, the sequential one, and the sequential one with a
policy lag of one update) and a two-minute training
of the RL baseline. It prints a markdown table to paste into ``docs/benchmarks.md`` and
writes every result to ``--out``. ``--tiny --allow-cpu`` runs the same steps at toy sizes
without a GPU (to test the script itself).
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

from memnav.atomic import write_json_atomic

STEPS = ("render", "env", "reach", "train", "train_sequential", "train_lagged", "fit")


def _commands(out: Path, tiny: bool) -> dict[str, tuple[list[str], float]]:
    """step -> (command, time cap in seconds)."""
    py = [sys.executable, "-m"]
    base = "configs/ppo/cpu.yaml" if tiny else "configs/ppo/paper.yaml"
    if tiny:
        size, workers, envs, reach_cfg = "32", ["1"], "2", ["cpu"]
        train_cfg, fit_time = [base, "configs/ppo/variants/rl_baseline.yaml"], "00:00:00:20"
    else:
        size, workers, envs, reach_cfg = "128", ["1", "4", "8"], "8", ["paper", "cpu"]
        train_cfg, fit_time = [base, "configs/ppo/variants/data_aug.yaml"], "00:00:02:00"
    fit = [*py, "memnav.lit", "fit", "--config", base, "--config",
           "configs/ppo/variants/rl_baseline.yaml", "--trainer.max_time", fit_time,
           "--trainer.max_steps", "-1", "--trainer.logger.init_args.save_dir", str(out / "fit")]
    if tiny:
        fit += ["--model.model.size", "32", "--model.ppo.num_envs", "2",
                "--model.ppo.rollout_steps", "8"]
    train = [*py, "memnav.bench", "train", "--json", str(out / "train.json"), "--config",
             *train_cfg, "--updates", "1" if tiny else "3", "--seconds", "2" if tiny else "10"]
    return {
        "render": ([*py, "memnav.bench", "render", "--json", str(out / "render.json"), "--rounds",
                    "1" if tiny else "3", "--seconds", "0.3" if tiny else "1", "--size", size,
                    "--workers", *workers], 120),
        "env": ([*py, "memnav.bench", "env", "--json", str(out / "env.json"), "--rounds",
                 "1" if tiny else "3", "--seconds", "0.3" if tiny else "1", "--size", size,
                 "--num-envs", envs, "--episodes", "40" if tiny else "2000"], 90),
        "reach": ([*py, "memnav.bench", "reach", "--json", str(out / "reach.json"), "--configs",
                   *reach_cfg, "--seconds", "0.5" if tiny else "5"]
                  + (["--batch", "4"] if tiny else []), 60),
        # the overlapped sampler (two env groups), then the sequential one
        "train": ([*train, "--env-groups", "2"], 120),
        "train_sequential": ([*train[:5], str(out / "train_sequential.json"), *train[6:],
                              "--env-groups", "1"], 120),
        # the next rollout collected during the update (ppo.policy_lag 1), sequential sampler
        "train_lagged": ([*train[:5], str(out / "train_lagged.json"), *train[6:],
                          "--env-groups", "1", "--policy-lag", "1"], 120),
        "fit": (fit, 60 if tiny else 170),
    }


def _figures(out: Path) -> list[tuple[str, str]]:
    rows = []

    def get(name):
        p = out / f"{name}.json"
        return json.loads(p.read_text()) if p.exists() else None

    if r := get("render"):
        rows += [("GL renderer", r["gl_renderer"]),
                 (f"panoramas/s, 1 process ({r['views']} x {r['height']}^2)",
                  f"{r['panoramas_per_s']:.0f} (floor {r['floor_panoramas_per_s']:.0f}, "
                  f"ratio {r['ratio']:.2f})")]
        rows += [(f"panoramas/s, {n} processes", f"{v:.0f}") for n, v in r["workers"].items()]
    if r := get("env"):
        rows += [(f"env steps/s, {r['num_envs']} workers", f"{r['vector_env_steps_per_s']:.0f} "
                  f"(ratio to rendering {r['vector_ratio']:.2f})")]
    if r := get("reach"):
        rows += [(f"stage 1 pairs/s, {k} config", f"{v['pairs_per_s']:.0f} (batch {v['batch']})")
                 for k, v in r.items() if isinstance(v, dict)]
    if r := get("train"):
        configs = [r["config"]] if isinstance(r["config"], str) else r["config"]
        rows += [(f"stage 2 env steps/s, {' + '.join(Path(c).name for c in configs)}",
                  f"{r['env_steps_per_s']:.0f} (sim {r['sim_share']:.2f} / act "
                  f"{r['forward_share']:.2f} / update {r['update_share']:.2f}; bottleneck "
                  f"{r['bottleneck']})")]
    if (r := get("train")) and (q := get("train_sequential")):
        rows += [("stage 2 env steps/s, sequential sampler (env_groups 1)",
                  f"{q['env_steps_per_s']:.0f} (overlapped, env_groups {r['env_groups']}: "
                  f"{r['env_steps_per_s'] / q['env_steps_per_s']:.2f}x)")]
    if (q := get("train_sequential")) and (g := get("train_lagged")):
        rows += [("stage 2 env steps/s, policy lag 1 (next rollout collected during the update)",
                  f"{g['env_steps_per_s']:.0f} ({g['env_steps_per_s'] / q['env_steps_per_s']:.2f}x "
                  "the sequential sampler)")]
    summaries = sorted((out / "fit").glob("*/version_*/summary.json"))
    if summaries:
        s = json.loads(summaries[-1].read_text())
        rows += [("2-minute RL-baseline fit: env steps, env steps/s",
                  f"{s.get('env_steps_total')}, {s.get('env_steps_per_s') or 0:.0f}")]
    return rows


def run(args) -> dict:
    import torch

    cuda = torch.cuda.is_available()
    if not cuda and not args.allow_cpu:
        raise SystemExit("bench gpu: no CUDA device here; run it on a GPU machine "
                         "(--tiny --allow-cpu dry-runs the script on a CPU)")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    env["PYOPENGL_PLATFORM"] = env["MUJOCO_GL"]
    deadline = time.monotonic() + args.budget
    steps = {}
    for name, (cmd, cap) in _commands(out, args.tiny).items():
        if name not in args.only:
            continue
        left = deadline - time.monotonic()
        if left < 10:
            steps[name] = {"status": "skipped: time budget spent"}
            continue
        t0 = time.monotonic()
        try:
            proc = subprocess.run(cmd, env=env, capture_output=True, text=True,
                                  timeout=min(cap, left))
            status = "ok" if proc.returncode == 0 else f"failed (exit {proc.returncode})"
            tail = proc.stderr[-1500:] if proc.returncode else ""
        except subprocess.TimeoutExpired:
            status, tail = f"timed out after {min(cap, left):.0f} s", ""
        steps[name] = {"status": status, "seconds": time.monotonic() - t0, "command": cmd,
                       "stderr_tail": tail}
        print(f"[{name}] {status} in {steps[name]['seconds']:.0f} s", flush=True)
    device = torch.cuda.get_device_name() if cuda else "cpu (dry run)"
    rows = [("device", device), ("date", _dt.date.today().isoformat()),
            ("machine", f"{platform.node()}, {os.cpu_count()} CPUs")] + _figures(out)
    table = "| figure | value |\n|---|---|\n" + "".join(f"| {k} | {v} |\n" for k, v in rows)
    print(table)
    result = {"device": device, "steps": steps, "table": table}
    write_json_atomic(out / "gpu_check.json", result)
    (out / "gpu_check.md").write_text(table)
    return result
