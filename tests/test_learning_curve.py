"""The learning curve through imitation and fine-tuning (memnav.eval.learning_curve)."""

import json

import pytest
import yaml

from memnav.eval.__main__ import main
from memnav.eval.learning_curve import run_summary, stitch

EVAL = {"scenes": 4, "episodes_per_scene": 12, "difficulties": ["easy", "medium", "hard", "extra"],
        "seed": 0, "max_steps": 500}


def _run(path, summary: dict, evaluation: dict = EVAL, attempt: str = "attempt0"):
    """A recipe stage's directory with one finished attempt."""
    d = path / attempt
    d.mkdir(parents=True)
    (d / "summary.json").write_text(json.dumps(summary))
    (d / "config.yaml").write_text(yaml.safe_dump({"model": {"init_args": {"evaluation": evaluation}}}))
    return path


def _clone(path, **kw):
    return _run(path, {"imitation_curve": [
        {"round": 0, "frames": 1000, "train_accuracy": 0.9, "val_success": 0.25},
        {"round": 1, "frames": 1500, "train_accuracy": 0.9, "val_success": 0.3}]}, **kw)


def _ppo(path, **kw):
    return _run(path, {"val_curve": [{"env_steps": 256, "val_success": 0.4},
                                     {"env_steps": 512, "val_success": 0.5}]}, **kw)


def test_each_stage_follows_the_previous_and_the_plot_keeps_its_points(tmp_path):
    clone, ppo = _clone(tmp_path / "clone"), _ppo(tmp_path / "ppo")
    stages = stitch([clone, ppo])
    assert stages == [("imitation", [(1000.0, 0.25), (1500.0, 0.3)]),
                      ("fine-tuning", [(1756.0, 0.4), (2012.0, 0.5)])]
    out = tmp_path / "img" / "curve.png"
    main(["learning", "--run", "data_aug seed 0", str(clone), str(ppo), "--out", str(out)])
    assert out.stat().st_size > 1000
    kept = json.loads(out.with_suffix(".json").read_text())
    assert kept["data_aug seed 0"][1]["points"] == [[1756.0, 0.4], [2012.0, 0.5]]


def test_the_last_attempt_of_a_stage_is_read(tmp_path):
    clone = _clone(tmp_path / "clone")
    (clone / "attempt10").mkdir()
    (clone / "attempt10" / "summary.json").write_text(json.dumps({"imitation_curve": [
        {"round": 0, "frames": 7, "val_success": 1.0}]}))
    (clone / "attempt10" / "config.yaml").write_text((clone / "attempt0" / "config.yaml").read_text())
    assert stitch([clone]) == [("imitation", [(7.0, 1.0)])]  # attempt10 after attempt0..9


def test_the_attempt_the_stage_manifest_names_is_read_before_a_later_one(tmp_path):
    from memnav.recipes.manifest import write_manifest

    clone = _clone(tmp_path / "clone")
    (clone / "attempt1").mkdir()  # a later attempt that did not finish the stage
    (clone / "attempt1" / "summary.json").write_text(json.dumps({"imitation_curve": [
        {"round": 0, "frames": 7, "val_success": 1.0}]}))
    (clone / "attempt1" / "config.yaml").write_text((clone / "attempt0" / "config.yaml").read_text())
    # the manifest names the run by the path it had when it ran; the stage has moved since
    write_manifest(clone, {"stage": "imitation", "status": "done",
                           "run": "/elsewhere/stages/imitation-0/attempt0"})
    assert run_summary(clone) == clone / "attempt0" / "summary.json"
    assert stitch([clone]) != [("imitation", [(7.0, 1.0)])]


def test_stages_that_score_different_val_episodes_are_refused_naming_the_field(tmp_path):
    clone = _clone(tmp_path / "clone", evaluation={**EVAL, "difficulties": ["easy", "medium"]})
    ppo = _ppo(tmp_path / "ppo")
    with pytest.raises(SystemExit, match=r"ppo: evaluation\.difficulties is .*the stages score "
                                         r"different val episodes"):
        stitch([clone, ppo])


def test_a_run_without_val_points_says_which_option_gives_them(tmp_path):
    clone = _run(tmp_path / "clone", {"imitation_curve": [{"round": 0, "frames": 10}]})
    with pytest.raises(SystemExit, match=r"summary\.json: no val points \(imitation\.val_episodes"):
        stitch([clone])
    with pytest.raises(SystemExit, match="no summary.json"):
        stitch([tmp_path / "missing"])
