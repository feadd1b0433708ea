import gzip
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from memnav.envs import episodes as E
from memnav.envs.builder import build_model, make_data
from memnav.envs.layout import generate_house
from memnav.envs.navgrid import NavGrid
from test_navgrid import _room, _scene


@pytest.fixture(scope="module")
def grid5():
    m = build_model(generate_house(5))
    return NavGrid.from_model(m, make_data(m))


def test_difficulty_bins_are_respected(grid5):
    counts = {"easy": 20, "medium": 20, "hard": 20, "extra": 5}
    eps = E.generate_episodes(grid5, "house_000005", counts, np.random.default_rng(0))
    assert {k: sum(e.difficulty == k for e in eps) for k in counts} == counts
    for e in eps[:20]:
        lo, hi = E.DIFFICULTIES[e.difficulty]
        assert lo <= e.geodesic_distance < hi
        # the stored distance is the geodesic from start to goal on this grid
        assert grid5.geodesic(e.start[:2], e.goal[:2]) == pytest.approx(e.geodesic_distance, abs=0.06)
        assert e.geodesic_distance >= math.dist(e.start[:2], e.goal[:2]) - 0.06
        assert grid5.is_navigable(*e.start[:2]) and grid5.is_navigable(*e.goal[:2])
    assert len({e.episode_id for e in eps}) == len(eps)


def test_generation_is_reproducible(grid5):
    a = E.generate_episodes(grid5, "s", {"easy": 5}, np.random.default_rng(3))
    b = E.generate_episodes(grid5, "s", {"easy": 5}, np.random.default_rng(3))
    assert [e.start for e in a] == [e.start for e in b]


def test_small_house_says_so():
    grid = NavGrid.from_model(*_scene(_room(4.0, 3.0)))
    with pytest.raises(ValueError, match=r"cannot fill extra \(10.0-15.0 m"):
        E.generate_episodes(grid, "tiny", {"easy": 2, "extra": 1}, np.random.default_rng(0))


def test_frame_conversion_round_trips():
    for yaw in np.linspace(-math.pi + 0.01, math.pi - 0.01, 13):
        q = E.yaw_to_habitat_rotation(yaw)
        assert E.habitat_rotation_to_yaw(q) == pytest.approx(yaw)
        # Habitat's forward (-z rotated about +y) maps to (cos yaw, sin yaw) in MuJoCo
        theta = 2 * math.atan2(q[1], q[3])
        fwd_h = (-math.sin(theta), 0.0, -math.cos(theta))
        fx, fy, _ = E.from_habitat_position(list(fwd_h))
        assert (fx, fy) == (pytest.approx(math.cos(yaw)), pytest.approx(math.sin(yaw)))
    assert E.to_habitat_position(1.0, 2.0) == [1.0, 0.0, -2.0]
    assert E.from_habitat_position([1.0, 0.0, -2.0]) == (1.0, 2.0, 0.0)


@pytest.mark.parametrize("fmt, name", [("imagenav", "eps.json.gz"), ("habitat", "eps.json"),
                                       ("habitat", "eps.json.gz")])
def test_round_trip_both_formats(grid5, tmp_path, fmt, name):
    eps = E.generate_episodes(grid5, "house_000005", {"easy": 3, "hard": 3},
                              np.random.default_rng(1), with_paths=True)
    path = E.save_episodes(eps, tmp_path / name, format=fmt)
    raw = path.read_bytes()
    data = json.loads(gzip.decompress(raw) if name.endswith(".gz") else raw)
    assert isinstance(data, list) if fmt == "imagenav" else list(data) == ["episodes"]
    first = data[0] if fmt == "imagenav" else data["episodes"][0]
    assert first["start_position"][1] == 0.0  # y is up in the file
    assert set(first) >= {"episode_id", "scene_id", "start_position", "start_rotation", "info",
                          "goals", "shortest_paths", "start_room"}
    back = E.load_episodes(path)
    for a, b in zip(eps, back):
        assert (a.episode_id, a.scene_id, a.difficulty) == (b.episode_id, b.scene_id, b.difficulty)
        assert np.allclose(a.start, b.start) and np.allclose(a.goal, b.goal)
        assert a.geodesic_distance == pytest.approx(b.geodesic_distance)
        assert np.allclose(a.shortest_path, b.shortest_path)


