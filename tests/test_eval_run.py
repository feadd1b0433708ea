"""``python -m memnav.eval run``: one agent on a protocol's episodes, in one process or in
several over whole houses, with the file's provenance."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from memnav.eval.protocol import Protocol
from memnav.eval.run import parse_agent, run

ROOT = Path(__file__).parents[1]
TINY = Protocol("tiny", "test", scenes=2, episodes_per_scene=3, difficulties=("easy",),
                max_steps=15, seed=0)


def _episodes(path: Path) -> list[dict]:
    return json.loads(path.read_text())["episodes"]


def test_workers_score_the_same_episodes_as_one_process(tmp_path):
    one = run("forward", TINY, tmp_path / "one")
    two = run("forward", TINY, tmp_path / "two", workers=2)
    a, b = _episodes(one), _episodes(two)
    assert len(a) == TINY.episodes and len({e["scene_id"] for e in a}) == 2
    drop = ("seconds",)  # wall time differs
    assert [{k: v for k, v in e.items() if k not in drop} for e in a] == \
        [{k: v for k, v in e.items() if k not in drop} for e in b]
    head = json.loads(two.read_text())
    assert head["method"] == "forward" and head["split"] == "test"
    prov = head["provenance"]
    assert prov["agent"] == "forward" and prov["protocol"] == "tiny" and prov["workers"] == 2
    assert prov["protocol_fields"]["max_steps"] == 15 and "commit" in prov
    summary = json.loads((tmp_path / "two" / "summary.json").read_text())
    assert summary["episodes"] == TINY.episodes
    assert summary["results"]["overall"]["success"]["mean"] == pytest.approx(
        sum(e["success"] for e in b) / len(b))


def test_the_blind_agent_is_the_best_walker_and_scores_its_row_again(tmp_path):
    from memnav.envs.render import CameraConfig
    from memnav.eval.blind import blind_references
    from memnav.eval.run import env_config

    rows = blind_references(env_config(TINY, CameraConfig(height=32, width=32), render=False),
                            TINY.episodes)
    head = json.loads(run("blind", TINY, tmp_path).read_text())
    assert head["method"] == f"best blind walker ({rows[0]['walker']})"
    eps = head["episodes"]
    assert sum(e["success"] for e in eps) / len(eps) == pytest.approx(rows[0]["success"])


@pytest.mark.parametrize("text,message", [
    ("policy", "a policy is named policy:CHECKPOINT"),
    ("policy:/no/such.ckpt", "no such checkpoint file /no/such.ckpt"),
    ("walker", "expected one of policy:CKPT, sptm"),
    ("forward:3", "expected one of"),
])
def test_a_bad_agent_is_named(text, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(")):
        parse_agent(text)


def test_the_cli_names_a_bad_protocol_and_a_bad_agent(tmp_path):
    def cli(*args):
        return subprocess.run([sys.executable, "-m", "memnav.eval", "run", *args, "--out",
                               str(tmp_path / "o")], capture_output=True, text=True, cwd=ROOT,
                              timeout=120)

    r = cli("--agent", "forward", "--protocol", "nope")
    assert r.returncode == 2 and "protocol nope: no such protocol" in r.stderr
    r = cli("--agent", "sptm", "--protocol", "heldout48")
    assert r.returncode == 2 and "--agent sptm needs --reachability-checkpoint" in r.stderr
    assert not (tmp_path / "o" / "episodes.json").exists()


def test_a_protocol_without_sliding_scores_the_same_episodes_with_blocked_moves(tmp_path):
    """``allow_sliding: false`` (``configs/eval/test400_nosliding.yaml``): the same
    episodes, moves into obstacles stay put; a protocol with sliding keeps the key it had
    before the option existed, so results and recipe stages filed under it still match."""
    from dataclasses import replace

    from memnav.eval.protocol import load_protocol
    from memnav.lit.options import EvalConfig

    with_, without = load_protocol("test400"), load_protocol("test400_nosliding")
    assert "allow_sliding" not in with_.key()
    assert without.key() == {**with_.key(), "allow_sliding": False}
    assert without.eval_flags() == with_.eval_flags() + ["--no-sliding"]
    assert without.lit_overrides()[-2:] == ["--model.evaluation.allow_sliding", "false"]
    assert EvalConfig(protocol="test400_nosliding").allow_sliding is False
    stiff = replace(TINY, name="tiny_stiff", allow_sliding=False)
    a = _episodes(run("forward", TINY, tmp_path / "slide"))
    b = _episodes(run("forward", stiff, tmp_path / "stiff"))
    assert [e["episode_id"] for e in a] == [e["episode_id"] for e in b]
    # walking straight on: with sliding it drifts along what it hits, without it stops dead
    assert sum(e["collisions"] for e in b) > 0
    assert sum(e["path_length"] for e in b) < sum(e["path_length"] for e in a)
