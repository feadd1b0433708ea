"""The recipe runner: composition, keys, caching, resume, provenance, dry runs and SLURM."""

import copy
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from memnav.recipes.compose import compose, get_dotted, merge, set_dotted
from memnav.recipes.plan import resolve
from memnav.recipes.recipe import list_recipes, load_recipe

ROOT = Path(__file__).parents[1]
TINY_FIT = {"model": {"init_args": {"ppo": {"num_envs": 2, "rollout_steps": 8},
                                    "model": {"size": 32, "hidden": 32, "head_hidden": 32},
                                    "task": {"train_scenes": 2}}},
            "trainer": {"max_steps": 4, "enable_progress_bar": False,
                        "enable_model_summary": False, "log_every_n_steps": 1}}
"""A PPO fit of one update (ppo_epochs 2 x minibatches 2 = 4 steps) on two houses."""
PROTOCOL = {"split": "test", "scenes": 1, "episodes_per_scene": 2, "difficulties": ["easy"],
            "max_steps": 20, "seed": 0}


def _files(tmp_path: Path, fit: dict = TINY_FIT, protocol: dict = PROTOCOL, **stages) -> Path:
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump(fit))
    (tmp_path / "proto.yaml").write_text(yaml.safe_dump(protocol))
    recipe = {"description": "a tiny fit, its test and two baselines", "seeds": [0, 1],
              "stages": {"policy": {"kind": "fit", "defaults": ["configs/ppo/cpu.yaml",
                                                                str(tmp_path / "tiny.yaml")]},
                         "test": {"kind": "test", "of": "policy",
                                  "protocol": str(tmp_path / "proto.yaml")},
                         "baselines": {"kind": "baselines", "protocol": str(tmp_path / "proto.yaml"),
                                       "methods": ["random", "forward"], "options": {"size": 32}},
                         **stages},
              "report": {"table": {"ours": "test.episodes", "random": "baselines.random"}}}
    path = tmp_path / "tiny_recipe.yaml"
    path.write_text(yaml.safe_dump(recipe, sort_keys=False))
    return path


def _cli(*args: str, check: bool = True, **kw) -> subprocess.CompletedProcess:
    r = subprocess.run([sys.executable, "-m", "memnav.recipes", *args], cwd=ROOT,
                       capture_output=True, text=True, timeout=400, **kw)
    if check:
        assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    return r


def _statuses(stdout: str) -> dict[str, str]:
    line = [ln for ln in stdout.splitlines() if ln.startswith("tiny_recipe seed")][-1]
    return dict(part.strip().split(" ") for part in line.split(": ", 1)[1].split(", "))


# ---------------------------------------------------------------- composition and plans

def test_merge_and_dotted_keys_follow_jsonargparse():
    base = {"model": {"class_path": "A", "init_args": {"x": 1, "l": [1, 2], "g": {"a": 1}}}}
    up = {"model": {"init_args": {"l": [3], "g": {"b": 2}}}}
    merged = merge(base, up)
    assert merged["model"]["init_args"] == {"x": 1, "l": [3], "g": {"a": 1, "b": 2}}
    # another class starts over, as jsonargparse does
    assert merge(base, {"model": {"class_path": "B"}}) == {"model": {"class_path": "B"}}
    set_dotted(merged, "model.g.c", 3)  # through init_args
    set_dotted(merged, "trainer.max_steps", 5)
    assert merged["model"]["init_args"]["g"] == {"a": 1, "b": 2, "c": 3}
    assert get_dotted(merged, "model.x") == 1 and get_dotted(merged, "trainer.max_steps") == 5
    with pytest.raises(ValueError, match="model.x is a value"):
        set_dotted(merged, "model.x.y", 1)
    assert base["model"]["init_args"]["l"] == [1, 2]  # inputs unchanged


def test_compose_equals_the_cli_order_of_config_files():
    c = compose(["configs/ppo/cpu.yaml", "configs/ppo/variants/ep_memory.yaml"],
                {"model.ppo.lr": 1e-4}, "test")
    assert get_dotted(c, "model.model.memory") == "episodic"
    assert get_dotted(c, "model.model.augment") is True
    assert get_dotted(c, "model.ppo.lr") == 1e-4
    assert get_dotted(c, "model.ppo.num_envs") is not None  # the base's options stay


