"""Episode files that are valid field by field but wrong together (issue 43): duplicate ids,
degenerate rotations, starts and goals off the navigable island, refused at load naming the
file; and a closed env refusing calls with a clear error."""

import copy
import json
import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from memnav.envs import episodes as E
from memnav.envs.imagenav import ImageNavConfig, ImageNavEnv
from memnav.envs.render import CameraConfig
from memnav.envs.scene import Scene
from memnav.envs.vector import make_vector_env

HOUSE = "house_000003"
TWO_ROOMS = str(Path(__file__).parents[1] / "assets" / "scenes" / "two_rooms.xml")


def _item(eid, **change) -> dict:
    """One valid episode in the dataset layout (no scene needed to load it)."""
    d = {"episode_id": eid, "scene_id": "s", "start_position": [1.0, 0.0, -2.0],
         "start_rotation": [0.0, 0.7071068, 0.0, 0.7071068],
         "info": {"geodesic_distance": 2.4, "difficulty": "easy"},
         "goals": [{"position": [2.0, 0.0, -3.5], "radius": None}]}
    return {**d, **change}


def _write(path: Path, items: list) -> Path:
    path.write_text(json.dumps(items))
    return path


@pytest.fixture(scope="module")
def scene_episodes(tmp_path_factory) -> dict[str, list[E.Episode]]:
    """Three valid episodes on each scene kind: a procedural house and a scene file."""
    out = {}
    for sid in (HOUSE, TWO_ROOMS):
        grid = Scene.load(sid).grid
        out[sid] = E.generate_episodes(grid, sid, {"easy": 3}, np.random.default_rng(0))
    return out


# ----------------------------------------------------------------------------- at load


@pytest.mark.parametrize("ids, again", [(("a", "b", "a"), 2), ((4, 5, 4), 2), ((7, "7", 8), 1)])
def test_duplicate_episode_ids_are_refused_naming_file_and_id(tmp_path, ids, again):
    path = _write(tmp_path / "dups.json", [_item(i) for i in ids])
    with pytest.raises(ValueError) as err:
        E.load_episodes(path)
    assert str(err.value) == (f"{path}: episode {again} (episode_id {ids[again]!r}): duplicate "
                              f"episode_id, also episode 0 (episode_id {ids[0]!r})")


def test_degenerate_rotations_are_refused_naming_file_field_and_value(tmp_path):
    nan = float("nan")
    cases = [  # (field, quaternion, what the message says)
        ("start_rotation", [0.0, 0.0, 0.0, 0.0], "not a unit quaternion (norm 0)"),
        ("start_rotation", [0.0, 2.0, 0.0, 2.0], "not a unit quaternion (norm 2.828)"),
        ("start_rotation", [0.0, 0.5, 0.0, 0.5], "not a unit quaternion (norm 0.7071)"),
        ("goals[0].rotation", [0.0, 0.0, 0.0, 0.0], "not a unit quaternion (norm 0)"),
        ("goals[0].rotation", [0.0, 1.0, 0.0, 0.2], "not a unit quaternion (norm 1.02)"),
        ("memnav.goal_rotation", [0.0, 0.0, 0.0, 0.0], "not a unit quaternion"),
        # NaN was refused before (not finite); kept here so that it stays refused
        ("start_rotation", [0.0, nan, 0.0, 1.0], "expected 4 finite numbers"),
    ]
    for name, q, says in cases:
        if name == "start_rotation":
            item = _item("ep9", start_rotation=q)
        elif name == "goals[0].rotation":
            item = _item("ep9", goals=[{"position": [2.0, 0.0, -3.5], "rotation": q}])
        else:
            item = _item("ep9", memnav={"goal_rotation": q})
        path = _write(tmp_path / "rot.json", [_item("ep8"), item])
        with pytest.raises(ValueError) as err:
            E.load_episodes(path)
        msg = str(err.value)
        assert msg.startswith(f"{path}: episode 1 (episode_id 'ep9'): {name}: "), msg
        assert says in msg and repr(q) in msg and "\n" not in msg


