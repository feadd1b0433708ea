"""Bad input, tried as a new user would (issue 17, part 5): each ends in one ``error:`` line
naming the file, field or flag, with exit status 2 and nothing half-written. Entry points
run in-process; no test renders or trains."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
import torch

from memnav.atomic import staged_directory
from memnav.cli_errors import EXIT_CODE, one_line_errors
from memnav.envs.house import HouseSpec, validate
from memnav.envs.layout import generate_house

ROOT = Path(__file__).parents[1]
PPO_CPU = str(ROOT / "configs/ppo/cpu.yaml")
EP_MEMORY = str(ROOT / "configs/ppo/variants/ep_memory.yaml")


def refused(main, argv: list[str], capsys) -> str:
    """Runs ``main(argv)``, which must exit with status 2 after exactly one non-empty stderr
    line starting with ``error:``; returns that line."""
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == EXIT_CODE
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), lines
    return lines[0]


def leftovers(folder: Path) -> list[str]:
    """Temporary files or folders a staged write left in ``folder``."""
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def house_file(tmp_path: Path, name: str, mutate) -> Path:
    d = generate_house(4).to_dict()  # 19.2 x 10.2 m, several rooms
    mutate(d)
    path = tmp_path / name
    path.write_text(json.dumps(d))
    return path


# ----------------------------------------------------------------------------- the helper

def test_one_line_errors_prints_one_line_and_debug_shows_the_traceback(capsys, monkeypatch):
    calls = []

    @one_line_errors
    def main(argv: list[str] | None = None) -> None:
        calls.append(argv)
        if argv and argv[0] == "exit":
            raise SystemExit("--thing 'x': expected NAME=PATH")
        if argv and argv[0] == "ok":
            raise SystemExit(0)
        raise ValueError(f"house.json: furniture[{len(argv)}].kind: unknown\nsecond line")

    line = refused(main, ["a", "b"], capsys)
    assert line == "error: house.json: furniture[2].kind: unknown; second line"
    assert refused(main, ["exit"], capsys) == "error: --thing 'x': expected NAME=PATH"
    with pytest.raises(SystemExit) as e:  # a plain status passes unchanged (--help)
        main(["ok"])
    assert e.value.code == 0 and capsys.readouterr().err == ""
    with pytest.raises(ValueError, match=r"furniture\[1\]"):  # --debug: removed, re-raises
        main(["a", "--debug"])
    assert calls[-1] == ["a"]
    monkeypatch.setenv("MEMNAV_DEBUG", "1")
    with pytest.raises(ValueError, match=r"furniture\[3\]"):
        main(["a", "b", "c"])


# ----------------------------------------------------------------------------- HouseSpec

def test_unknown_furniture_kind_is_refused_at_load_before_preview_writes(tmp_path, capsys):
    from memnav.envs.preview import main

    path = house_file(tmp_path, "throne.json",
                      lambda d: d["furniture"][2].__setitem__("kind", "throne"))
    out = tmp_path / "out"
    line = refused(main, ["--scene", str(path), "--out", str(out), "--size", "16"], capsys)
    assert f"{path}: furniture[2].kind: unknown furniture kind 'throne'" in line
    assert "'sofa'" in line and "'mesh'" in line  # the kinds allowed
    assert not out.exists() and leftovers(tmp_path) == []


def test_furniture_outside_the_footprint_is_refused(tmp_path, capsys):
    from memnav.envs.assets.__main__ import main

    path = house_file(tmp_path, "far.json", lambda d: d["furniture"][0].__setitem__("x", 20.0))
    line = refused(main, ["info", "--scene", str(path)], capsys)
    assert f"{path}: furniture[0].x:" in line and "x = 20" in line
    assert "outside the footprint [0, 19.2]" in line


def test_furniture_in_another_room_is_refused(tmp_path):
    spec = generate_house(4)
    f = spec.furniture[0]
    other = next(i for i, r in enumerate(spec.rooms)
                 if not (r.x0 <= f.x <= r.x1 and r.y0 <= f.y <= r.y1))
    d = spec.to_dict()
    d["furniture"][0]["room"] = other
    with pytest.raises(ValueError, match=rf"house.json: furniture\[0\]\.[xy]: .*its centre is "
                                         rf"outside its room, rooms\[{other}\]"):
        HouseSpec.from_dict(d, source="house.json")


def test_furniture_reaching_through_its_wall_is_refused():
    spec = generate_house(4)
    d = spec.to_dict()
    piece, room = d["furniture"][0], spec.rooms[spec.furniture[0].room]
    piece["yaw"], piece["size"][0] = 0.0, 0.4
    piece["x"] = room.x1 - 0.1  # centre inside, the 0.4 m box 0.1 m past the wall centre
    with pytest.raises(ValueError, match=r"furniture\[0\]\.x: .*its footprint \[.*\] is "
                                         r"outside its room"):
        HouseSpec.from_dict(d, source="house.json")
    piece["x"] = room.x1 - 0.2 + spec.wall_thickness / 2  # flush with the wall's far face
    HouseSpec.from_dict(d, source="house.json")


@pytest.mark.parametrize("k, value, field", [(0, -3.0, r"pos\[0\]: x = -3 is outside the "
                                              r"footprint"),
                                             (2, 9.0, r"pos\[2\]: z = 9 is outside the "
                                              r"room's height"),
                                             (2, 0.0, r"pos\[2\]: z = 0 ")])
def test_a_light_outside_its_room_is_refused(k, value, field):
    d = generate_house(4).to_dict()
    d["lights"][1]["pos"][k] = value
    with pytest.raises(ValueError, match=rf"house.json: lights\[1\]\.{field}"):
        HouseSpec.from_dict(d, source="house.json")


def test_a_light_in_the_next_room_is_refused():
    spec = generate_house(4)
    d = spec.to_dict()
    d["lights"][0]["pos"][:2] = list(spec.rooms[1].centre)
    with pytest.raises(ValueError, match=r"lights\[0\]\.pos\[[01]\]: .* outside its room, "
                                         r"rooms\[0\]"):
        HouseSpec.from_dict(d, source="house.json")


def test_procedural_and_shipped_houses_pass_the_validation():
    """A validation that refused memnav's own houses would be the bug: 300 procedural seeds
    round-trip through JSON, and the shipped house files load."""
    for seed in range(300):
        spec = generate_house(seed)
        validate(spec, f"house {seed}")
        assert HouseSpec.from_json(spec.to_json(), source=f"house {seed}") == spec
    for path in (ROOT / "assets/scenes").glob("*.json"):
        assert HouseSpec.load(path).rooms


# ----------------------------------------------------------------------------- outputs

def test_preview_out_naming_a_file_is_refused(tmp_path, capsys):
    from memnav.envs.preview import main

    out = tmp_path / "notes.txt"
    out.write_text("mine")
    line = refused(main, ["--seed", "3", "--out", str(out)], capsys)
    assert f"--out {out}: is a file" in line and "directory" in line
    assert out.read_text() == "mine" and leftovers(tmp_path) == []


def test_a_preview_whose_build_fails_leaves_an_existing_out_as_it_was(tmp_path, capsys,
                                                                      monkeypatch):
    import memnav.envs.preview as P

    def fails(spec, visual=None):
        raise ValueError("house_000003: furniture[0]: cannot build")

    monkeypatch.setattr(P, "build_model", fails)
    out = tmp_path / "out"
    out.mkdir()
    (out / "house.json").write_text("the previous house")
    line = refused(P.main, ["--seed", "3", "--out", str(out)], capsys)
    assert line == "error: house_000003: furniture[0]: cannot build"
    assert os.listdir(out) == ["house.json"] and (out / "house.json").read_text() == \
        "the previous house"
    assert leftovers(tmp_path) == []


def test_staged_directory_writes_all_or_nothing(tmp_path):
    out = tmp_path / "a" / "b" / "out"
    with pytest.raises(RuntimeError, match="build failed"):
        with staged_directory(out) as tmp:
            (tmp / "house.json").write_text("{}")
            raise RuntimeError("build failed")
    assert not (tmp_path / "a").exists()  # nor the parent folders made for it
    with staged_directory(out) as tmp:
        (tmp / "house.json").write_text("1")
        (tmp / "map.png").write_text("1")
    assert sorted(os.listdir(out)) == ["house.json", "map.png"]
    (out / "mine.txt").write_text("kept")
    with staged_directory(out, replaces=("house.json", "map.png")) as tmp:  # into a folder
        (tmp / "house.json").write_text("2")
    assert sorted(os.listdir(out)) == ["house.json", "mine.txt"]  # no stale map.png
    assert (out / "house.json").read_text() == "2" and leftovers(out.parent) == []
    with pytest.raises(ValueError, match="not a directory"):
        with staged_directory(out / "mine.txt"):
            pass


def test_export_of_a_bad_house_writes_nothing_and_into_a_folder_names_the_scene(tmp_path,
                                                                                capsys):
    from memnav.envs.assets.__main__ import main

    path = house_file(tmp_path, "lamp.json", lambda d: d["lights"][0]["pos"].__setitem__(2, 9.0))
    glb = tmp_path / "out" / "house.glb"
    line = refused(main, ["export", "--scene", str(path), "--out", str(glb)], capsys)
    assert f"{path}: lights[0].pos[2]" in line
    assert not (tmp_path / "out").exists() and leftovers(tmp_path) == []
    folder = tmp_path / "glbs"
    folder.mkdir()
    main(["export", "--scene", str(ROOT / "assets/scenes/two_rooms.xml"), "--out", str(folder),
          "--texture-size", "16"])
    assert os.listdir(folder) == ["two_rooms.glb"] and (folder / "two_rooms.glb").stat().st_size
    assert "two_rooms.glb" in capsys.readouterr().out


def test_generate_writes_no_house_when_one_fails(tmp_path, capsys, monkeypatch):
    import memnav.envs.assets.generate as G
    from memnav.envs.assets.__main__ import main

    real = G.generate_house

    def fails_on_2(seed, config=None):
        if seed == 2:
            raise ValueError(f"seed {seed}: rooms are not connected")
        return real(seed, config)

    monkeypatch.setattr(G, "generate_house", fails_on_2)
    out = tmp_path / "houses"
    line = refused(main, ["generate", "--seeds", "0-3", "--out", str(out)], capsys)
    assert line == "error: seed 2: rooms are not connected"
    assert not out.exists() and leftovers(tmp_path) == []


# ----------------------------------------------------------------------------- GL

def test_glfw_without_a_display_is_refused_before_anything_is_written(tmp_path, capsys,
                                                                      monkeypatch):
    from memnav.envs.preview import main

    monkeypatch.setenv("MUJOCO_GL", "glfw")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    out = tmp_path / "preview"
    line = refused(main, ["--seed", "3", "--out", str(out)], capsys)
    assert "MUJOCO_GL=glfw" in line and "DISPLAY" in line
    assert "MUJOCO_GL=egl" in line and "MUJOCO_GL=osmesa" in line
    assert not out.exists() and leftovers(tmp_path) == []
    runs = tmp_path / "runs"
    line = refused(lit_main(), ["fit", "--config", PPO_CPU, "--trainer.default_root_dir",
                                str(runs), "--trainer.logger.init_args.save_dir", str(runs)],
                   capsys)
    assert "MUJOCO_GL=glfw" in line and not runs.exists()
    monkeypatch.setenv("DISPLAY", ":0")  # with a display, glfw is the user's choice
    from memnav.envs import gl

    assert gl.select_backend() == "glfw"


# ----------------------------------------------------------------------------- eval

def test_eval_names_a_bad_episodes_file_in_one_line(tmp_path, capsys):
    from memnav.eval.__main__ import main

    bad = tmp_path / "episodes.json"
    bad.write_text("[1, 2")
    line = refused(main, ["table", "--episodes", f"A={bad}"], capsys)
    assert line.startswith(f"error: {bad}: expected an episodes.json written by memnav")


# ----------------------------------------------------------------------------- stage 2

@pytest.fixture(scope="module")
def ckpts(tmp_path_factory) -> dict[str, Path]:
    """Checkpoint files of each kind (their keys, not trained weights) and broken ones."""
    d = tmp_path_factory.mktemp("ckpts")
    stage1 = d / "stage1.ckpt"
    torch.save({"state_dict": {"net.f.0.weight": torch.zeros(2)},
                "hyper_parameters": {"backbone": "small"}}, stage1)
    stage2 = d / "stage2.ckpt"
    torch.save({"state_dict": {"agent.policy.critic.weight": torch.zeros(2)},
                "hyper_parameters": {"model": {"backbone": "small"}, "ppo": {}}}, stage2)
    data = stage2.read_bytes()
    (d / "truncated.ckpt").write_bytes(data[: len(data) // 2])
    (d / "garbage.ckpt").write_bytes(b"hello, this is not a checkpoint\n" * 8)
    return {p.stem: p for p in d.iterdir()}


def lit_main():
    from memnav.lit.cli import main

    return main


def test_memory_variant_without_a_stage1_checkpoint_names_the_command(capsys):
    line = refused(lit_main(), ["fit", "--config", PPO_CPU, "--config", EP_MEMORY], capsys)
    assert "--model.model.reachability_checkpoint" in line and "'episodic'" in line
    assert "python -m memnav.lit fit --config configs/reachability_cpu.yaml" in line
    assert "Union" not in line


@pytest.mark.parametrize("name, said", [
    ("missing", "no such file"),
    ("garbage", "not a readable checkpoint"),
    ("truncated", "not a readable checkpoint"),
    ("stage2", "this is a stage-2 (PPO) checkpoint"),
])
def test_a_bad_stage1_checkpoint_names_the_path_and_the_kind_expected(ckpts, capsys, name, said):
    path = ckpts.get(name, ckpts["stage1"].with_name("missing.ckpt"))
    line = refused(lit_main(), ["fit", "--config", PPO_CPU, "--config", EP_MEMORY,
                                "--model.model.reachability_checkpoint", str(path)], capsys)
    assert f"--model.model.reachability_checkpoint {path}: {said}" in line
    assert "expected a stage-1 (reachability) checkpoint" in line
    assert "weights_only" not in line and "Union" not in line


@pytest.mark.parametrize("name, said", [("stage1", "this is a stage-1 (reachability) checkpoint"),
                                        ("garbage", "not a readable checkpoint")])
def test_a_bad_init_checkpoint_names_the_path_and_the_kind_expected(ckpts, capsys, name, said):
    path = ckpts[name]
    line = refused(lit_main(), ["fit", "--config", PPO_CPU, "--model.init_checkpoint",
                                str(path)], capsys)
    assert f"--model.init_checkpoint {path}: {said}" in line
    assert "expected a stage-2 (PPO) checkpoint" in line and "weights_only" not in line


def test_a_view_size_below_the_encoders_minimum_names_the_flag(capsys):
    from memnav.models.encoder import MIN_VIEW_SIZE

    small = MIN_VIEW_SIZE - 1
    line = refused(lit_main(), ["fit", "--config", PPO_CPU, "--model.model.size", str(small)],
                   capsys)
    assert line.startswith(f"error: --model.model.size: {small} pixels per view side")
    assert f"at least {MIN_VIEW_SIZE}" in line


def test_a_mistyped_option_is_one_line_naming_its_group(capsys):
    line = refused(lit_main(), ["fit", "--config", PPO_CPU, "--model.model.sizee", "64"], capsys)
    assert line == "error: --model.model: Option 'sizee' is not accepted"
    line = refused(lit_main(), ["fit", "--config", PPO_CPU, "--model.ppo.num_envs", "3"], capsys)
    assert line == "error: --model.ppo: num_envs=3 must be divisible by num_minibatches=2"


BEARING_CPU = str(ROOT / "configs/bearing/cpu.yaml")


NEAR_GOAL_CPU = str(ROOT / "configs/near_goal/cpu.yaml")


@pytest.mark.parametrize("config, group", [(BEARING_CPU, "bearing"),
                                           (NEAR_GOAL_CPU, "near_goal")])
@pytest.mark.parametrize("name, said", [("missing", "no such file"),
                                        ("stage2", "this is a stage-2 (PPO) checkpoint")])
def test_a_bad_side_stage1_checkpoint_names_the_flag(ckpts, capsys, name, said, config, group):
    """The goal-bearing and near-goal stages name their stage-1 flag for a missing file and
    for a checkpoint of another kind."""
    path = ckpts.get(name, ckpts["stage1"].with_name("missing.ckpt"))
    flag = f"--model.{group}.stage1_checkpoint"
    line = refused(lit_main(), ["fit", "--config", config, flag, str(path)], capsys)
    assert f"{flag} {path}: {said}" in line
    assert "expected a stage-1 (reachability) checkpoint" in line and "Union" not in line


def test_a_stage1_checkpoint_given_as_the_bearing_network_is_refused(ckpts, capsys):
    path = ckpts["stage1"]
    line = refused(lit_main(), ["fit", "--config", PPO_CPU,
                                "--model.model.bearing_checkpoint", str(path)], capsys)
    assert f"--model.model.bearing_checkpoint: bearing_checkpoint {path}" in line
    assert "expected a goal-bearing network" in line


def test_a_wrong_near_goal_input_is_refused_naming_the_flag(ckpts, tmp_path, capsys):
    """``model.near_goal_checkpoint``: a stage-1 file is not a detector, and a detector
    trained for another view size than the policy's is named with both sizes."""
    import torch

    from memnav.models.near_goal import NearGoalNet, save_near_goal_net

    flag = "--model.model.near_goal_checkpoint"
    path = ckpts["stage1"]
    line = refused(lit_main(), ["fit", "--config", PPO_CPU, flag, str(path)], capsys)
    assert f"{flag}: near-goal checkpoint {path}: expected a near-goal detector" in line
    torch.manual_seed(0)
    small = tmp_path / "near16.pt"
    save_near_goal_net(NearGoalNet("small", "batch", views=4), small,
                       trained={"views": 4, "size": 16, "radius": 1.0})
    line = refused(lit_main(), ["fit", "--config", PPO_CPU, flag, str(small)], capsys)
    assert f"{flag}: the near-goal detector {small} was trained for size 16 (here 64)" in line