def test_every_shipped_recipe_resolves(tmp_path):
    names = list_recipes()
    assert {"rl_baseline_cpu", "data_aug_cpu", "ep_memory_cpu", "lt_memory_cpu",
            "ep_memory_aug_cpu"} <= set(names)
    plans = {n: resolve(n, 0, tmp_path) for n in names}
    keys = {n: {s.name: s.key for s in p.stages} for n, p in plans.items()}
    rows = ["rl_baseline_cpu", "data_aug_cpu", "ep_memory_cpu", "lt_memory_cpu",
            "ep_memory_aug_cpu"]
    # the shared stages are one stage: same key in every CPU row
    for stage in ("stage1", "bearing", "near_goal", "baselines", "blind"):
        assert len({keys[n][stage] for n in rows}) == 1, stage
    assert len({keys[n]["finetune"] for n in rows}) == 5
    assert keys["main"]["stage1"] == keys["rl_baseline_cpu"]["stage1"]  # one stage 1
    # the report's rows are named by the variant, not by "${variant}"
    assert plans["data_aug_cpu"].table["data_aug"] == ("test", "episodes")
    assert plans["paper_lt_memory"].table["lt_memory"] == ("test", "episodes")
    aug = plans["ep_memory_aug_cpu"].stage("finetune").spec["config"]
    plain = plans["ep_memory_cpu"].stage("finetune").spec["config"]
    assert get_dotted(aug, "model.model.augment") is True
    assert get_dotted(plain, "model.model.augment") is False
    assert get_dotted(aug, "model.model.memory") == "episodic"


def test_the_recipes_on_the_expert_data_at_scale_share_its_stages_and_its_dataset(tmp_path):
    plans = {n: resolve(n, 0, tmp_path) for n in ("expert_data_cpu", "scale_cpu",
                                                 "data_aug_scale_cpu")}
    for stage in ("stage1", "perception"):  # one cached stage serves every recipe
        assert len({p.stage(stage).key for p in plans.values()}) == 1, stage
    aug = plans["data_aug_scale_cpu"]
    assert {s.name for s in aug.stages}.isdisjoint({"bearing", "near_goal", "baselines"})
    for stage in ("imitation", "finetune"):  # perception gives the bearing and near-goal
        assert aug.stage(stage).inputs["model.model.bearing_checkpoint"] == ("perception", "best")
        assert aug.stage(stage).inputs["model.model.near_goal_checkpoint"] == ("perception", "best")
    clone = aug.stage("imitation").spec["config"]
    plain = plans["scale_cpu"].stage("clone1200").spec["config"]
    # the same expert episodes (collection settings and count), augmented
    for key in ("model.task", "model.imitation"):
        assert get_dotted(clone, key) == get_dotted(plain, key), key
    assert get_dotted(clone, "model.task.difficulties") == ["easy", "medium", "hard", "extra"]
    assert get_dotted(clone, "model.model.augment") is True
    assert get_dotted(plain, "model.model.augment") is False
    protocols = {s.name: s.spec["protocol"]["name"] for s in aug.stages if s.kind == "test"}
    assert protocols == {"test": "test400", "test_nosliding": "test400_nosliding",
                         "clone_val": "val128", "finetune_val": "val128"}
    assert aug.table["data_aug, sliding off"] == ("test_nosliding", "episodes")


def test_the_all_bins_row_changes_only_the_clones_data(tmp_path):
    plans = {n: resolve(n, 0, tmp_path) for n in ("data_aug_cpu", "data_aug_all_bins_cpu",
                                                 "data_aug_scale_cpu")}
    row, bins, scale = plans["data_aug_cpu"], plans["data_aug_all_bins_cpu"], plans["data_aug_scale_cpu"]
    for stage in ("stage1", "bearing", "near_goal"):  # the row's goal networks, cached once
        assert bins.stage(stage).key == row.stage(stage).key, stage
    assert bins.stage("imitation").inputs == row.stage("imitation").inputs
    assert bins.stage("imitation").key != row.stage("imitation").key
    clone = bins.stage("imitation").spec["config"]
    for key in ("model.task", "model.imitation"):  # the scale clone's episodes and budget
        assert get_dotted(clone, key) == get_dotted(scale.stage("imitation").spec["config"], key), key
    # PPO's options are the row's; only its input clone differs
    assert bins.stage("finetune").spec["config"] == row.stage("finetune").spec["config"]
    protocols = {s.name: s.spec["protocol"]["name"] for s in row.stages if s.kind == "test"}
    assert protocols == {"test": "test400", "test_nosliding": "test400_nosliding",
                         "clone_val": "val128", "finetune_val": "val128"}
    # the all-bins clone alone is also scored on the test split
    tests = {s.name: s for s in bins.stages if s.kind == "test"}
    assert set(tests) == {"test", "clone_test", "clone_val", "finetune_val"}
    assert tests["clone_test"].spec["protocol"]["name"] == "test400"
    assert tests["clone_test"].inputs == tests["clone_val"].inputs  # the clone's checkpoint


