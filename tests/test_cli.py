import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from memnav.envs.house import HouseSpec
from memnav.envs.layout import generate_house
from memnav.envs.preview import main as preview_main


def test_preview_writes_spec_and_pictures(tmp_path, capsys):
    preview_main(["--seed", "3", "--out", str(tmp_path), "--panoramas", "2", "--size", "64"])
    assert HouseSpec.load(tmp_path / "house.json") == generate_house(3)
    over = cv2.imread(str(tmp_path / "overhead.png"))
    pano = cv2.imread(str(tmp_path / "panoramas.png"))
    sheet = cv2.imread(str(tmp_path / "materials.png"))
    assert over is not None and over.std() > 10
    assert pano.shape == (2 * 64, 4 * 64, 3) and pano.std() > 10
    assert sheet is not None
    assert "house with 3 rooms" in capsys.readouterr().out


def test_preview_of_a_scene_file(tmp_path):
    spec = generate_house(8)
    path = tmp_path / "mine.json"
    spec.to_json(path)
    preview_main(["--scene", str(path), "--out", str(tmp_path / "out"), "--panoramas", "1",
                  "--size", "32"])
    assert (tmp_path / "out" / "overhead.png").exists()


def test_preview_of_a_source_writes_one_folder_per_scene(tmp_path, capsys):
    from pathlib import Path

    scenes = Path(__file__).parents[1] / "assets" / "scenes"
    preview_main(["--scene", "procedural:4-5", "--out", str(tmp_path / "p"), "--panoramas", "1",
                  "--size", "16"])
    assert sorted(d.name for d in (tmp_path / "p").iterdir()) == ["house_000004", "house_000005"]
    assert (tmp_path / "p" / "house_000005" / "house.json").exists()  # houses keep their spec
    preview_main(["--scene", str(scenes), "--out", str(tmp_path / "d"), "--panoramas", "1",
                  "--size", "16"])
    folders = {d.name for d in (tmp_path / "d").iterdir()}
    assert {"two_rooms_xml", "house_seed3_glb", "studio_json"} <= folders
    assert all((tmp_path / "d" / f / "overhead.png").exists() for f in folders)
    assert "house_000004: house with" in capsys.readouterr().out


