"""Stage 2 training throughput: end-to-end PPO env steps/s and where the time goes.

Trains the policy of a PPO config (the module's own ``training_step`` under a Lightning
Trainer: rollout with the vector env, then the PPO epochs) for ``--updates`` updates and
reads the shares the module logs: simulation (waiting for env workers), acting (policy and
memory forward) and update (PPO epochs). The floor is the same vector env stepped with
random actions and no model, in the same run (before and after training): the ratio says
how close training comes to the simulator's own speed.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import lightning as L
import torch
import yaml

from memnav.bench.env import vector_rate
from memnav.bench.render import multi_process
from memnav.bench.report import report
from memnav.envs import gl
from memnav.envs.render import CameraConfig
from memnav.envs.scene_ids import SceneSplits
from memnav.lit.options import WorkerConfig
from memnav.lit.ppo import PPOModule

SHARES = ("sim_share", "forward_share", "update_share")


class _Meter(L.Callback):
    """Per-update throughput and time shares, as the module logged them."""

    def __init__(self):
        self.rows: list[dict[str, float]] = []

    def on_train_batch_end(self, trainer, *_):
        m = trainer.callback_metrics
        self.rows.append({k: float(m[k]) for k in ("env_steps_per_s", *SHARES)})


def _floor(module: PPOModule, seconds: float) -> float:
    """Env steps/s of the config's vector env alone, random actions (resets included)."""
    context = "spawn" if gl.has_context_here() else None
    return vector_rate(module.ppo.num_envs, module.env_config(), seconds, context,
                       first_action=0)


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def load_module(configs: str | list[str], reachability_checkpoint: str | None = None,
                overrides: dict | None = None) -> PPOModule:
    """A ``PPOModule`` from PPO YAML configs' ``model.init_args``, composed in order as
    ``--config A --config B`` composes them (later files override, mappings merge), then
    ``overrides`` (the same nesting: ``{"ppo": {"num_envs": 2}}``)."""
    init: dict = {}
    for config in [configs] if isinstance(configs, str) else configs:
        path = Path(config)
        try:
            part = (yaml.safe_load(path.read_text()) or {}).get("model", {}).get("init_args", {})
        except (OSError, AttributeError) as e:
            raise ValueError(f"{path}: expected a PPO config with model.init_args ({e})") from e
        init = _merge(init, part)
    if not init:
        raise ValueError(f"{configs}: no model.init_args in these PPO configs")
    if reachability_checkpoint:
        init = _merge(init, {"model": {"reachability_checkpoint": reachability_checkpoint}})
    return PPOModule(**_merge(init, overrides or {}))


BASE = "configs/ppo/cpu.yaml"
FROZEN_AUG = [BASE, "configs/ppo/recipes/learning_curve_cpu.yaml",
              "configs/ppo/variants/data_aug.yaml"]
"""The frozen-encoder config with augmentation on."""
SUITE = {
    "rl_baseline": [BASE, "configs/ppo/variants/rl_baseline.yaml"],
    "data_aug": [BASE, "configs/ppo/variants/data_aug.yaml"],
    "ep_memory": [BASE, "configs/ppo/variants/ep_memory.yaml"],
    "lt_memory": [BASE, "configs/ppo/variants/lt_memory.yaml"],
    "frozen_encoder": [BASE, "configs/ppo/recipes/learning_curve_cpu.yaml"],
    # augmentation on the frozen encoder, the update on a fresh draw (re-encoded) or on the
    # act-time draw's kept features (SUITE_OVERRIDES): the data_aug recipes' two PPO paths
    "data_aug_frozen": FROZEN_AUG,
    "data_aug_replay": FROZEN_AUG,
    "expert": None,  # the shortest-path expert in the vector env workers (imitation data)
}
"""The CPU configs ``bench train`` measures when no ``--config`` is given."""
SUITE_OVERRIDES = {"data_aug_replay": {"model": {"augment_replay": True}}}
"""Options of a ``SUITE`` config beyond its files."""
FROZEN = ("frozen_encoder", "data_aug_frozen", "data_aug_replay")
"""The ``SUITE`` configs on a frozen stage-1 encoder (given the benchmark's checkpoint)."""
TINY = {"model": {"size": 32}, "ppo": {"num_envs": 2, "rollout_steps": 8},
        "task": {"max_steps": 20}}