def test_the_wide_ppo_recipe_shares_the_clone_and_trains_on_all_four_bins(tmp_path):
    bins, wide = (resolve(n, 0, tmp_path) for n in ("data_aug_all_bins_cpu",
                                                    "data_aug_all_bins_wide_ppo_cpu"))
    for stage in ("stage1", "bearing", "near_goal", "imitation", "clone_val", "clone_test"):
        assert wide.stage(stage).key == bins.stage(stage).key, stage  # the clone is reused
    for stage in ("finetune", "finetune_val", "test"):
        assert wide.stage(stage).key != bins.stage(stage).key, stage  # PPO is new
    base = bins.stage("finetune").spec["config"]
    cfg = wide.stage("finetune").spec["config"]
    task = get_dotted(cfg, "model.task")
    assert task["difficulties"] == ["easy", "medium", "hard", "extra"] and task["max_steps"] == 500
    assert {k: v for k, v in task.items() if k not in ("difficulties", "max_steps",
                                                       "episodes_per_scene")} == \
        {k: v for k, v in get_dotted(base, "model.task").items()
         if k not in ("difficulties", "max_steps", "episodes_per_scene")}
    assert get_dotted(cfg, "model.ppo") == get_dotted(base, "model.ppo")  # nothing else moves
    assert get_dotted(cfg, "model.model") == get_dotted(base, "model.model")


@pytest.mark.parametrize("name, base, key, value", [
    ("data_aug_all_bins_replay_cpu", "data_aug_all_bins_cpu", "model.augment_replay", True),
    ("data_aug_all_bins_replay_lr3_cpu", "data_aug_all_bins_replay_cpu", "ppo.lr", 3.0e-4),
    ("data_aug_all_bins_replay_stop25_cpu", "data_aug_all_bins_replay_cpu",
     "task.failed_stop_reward", -0.25),
    ("data_aug_all_bins_replay_2x_cpu", "data_aug_all_bins_replay_cpu", "ppo.max_env_steps",
     107520),
    ("data_aug_all_bins_wide_replay_cpu", "data_aug_all_bins_wide_ppo_cpu",
     "model.augment_replay", True),
    ("data_aug_all_bins_replay_deep_stop25_cpu", "data_aug_all_bins_replay_deep_stop_cpu",
     "task.failed_stop_reward", -0.25)])
def test_the_replay_tuning_recipes_change_one_fine_tuning_option(tmp_path, name, base, key,
                                                                 value):
    base, tuned = (resolve(n, 0, tmp_path) for n in (base, name))
    for stage in ("stage1", "bearing", "near_goal", "imitation", "clone_val", "clone_test"):
        assert tuned.stage(stage).key == base.stage(stage).key, stage
    for stage in ("finetune", "finetune_val", "test"):
        assert tuned.stage(stage).key != base.stage(stage).key, stage
    want = copy.deepcopy(base.stage("finetune").spec["config"])
    assert get_dotted(want, "model." + key, False) != value  # a change, not a restatement
    set_dotted(want, "model." + key, value)
    assert tuned.stage("finetune").spec["config"] == want


def test_the_replay_row_is_the_augmentation_row_with_ppo_on_the_act_time_draw(tmp_path):
    row, replay = (resolve(n, 0, tmp_path) for n in ("data_aug_cpu", "data_aug_replay_cpu"))
    for stage in ("stage1", "bearing", "near_goal", "imitation", "clone_val"):
        assert replay.stage(stage).key == row.stage(stage).key, stage
    want = copy.deepcopy(row.stage("finetune").spec["config"])
    want["model"]["init_args"]["model"]["augment_replay"] = True
    assert replay.stage("finetune").spec["config"] == want
    assert {s.name for s in replay.stages if s.kind == "test"} == {"test", "clone_val",
                                                                   "finetune_val"}


