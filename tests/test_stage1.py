import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from memnav.envs.random_walk import WalkConfig, collect, load
from memnav.envs.render import CameraConfig
from memnav.lit.reach_data import PairDataset
from memnav.models.reachability import ReachabilityNet

ROOT = Path(__file__).parents[1]


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    cache = tmp_path_factory.mktemp("walks")
    path = collect("house_000003", WalkConfig(steps=150, seed=1), CameraConfig(height=32, width=32),
                   cache, progress=False)
    return load(path), cache


def test_random_walk_is_cached_and_valid(walk):
    traj, cache = walk
    assert traj.observations.shape == (151, 4, 32, 32, 3) and traj.observations.dtype == np.uint8
    steps = np.hypot(*np.diff(traj.poses[:, :2], axis=0).T)
    assert steps.max() <= 1.0 + 1e-6 and (steps > 0.5).any()  # 1 m forward steps, with turns
    turns = np.abs(np.diff(np.unwrap(traj.poses[:, 2])))
    assert np.allclose(turns[turns > 1e-6], np.radians(30), atol=1e-6)
    again = collect("house_000003", WalkConfig(steps=150, seed=1), CameraConfig(height=32, width=32),
                    cache, progress=False)
    assert np.array_equal(load(again).observations, traj.observations)  # from the cache


def test_tiny_training_on_rendered_pairs_lowers_the_loss(walk):
    traj, _ = walk
    ds = PairDataset([traj], pairs=32, k=5, negative_gap=30, seed=0)
    x1, x2, y = (torch.stack(t) for t in zip(*[ds[i] for i in range(len(ds))]))
    torch.manual_seed(0)
    net = ReachabilityNet("small", "batch", hidden=64)
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)

    def loss():
        return F.binary_cross_entropy_with_logits(net(x1, x2), y)

    net.eval()
    with torch.no_grad():
        before = loss().item()
    net.train()
    for _ in range(40):
        opt.zero_grad()
        loss().backward()
        opt.step()
    net.eval()
    with torch.no_grad():
        after = loss().item()
    assert after < 0.7 * before, (before, after)


