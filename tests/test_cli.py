import json
import subprocess
import sys

import cv2
import numpy as np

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


def test_shipped_scenes_load():
    from pathlib import Path

    scenes = sorted(Path(__file__).parents[1].glob("assets/scenes/*.json"))
    assert scenes, "assets/scenes ships example houses"
    for path in scenes:
        spec = HouseSpec.load(path)
        assert spec.rooms and spec.doors


def test_render_benchmark_writes_its_json(tmp_path):
    out = tmp_path / "render.json"
    proc = subprocess.run(
        [sys.executable, "-m", "memnav.bench", "render", "--json", str(out), "--rounds", "1",
         "--seconds", "0.2", "--workers", "1", "--size", "32"],
        capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    r = json.loads(out.read_text())
    for key in ("gl_renderer", "panoramas_per_s", "floor_panoramas_per_s", "ratio", "workers",
                "new_house_s", "rss_mb"):
        assert key in r, key
    assert np.isclose(r["ratio"], r["panoramas_per_s"] / r["floor_panoramas_per_s"])
    assert r["panoramas_per_s"] > 0 and r["workers"]["1"] > 0
    assert "ratio" in proc.stdout


def test_env_benchmark_writes_its_json(tmp_path):
    out = tmp_path / "env.json"
    proc = subprocess.run(
        [sys.executable, "-m", "memnav.bench", "env", "--json", str(out), "--rounds", "1",
         "--seconds", "0.3", "--num-envs", "2", "--size", "32", "--episodes", "40"],
        capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    r = json.loads(out.read_text())
    for key in ("env_steps_per_s", "render_only_steps_per_s", "ratio", "vector_env_steps_per_s",
                "distance_field_ms", "episodes_s"):
        assert r[key] > 0, key
    assert np.isclose(r["ratio"], r["env_steps_per_s"] / r["render_only_steps_per_s"])


def test_oracle_cli(tmp_path):
    from memnav.envs.oracle import main as oracle_main

    out = tmp_path / "oracle.json"
    oracle_main(["--num-episodes", "12", "--scenes", "2", "--json", str(out)])
    r = json.loads(out.read_text())
    assert r["num_episodes"] == 12 and len(r["episodes"]) == 12
    assert r["success"] >= 0.98 and r["spl"] >= 0.9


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
    out = tmp_path / "reach.json"
    proc = subprocess.run(
        [sys.executable, "-m", "memnav.bench", "reach", "--json", str(out), "--configs", "cpu",
         "--seconds", "0.5", "--batch", "4"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    r = json.loads(out.read_text())
    assert r["cpu"]["pairs_per_s"] > 0 and r["cpu"]["no_augment_pairs_per_s"] > 0