def test_the_deep_stop_recipe_changes_only_where_the_clones_expert_stops(tmp_path):
    base, deep = (resolve(n, 0, tmp_path) for n in ("data_aug_all_bins_replay_cpu",
                                                    "data_aug_all_bins_replay_deep_stop_cpu"))
    for stage in ("stage1", "bearing", "near_goal"):
        assert deep.stage(stage).key == base.stage(stage).key, stage  # the goal networks
    for stage in ("imitation", "finetune", "finetune_val", "test"):
        assert deep.stage(stage).key != base.stage(stage).key, stage
    want = copy.deepcopy(base.stage("imitation").spec["config"])
    assert get_dotted(want, "model.task.expert_stop_fraction", None) is None  # the default
    set_dotted(want, "model.task.expert_stop_fraction", 0.4)
    assert deep.stage("imitation").spec["config"] == want
    assert deep.stage("finetune").spec["config"] == base.stage("finetune").spec["config"]


@pytest.mark.parametrize("name, base", [
    ("data_aug_all_bins_replay_veto_cpu", "data_aug_all_bins_replay_cpu"),
    ("data_aug_all_bins_replay_deep_stop25_veto_cpu", "data_aug_all_bins_replay_deep_stop25_cpu")])
def test_the_veto_recipes_evaluate_the_same_policy_with_the_detector(tmp_path, name, base):
    """Every stage up to the fine-tuning is the base recipe's (no training); its val and test
    stages read the near_goal stage's detector as `run`'s --veto-detector, with --veto-below
    0.9; a test stage without inputs reads only its checkpoint (its key is unchanged)."""
    base, veto = (resolve(n, 0, tmp_path) for n in (base, name))
    for stage in ("stage1", "bearing", "near_goal", "imitation", "finetune"):
        assert veto.stage(stage).key == base.stage(stage).key, stage
    for stage in ("finetune_val", "test"):
        v, b = veto.stage(stage), base.stage(stage)
        assert v.inputs == {"veto_detector": ("near_goal", "best"), "ckpt_path": ("finetune", "last")}
        assert b.inputs == {"ckpt_path": ("finetune", "last")}
        assert v.spec["options"] == {**b.spec["options"], "veto_below": 0.9}
        assert v.spec["protocol"] == b.spec["protocol"] and v.key != b.key
    assert {s.name for s in veto.stages if s.kind == "test"} == {"test", "finetune_val"}


def test_a_test_stage_passes_its_inputs_to_run_as_flags(tmp_path, monkeypatch):
    """A test stage's inputs become flags of `memnav.eval run` beside its options; its
    checkpoint is the agent, not a flag."""
    from memnav.recipes import stages
    from memnav.recipes.plan import PlannedStage

    seen = {}
    monkeypatch.setattr(stages, "_eval_run", lambda stage, agent, out, options, log, echo:
                        seen.update(agent=agent, options=options) or out)
    stage = PlannedStage("test", "test", "k", tmp_path, {"options": {"veto_below": "0.8"}})
    outputs, _ = stages._test(None, stage, {"ckpt_path": Path("/c/last.ckpt"),
                                            "veto_detector": Path("/d/best.ckpt")},
                              tmp_path / "log", False)
    assert seen == {"agent": "policy:/c/last.ckpt",
                    "options": {"veto_below": "0.8", "veto_detector": "/d/best.ckpt"}}
    assert outputs == {"episodes": tmp_path / "episodes.json"}


def test_the_curve_pair_sits_on_the_rows_stages_and_differs_only_in_memory(tmp_path):
    plans = {n: resolve(n, 0, tmp_path) for n in ("data_aug_cpu", "data_aug_curve_cpu",
                                                 "ep_memory_aug_curve_cpu")}
    row, aug, mem = plans["data_aug_cpu"], plans["data_aug_curve_cpu"], plans["ep_memory_aug_curve_cpu"]
    for plan in (aug, mem):
        for stage in ("stage1", "bearing", "near_goal"):
            assert plan.stage(stage).key == row.stage(stage).key, stage
        assert [s.name for s in plan.stages if s.kind == "test"] == ["test"]
    for stage in ("imitation", "finetune"):
        a, m = aug.stage(stage).spec["config"], mem.stage(stage).spec["config"]
        assert get_dotted(a, "model.model.augment") is get_dotted(m, "model.model.augment") is True
        assert get_dotted(m, "model.model.memory") == "episodic"
        # the clone's expert episodes are the row's
        assert get_dotted(a, "model.task") == get_dotted(row.stage(stage).spec["config"], "model.task")
    assert get_dotted(aug.stage("finetune").spec["config"], "model.ppo.max_env_steps") == 2 * 53760
    for plan in (aug, mem):  # both update on the act-time draw; the clones are unchanged
        assert get_dotted(plan.stage("finetune").spec["config"], "model.model.augment_replay")
        assert not get_dotted(plan.stage("imitation").spec["config"], "model.model.augment_replay")


