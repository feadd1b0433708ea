import os
import subprocess
import sys


from memnav.envs.imagenav import ImageNavConfig
from memnav.envs.vector import make_vector_env, worker_configs

CFG = ImageNavConfig(scenes=("house_000003", "house_000008", "house_000011"),
                     episodes_per_scene=2, difficulties=("easy",))

SCRIPT = """
import sys
import numpy as np
from memnav.envs import gl
from memnav.envs.imagenav import ImageNavConfig
from memnav.envs.vector import make_vector_env
cfg = ImageNavConfig(scenes=("house_000003", "house_000008"), episodes_per_scene=2,
                     difficulties=("easy",))
venv = make_vector_env(2, cfg, context=sys.argv[1])
obs, info = venv.reset(seed=0)
assert obs["rgb"].shape == (2, 4, 128, 128, 3), obs["rgb"].shape
assert set(info["scene_id"]) == {"house_000003", "house_000008"}, info["scene_id"]
for _ in range(5):
    obs, r, term, trunc, info = venv.step(np.array([1, 2]))
assert obs["rgb"].std() > 5 and np.isfinite(r).all()
assert not gl._CONTEXT_PIDS, "the parent never created a GL context"
venv.close()
print("ok")
"""


def _run(context):
    out = subprocess.run([sys.executable, "-c", SCRIPT, context], capture_output=True,
                         text=True, timeout=300, cwd=os.path.dirname(__file__))
    assert out.returncode == 0 and out.stdout.strip().endswith("ok"), out.stderr[-3000:]


def test_vector_env_with_fork():
    _run("fork")


def test_vector_env_with_spawn():
    _run("spawn")


def test_workers_get_disjoint_streams():
    configs = worker_configs(CFG, 3)
    assert [c.scenes for c in configs] == [("house_000003",), ("house_000008",), ("house_000011",)]
    assert [c.worker_index for c in configs] == [0, 1, 2]
    shared = worker_configs(CFG, 4)  # fewer scenes than workers: shared scenes, own streams
    assert all(c.scenes == CFG.scenes for c in shared)
    assert len({c.worker_index for c in shared}) == 4


def test_crashed_worker_is_reported_not_hung():
    bad = ImageNavConfig(scenes=("no_such_scene", "house_000003"), episodes_per_scene=1)
    venv = make_vector_env(2, bad, context="spawn")
    try:
        venv.reset(seed=0)
    except Exception as e:  # gymnasium re-raises the worker's error in the parent
        assert "no_such_scene" in str(e) or "unknown scene id" in str(e)
    else:
        raise AssertionError("a worker with an unknown scene must fail loudly")
    finally:
        venv.close(terminate=True)