def test_shortest_path_goes_from_start_to_goal(grid5):
    (e,) = E.generate_episodes(grid5, "s", {"medium": 1}, np.random.default_rng(4),
                               with_paths=True)
    path = np.array(e.shortest_path)
    assert np.allclose(path[0], e.start[:2], atol=0.05) and np.allclose(path[-1], e.goal[:2], atol=0.05)
    length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
    assert length == pytest.approx(e.geodesic_distance, rel=0.1)


def test_reads_the_public_dataset_layout(tmp_path):
    """An episode as the image-goal-nav-dataset writes it (no goal rotation, no paths)."""
    item = {"episode_id": "7", "scene_id": "house_000003", "start_position": [1.0, 0.0, -2.0],
            "start_rotation": [0.0, 0.7071068, 0.0, 0.7071068],
            "info": {"geodesic_distance": 2.4, "difficulty": "easy"},
            "goals": [{"position": [2.0, 0.0, -3.5], "radius": None}],
            "shortest_paths": None, "start_room": None}
    path = tmp_path / "d.json.gz"
    path.write_bytes(gzip.compress(json.dumps({"episodes": [item]}).encode()))
    (ep,) = E.load_episodes(path)
    assert ep.start[:2] == (1.0, 2.0) and ep.goal[:2] == (2.0, 3.5)
    assert abs(ep.start[2]) == pytest.approx(math.pi)  # theta = 90 deg about +y faces -x
    assert ep.goal_radius is None  # null: the env's success_distance
    assert ep.goal[2] == pytest.approx(E.default_goal_yaw("7"))


def _dataset_item(k: int) -> dict:
    """An episode as the image-goal-nav-dataset has it, plus what a user's file may carry:
    integer ids, heights, null radii, keys memnav does not use, a quaternion with w < 0."""
    theta = 1.1 + 2.3 * k  # w = cos(theta / 2) < 0 for k = 1
    return {"episode_id": k, "scene_id": "gibson/Adrian.glb",
            "start_position": [1.25 + k, 0.163, -2.5], "info": {
                "geodesic_distance": 2.4 + k, "difficulty": "easy", "euclid": 2.1},
            "start_rotation": [0.0, math.sin(theta / 2), 0.0, math.cos(theta / 2)],
            "goals": [{"position": [2.0, 0.163 + 0.01 * k, -3.5], "radius": None,
                       "object_id": 12}, {"position": [0.0, 0.0, 0.0], "radius": 0.2}],
            "shortest_paths": None, "start_room": None, "scene_dataset": "gibson",
            "object_category": None}


@pytest.mark.parametrize("fmt, name", [("imagenav", "d.json"), ("habitat", "d.json.gz")])
def test_dataset_files_round_trip_losslessly(tmp_path, fmt, name):
    items = [_dataset_item(k) for k in range(3)]
    src = tmp_path / ("src_" + name)
    raw = json.dumps(items if fmt == "imagenav" else {
        "config": {"version": 1}, "episodes": items, "scene_dataset": "gibson"}).encode()
    src.write_bytes(gzip.compress(raw) if name.endswith(".gz") else raw)
    eps = E.load_episodes(src)
    assert [e.episode_id for e in eps] == [0, 1, 2]  # the JSON type is kept
    assert eps[1].start_height == pytest.approx(0.163)
    assert eps[2].goal_height == pytest.approx(0.183)
    out = E.save_episodes(eps, tmp_path / name, format=fmt)
    data = out.read_bytes()
    data = gzip.decompress(data) if name.endswith(".gz") else data
    assert data == raw  # byte for byte: what memnav did not change it writes back as read