@pytest.mark.parametrize("name", ["two_rooms.xml", "house_seed3.glb"])
def test_preview_overhead_of_a_scene_without_house_spec_shows_its_rooms(tmp_path, name):
    from pathlib import Path

    scene = Path(__file__).parents[1] / "assets" / "scenes" / name
    preview_main(["--scene", str(scene), "--out", str(tmp_path), "--panoramas", "1",
                  "--size", "32"])
    over = cv2.imread(str(tmp_path / "overhead.png"))
    # framed by the house (an infinite floor plane bounds nothing), not its ceiling: the
    # floor inside shows through and the walls are darker than the middle of a room
    h, w = over.shape[:2]
    assert max(h, w) < 600 and over.std() > 10
    centre = over[h // 4: 3 * h // 4, w // 4: 3 * w // 4].mean()
    rows, cols = over.mean(axis=(1, 2)), over.mean(axis=(0, 2))
    assert rows[:h // 8].min() < 0.8 * centre and cols[:w // 8].min() < 0.8 * centre


def test_shipped_scenes_load():
    from pathlib import Path

    scenes = sorted(Path(__file__).parents[1].glob("assets/scenes/*.json"))
    assert scenes, "assets/scenes ships example houses"
    for path in scenes:
        spec = HouseSpec.load(path)
        assert spec.rooms and spec.doors


def _bench(which: str, out, *args: str) -> tuple[dict, str]:
    """Runs ``python -m memnav.bench WHICH --json OUT ARGS``; (its JSON, its stdout)."""
    proc = subprocess.run([sys.executable, "-m", "memnav.bench", which, "--json", str(out),
                           *args], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(out.read_text()), proc.stdout


def test_render_benchmark_with_the_miniworld_peer(tmp_path):
    """`bench render --peer miniworld --tiny` times Miniworld alternating with ours and writes
    the peer keys; without Miniworld it says how to install it."""
    from memnav.bench import peer

    if not peer.available():
        proc = subprocess.run([sys.executable, "-m", "memnav.bench", "render", "--tiny",
                               "--peer", "miniworld", "--json", str(tmp_path / "r.json")],
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode != 0 and "pip install miniworld" in proc.stderr
        pytest.skip("Miniworld is not installed (pip install -e '.[bench]'): checked the message")
    r, stdout = _bench("render", tmp_path / "render.json", "--tiny", "--peer", "miniworld")
    for key in ("frames_per_s", "peer_frames_per_s", "peer_ratio", "large_house_ratio"):
        assert key in r, key
    assert r["frames_per_s"] == pytest.approx(r["views"] * r["panoramas_per_s"])
    assert r["peer_ratio"] == pytest.approx(r["frames_per_s"] / r["peer_frames_per_s"])
    assert r["peer_frames_per_s"] > 0 and "peer ratio" in stdout


def test_render_benchmark_writes_its_json(tmp_path):
    r, stdout = _bench("render", tmp_path / "render.json", "--rounds", "1", "--seconds", "0.2",
                       "--workers", "1", "--size", "32")
    for key in ("gl_renderer", "panoramas_per_s", "floor_panoramas_per_s", "ratio", "workers",
                "new_house_s", "rss_mb"):
        assert key in r, key
    assert np.isclose(r["ratio"], r["panoramas_per_s"] / r["floor_panoramas_per_s"])
    assert r["panoramas_per_s"] > 0 and r["workers"]["1"] > 0
    assert "ratio" in stdout
    assert r["large_house_rooms"] == 9 and r["house_rooms"] == 3
    assert np.isclose(r["large_house_ratio"],
                      r["large_house_panoramas_per_s"] / r["panoramas_per_s"])


def test_scan_benchmark_writes_its_json(tmp_path):
    r, stdout = _bench("scan", tmp_path / "scan.json", "--faces", "20000", "--rounds", "1",
                       "--seconds", "0.2", "--size", "32")
    assert 15000 < r["faces"] < 25000 and r["textures"] == 8  # one texture per room
    # 8 rooms of 4 x 3 m minus the agent's radius along the walls
    assert 50 < r["island_m2"] < 96
    assert np.isclose(r["ratio"], r["panoramas_per_s"] / r["floor_panoramas_per_s"])
    assert r["read_convert_s"] > 0 and "ratio" in stdout


def test_env_benchmark_writes_its_json(tmp_path):
    r, _ = _bench("env", tmp_path / "env.json", "--rounds", "1", "--seconds", "0.3",
                  "--num-envs", "2", "--size", "32", "--episodes", "40")
    for key in ("env_steps_per_s", "render_only_steps_per_s", "ratio", "vector_env_steps_per_s",
                "distance_field_ms", "episodes_s"):
        assert r[key] > 0, key
    assert np.isclose(r["ratio"], r["env_steps_per_s"] / r["render_only_steps_per_s"])


def test_topdown_cli_draws_the_trajectory(tmp_path):
    from memnav.envs.topdown import COLOURS
    from memnav.envs.topdown import main as topdown_main

    out = tmp_path / "map.png"
    topdown_main(["--seed", "5", "--difficulty", "medium", "--out", str(out)])
    img = cv2.imread(str(out))[..., ::-1]
    tint = (0.6 * np.array(COLOURS["success"]) + 0.4 * np.array(COLOURS["island"])).astype(int)
    for name, colour in [(n, np.array(COLOURS[n])) for n in ("path", "start", "goal", "obstacle")
                         ] + [("success region", tint)]:
        assert (np.abs(img.astype(int) - colour).sum(-1) < 10).sum() > 20, name


def test_reach_benchmark_writes_its_json(tmp_path):
    r, _ = _bench("reach", tmp_path / "reach.json", "--configs", "cpu", "--seconds", "0.5",
                  "--batch", "4")
    assert r["cpu"]["pairs_per_s"] > 0 and r["cpu"]["no_augment_pairs_per_s"] > 0


def test_attention_benchmark_writes_its_json(tmp_path):
    from memnav.bench.__main__ import main

    out = tmp_path / "attention.json"
    main(["attention", "--steps", "64", "--slots", "5", "--distinct", "40", "--rounds", "2",
          "--json", str(out)])
    r = json.loads(out.read_text())
    assert (r["steps"], r["slots"], r["distinct"]) == (64, 5, 40)
    assert len(r["seconds"]["slot_table"]) == len(r["seconds"]["multihead"]) == 2
    assert r["speedup"] == pytest.approx(r["best_seconds"]["multihead"]
                                         / r["best_seconds"]["slot_table"])


def test_augment_benchmark_writes_its_json(tmp_path):
    from memnav.bench.__main__ import main

    out = tmp_path / "augment.json"
    main(["augment", "--views", "16", "--size", "16", "--rounds", "2", "--json", str(out)])
    r = json.loads(out.read_text())
    assert (r["views"], r["size"]) == (16, 16)
    assert len(r["seconds"]["panorama_augment"]) == len(r["seconds"]["kornia_color_jitter"]) == 2
    assert r["views_per_s"]["panorama_augment"] == pytest.approx(
        16 / min(r["seconds"]["panorama_augment"]))


def test_train_benchmark_writes_its_json(tmp_path):
    config = tmp_path / "tiny_ppo.yaml"
    config.write_text(
        "model:\n  class_path: memnav.lit.ppo.PPOModule\n  init_args:\n"
        "    model: {backbone: small, size: 32, hidden: 32, augment: false}\n"
        "    ppo: {num_envs: 2, rollout_steps: 8, ppo_epochs: 1, num_minibatches: 1}\n"
        "    task: {train_scenes: 2, episodes_per_scene: 2, difficulties: [easy], max_steps: 6}\n")
    r, _ = _bench("train", tmp_path / "train.json", "--config", str(config), "--updates", "2",
                  "--seconds", "1", "--env-groups", "1")
    assert r["env_groups"] == 1 and r["torch_threads"] is None and r["render_threads"] == 1
    assert r["updates_timed"] == 2 and r["env_steps_per_s"] > 0 and r["env_only_steps_per_s"] > 0
    shares = [r[k] for k in ("sim_share", "forward_share", "update_share")]
    assert all(0 < s < 1 for s in shares) and abs(sum(shares) - 1) < 0.05
    assert r["bottleneck"] in ("sim", "forward", "update")
    assert np.isclose(r["ratio"], r["env_steps_per_s"] / r["render_only_steps_per_s"])
    assert np.isclose(r["env_only_ratio"], r["env_steps_per_s"] / r["env_only_steps_per_s"])


def test_train_benchmark_over_the_cpu_configs(tmp_path):
    """Without --config, `bench train` measures each CPU config beside the render-only rate
    of the same env count and image size (here a subset, at toy sizes)."""
    names = ["ep_memory", "frozen_encoder", "expert"]
    r, stdout = _bench("train", tmp_path / "train.json", "--tiny", "--only", *names)
    assert set(r["configs"]) == set(names) and r["tiny"]
    for name, c in r["configs"].items():
        assert c["env_steps_per_s"] > 0 and c["render_only_steps_per_s"] > 0, name
        assert np.isclose(c["ratio"], c["env_steps_per_s"] / c["render_only_steps_per_s"])
        assert name in stdout
    assert r["configs"]["ep_memory"]["memory"] == "episodic"
    assert r["configs"]["frozen_encoder"]["freeze_encoder"]
    assert r["configs"]["expert"]["num_envs"] == 4  # the expert acts in four env workers
    assert r["configs"]["ep_memory"]["env_groups"] == 1  # cpu.yaml: the measured best


def test_train_benchmark_names_a_bad_config(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("trainer: {}\n")
    proc = subprocess.run([sys.executable, "-m", "memnav.bench", "train", "--config", str(bad)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0 and "bad.yaml" in proc.stderr


def test_gpu_check_refuses_without_a_gpu_and_dry_runs(tmp_path):
    import torch

    if torch.cuda.is_available():
        pytest.skip("a GPU is present: the refusal is not testable here")
    refused = subprocess.run([sys.executable, "-m", "memnav.bench", "gpu", "--out", str(tmp_path)],
                             capture_output=True, text=True, timeout=120)
    assert refused.returncode != 0 and "no CUDA device" in refused.stderr
    proc = subprocess.run(
        [sys.executable, "-m", "memnav.bench", "gpu", "--tiny", "--allow-cpu", "--out",
         str(tmp_path), "--only", "render", "reach"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    r = json.loads((tmp_path / "gpu_check.json").read_text())
    assert r["steps"]["render"]["status"] == "ok" and r["steps"]["reach"]["status"] == "ok"
    assert set(r["steps"]) == {"render", "reach"}
    assert "| panoramas/s, 1 process" in r["table"] and "stage 1 pairs/s, cpu config" in r["table"]


def test_gpu_check_reports_the_overlapped_sampler_beside_the_sequential_one(tmp_path):
    from memnav.bench.gpu import _commands, _figures

    cmds = _commands(tmp_path, tiny=False)
    seq, over = cmds["train_sequential"][0], cmds["train"][0]
    assert seq[-2:] == ["--env-groups", "1"] and over[-2:] == ["--env-groups", "2"]
    assert seq[:-2] == [
        str(tmp_path / "train_sequential.json") if a == str(tmp_path / "train.json") else a
        for a in over[:-2]]
    common = dict(config=["configs/ppo/paper.yaml"], sim_share=0.5, forward_share=0.2,
                  update_share=0.3, bottleneck="sim")
    (tmp_path / "train.json").write_text(json.dumps(dict(common, env_steps_per_s=150.0,
                                                         env_groups=2)))
    (tmp_path / "train_sequential.json").write_text(json.dumps(dict(common, env_steps_per_s=100.0,
                                                                    env_groups=1)))
    rows = dict(_figures(tmp_path))
    assert rows["stage 2 env steps/s, sequential sampler (env_groups 1)"] == (
        "100 (overlapped, env_groups 2: 1.50x)")


def _recording_python(tmp_path):
    """A stand-in python for scripts/cpu_experiments.sh: it records each call's arguments as
    a JSON line in the returned log, and answers the script's ``-c`` look-up of a stage's best
    checkpoint with ``best.ckpt`` beside the summary it was asked to read."""
    log = tmp_path / "calls.jsonl"
    fake = tmp_path / "python"
    fake.write_text(f"#!{sys.executable}\nimport json, sys\n"
                    "if sys.argv[1] == '-c':\n"
                    "    print(sys.argv[3].replace('summary.json', 'best.ckpt'))\nelse:\n"
                    f"    open({str(log)!r}, 'a').write(json.dumps(sys.argv[1:]) + '\\n')\n")
    fake.chmod(0o755)
    return fake, log


def test_cpu_experiment_script_runs_resolve_to_the_paths_it_reads(tmp_path):
    """RECIPE=bearing scripts/cpu_experiments.sh, its commands recorded by a stand-in python:
    parsed as LightningCLI parses them (``--print_config``), the clone writes where the
    fine-tuning initialises from, the fine-tuning where the test restores from (a recipe
    config after the run's name once renamed the runs), and data_aug keeps augmenting."""
    import os
    from pathlib import Path

    import yaml

    root = Path(__file__).parents[1]
    fake, log = _recording_python(tmp_path)
    out = tmp_path / "out"
    proc = subprocess.run(["bash", "scripts/cpu_experiments.sh", "S1.ckpt", "14", "0", str(out)],
                          capture_output=True, text=True, timeout=60, cwd=root,
                          env=dict(os.environ, PYTHON=str(fake), RECIPE="bearing"))
    assert proc.returncode == 0, proc.stderr
    calls = [json.loads(line) for line in log.read_text().splitlines()]
    lit = [c for c in calls if c[:2] == ["-m", "memnav.lit"]]
    assert len(lit) == 1 + 4 * 4  # the bearing stage, then per variant clone, fit, 2 test shards

    def resolved(call: list[str]) -> dict:
        proc = subprocess.run([sys.executable, *call, "--print_config"], capture_output=True,
                              text=True, timeout=120, cwd=root)
        assert proc.returncode == 0, proc.stderr[-2000:]
        return yaml.safe_load(proc.stdout)

    def run_dir(cfg: dict) -> Path:
        args = cfg["trainer"]["logger"]["init_args"]
        return Path(args["save_dir"]) / args["name"]

    clone, fit, test = [c for c in lit if "configs/ppo/variants/data_aug.yaml" in c][:3]
    clone_cfg, fit_cfg = resolved(clone), resolved(fit)
    assert clone_cfg["model"]["init_args"]["model"]["augment"] is True
    assert fit_cfg["model"]["init_args"]["model"]["augment"] is True
    assert fit_cfg["model"]["init_args"]["init_checkpoint"] == str(
        run_dir(clone_cfg) / "version_0" / "checkpoints" / "last.ckpt")
    assert run_dir(fit_cfg) == out / "seed0" / "ppo_data_aug_cpu"
    assert test[test.index("--ckpt_path") + 1] == str(
        run_dir(fit_cfg) / "version_0" / "checkpoints" / "last.ckpt")


def test_cpu_experiment_script_runs_the_variants_asked_for(tmp_path):
    """VARIANTS picks and orders the variants; an unknown one stops the script before any
    stage runs, naming it."""
    import os
    from pathlib import Path

    root = Path(__file__).parents[1]
    fake, log = _recording_python(tmp_path)

    def run(variants: str) -> subprocess.CompletedProcess:
        return subprocess.run(["bash", "scripts/cpu_experiments.sh", "S1.ckpt", "14", "0",
                               str(tmp_path / "out")], capture_output=True, text=True,
                              timeout=60, cwd=root, env=dict(os.environ, PYTHON=str(fake),
                                                             RECIPE="bearing", VARIANTS=variants))

    proc = run("ep_memory rl_baseline")
    assert proc.returncode == 0, proc.stderr
    calls = [json.loads(line) for line in log.read_text().splitlines()]
    fits = [c for c in calls if c[:3] == ["-m", "memnav.lit", "fit"]]
    order = [next(a for a in c if a.startswith("configs/ppo/variants/")) for c in fits[1:]]
    assert order == ["configs/ppo/variants/ep_memory.yaml"] * 2 + [
        "configs/ppo/variants/rl_baseline.yaml"] * 2  # the clone, then the fine-tuning
    log.unlink()
    proc = run("ep_memory lt_memroy")
    assert proc.returncode == 2 and "lt_memroy" in proc.stderr, proc.stderr
    assert not log.exists()


def test_cpu_experiment_script_refuses_to_read_an_earlier_runs_results(tmp_path):
    """Every stage is written to an explicit version_0, the one read back; a run directory
    left by an earlier run of the same OUT and SEED stops the script before any stage runs,
    naming it, while another SEED in the same OUT still runs."""
    import os
    from pathlib import Path

    root = Path(__file__).parents[1]
    fake, log = _recording_python(tmp_path)
    out = tmp_path / "out"

    def run(seed: str) -> subprocess.CompletedProcess:
        return subprocess.run(["bash", "scripts/cpu_experiments.sh", "S1.ckpt", "14", seed,
                               str(out)], capture_output=True, text=True, timeout=60, cwd=root,
                              env=dict(os.environ, PYTHON=str(fake), RECIPE="bearing",
                                       VARIANTS="ep_memory", BASELINES="0"))

    assert run("0").returncode == 0
    fits = [c for c in map(json.loads, log.read_text().splitlines()) if c[2:3] == ["fit"]]
    assert len(fits) == 3  # the bearing stage, the clone, the fine-tuning
    assert all(c[c.index("--trainer.logger.init_args.version") + 1] == "0" for c in fits)
    log.unlink()
    for stale in ("bearing_cpu", "il_ep_memory_cpu", "ppo_ep_memory_cpu"):
        (out / "seed0" / stale / "version_0").mkdir(parents=True)
        proc = run("0")
        assert proc.returncode == 2 and str(out / "seed0" / stale) in proc.stderr, proc.stderr
        assert not log.exists()
        (out / "seed0" / stale / "version_0").rmdir()
        (out / "seed0" / stale).rmdir()
    (out / "seed0" / "ppo_ep_memory_cpu").mkdir()
    assert run("1").returncode == 0 and log.exists()


def test_cpu_experiment_script_skips_the_baselines_for_a_further_seed(tmp_path):
    """BASELINES=0 (a further seed) runs no baseline and no blind walker, and still tables the
    variants' test shards; by default both run."""
    import os
    from pathlib import Path

    root = Path(__file__).parents[1]
    fake, log = _recording_python(tmp_path)

    def evals(**extra: str) -> list[list[str]]:
        proc = subprocess.run(["bash", "scripts/cpu_experiments.sh", "S1.ckpt", "14", "1",
                               str(tmp_path / "out")], capture_output=True, text=True,
                              timeout=60, cwd=root, env=dict(os.environ, PYTHON=str(fake),
                                                             VARIANTS="ep_memory", **extra))
        assert proc.returncode == 0, proc.stderr
        calls = [json.loads(line) for line in log.read_text().splitlines()]
        log.unlink()
        return [c[2:] for c in calls if c[:2] == ["-m", "memnav.eval"]]

    assert [c[0] for c in evals()] == ["baselines", "baselines", "blind", "table"]
    table = evals(BASELINES="0")
    assert [c[0] for c in table] == ["table"]
    assert [a.split("=")[0] for a in table[0] if "episodes.json" in a] == ["ep_memory"] * 2


def test_cpu_experiment_script_fine_tunes_on_hard_episodes(tmp_path):
    """FINETUNE=hard: the fine-tuning (and only it, not the clone) sees hard episodes of 250
    steps with a cost on a failed STOP, as LightningCLI resolves the recorded commands; with a
    recipe that does not fine-tune a clone it is refused, naming the variable."""
    import os
    from pathlib import Path

    import yaml

    root = Path(__file__).parents[1]
    fake, log = _recording_python(tmp_path)

    def run(**extra: str) -> subprocess.CompletedProcess:
        return subprocess.run(["bash", "scripts/cpu_experiments.sh", "S1.ckpt", "14", "0",
                               str(tmp_path / "out")], capture_output=True, text=True,
                              timeout=60, cwd=root, env=dict(os.environ, PYTHON=str(fake),
                                                             VARIANTS="ep_memory", **extra))

    assert run(RECIPE="bearing", FINETUNE="hard", PPO_ENV_STEPS="53760").returncode == 0
    calls = [json.loads(line) for line in log.read_text().splitlines()]
    fits = [c for c in calls if c[:3] == ["-m", "memnav.lit", "fit"]]
    # picked by their base config, not by position: the clone's, then PPO's
    clone, = [c for c in fits if c[c.index("--config") + 1] == "configs/il/cpu.yaml"]
    fit, = [c for c in fits if c[c.index("--config") + 1] == "configs/ppo/cpu.yaml"]

    def task(call: list[str]) -> dict:
        proc = subprocess.run([sys.executable, *call, "--print_config"], capture_output=True,
                              text=True, timeout=120, cwd=root)
        assert proc.returncode == 0, proc.stderr[-2000:]
        return yaml.safe_load(proc.stdout)["model"]["init_args"]["task"]

    assert fit[fit.index("--model.ppo.max_env_steps") + 1] == "53760"
    assert fit[fit.index("--trainer.max_time") + 1] == "00:00:14:00"  # MINUTES, Lightning's form
    assert "--model.ppo.max_env_steps" not in clone
    fit_task, clone_task = task(fit), task(clone)
    assert fit_task["difficulties"] == ["easy", "medium", "hard"]
    assert (fit_task["max_steps"], fit_task["failed_stop_reward"]) == (250, -0.5)
    assert "hard" not in clone_task["difficulties"] and clone_task["max_steps"] == 100
    assert clone_task["failed_stop_reward"] == 0.0
    for bad in (dict(RECIPE="paper", FINETUNE="hard"), dict(RECIPE="bearing", FINETUNE="long")):
        proc = run(**bad)
        assert proc.returncode == 2 and "FINETUNE" in proc.stderr


def test_cpu_experiment_script_feeds_the_near_goal_detector_to_every_stage_2_run(tmp_path):
    """NEAR_GOAL=1: the near-goal stage runs once per OUT (a second seed reuses a finished
    run; a run killed, or stopped with no best checkpoint, trains again into the same
    version), and the clone, the fine-tuning and the test all resolve to its best checkpoint
    as the policy's near-goal input; with a recipe that has no clone it is refused, naming
    it."""
    import os
    from pathlib import Path

    import yaml

    root = Path(__file__).parents[1]
    fake, log = _recording_python(tmp_path)
    out = tmp_path / "out"

    def run(seed: str, minutes: str = "14", **extra: str) -> list[list[str]]:
        proc = subprocess.run(["bash", "scripts/cpu_experiments.sh", "S1.ckpt", minutes, seed,
                               str(out)], capture_output=True, text=True, timeout=60, cwd=root,
                              env=dict(os.environ, PYTHON=str(fake), VARIANTS="ep_memory",
                                       BASELINES="0", **extra))
        assert proc.returncode == 0, proc.stderr
        calls = [json.loads(line) for line in log.read_text().splitlines()]
        log.unlink()
        return [c for c in calls if c[:2] == ["-m", "memnav.lit"]]

    def resolved(call: list[str]) -> dict:
        proc = subprocess.run([sys.executable, *call, "--print_config"], capture_output=True,
                              text=True, timeout=120, cwd=root)
        assert proc.returncode == 0, proc.stderr[-2000:]
        return yaml.safe_load(proc.stdout)["model"]["init_args"]

    lit = run("0", RECIPE="bearing", NEAR_GOAL="1")
    stage = [c for c in lit if "configs/near_goal/cpu.yaml" in c]
    assert len(stage) == 1 and len(lit) == 1 + 1 + 4  # bearing, detector, clone, fit, 2 shards
    cfg = resolved(stage[0])
    assert cfg["near_goal"]["stage1_checkpoint"] == "S1.ckpt"
    assert stage[0][stage[0].index("--trainer.logger.init_args.version") + 1] == "0"
    detector = str(out / "near_goal_cpu" / "version_0" / "best.ckpt")
    clone, fit, test = [c for c in lit if "configs/ppo/variants/ep_memory.yaml" in c][:3]
    for call in (clone, fit):
        assert resolved(call)["model"]["near_goal_checkpoint"] == detector
    assert test[test.index("--model.model.near_goal_checkpoint") + 1] == detector
    # a killed run (no summary) or one that ended before validating (no best checkpoint)
    # trains again; a finished one is reused by a further seed
    summary = out / "near_goal_cpu" / "version_0" / "summary.json"
    summary.parent.mkdir(parents=True)

    def trains() -> bool:
        return any("configs/near_goal/cpu.yaml" in c for c in run("1", RECIPE="bearing",
                                                                 NEAR_GOAL="1"))

    assert trains()
    summary.write_text(json.dumps({"stage": "fit", "epoch": 0}))
    assert trains()
    summary.write_text(json.dumps({"stage": "fit", "best_checkpoint": "best.ckpt"}, indent=1))
    lit = run("1", "100", RECIPE="bearing", NEAR_GOAL="1")
    assert not [c for c in lit if "configs/near_goal/cpu.yaml" in c]
    fit = next(c for c in lit if c[2] == "fit" and "configs/ppo/cpu.yaml" in c)
    assert fit[fit.index("--trainer.max_time") + 1] == "00:01:40:00"  # 100 minutes
    assert all(c[c.index("--model.model.near_goal_checkpoint") + 1] == detector
               for c in lit if "configs/ppo/variants/ep_memory.yaml" in c)
    assert not [c for c in run("0", RECIPE="bearing") if "--model.model.near_goal_checkpoint" in c]
    for bad in (dict(RECIPE="paper", NEAR_GOAL="1"), dict(RECIPE="bearing", NEAR_GOAL="yes")):
        proc = subprocess.run(["bash", "scripts/cpu_experiments.sh", "S1.ckpt", "14", "0",
                               str(out)], capture_output=True, text=True, timeout=60, cwd=root,
                              env=dict(os.environ, PYTHON=str(fake), **bad))
        assert proc.returncode == 2 and "NEAR_GOAL" in proc.stderr, proc.stderr


def test_paper_cluster_launcher_dry_run(tmp_path):
    import os
    import re
    from pathlib import Path

    root = Path(__file__).parents[1]
    proc = subprocess.run(["bash", "scripts/paper_slurm.sh", "--nodes", "4", "--gpus", "8",
                           "--out", str(tmp_path)], capture_output=True, text=True, timeout=60,
                          cwd=root, env=dict(os.environ, DRY_RUN="1"))
    assert proc.returncode == 0, proc.stderr
    jobs = [line for line in proc.stderr.splitlines() if line.startswith("sbatch")]
    assert len(jobs) == 1 + 4 * 2  # stage 1, then a fit and a test per variant
    assert "afterok" not in jobs[0] and "--nodes=4" in jobs[0]
    for variant in ("rl_baseline", "data_aug", "ep_memory", "lt_memory"):
        fit = next(j for j in jobs if f"--job-name=memnav-{variant} " in j)
        test = next(j for j in jobs if f"--job-name=memnav-{variant}-test " in j)
        assert "--dependency=afterok:stage1" in fit and f"--dependency=afterok:{variant}" in test
        assert "--config configs/ppo/paper.yaml" in fit and "--trainer.num_nodes 4" in fit
        assert f"--config configs/ppo/variants/{variant}.yaml" in fit
        assert f"--config configs/ppo/variants/{variant}.yaml" in test
        assert " test " in test and f"{tmp_path}/{variant}/main/checkpoints/last.ckpt" in test
        for cfg in re.findall(r"--config (\S+)", fit):
            assert (root / cfg).exists(), cfg


def test_paper_cluster_launcher_bearing_recipe_dry_run(tmp_path):
    """RECIPE=bearing: the goal-bearing stage after stage 1, each clone after it and reading
    its checkpoint, the fine-tuning reading it too."""
    import os
    from pathlib import Path

    root = Path(__file__).parents[1]
    proc = subprocess.run(["bash", "scripts/paper_slurm.sh", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=60, cwd=root,
                          env=dict(os.environ, DRY_RUN="1", RECIPE="bearing"))
    assert proc.returncode == 0, proc.stderr
    jobs = [line for line in proc.stderr.splitlines() if line.startswith("sbatch")]
    assert len(jobs) == 2 + 4 * 3  # stage 1, the bearing stage, then clone, fit, test
    bearing = next(j for j in jobs if "--job-name=memnav-bearing " in j)
    assert "--dependency=afterok:stage1" in bearing and "configs/bearing/paper.yaml" in bearing
    net = f"--model.model.bearing_checkpoint {tmp_path}/bearing/main/checkpoints/last.ckpt"
    for variant in ("rl_baseline", "ep_memory"):
        il = next(j for j in jobs if f"--job-name=memnav-{variant}-il " in j)
        fit = next(j for j in jobs if f"--job-name=memnav-{variant} " in j)
        assert "--dependency=afterok:bearing" in il and net in il and net in fit
        assert f"--dependency=afterok:{variant}-il" in fit