def test_near_goal_houses_that_are_held_out_are_refused(capsys):
    line = refused(lit_main(), ["fit", "--config", NEAR_GOAL_CPU,
                                "--model.near_goal.train_scenes", "split:test:3"], capsys)
    assert "near_goal.train_scenes: holds val/test-split houses" in line


# ----------------------------------------------------------------------------- small items


def test_an_empty_or_broken_config_file_is_named(tmp_path, capsys):
    empty, broken, listing = tmp_path / "empty.yaml", tmp_path / "broken.yaml", tmp_path / "l.yaml"
    empty.write_text("# nothing but a comment\n")
    broken.write_text("trainer:\n  max_steps: [1\nmodel: {}\n")
    listing.write_text("- trainer\n")
    line = refused(lit_main(), ["fit", "--config", PPO_CPU, "--config", str(empty)], capsys)
    assert line == f"error: --config {empty}: empty (no options in it)"
    line = refused(lit_main(), ["fit", f"--config={broken}"], capsys)
    assert line.startswith(f"error: --config {broken}: not valid YAML at line 3")
    assert "unicode string" not in line
    line = refused(lit_main(), ["fit", "--config", str(listing)], capsys)
    assert line.endswith("at the top, got a list")


def test_an_output_file_naming_a_directory_fails_before_the_work(tmp_path, capsys, monkeypatch):
    from memnav.envs import gl
    from memnav.envs.episodes import main as episodes_main
    from memnav.eval.__main__ import main as eval_main

    def no_work(*a, **k):
        raise AssertionError("the work started")

    monkeypatch.setattr(gl, "select_backend", no_work)
    line = refused(eval_main, ["blind", "--out", str(tmp_path)], capsys)
    assert line == f"error: --out {tmp_path}: is a directory; give a file name"
    line = refused(eval_main, ["stop-rule", "--episodes", "x.json", "--bearing-checkpoint",
                               "n.pt", "--threshold", "1", "--json", str(tmp_path)], capsys)
    assert line == f"error: --json {tmp_path}: is a directory; give a file name"
    (tmp_path / "file").write_text("")
    line = refused(eval_main, ["pool", "--episodes", "a.json", "--out",
                               str(tmp_path / "file" / "x.json")], capsys)
    assert line.endswith(f"{tmp_path / 'file'} is a file, not a folder")
    monkeypatch.setattr("memnav.envs.episodes.SceneSplits", no_work)
    line = refused(episodes_main, ["--split", "val", "--out", str(tmp_path)], capsys)
    assert line == f"error: --out {tmp_path}: is a directory; give a file name"