def test_an_extending_recipe_merges_stages_and_null_removes_a_stage_and_its_row(tmp_path):
    base = _files(tmp_path)
    ext = tmp_path / "ext.yaml"
    ext.write_text(yaml.safe_dump({
        "defaults": [str(base)], "seeds": [3],
        "stages": {"baselines": None, "test": {"shards": 2}},
        "report": {"table": {"random": None}}}))
    recipe = load_recipe(ext)
    assert [s.name for s in recipe.stages] == ["policy", "test"]
    test = recipe.stage("test")
    assert test.spec["shards"] == 2 and test.spec["of"] == "policy"  # merged key by key
    plan = resolve(ext, 3, tmp_path / "out")
    assert plan.table == {"ours": ("test", "episodes")}
    assert plan.stage("policy").key == resolve(base, 3, tmp_path / "out").stage("policy").key
    # a row naming a removed stage, left in, is refused naming it
    ext.write_text(yaml.safe_dump({"defaults": [str(base)], "stages": {"baselines": None}}))
    with pytest.raises(ValueError, match=r"report\.table\.random: 'baselines\.random' names no "
                                         r"stage"):
        load_recipe(ext)


def test_a_change_reruns_only_what_depends_on_it(tmp_path):
    path = _files(tmp_path)
    before = {s.name: s.key for s in resolve(path, 0, tmp_path / "out").stages}
    other_seed = {s.name: s.key for s in resolve(path, 1, tmp_path / "out").stages}
    assert other_seed["baselines"] == before["baselines"]  # not seeded: shared
    assert other_seed["policy"] != before["policy"] and other_seed["test"] != before["test"]
    _files(tmp_path, fit={**TINY_FIT, "trainer": {**TINY_FIT["trainer"], "max_steps": 8}})
    after = {s.name: s.key for s in resolve(path, 0, tmp_path / "out").stages}
    assert after["policy"] != before["policy"] and after["test"] != before["test"]
    assert after["baselines"] == before["baselines"]
    # where it runs is not part of a key
    assert {s.name: s.key for s in resolve(path, 0, tmp_path / "elsewhere").stages} == after


@pytest.mark.parametrize("edit,says", [
    (lambda r: r["stages"]["test"].update(of="nothing"), "reads stage 'nothing', which is not"),
    (lambda r: r["stages"]["test"].update(shard=2), "unknown field(s) ['shard'] for a test"),
    (lambda r: r["stages"]["policy"].update(kind="train"), "stages.policy.kind: expected one of"),
    (lambda r: r.update(seed=[0]), "unknown field(s) ['seed']"),
    (lambda r: r["stages"]["test"].update(protocol="nope"), "protocol nope: no such protocol"),
    (lambda r: r["stages"]["policy"].update(defaults=["configs/none.yaml"]), "no such file"),
    (lambda r: r["stages"]["baselines"].update(inputs={"x": "policy.nope"}),
     "stage policy (fit) has no output 'nope'"),
])
def test_a_bad_recipe_is_one_line_naming_file_and_field(tmp_path, edit, says):
    path = _files(tmp_path)
    recipe = yaml.safe_load(path.read_text())
    edit(recipe)
    path.write_text(yaml.safe_dump(recipe, sort_keys=False))
    r = _cli("show", str(path), "--out", str(tmp_path / "out"), check=False)
    assert r.returncode == 2
    line = r.stderr.strip().splitlines()[-1]
    assert line.startswith("error: ") and says in line, line
    assert "Traceback" not in r.stderr


# ---------------------------------------------------------------- running