def test_what_changed_is_written_and_what_memnav_adds_is_kept_apart(tmp_path):
    (ep,) = E.load_episodes(_write(tmp_path / "one.json", [_dataset_item(1)]))
    ep.start = (ep.start[0] + 1.0, ep.start[1], ep.start[2])
    ep.goal = (ep.goal[0], ep.goal[1], 0.3)  # a heading other than Habitat's default
    ep.shortest_path = [(2.25, 2.5), (2.0, 3.5)]
    (d,) = json.loads(E.save_episodes([ep], tmp_path / "out.json").read_text())
    src = _dataset_item(1)
    assert d["start_position"] == [3.25, 0.163, -2.5]  # x moved, the height kept
    assert d["start_rotation"] == src["start_rotation"]
    assert d["goals"] == src["goals"]  # no "rotation" key added to Habitat's goal object
    assert d["shortest_paths"] is None and d["memnav"]["shortest_path"] == [
        [2.25, 0.0, -2.5], [2.0, 0.0, -3.5]]
    assert {k for k in d if k not in src} == {"memnav"}
    (back,) = E.load_episodes(tmp_path / "out.json")
    assert back.goal[2] == pytest.approx(0.3) and back.shortest_path == ep.shortest_path
    # what the user removes goes: an unknown key, memnav's path
    del back.extra["scene_dataset"]
    back.shortest_path = None
    (d,) = json.loads(E.save_episodes([back], tmp_path / "out2.json").read_text())
    assert "scene_dataset" not in d and "shortest_path" not in d["memnav"]
    assert d["object_category"] is None and d["memnav"]["goal_rotation"]


def _write(path, items):
    path.write_text(json.dumps(items))
    return path


def test_goal_heading_follows_habitats_rule():
    """Habitat's ImageGoalSensor: seed = abs(hash(id)) % 2**32, RandomState(seed).uniform(0,
    2 pi). The constants are MT19937's first doubles for seeds 7, 2 and 5 (NumPy's
    ``RandomState(s).random_sample()``); hash of an int is the int, except hash(-1) == -2,
    and ints reduce modulo 2**61 - 1."""
    first = {7: 0.07630828937395717, 2: 0.43599490214200376, 5: 0.22199317108973948}
    for eid, seed in ((7, 7), (2, 2), (-2, 2), (-1, 2), (5, 5), (2 ** 61 - 1 + 5, 5)):
        assert E.goal_heading_angle(eid) == pytest.approx(2 * math.pi * first[seed], abs=1e-12)
    # string ids (Habitat salts their hash per process): the same heading in processes with
    # different hash seeds
    code = "from memnav.envs.episodes import goal_heading_angle as h; print(repr(h('ep-1')))"
    runs = {subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           env={**os.environ, "PYTHONHASHSEED": seed}, check=True).stdout
            for seed in ("1", "2")}
    assert runs == {repr(E.goal_heading_angle("ep-1")) + "\n"}
    assert E.goal_heading_angle("ep-1") != E.goal_heading_angle("ep-2")
    # the quaternion [0, sin(a/2), 0, cos(a/2)] about Habitat's up axis is yaw a + pi/2
    a = E.goal_heading_angle(7)
    assert E.default_goal_yaw(7) == pytest.approx(a + math.pi / 2)
    item = _dataset_item(7)
    (ep,) = E.load_episodes(_write(Path(tempfile.mkdtemp()) / "h.json", [item]))
    assert ep.goal[2] == pytest.approx(a + math.pi / 2)
    item["goals"][0]["rotation"] = [0.0, 0.0, 0.0, 1.0]  # a file's own rotation is kept
    (ep,) = E.load_episodes(_write(Path(tempfile.mkdtemp()) / "h.json", [item]))
    assert ep.goal[2] == pytest.approx(math.pi / 2)


@pytest.mark.parametrize("content, message", [
    (b"\x1f\x8b\x08\x00garbage", "truncated or corrupt gzip"),
    (b'[{"episode_id": "a"', "not valid JSON"),
    (b'{"episodes": 3}', "expected a list"),
    (b'{"foo": []}', "expected a list of episodes or"),
    (b'[{"episode_id": "e1", "scene_id": "s", "start_position": [0, 0], '
     b'"start_rotation": [0, 0, 0, 1], "goals": [{"position": [0, 0, 0]}]}]',
     r"episode 0 \(episode_id 'e1'\): start_position: expected 3"),
    (b'[{"episode_id": "e2", "scene_id": "s", "start_position": [0, 0, 0]}]',
     r"episode_id 'e2'\): missing field 'start_rotation'"),
    (b'[{"episode_id": "e3", "scene_id": "s", "start_position": [0, 0, 0], '
     b'"start_rotation": [0.5, 0, 0.5, 0.7], "goals": [{"position": [0, 0, 0]}]}]',
     "not about the up axis"),
    (b'[]', "no episodes in this file"),
    (b'{"episodes": []}', "no episodes in this file"),
] + [(json.dumps([dict(_dataset_item(0), **change)]).encode(), message) for change, message in [
    ({"goals": [{"position": [0, 0, 0], "radius": 0}]}, r"goals\[0\].radius: expected a pos"),
    ({"goals": [{"position": [0, 0, 0], "radius": -1.0}]}, "radius: expected a positive"),
    ({"info": {"geodesic_distance": float("inf")}}, "info.geodesic_distance: expected a fin"),
    ({"info": {"geodesic_distance": float("nan")}}, "info.geodesic_distance: expected a fin"),
    ({"info": {}}, "info.geodesic_distance: expected a finite number >= 0, got None"),
    ({"episode_id": 1.5}, "episode_id: expected a string or an integer"),
]])
def test_bad_episode_files_name_file_and_episode(tmp_path, content, message):
    path = tmp_path / "bad.json.gz"
    path.write_bytes(content)
    with pytest.raises(ValueError, match=message) as err:
        E.load_episodes(path)
    assert "bad.json.gz" in str(err.value)