def _cli(*args, timeout=600):
    proc = subprocess.run([sys.executable, "-m", "memnav.lit", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


SHIPPED = [[], ["configs/reachability.yaml"], ["configs/reachability_cpu.yaml"],
           ["configs/reachability.yaml", "configs/trainer/ddp.yaml"],
           ["configs/reachability.yaml", "configs/trainer/ddp_multinode.yaml"],
           ["configs/reachability_cpu.yaml", "configs/trainer/cpu_ddp.yaml"]]
"""Stage 1's shipped config combinations (none: the embedded default)."""


def test_every_shipped_config_parses(print_configs):
    printed = print_configs({" ".join(c) or "default": [a for f in c for a in ("--config", f)]
                             for c in SHIPPED})
    assert len(printed) == len(SHIPPED)
    for key, out in printed.items():
        assert "model:" in out and "data:" in out, key
        if "configs/trainer/ddp.yaml" in key:
            assert "strategy: ddp" in out and "backbone: resnet18" in out, key


def test_embedded_default_end_to_end_reduced(tmp_path):
    common = ["--data.cache_dir", str(tmp_path / "cache"),
              "--trainer.logger.init_args.save_dir", str(tmp_path / "runs")]
    out = _cli("fit", "--data.train_scenes", "1", "--data.val_scenes", "1", "--data.steps", "80",
               "--data.pairs", "40", "--data.size", "32", "--data.batch_size", "16",
               "--trainer.max_epochs", "1", "--trainer.limit_train_batches", "3",
               "--pictures.n_points", "60", "--pictures.references", "3", *common)
    run = tmp_path / "runs" / "reachability_cpu" / "version_0"
    assert str(run) in out and "best checkpoint" in out
    summary = json.loads((run / "summary.json").read_text())
    for key in ("val_acc", "val_auc", "train_acc", "val_precision", "val_recall",
                "heatmap_near_far_ratio", "negative_label_noise", "best_checkpoint"):
        assert key in summary, key
    assert 0 <= summary["val_acc"] <= 1
    assert (run / "pictures" / "heatmap.png").exists() and (run / "pictures" / "pr_curve.png").exists()
    # validate on the best checkpoint with the run's own config
    _cli("validate", "--config", str(run / "config.yaml"), "--ckpt_path",
         summary["best_checkpoint"], "--trainer.logger.init_args.version", "validate")
    val = json.loads((tmp_path / "runs" / "reachability_cpu" / "validate" / "summary.json").read_text())
    assert val["stage"] == "validate"
    assert val["val_acc"] == pytest.approx(summary["best_val_acc"], abs=1e-6)
    _cli("test", "--config", str(run / "config.yaml"), "--ckpt_path", summary["best_checkpoint"],
         "--data.test_scenes", "1", "--trainer.logger.init_args.version", "test")
    test = json.loads((tmp_path / "runs" / "reachability_cpu" / "test" / "summary.json").read_text())
    assert test["stage"] == "test" and 0 <= test["test_acc"] <= 1 and "test_auc" in test


def test_cpu_config_matches_the_embedded_default():
    from memnav.lit.cli import DEFAULT_CONFIG

    strip = lambda text: [l for l in text.splitlines() if not l.startswith("#")]  # noqa: E731
    assert strip((ROOT / "configs/reachability_cpu.yaml").read_text()) == strip(
        DEFAULT_CONFIG.read_text())


def test_main_job_recipe_reduced(tmp_path):
    """The main job's recipe (``configs/recipes/main.yaml``: stage 1 -> goal perception ->
    imitation -> PPO fine-tuning -> held-out check), each stage cut to seconds by a recipe
    extending it: the stages hand their checkpoints on, the imitation stage reuses the
    perception stage's expert episodes, and the run record's summary has the check's
    fields."""
    import yaml

    recipe = tmp_path / "main_tiny.yaml"
    out = tmp_path / "out"
    recipe.write_text(yaml.safe_dump({"defaults": ["main"], "stages": {
        "stage1": {"overrides": {
            "data.train_scenes": 1, "data.val_scenes": 1, "data.steps": 80, "data.pairs": 40,
            "data.size": 32, "data.batch_size": 16, "trainer.max_epochs": 1,
            "trainer.limit_train_batches": 2, "pictures.n_points": 40, "pictures.references": 2,
            "data.cache_dir": str(tmp_path / "cache")}},
        "perception": {"overrides": {
            "model.perception.episodes": 4, "model.perception.collect_workers": 2,
            "model.perception.data_root": "${out}/expert", "model.perception.size": 32,
            "model.perception.input_size": None, "model.perception.hidden": 32,
            "model.perception.batch_size": 8, "model.perception.steps_per_epoch": 4,
            "model.perception.val_scenes": 1, "model.perception.val_episodes_per_scene": 2,
            "model.perception.val_frames": 16, "model.perception.near_val_scenes": 0,
            "model.task.train_scenes": 1, "model.task.max_steps": 20, "trainer.max_epochs": 1}},
        "imitation": {"overrides": {
            "model.imitation.episodes": 4, "model.imitation.dagger_episodes": 2,
            "model.imitation.dagger_rounds": 1,
            "model.imitation.epochs_per_round": 1, "model.imitation.collect_workers": 2,
            "model.imitation.data_root": "${out}/expert", "model.model.size": 32,
            "model.model.hidden": 32, "model.task.train_scenes": 1, "model.task.max_steps": 20}},
        "finetune": {"overrides": {
            "trainer.max_steps": 2, "model.ppo.num_envs": 2, "model.ppo.rollout_steps": 8,
            "model.ppo.critic_warmup_updates": 1, "model.ppo.actor_warmup_updates": 1,
            "model.model.size": 32, "model.model.hidden": 32, "model.task.train_scenes": 1}},
        "check": {"protocol": str(tmp_path / "check.yaml")}}}))
    (tmp_path / "check.yaml").write_text(yaml.safe_dump(
        {"split": "test", "scenes": 1, "episodes_per_scene": 2, "difficulties": ["easy"],
         "max_steps": 10}))
    code = ("from memnav.recipes.main_job import main_job; "
            f"main_job({str(recipe)!r}, {str(out)!r}, echo=False)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=600, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "held-out check" in proc.stdout and "finetune (ran)" in proc.stdout
    summary = json.loads((out / "main_tiny" / "seed0" / "summary.json").read_text())
    for key in ("heldout_success", "heldout_success_ci", "blind_success", "blind_success_ci",
                "heldout_episodes"):
        assert key in summary, key
    assert summary["heldout_episodes"] == 2
    lo, hi = summary["heldout_success_ci"]
    assert 0 <= lo <= summary["heldout_success"] <= hi <= 1
    # a success came within the success distance and stopped
    assert summary["heldout_success"] <= summary["heldout_reached"] <= 1
    assert summary["heldout_success"] <= summary["heldout_stopped"] <= 1
    stages = summary["stages"]
    assert summary["checkpoint"] == stages["finetune"]["last"]
    for name in ("trajectories", "panoramas"):  # the pictures, and where they are said to be
        picture = Path(summary["heldout_pictures"][name])
        assert picture.stat().st_size > 1000 and str(picture) in proc.stdout
    il_log = (Path(stages["imitation"]["dir"]) / "log.txt").read_text()
    assert "4 resumed from disk" in il_log  # the perception stage's episodes
    assert stages["perception"]["best"] in (Path(stages["finetune"]["dir"]) / "config.yaml"
                                            ).read_text()
    il = json.loads((Path(stages["imitation"]["dir"]) / "attempt0" / "summary.json").read_text())
    assert [p["round"] for p in il["imitation_curve"]] == [0, 1]
    ft = json.loads((Path(stages["finetune"]["dir"]) / "attempt0" / "summary.json").read_text())
    for key in ("env_steps_per_s", "train_success", "learning_curve_png"):
        assert key in ft, key
    config = (Path(stages["finetune"]["dir"]) / "config.yaml").read_text()
    assert stages["stage1"]["best"] in config and stages["imitation"]["last"] in config
    # again: every stage is reused
    again = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           timeout=300, cwd=ROOT)
    assert again.returncode == 0 and again.stdout.count("(cached)") == 5, again.stdout[-2000:]
