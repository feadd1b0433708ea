"""A checkpoint whose pickle carries code never runs it: every loader and checkpoint flag
refuses it with a line saying so, and the payload's marker file stays absent."""

import builtins
import os
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).parents[1]


class Payload:
    """Unpickling this calls ``open(marker, "w")``: the file appears if the pickle runs."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return builtins.open, (self.marker, "w")


@pytest.fixture
def evil(tmp_path):
    """(a checkpoint-shaped file with a payload in it, the payload's marker)."""
    marker = tmp_path / "PAYLOAD_RAN"
    path = tmp_path / "evil.ckpt"
    torch.save({"state_dict": {"net.w": torch.zeros(1), "agent.policy.w": torch.zeros(1),
                               "bearing.w": torch.zeros(1)},
                "args": {"extra": Payload(marker)},
                "hyper_parameters": {"backbone": "small"}}, path)
    # the payload is real: an unguarded load runs it
    torch.load(path, weights_only=False)
    assert marker.exists()
    marker.unlink()
    return path, marker


def _refused(err: BaseException, path: Path) -> None:
    text = str(err)
    assert str(path) in text and "refused" in text and "io.open" in text, text
    assert "\n" not in text and "weights_only" not in text


def test_every_loader_refuses_a_pickle_that_runs_code(evil):
    from memnav.lit.checkpoint_io import AtomicCheckpointIO
    from memnav.lit.ppo import init_policy_weights
    from memnav.models.agent import AgentConfig, MemoryAgent
    from memnav.models.bearing import load_bearing_net
    from memnav.models.checkpoints import STAGE1, read_checkpoint, safe_load
    from memnav.models.near_goal import load_near_goal_net
    from memnav.models.reachability import load_reachability_net

    path, marker = evil
    loaders = {
        "safe_load": lambda: safe_load(path),
        "read_checkpoint": lambda: read_checkpoint(path, STAGE1),
        "load_reachability_net": lambda: load_reachability_net(path),
        "load_bearing_net": lambda: load_bearing_net(path),
        "load_near_goal_net": lambda: load_near_goal_net(path),
        "MemoryAgent.from_checkpoint": lambda: MemoryAgent.from_checkpoint(path),
        "init_policy_weights": lambda: init_policy_weights(str(path), AgentConfig()),
        "AtomicCheckpointIO.load_checkpoint": lambda: AtomicCheckpointIO().load_checkpoint(path),
    }
    for name, load in loaders.items():
        with pytest.raises(ValueError) as e:
            load()
        _refused(e.value, path)
        assert not marker.exists(), f"{name} ran the payload"


FLAGS = [
    ["--config", "configs/ppo/cpu.yaml", "--model.model.bearing_checkpoint"],
    ["--config", "configs/ppo/cpu.yaml", "--model.model.near_goal_checkpoint"],
    ["--config", "configs/ppo/cpu.yaml", "--model.model.reachability_checkpoint"],
    ["--config", "configs/ppo/cpu.yaml", "--model.init_checkpoint"],
    ["--config", "configs/ppo/cpu.yaml", "--ckpt_path"],
    ["--config", "configs/il/cpu.yaml", "--model.model.reachability_checkpoint"],
    ["--config", "configs/bearing/cpu.yaml", "--model.bearing.stage1_checkpoint"],
]


@pytest.mark.parametrize("flags", FLAGS, ids=[f[-1] + ":" + f[1].split("/")[1] for f in FLAGS])
def test_every_checkpoint_flag_refuses_it_in_one_line(flags, evil, tmp_path, monkeypatch,
                                                      capsys):
    from memnav.cli_errors import ErrorExit
    from memnav.lit.cli import main

    path, marker = evil
    monkeypatch.chdir(ROOT)
    with pytest.raises(ErrorExit) as e:
        main(["fit", *flags, str(path), "--trainer.logger.init_args.save_dir", str(tmp_path)])
    _refused(e.value, path)
    assert not marker.exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("error: ") and "refused" in err[-1]


def test_eval_stop_rule_and_policy_refuse_it(evil, tmp_path, monkeypatch):
    """``memnav.eval``'s checkpoint options (the policy agent, the stop-rule tool)."""
    import json

    from memnav.cli_errors import ErrorExit
    from memnav.eval.__main__ import main

    path, marker = evil
    episodes = tmp_path / "episodes.json"
    episodes.write_text(json.dumps({"split": "val", "method": "x", "episodes": []}))
    for argv in (["stop-rule", "--episodes", str(episodes), "--bearing-checkpoint", str(path),
                  "--threshold", "1.0"],
                 ["stop-rule", "--episodes", str(episodes), "--detector-checkpoint", str(path),
                  "--threshold", "0.5"],
                 ["video", "--ckpt", str(path), "--out", str(tmp_path / "v.mp4")]):
        with pytest.raises(ErrorExit) as e:
            main(argv)
        assert "refused" in str(e.value) and str(path) in str(e.value), (argv, str(e.value))
        assert not marker.exists(), argv


def test_a_checkpoint_of_weights_and_plain_types_still_loads(tmp_path):
    from memnav.models.checkpoints import safe_load

    path = tmp_path / "ok.ckpt"
    torch.save({"state_dict": {"w": torch.ones(2)}, "args": {"hidden": 8, "names": ["a"]},
                "nested": (1, 2.5, None, "s")}, path)
    got = safe_load(path)
    assert torch.equal(got["state_dict"]["w"], torch.ones(2)) and got["args"]["hidden"] == 8
    assert os.path.exists(path)