def test_run_caches_stages_writes_manifests_and_dry_run_plans_what_runs(tmp_path):
    path, out = _files(tmp_path), tmp_path / "out"
    planned = json.loads(_cli("run", str(path), "--seed", "0", "--out", str(out), "--dry-run",
                              "--json").stdout)
    assert not (out / "stages").exists()  # a dry run runs nothing
    r = _cli("run", str(path), "--seed", "0", "--out", str(out), "--quiet")
    assert _statuses(r.stdout) == {"policy": "ran", "test": "ran", "baselines": "ran"}
    executed = json.loads((out / "tiny_recipe" / "seed0" / "plan.json").read_text())
    assert planned == [executed]
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True,
                          text=True).stdout.strip() or None  # None: a checkout without git
    for stage in executed["stages"]:
        m = json.loads((Path(stage["dir"]) / "manifest.json").read_text())
        assert m["status"] == "done" and m["key"] == stage["key"]
        assert m["git"]["commit"] == head
        assert isinstance(m["git"]["dirty"], bool) or head is None
        assert m["packages"]["torch"] and m["wall_s"] > 0 and m["machine"]["cpus"] >= 1
        for o in m["outputs"].values():
            assert Path(o["path"]).is_file() and len(o["sha256"]) == 64
    fit = next(s for s in executed["stages"] if s["kind"] == "fit")
    written = yaml.safe_load((Path(fit["dir"]) / "config.yaml").read_text())
    assert get_dotted(written, "model.ppo.num_envs") == 2  # the config that ran, in the stage
    test_stage = next(s for s in executed["stages"] if s["kind"] == "test")
    episodes = json.loads((Path(test_stage["dir"]) / "episodes.json").read_text())
    assert len(episodes["episodes"]) == 2
    prov = episodes["provenance"]
    assert prov["recipe"] == "tiny_recipe" and prov["seed"] == 0 and prov["git"]["commit"] == head
    assert prov["inputs"]["ckpt_path"] == fit["key"] and prov["protocol_fields"]["scenes"] == 1
    assert prov["protocol"] == test_stage["spec"]["protocol"]["name"]  # a name, as `eval run` writes
    assert (out / "tiny_recipe" / "seed0" / "table.md").read_text().count("| ours |") == 1

    # again: everything cached; another seed: only the seeded stages run
    assert set(_statuses(_cli("run", str(path), "--seed", "0", "--out", str(out),
                              "--quiet").stdout).values()) == {"cached"}
    shown = _cli("show", str(path), "--seed", "1", "--out", str(out)).stdout
    assert "baselines [baselines]" in shown and shown.count(": done") == 1
    # a changed protocol reruns the test and the baselines, not the fit
    _files(tmp_path, protocol={**PROTOCOL, "episodes_per_scene": 3})
    r = _cli("run", str(path), "--seed", "0", "--out", str(out), "--quiet")
    assert _statuses(r.stdout) == {"policy": "cached", "test": "ran", "baselines": "ran"}


def test_a_stale_or_unfinished_directory_is_never_read(tmp_path):
    path, out = _files(tmp_path), tmp_path / "out"
    plan = resolve(path, 0, out)
    fit = plan.stage("policy")
    # a directory of the fit's key that a killed run left: no done manifest
    (fit.dir / "attempt0" / "checkpoints").mkdir(parents=True)
    (fit.dir / "manifest.json").write_text(json.dumps(
        {"format": "memnav.stage/1", "key": fit.key, "status": "running"}))
    assert fit.status() == "partial"
    r = _cli("exec", str(path), "--seed", "0", "--out", str(out), "--stage", "policy")
    assert r.stdout.strip().splitlines()[-1] == "stage policy: ran"
    # a done manifest of another key (a copied directory) does not count either
    m = json.loads((fit.dir / "manifest.json").read_text())
    (fit.dir / "manifest.json").write_text(json.dumps({**m, "key": "0" * 16}))
    assert fit.status() == "partial"