def stage1_checkpoint(path: Path) -> str:
    """An untrained stage-1 network like the CPU default's, written to ``path``: benchmarks
    need its cost, not its skill."""
    from memnav.lit.reachability import ReachabilityModule

    m = ReachabilityModule(backbone="small", norm="batch", hidden=512, pair_features="symmetric")
    torch.save({"state_dict": m.state_dict(), "hyper_parameters": dict(m.hparams),
                "pytorch-lightning_version": L.__version__}, path)
    return str(path)


@contextlib.contextmanager
def _render_threads(n: int | None):
    """``LP_NUM_THREADS=n`` for the processes started inside (env workers, render-only
    processes read it when they start); None leaves it as it is."""
    saved = os.environ.get("LP_NUM_THREADS")
    if n is not None:
        os.environ["LP_NUM_THREADS"] = str(n)
    try:
        yield
    finally:
        if saved is None:
            os.environ.pop("LP_NUM_THREADS", None)
        else:
            os.environ["LP_NUM_THREADS"] = saved


def _suite_overrides(name: str, reach: str, tiny: bool) -> dict:
    """A ``SUITE`` config's overrides: its own, the frozen encoder's checkpoint, ``TINY``
    sizes."""
    extra = _merge(SUITE_OVERRIDES.get(name, {}),
                   {"model": {"encoder_checkpoint": reach}} if name in FROZEN else {})
    return _merge(TINY, extra) if tiny else extra


def _render_only(num_envs: int, camera: CameraConfig, seconds: float) -> float:
    """Panoramas/s of ``num_envs`` processes rendering train houses at ``camera``'s size: the
    rate a sampler would reach if simulation were rendering alone."""
    return multi_process(SceneSplits().seeds("train")[0], camera, num_envs, seconds)[0]


def measure(configs: list[str], reach: str | None, updates: int, seconds: float, cuda: bool,
            overrides: dict | None = None, floors: bool = True) -> dict:
    """End-to-end env steps/s of a PPO config (median over ``updates`` after a warm-up one),
    its time shares, and (``floors``) the env-only floor (random actions, before and after)
    and the render-only rate of the same env count and image size."""
    module = load_module(configs, reach, overrides)
    c, p, w = module.agent_config, module.ppo, module.workers
    sampler = {"env_groups": w.env_groups, "torch_threads": w.torch_threads,
               "render_threads": w.render_threads}
    with _render_threads(w.render_threads):  # the floors and render-only run like the workers
        if not floors:
            return {**sampler, **_train(module, updates, cuda)}
        floor_rates = [_floor(module, seconds)]
        r = _train(module, updates, cuda)
        floor_rates.append(_floor(module, seconds))
        render = _render_only(p.num_envs, CameraConfig(views=c.views, height=c.size,
                                                       width=c.size), seconds)
    floor = statistics.mean(floor_rates)
    return {"config": configs, "num_envs": p.num_envs, "rollout_steps": p.rollout_steps,
            "backbone": c.backbone, "views": c.views, "size": c.size, "memory": c.memory,
            "augment": c.augment, "freeze_encoder": c.freeze_encoder,
            "augment_replay": c.augment_replay, "policy_lag": p.policy_lag,
            **sampler, **r,
            "render_only_steps_per_s": render, "ratio": r["env_steps_per_s"] / render,
            "env_only_steps_per_s": floor, "env_only_ratio": r["env_steps_per_s"] / floor}


def _train(module: PPOModule, updates: int, cuda: bool) -> dict:
    """Trains ``module`` for a warm-up update and ``updates`` more: the median env steps/s
    and the mean time shares of the timed ones."""
    p = module.ppo
    meter = _Meter()
    trainer = L.Trainer(accelerator="gpu" if cuda else "cpu", devices=1, logger=False,
                        enable_checkpointing=False, enable_progress_bar=False,
                        enable_model_summary=False, callbacks=[meter],
                        max_steps=(updates + 1) * p.ppo_epochs * p.num_minibatches)
    t0 = time.perf_counter()
    trainer.fit(module)
    wall = time.perf_counter() - t0
    rows = meter.rows[1:]  # the first update includes starting the env workers
    if not rows:
        raise RuntimeError("bench train: no update finished after the warm-up one")
    shares = {k: statistics.mean(r[k] for r in rows) for k in SHARES}
    return {"updates_timed": len(rows), "wall_s": wall,
            "env_steps_per_s": statistics.median(r["env_steps_per_s"] for r in rows), **shares,
            "bottleneck": max(shares, key=shares.get).removesuffix("_share")}