def test_near_unit_rotations_and_valid_files_still_load(tmp_path, scene_episodes):
    # a hand-written quaternion rounded to two decimals is 4e-3 off unit norm: a rotation
    path = _write(tmp_path / "ok.json", [
        _item(1, start_rotation=[0.0, 0.71, 0.0, 0.71]), _item(2),
        _item("3", goals=[{"position": [2.0, 0.0, -3.5], "rotation": [0, 0, 0, 1.0001]}])])
    eps = E.load_episodes(path)
    assert [e.episode_id for e in eps] == [1, 2, "3"]
    assert eps[0].start[2] == pytest.approx(eps[1].start[2])
    # episodes sampled on a scene's grid pass its navigability check
    for sid, sampled in scene_episodes.items():
        out = E.save_episodes(sampled, tmp_path / "sampled.json.gz")
        back = E.load_episodes(out)
        assert E.check_navigable(back, Scene.load(sid).grid, out) is None


# ----------------------------------------------------------------------------- off the island


@pytest.mark.parametrize("scene_id", [HOUSE, TWO_ROOMS], ids=["procedural", "file"])
@pytest.mark.parametrize("what", ["start", "goal"])
def test_off_island_episodes_are_reported_when_their_scene_loads(tmp_path, scene_episodes,
                                                                 scene_id, what):
    good = scene_episodes[scene_id]
    bad = copy.deepcopy(good[0])
    bad.episode_id = "ep17"
    if what == "start":
        bad.start = (-40.0, 3.2, 0.0)
    else:
        bad.goal = (-40.0, 3.2, 0.0)
    # the bad episode last: served or not, it is reported at the scene's first build
    path = E.save_episodes([*good, bad], tmp_path / "episodes.json.gz")
    env = ImageNavEnv(ImageNavConfig(scenes=(), episodes_file=str(path),
                                     render_observations=False))
    with pytest.raises(ValueError) as err:
        env.reset(options={"episode": good[0]})  # a valid episode of that scene: refused too
    msg = str(err.value)
    how = "is off" if what == "start" else "is unreachable: off"
    assert re.fullmatch(
        re.escape(f"{path}: episode 'ep17': {what} (-40.00, 3.20) {how} the navigable island of "
                  f"scene {scene_id!r} (nearest navigable cell ") + r"\d+\.\d\d m away\)", msg), msg
    env.close()


def test_reset_reports_an_off_island_episode_as_load_does(scene_episodes):
    good = scene_episodes[HOUSE][0]
    bad = copy.deepcopy(good)
    bad.episode_id, bad.start = "x1", (-40.0, 3.2, 0.0)
    grid = Scene.load(HOUSE).grid
    with pytest.raises(ValueError, match="f.json: episode 'x1': start") as at_load:
        E.check_navigable([good, bad, bad], grid, "f.json")
    assert str(at_load.value).endswith("m away); 1 more episodes of this scene likewise")
    env = ImageNavEnv(ImageNavConfig(scenes=(HOUSE,), render_observations=False))
    with pytest.raises(ValueError) as at_reset:
        env.reset(options={"episode": bad})
    assert str(at_load.value).startswith(f"f.json: {at_reset.value}")
    env.close()


# ----------------------------------------------------------------------------- closed env


@pytest.mark.parametrize("render", [False, True], ids=["blank", "rendered"])
def test_a_closed_env_says_so(render):
    env = ImageNavEnv(ImageNavConfig(scenes=(HOUSE,), episodes_per_scene=2,
                                     difficulties=("easy",), render_observations=render,
                                     camera=CameraConfig(views=1, height=8, width=8)))
    env.reset(seed=0)
    env.close()
    env.close()  # twice is fine
    for call, fn in [("step", lambda: env.step(1)), ("reset", env.reset),
                     ("render", env.render), ("panorama_at", lambda: env.panorama_at(0, 0, 0))]:
        with pytest.raises(RuntimeError, match=rf"^ImageNavEnv\.{call}: the env is closed$"):
            fn()


def test_a_closed_sync_vector_env_says_so():
    venv = make_vector_env(1, ImageNavConfig(scenes=(HOUSE,), episodes_per_scene=2,
                                             difficulties=("easy",), render_observations=False),
                           asynchronous=False)
    venv.reset(seed=0)
    venv.close()
    with pytest.raises(RuntimeError, match=r"ImageNavEnv\.step: the env is closed"):
        venv.step(np.array([1]))
    assert isinstance(venv, gym.vector.SyncVectorEnv)