def test_a_stage_killed_mid_fit_resumes_from_its_last_checkpoint(tmp_path):
    slow = {**TINY_FIT, "trainer": {**TINY_FIT["trainer"], "max_steps": 24},
            "checkpoint": {"every_n_train_steps": 4, "save_last": True}}
    path, out = _files(tmp_path, fit=slow), tmp_path / "out"
    fit = resolve(path, 0, out).stage("policy")
    p = subprocess.Popen([sys.executable, "-m", "memnav.recipes", "run", str(path), "--seed", "0",
                          "--out", str(out), "--quiet"], cwd=ROOT, start_new_session=True,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    last = fit.dir / "attempt0" / "checkpoints" / "last.ckpt"
    t0 = time.time()
    while not last.exists():  # written by a rename: complete once it exists
        assert p.poll() is None and time.time() - t0 < 240
        time.sleep(0.1)
    os.killpg(p.pid, signal.SIGKILL)  # the runner and the fit, as a lost machine would
    p.wait()
    assert fit.status() == "partial"
    r = _cli("exec", str(path), "--seed", "0", "--out", str(out), "--stage", "policy")
    assert r.stdout.strip().splitlines()[-1] == "stage policy: resumed"
    m = json.loads((fit.dir / "manifest.json").read_text())
    assert m["status"] == "done" and m["resumed_from"] == str(last)
    resumed = fit.dir / "attempt1" / "checkpoints" / "last.ckpt"
    assert m["outputs"]["last"]["path"] == str(resumed)
    import torch

    assert torch.load(resumed, weights_only=True)["global_step"] == 24
    assert (fit.dir / "attempt0" / "metrics.csv").exists()  # the cut attempt's curve is kept


def test_the_slurm_backend_submits_the_plan_with_its_dependencies(tmp_path):
    """Through submitit's own SLURM executor, against a stand-in cluster: an ``sbatch`` that
    keeps each submission script and answers with a job id."""
    pytest.importorskip("submitit")
    from memnav.recipes.backends import SlurmOptions, exec_command, submit_slurm

    bin_ = tmp_path / "bin"
    bin_.mkdir()
    (bin_ / "sbatch").write_text(
        '#!/bin/sh\njobs=$(dirname "$0")/../jobs; mkdir -p "$jobs"\n'
        'id=$((1000 + $(ls "$jobs" | wc -l))); cp "$1" "$jobs/$id.sh"\n'
        'echo "Submitted batch job $id"\n')
    (bin_ / "srun").write_text('#!/bin/sh\nexec "$@"\n')
    for f in bin_.iterdir():
        f.chmod(0o755)
    path = _files(tmp_path)
    recipe = yaml.safe_load(path.read_text())
    recipe["stages"]["policy"]["overrides"] = {"trainer.accelerator": "gpu",
                                               "trainer.num_nodes": 2, "trainer.devices": 4}
    recipe["stages"]["again"] = {"kind": "test", "of": "policy", "protocol": str(tmp_path / "proto.yaml"),
                                 "options": {"sample": True}}
    path.write_text(yaml.safe_dump(recipe, sort_keys=False))
    plan = resolve(path, 0, tmp_path / "out")
    old = os.environ["PATH"]
    os.environ["PATH"] = f"{bin_}:{old}"
    try:
        jobs = submit_slurm(plan, SlurmOptions(partition="gpu"))
    finally:
        os.environ["PATH"] = old
    assert jobs == {"policy": "1000", "test": "1001", "baselines": "1002", "again": "1003"}
    script = {n: (tmp_path / "jobs" / f"{j}.sh").read_text() for n, j in jobs.items()}
    assert "--dependency" not in script["policy"] and "--dependency" not in script["baselines"]
    assert "#SBATCH --dependency=afterok:1000" in script["test"]
    assert "#SBATCH --dependency=afterok:1000" in script["again"]
    assert "#SBATCH --nodes=2" in script["policy"] and "#SBATCH --gpus-per-node=4" in script["policy"]
    assert "#SBATCH --ntasks-per-node=4" in script["policy"]
    assert "#SBATCH --nodes=1" in script["test"] and "#SBATCH --partition=gpu" in script["test"]
    assert "#SBATCH --gpus-per-node=1" in script["test"]  # the tested fit ran on GPUs
    # each job runs the stage's exec command, the one `show` prints
    import pickle

    submitted = sorted((tmp_path / "out" / "tiny_recipe" / "seed0" / "slurm").glob("*submitted.pkl"))
    commands = [pickle.loads(f.read_bytes()).function.command for f in submitted]
    assert sorted(map(tuple, commands)) == sorted(tuple(exec_command(plan, s)) for s in plan.stages)


_PARSE_ALL = """
import contextlib, io, json, sys, tempfile, yaml
from pathlib import Path
from memnav.lit.cli import main
from memnav.recipes.compose import set_dotted
from memnav.recipes.plan import resolve
from memnav.recipes.recipe import list_recipes
out, parsed = Path(sys.argv[1]), {}
for name in list_recipes():
    for s in resolve(name, 0, out).stages:
        if s.kind != "fit" or s.key in parsed:
            continue
        config = s.spec["config"]
        for option in s.inputs:
            set_dotted(config, option, "placeholder.ckpt")
        path = out / f"{s.key}.yaml"
        path.write_text(yaml.safe_dump(config))
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            try:
                main(["fit", "--config", str(path), "--print_config"])
            except SystemExit as e:
                assert e.code in (0, None), (name, s.name, e.code)
        parsed[s.key] = yaml.safe_load(buf.getvalue())
print(json.dumps(parsed))
"""


def test_every_shipped_fit_stage_parses_as_the_cli_parses_it(tmp_path):
    """Each distinct fit stage of every shipped recipe, as the CLI reads it
    (``--print_config``): the composition is a valid config, and what the recipe says holds
    in the parsed result (the variant's augmentation, the seed, the fine-tuning's budget)."""
    r = subprocess.run([sys.executable, "-c", _PARSE_ALL, str(tmp_path)], cwd=ROOT,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    parsed = json.loads(r.stdout.strip().splitlines()[-1])
    for name in list_recipes():
        recipe = load_recipe(name)
        plan = resolve(recipe, 0, tmp_path)
        for stage in plan.stages:
            if stage.kind != "fit":
                continue
            cfg = parsed[stage.key]
            assert cfg["seed_everything"] == 0
            if stage.name in ("imitation", "finetune") and "augment" in recipe.vars:
                model = cfg["model"]["init_args"]["model"]
                assert model["augment"] is recipe.vars["augment"], (name, stage.name)
                assert model["near_goal_checkpoint"] == "placeholder.ckpt"
            if stage.name == "finetune" and name.endswith("_cpu"):
                want = recipe.vars.get("ppo_steps", 53760)  # the rows' budget, or the recipe's
                assert cfg["model"]["init_args"]["ppo"]["max_env_steps"] == want
            if name.endswith("_curve_cpu") and stage.name == "finetune":  # the val curve
                assert cfg["model"]["init_args"]["evaluation"]["during_fit"] is True
                assert cfg["trainer"]["val_check_interval"] == 84
                assert cfg["trainer"]["check_val_every_n_epoch"] is None
            if name.endswith("_curve_cpu") and stage.name == "imitation":
                assert cfg["model"]["init_args"]["imitation"]["val_episodes"] == 48
                assert cfg["model"]["init_args"]["evaluation"]["max_steps"] == 500
            if stage.name == "finetune" and "augment" in recipe.vars:  # the hard fine-tuning
                cost = -0.25 if "stop25" in name else -0.5  # the *stop25* recipes halve it
                assert cfg["model"]["init_args"]["task"]["failed_stop_reward"] == cost
            if stage.name == "imitation":  # where the expert stops: the deep-stop recipes move it
                fraction = 0.4 if "deep_stop" in name else 0.8
                assert cfg["model"]["init_args"]["task"].get("expert_stop_fraction",
                                                             0.8) == fraction
            paper = name.endswith("_paper") or name.startswith("paper_")
            if paper and stage.name in ("stage1", "imitation", "finetune", "ppo"):
                assert cfg["trainer"]["strategy"] == "ddp" and cfg["trainer"]["num_nodes"] == 4
                assert cfg["model"]["init_args"].get("model", {}).get("size", 128) == 128


def test_every_committed_episodes_file_carries_its_provenance():
    from memnav.eval.protocol import load_protocol

    files = sorted((ROOT / "docs" / "episodes").glob("*.json"))
    assert files
    recipes = set(list_recipes())
    for f in files:
        d = json.loads(f.read_text())
        prov = d["provenance"]
        assert len(prov["commit"]) == 40, f
        p = load_protocol(prov["protocol"])
        assert len(d["episodes"]) == p.episodes and d["split"] == p.split, f
        assert {e["scene_id"] for e in d["episodes"]} == {
            f"house_{(200000 if p.split == 'test' else 100000) + k}" for k in range(p.scenes)}, f
        # made by a recipe, or by `memnav.eval run` (its agent), or reconstructed with a note
        recipe = prov.get("recipe")
        assert recipe in recipes or (recipe is None and (prov.get("agent")
                                                          or prov.get("reconstructed"))), f