GRID = {"torch_threads": (1, 2), "render_threads": (0, 1, 2), "env_groups": (1, 2)}
"""The sampler settings ``bench train --grid`` crosses (the expert: render threads x env
workers 2, 4)."""


def grid(names: list[str], reach: str, updates: int, cuda: bool, tiny: bool) -> dict:
    """Env steps/s of each config in ``names`` at every point of ``GRID``, and the best."""
    out = {}
    for name in names:
        rows = []
        if SUITE[name] is None:
            for lp in GRID["render_threads"]:
                for n in (2, 4):
                    rows.append(measure_expert(2.0 if tiny else 20.0, size=32 if tiny else 64,
                                               num_envs=n, render_threads=lp))
        else:
            base = _suite_overrides(name, reach, tiny)
            for tt in GRID["torch_threads"]:
                for lp in GRID["render_threads"]:
                    for groups in GRID["env_groups"]:
                        w = {"workers": {"torch_threads": tt, "render_threads": lp,
                                         "env_groups": groups}}
                        rows.append(measure(SUITE[name], reach, updates, 0.0, cuda,
                                            _merge(base, w), floors=False))
        best = max(rows, key=lambda r: r["env_steps_per_s"])
        out[name] = {"points": rows, "best": best}
    return out


def measure_expert(seconds: float, size: int = 64, scenes: int = 24, num_envs: int = 4,
                   episodes_per_scene: int = 50,
                   render_threads: int | None = WorkerConfig.render_threads) -> dict:
    """The shortest-path expert stepping ``num_envs`` vector-env workers for ``seconds``: the
    imitation stage's collection (the label is ``info["expert_action"]``, computed in the
    workers; goal panoramas, geodesic fields and house loads included), against as many
    processes rendering at the same size. The default workload is the imitation data of issue
    16's first try: easy and medium episodes, 50 per house, over 24 train houses."""
    from memnav.envs.imagenav import ImageNavConfig
    from memnav.envs.vector import make_env_groups
    from memnav.envs.workers import first_ready

    cam = CameraConfig(views=4, height=size, width=size)
    config = ImageNavConfig(scenes=tuple(SceneSplits().scene_ids("train")[:scenes]),
                            episodes_per_scene=episodes_per_scene,
                            difficulties=("easy", "medium"), camera=cam, expert_action=True)
    with _render_threads(render_threads):  # the workers' and the render-only processes'
        # one group per worker: with the expert acting in the workers nothing needs the envs
        # in lockstep, and a worker starting an episode or loading a house holds up no other
        groups = make_env_groups(num_envs, num_envs, config,
                                 context="spawn" if gl.has_context_here() else None)
        try:
            infos = [g.reset(seed=k)[1] for k, g in enumerate(groups)]
            for _ in range(5):  # warm-up: contexts and first houses are built
                infos = [g.step(i["expert_action"])[-1] for g, i in zip(groups, infos)]
            for g, i in zip(groups, infos):
                g.step_async(i["expert_action"])
            n, t0 = 0, time.perf_counter()
            every = list(range(num_envs))
            while time.perf_counter() - t0 < seconds:
                # each worker served as it answers, as memnav.lit.dagger collects round 0
                for k in first_ready(groups, every, 60.0):
                    infos[k] = groups[k].step_wait()[-1]
                    groups[k].step_async(infos[k]["expert_action"])
                    n += 1
            rate = n / (time.perf_counter() - t0)
            for g in groups:
                g.step_wait()
        finally:
            for g in groups:
                g.close()
        render = _render_only(num_envs, cam, min(seconds, 10.0))
    return {"render_threads": render_threads, "num_envs": num_envs, "views": cam.views,
            "size": size, "scenes": scenes, "episodes_per_scene": episodes_per_scene,
            "env_steps_per_s": rate, "render_only_steps_per_s": render, "ratio": rate / render}


