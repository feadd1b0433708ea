"""bench profile: samples sorted into components by rule, and the command end to end."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from memnav.bench.profile import COMPONENTS, breakdown, classify

ROOT = Path(__file__).parents[1]


def test_each_stack_goes_to_the_first_rule_it_matches():
    fwd = "training_step (memnav/lit/ppo.py:1);forward (memnav/models/policy.py:9)"
    assert classify(fwd) == "policy forward"
    # a memory look-up calls the stage-1 network: it counts as the memory's
    assert classify("step (memnav/models/memory.py:3);compare (memnav/models/reachability.py:5)"
                    ) == "memory look-ups"
    assert classify(fwd + ";backward (torch/_tensor.py:1)") == "backward/optimiser"
    assert classify("render (memnav/envs/render.py:2)") == "rendering"
    assert classify("step (memnav/envs/imagenav.py:2);move (memnav/envs/motion.py:4)") == \
        "env logic"
    assert classify("<module> (x.py:1);_find_and_load (<frozen importlib._bootstrap>:1);"
                    "<module> (memnav/envs/render.py:1)") == "start-up"
    # the trainer blocked on its workers waits; reading their observations is a copy
    assert classify("step_wait (async_vector_env.py:3);recv (connection.py:7)") == "waiting"
    assert classify("step_wait (async_vector_env.py:3);read_from_shared_memory "
                    "(gymnasium/vector/utils/shared_memory.py:9)") == "inter-process copies"
    assert classify("main (x.py:1);wait (threading.py:3)") == "waiting"
    assert classify("main (x.py:1)") == "other"


def test_breakdown_shares_count_samples():
    raw = ("a (memnav/envs/render.py:1) 30\n"
           "b (memnav/models/policy.py:2) 10\n"
           "c (threading.py:3);wait (threading.py:4) 60\n")
    out = breakdown(raw)
    assert out["samples"] == 100 and set(out["share"]) == set(COMPONENTS)
    assert out["share"]["rendering"] == 0.3 and out["share"]["waiting"] == 0.6
    assert out["busy_share"]["rendering"] == pytest.approx(0.75)
    assert "waiting" not in out["busy_share"]
    assert sum(out["share"].values()) == pytest.approx(1.0)


@pytest.mark.skipif(shutil.which("py-spy") is None and
                    not Path(sys.executable).with_name("py-spy").exists(),
                    reason="py-spy is not installed (pip install -e '.[bench]')")
def test_profile_expert_writes_its_json(tmp_path):
    out = tmp_path / "profile.json"
    proc = subprocess.run([sys.executable, "-m", "memnav.bench", "profile", "expert",
                           "--episodes", "2", "--scenes", "1", "--json", str(out)],
                          capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads(out.read_text())
    assert result["samples"] > 0 and result["workload"]["what"] == "expert"
    assert result["share"]["rendering"] > 0 and result["share"]["env logic"] > 0
