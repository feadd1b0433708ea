"""Test set-up: a private material cache, and the GL backend chosen before mujoco loads
(``mujoco.Renderer``, used as a reference in render tests, fixes its backend at import)."""

import os
import tempfile

os.environ.setdefault("MEMNAV_CACHE", tempfile.mkdtemp(prefix="memnav-cache-"))

from memnav.envs import gl  # noqa: E402

gl.select_backend()

import pytest  # noqa: E402

from memnav.envs.builder import build_model  # noqa: E402
from memnav.envs.layout import generate_house  # noqa: E402


@pytest.fixture(scope="session")
def house3():
    return generate_house(3)


@pytest.fixture(scope="session")
def model3(house3):
    return build_model(house3)


@pytest.fixture(scope="session")
def bearing_ckpt(tmp_path_factory) -> str:
    """A goal-bearing network file (random weights) as ``scripts/probe_goal_bearing.py``
    saves one."""
    import torch

    from memnav.models.bearing import BearingNet, save_bearing_net

    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("bearing") / "bearing.pt"
    save_bearing_net(BearingNet("small", "batch", views=4), path, probe={"test": True})
    return str(path)


@pytest.fixture(scope="session")
def near_goal_ckpt(tmp_path_factory) -> str:
    """A near-goal detector file (random weights), as ``save_near_goal_net`` writes one."""
    import torch

    from memnav.models.near_goal import NearGoalNet, save_near_goal_net

    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("near_goal") / "near_goal.pt"
    save_near_goal_net(NearGoalNet("small", "batch", views=4), path)
    return str(path)


_PRINT = """
import contextlib, io, json, sys
from memnav.lit.cli import main
out = {}
for key, args in json.loads(sys.argv[1]).items():
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        try:
            main(["fit", *args, "--print_config"])
        except SystemExit as e:
            assert not e.code, (key, e.code)
    out[key] = buf.getvalue()
print(json.dumps(out))
"""


@pytest.fixture(scope="session")
def print_configs():
    """``print_configs({key: args})`` -> ``{key: printed config}``: ``memnav.lit fit ARGS
    --print_config`` for every key in one fresh process (the CLI's own parse, one import of
    torch and Lightning for all)."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    def run(runs: dict[str, list[str]]) -> dict[str, str]:
        proc = subprocess.run([sys.executable, "-c", _PRINT, json.dumps(runs)],
                              capture_output=True, text=True, timeout=300,
                              cwd=Path(__file__).parents[1])
        assert proc.returncode == 0, proc.stderr[-3000:]
        return json.loads(proc.stdout.splitlines()[-1])

    return run