def test_a_full_disk_names_the_output(tmp_path, monkeypatch):
    import errno

    from memnav.atomic import OutputWriteError, write_json_atomic

    target = write_json_atomic(tmp_path / "result.json", {"old": 1})

    def full(self, data):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(Path, "write_bytes", full)
    with pytest.raises(OutputWriteError) as e:
        write_json_atomic(target, {"new": 2})
    assert str(e.value) == (f"{target}: cannot write it (No space left on device); the "
                            "previous file is intact")
    monkeypatch.undo()
    assert json.loads(target.read_text()) == {"old": 1}
    out = tmp_path / "pictures"
    with pytest.raises(OutputWriteError) as e:
        with staged_directory(out) as tmp:
            raise OSError(errno.ENOSPC, "No space left on device", str(tmp / "a.png"))
    assert str(e.value) == f"{out}: cannot write its outputs (No space left on device); {out} " \
                           "is as it was"
    assert not out.exists() and leftovers(tmp_path) == []
    with pytest.raises(FileNotFoundError):  # not a write: reported as it is
        with staged_directory(out):
            open(tmp_path / "missing-input.json")


def test_more_envs_than_training_scenes_is_said(capsys):
    from memnav.lit.ppo import PPOModule

    m = PPOModule(model=dict(backbone="small", size=32, hidden=32),
                  ppo=dict(num_envs=4, rollout_steps=2, num_minibatches=2),
                  task=dict(train_scenes=2, episodes_per_scene=2, difficulties=("easy",)),
                  workers=dict(vector_context="sync"))
    m._start_envs()
    m.teardown("fit")
    err = capsys.readouterr().err
    assert "warning: ppo.num_envs 4 x 1 rank(s) > 2 training scenes" in err