def run(args) -> dict:
    cuda = args.device == "cuda" or (args.device == "auto" and torch.cuda.is_available())
    head = {"date": _dt.date.today().isoformat(),
            "machine": f"{platform.node()} {platform.machine()} {os.cpu_count()} CPUs",
            "device": torch.cuda.get_device_name() if cuda else "cpu",
            "gl_backend": gl.select_backend()}
    if args.config:  # one config, as given
        configs = [args.config] if isinstance(args.config, str) else list(args.config)
        over = {} if args.env_groups is None else {"workers": {"env_groups": args.env_groups}}
        if args.policy_lag:
            over = _merge(over, {"ppo": {"policy_lag": args.policy_lag[0]}})
        result = {**head, **measure(configs, args.reachability_checkpoint, args.updates,
                                    args.seconds, cuda, over)}
        r = result
        table = [("device / GL", f"{r['device']} / {r['gl_backend']}"),
                 ("config", f"{' + '.join(configs)} ({r['num_envs']} envs x "
                            f"{r['rollout_steps']} steps, {r['backbone']}, {r['views']} x "
                            f"{r['size']}^2, memory={r['memory']})"),
                 ("training env steps/s", f"{r['env_steps_per_s']:.1f}"),
                 ("render-only steps/s (same envs and size)",
                  f"{r['render_only_steps_per_s']:.1f}"),
                 ("sampler", f"env_groups {r['env_groups']}, torch_threads "
                             f"{r['torch_threads']}, render_threads {r['render_threads']}"),
                 ("ratio to render-only", f"{r['ratio']:.2f}"),
                 ("env-only steps/s (floor)", f"{r['env_only_steps_per_s']:.1f}"),
                 ("share: simulation", f"{r['sim_share']:.2f}"),
                 ("share: acting (policy + memory)", f"{r['forward_share']:.2f}"),
                 ("share: PPO update", f"{r['update_share']:.2f}"),
                 ("bottleneck", r["bottleneck"])]
        report(table, result, args.json)
        return result
    names = args.only or (["ep_memory"] if args.grid else list(SUITE))
    updates, seconds = (1, 0.5) if args.tiny else (args.updates, args.seconds)
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        reach = args.reachability_checkpoint or stage1_checkpoint(Path(tmp) / "stage1.ckpt")
        if args.grid:
            found = grid(names, reach, updates, cuda, args.tiny)
            result = {**head, "tiny": bool(args.tiny), "grid": found}
            keys = ("torch_threads", "render_threads", "env_groups", "num_envs")
            table = [("device / GL", f"{head['device']} / {head['gl_backend']}")] + [
                (f"{name}: " + ", ".join(f"{k}={r[k]}" for k in keys if k in r),
                 f"{r['env_steps_per_s']:.1f} env steps/s" + (" (best)" if r is g["best"] else ""))
                for name, g in found.items() for r in g["points"]]
            report(table, result, args.json)
            return result
        for name in names:
            if SUITE[name] is None:
                results[name] = measure_expert(2.0 if args.tiny else 4 * seconds,
                                               size=32 if args.tiny else 64)
                continue
            for lag in args.policy_lag or [None]:
                over = _suite_overrides(name, reach, args.tiny)
                if lag is not None:
                    over = _merge(over, {"ppo": {"policy_lag": lag}})
                key = name if lag is None else f"{name} (policy_lag {lag})"
                results[key] = measure(SUITE[name], reach, updates, seconds, cuda, over)
    result = {**head, "tiny": bool(args.tiny), "configs": results}
    table = [("device / GL", f"{head['device']} / {head['gl_backend']}")] + [
        (name, f"{r['env_steps_per_s']:.1f} env steps/s vs {r['render_only_steps_per_s']:.1f} "
               f"render-only ({r['num_envs']} env(s), {r['views']} x {r['size']}^2): ratio "
               f"{r['ratio']:.2f}") for name, r in results.items()]
    report(table, result, args.json)
    return result