def test_truncated_gzip_file(tmp_path, grid5):
    eps = E.generate_episodes(grid5, "s", {"easy": 50}, np.random.default_rng(0))
    path = E.save_episodes(eps, tmp_path / "e.json.gz")
    path.write_bytes(path.read_bytes()[:200])
    with pytest.raises(ValueError, match="e.json.gz: truncated or corrupt"):
        E.load_episodes(path)


def test_unfillable_bins_can_be_skipped(caplog):
    grid = NavGrid.from_model(*_scene(_room(4.0, 3.0)))
    eps = E.generate_episodes(grid, "tiny", {"easy": 3, "extra": 2}, np.random.default_rng(0),
                              skip_unfillable=True)
    assert [e.difficulty for e in eps] == ["easy"] * 3
    assert "cannot fill extra" in caplog.text


def test_small_house_env_tops_up_from_near_bins():
    from memnav.envs.imagenav import ImageNavConfig, ImageNavEnv

    env = ImageNavEnv(ImageNavConfig(scenes=("house_000003",), episodes_per_scene=4,
                                     difficulties=("easy", "extra"), render_observations=False))
    env.reset(seed=0)
    seen = [env.episode.difficulty] + [env.reset()[1]["difficulty"] for _ in range(3)]
    assert len(seen) == 4 and set(seen) <= {"easy", "extra"}
    env.close()


def test_dataset_cli_on_a_scene_source_feeds_the_env(tmp_path):
    from memnav.envs.imagenav import ImageNavConfig, ImageNavEnv
    from memnav.envs.render import CameraConfig

    root = Path(__file__).parents[1] / "assets" / "scenes"
    scenes = [str(root / "two_rooms.xml"), str(root / "house_seed3.glb")]
    out = tmp_path / "mine.json.gz"
    E.main(["--split", "test", "--scenes", ",".join(scenes), "--per-level", "3", "--levels",
            "easy", "medium", "--out", str(out)])
    eps = E.load_episodes(out)
    assert {e.scene_id for e in eps} == set(scenes)
    assert {e.difficulty for e in eps} <= {"easy", "medium"} and len(eps) >= 8
    env = ImageNavEnv(ImageNavConfig(scenes=(), episodes_file=str(out),
                                     camera=CameraConfig(views=4, height=16, width=16)))
    try:
        _, info = env.reset(seed=0)
        assert info["scene_id"] in scenes and info["episode_id"] in {e.episode_id for e in eps}
    finally:
        env.close()


def test_dataset_cli(tmp_path):
    out = tmp_path / "test.json.gz"
    E.main(["--split", "test", "--scenes", "2", "--per-level", "5", "--out", str(out)])
    eps = E.load_episodes(out)
    assert len({e.scene_id for e in eps}) == 2
    assert all(e.scene_id in E.SceneSplits().scene_ids("test") for e in eps)


def test_episodes_cli_says_what_is_wrong_in_one_line(tmp_path, capsys):
    out = tmp_path / "eps.json"
    with pytest.raises(SystemExit) as e:
        E.main(["--scenes", str(tmp_path / "gone.glb"), "--out", str(out)])
    assert e.value.code == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and "gone.glb" in lines[0]
    assert "no such file" in lines[0] and not out.exists()
