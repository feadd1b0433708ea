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


def _tiny_ppo_config(tmp_path):
    """A PPO config small enough for a benchmark run in seconds."""
    config = tmp_path / "tiny_ppo.yaml"
    config.write_text(
        "model:\n  class_path: memnav.lit.ppo.PPOModule\n  init_args:\n"
        "    model: {backbone: small, size: 32, hidden: 32, augment: false}\n"
        "    ppo: {num_envs: 2, rollout_steps: 8, ppo_epochs: 1, num_minibatches: 1}\n"
        "    task: {train_scenes: 2, episodes_per_scene: 2, difficulties: [easy], max_steps: 6}\n")
    return config


def test_train_benchmark_writes_its_json(tmp_path):
    config = _tiny_ppo_config(tmp_path)
    r, _ = _bench("train", tmp_path / "train.json", "--config", str(config), "--updates", "2",
                  "--seconds", "1", "--env-groups", "1")
    assert r["env_groups"] == 1 and r["torch_threads"] is None and r["render_threads"] == 1
    assert r["updates_timed"] == 2 and r["env_steps_per_s"] > 0 and r["env_only_steps_per_s"] > 0
    shares = [r[k] for k in ("sim_share", "forward_share", "update_share")]
    assert all(0 < s < 1 for s in shares) and abs(sum(shares) - 1) < 0.05
    assert r["bottleneck"] in ("sim", "forward", "update")
    assert np.isclose(r["ratio"], r["env_steps_per_s"] / r["render_only_steps_per_s"])
    assert np.isclose(r["env_only_ratio"], r["env_steps_per_s"] / r["env_only_steps_per_s"])


def test_train_benchmark_with_a_policy_lag(tmp_path):
    """--policy-lag 1: the next rollout is collected during the update, so the step waits
    for little of it and the shares overlap (their sum is not 1)."""
    config = _tiny_ppo_config(tmp_path)
    r, _ = _bench("train", tmp_path / "train.json", "--config", str(config), "--updates", "2",
                  "--seconds", "0.5", "--policy-lag", "1")
    assert r["policy_lag"] == 1 and r["updates_timed"] == 2 and r["env_steps_per_s"] > 0
    assert 0 < r["update_share"] <= 1 and r["sim_share"] > 0


def test_train_benchmark_over_the_cpu_configs(tmp_path):
    """Without --config, `bench train` measures each CPU config beside the render-only rate
    of the same env count and image size (here a subset, at toy sizes)."""
    names = ["ep_memory", "frozen_encoder", "data_aug_replay", "expert"]
    r, stdout = _bench("train", tmp_path / "train.json", "--tiny", "--only", *names)
    assert set(r["configs"]) == set(names) and r["tiny"]
    for name, c in r["configs"].items():
        assert c["env_steps_per_s"] > 0 and c["render_only_steps_per_s"] > 0, name
        assert np.isclose(c["ratio"], c["env_steps_per_s"] / c["render_only_steps_per_s"])
        assert name in stdout
    assert r["configs"]["ep_memory"]["memory"] == "episodic"
    assert r["configs"]["frozen_encoder"]["freeze_encoder"]
    assert not r["configs"]["frozen_encoder"]["augment_replay"]
    replay = r["configs"]["data_aug_replay"]  # the update reads the act-time draw's features
    assert replay["augment"] and replay["freeze_encoder"] and replay["augment_replay"]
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
    lag = cmds["train_lagged"][0]
    assert lag[-4:] == ["--env-groups", "1", "--policy-lag", "1"]
    (tmp_path / "train_lagged.json").write_text(json.dumps(dict(common, env_steps_per_s=120.0,
                                                                env_groups=1, policy_lag=1)))
    rows = dict(_figures(tmp_path))
    assert rows["stage 2 env steps/s, policy lag 1 (next rollout collected during the update)"] \
        == "120 (1.20x the sequential sampler)"
