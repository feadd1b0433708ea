import math
import multiprocessing as mp
import os

import mujoco
import numpy as np
import pytest

from memnav.envs import gl
from memnav.envs.builder import build_model, make_data
from memnav.envs.layout import generate_house
from memnav.envs.render import CameraConfig, PanoramaRenderer


@pytest.fixture(scope="module")
def renderer(model3):
    r = PanoramaRenderer(model3)
    yield r
    r.close()


def _pose(spec):
    x, y = spec.rooms[0].centre
    return x + 0.1, y - 0.2, 0.7


def test_shape_dtype_and_content(renderer, house3):
    pano = renderer.render(*_pose(house3))
    assert pano.shape == (4, 128, 128, 3) and pano.dtype == np.uint8
    assert pano.std() > 10 and 20 < pano.mean() < 235, "a lit, textured room, not a blank frame"
    assert renderer.gl_renderer and renderer.backend in gl.BACKENDS


def test_one_pass_equals_separate_views(renderer, house3):
    for pose in [_pose(house3), (house3.rooms[-1].centre + (2.0,))]:
        one = renderer.render(*pose).astype(int)
        sep = renderer.render_per_view(*pose).astype(int)
        assert np.abs(one - sep).max() <= 2


def test_renders_right_after_another_context_was_made_current(house3):
    """Skipping a redundant make_current must notice a context someone else made current
    (a raw GL context left current, a mujoco.Renderer's, a second PanoramaRenderer's): the
    pictures stay right."""
    a, b = (PanoramaRenderer(build_model(house3), CameraConfig(height=32, width=32))
            for _ in range(2))
    pose = _pose(house3)
    first = a.render(*pose)
    raw = mujoco.GLContext(16, 16)
    raw.make_current()  # and left current
    assert np.array_equal(a.render(*pose), first)
    raw.make_current()
    other = mujoco.Renderer(build_model(house3), 16, 16)
    other.render()
    assert np.array_equal(a.render(*pose), first)
    far = house3.rooms[-1].centre + (2.0,)
    b_far = b.render(*far)
    assert np.array_equal(a.render(*pose), first) and not np.array_equal(b_far, first)
    assert np.array_equal(b.render(*far), b_far)
    for r in (a, b, other):
        r.close()
    raw.free()


def test_matches_a_plain_mujoco_renderer(house3):
    """Our camera maths agrees with MuJoCo's own free camera at fovy = 360 / v."""
    model = build_model(house3)
    ours = PanoramaRenderer(model)
    x, y, yaw = _pose(house3)
    pano = ours.render(x, y, yaw)
    ours.close()
    ref_model = build_model(house3)
    ref_model.vis.global_.fovy = 90.0
    ref_model.vis.quality.offsamples = 0
    data = make_data(ref_model)
    with mujoco.Renderer(ref_model, 128, 128) as ref:
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.distance, cam.elevation = 1.0, 0.0
        for i in range(4):
            a = yaw - i * math.pi / 2
            cam.lookat[:] = (x + math.cos(a), y + math.sin(a), 1.25)
            cam.azimuth = math.degrees(a)
            ref.update_scene(data, cam)
            ref.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
            img = ref.render().astype(int)
            diff = np.abs(img - pano[i].astype(int))
            assert np.percentile(diff, 99) <= 2 and diff.mean() < 0.5, i


def test_views_tile_the_circle(renderer, house3):
    x, y, yaw = _pose(house3)
    a = renderer.render(x, y, yaw).astype(int)
    b = renderer.render(x, y, yaw - math.pi / 2).astype(int)
    assert np.abs(a[1:] - b[:-1]).max() <= 2  # turning right by one view shifts the strip
    assert np.abs(a - b).mean() > 5


def test_same_seed_same_bytes_and_different_seeds_differ(house3):
    pose = _pose(house3)
    imgs = []
    for seed in (3, 3, 8):
        spec = generate_house(seed)
        with PanoramaRenderer(build_model(spec)) as r:
            imgs.append(r.render(*(pose if seed == 3 else _pose(spec))))
    assert imgs[0].tobytes() == imgs[1].tobytes()
    assert np.abs(imgs[0].astype(int) - imgs[2].astype(int)).mean() > 5


def test_set_model_switches_house(house3):
    other = generate_house(8)
    r = PanoramaRenderer(build_model(house3))
    r.render(*_pose(house3))
    r.set_model(build_model(other))
    switched = r.render(*_pose(other))
    r.close()
    with PanoramaRenderer(build_model(other)) as fresh:
        assert np.abs(fresh.render(*_pose(other)).astype(int) - switched.astype(int)).max() <= 2


def test_light_culling_keeps_nearest(house3):
    spec = generate_house(5)  # nine rooms: more lights than OpenGL draws
    assert len(spec.lights) > 8
    with PanoramaRenderer(build_model(spec), CameraConfig(max_lights=4)) as r:
        x, y = spec.rooms[0].centre
        r.render(x, y, 0.0)
        assert r.scene.nlight == 4
        drawn = sorted(tuple(float(v) for v in r.scene.lights[i].pos[:2]) for i in range(1, 4))
        dist = sorted(spec.lights, key=lambda l: math.hypot(l.pos[0] - x, l.pos[1] - y))
        nearest = sorted(tuple(l.pos[:2]) for l in dist[:3])
        assert np.allclose(drawn, nearest, atol=1e-4)


def test_config_options(house3):
    cfg = CameraConfig(views=6, height=48, width=64, camera_height=0.9, shadows=True)
    with PanoramaRenderer(build_model(house3), cfg) as r:
        pano = r.render(*_pose(house3))
        assert pano.shape == (6, 48, 64, 3)
        assert r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW]
        assert np.abs(pano.astype(int) - r.render_per_view(*_pose(house3))).max() <= 2
    with pytest.raises(ValueError, match="CameraConfig.views"):
        CameraConfig(views=0)


def _child(model, pose, queue):
    try:
        r = PanoramaRenderer(model)
        queue.put(r.render(*pose).tobytes())
        r.close()
    except Exception as e:  # reported to the parent, never a silent hang
        queue.put(f"{type(e).__name__}: {e}")


def test_spawned_worker_renders_the_same(renderer, house3, model3):
    pose = _pose(house3)
    parent = renderer.render(*pose)
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_child, args=(model3, pose, q))
    p.start()
    child = q.get(timeout=120)
    p.join(timeout=60)
    assert isinstance(child, bytes), child
    assert np.abs(np.frombuffer(child, np.uint8).astype(int) - parent.ravel()).max() <= 2


FORK_SCRIPT = """
import multiprocessing as mp, sys
import numpy as np
from memnav.envs.builder import build_model
from memnav.envs.layout import generate_house
from memnav.envs.render import PanoramaRenderer
sys.path.insert(0, {tests!r})
from test_render import _child, _pose
spec = generate_house(3)
model = build_model(spec)
r = PanoramaRenderer(model)  # built in the parent, but no GL context yet
q = mp.get_context("fork").Queue()
procs = [mp.get_context("fork").Process(target=_child, args=(model, _pose(spec), q))
         for _ in range(2)]
[p.start() for p in procs]
out = [q.get(timeout=120) for _ in procs]
[p.join(timeout=60) for p in procs]
assert all(isinstance(o, bytes) for o in out), out
mine = r.render(*_pose(spec))  # the parent renders after forking
assert all(np.abs(np.frombuffer(o, np.uint8).astype(int) - mine.ravel()).max() <= 2 for o in out)
# a child forked now inherits a context: it must report, not hang
p = mp.get_context("fork").Process(target=_child, args=(model, _pose(spec), q))
p.start()
msg = q.get(timeout=60)
p.join(timeout=60)
assert isinstance(msg, str) and "forked from process" in msg, msg
print("ok")
"""


def test_fork_before_context_works_and_after_is_reported():
    import subprocess
    import sys

    tests = os.path.dirname(__file__)
    out = subprocess.run([sys.executable, "-c", FORK_SCRIPT.format(tests=tests)],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.strip().endswith("ok"), out.stderr[-2000:]


def test_close_is_idempotent_and_reopens(model3, house3):
    r = PanoramaRenderer(model3)
    first = r.render(*_pose(house3))
    r.close()
    r.close()
    assert np.array_equal(r.render(*_pose(house3)), first)
    r.close()


def test_backend_errors_are_clear(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "vulkan")
    with pytest.raises(ValueError, match="MUJOCO_GL='vulkan'"):
        gl.select_backend()
    monkeypatch.delenv("MUJOCO_GL")
    monkeypatch.setattr(gl, "_probe", lambda backend, timeout=60.0: None)
    with pytest.raises(RuntimeError, match="libosmesa6"):
        gl.select_backend()
    assert os.environ.get("MUJOCO_GL") is None


def test_overhead_shows_the_whole_house(renderer, house3):
    img = renderer.render_overhead(pixels_per_metre=20)
    (x0, x1), (y0, y1) = renderer.bounds()
    assert abs((x1 - x0) - (house3.footprint[0] + house3.wall_thickness)) < 0.05
    assert img.shape[1] == math.ceil((x1 - x0) * 20) and img.std() > 10
    pano = renderer.render(*_pose(house3))  # panoramas are unaffected afterwards
    assert np.abs(pano.astype(int) - renderer.render_per_view(*_pose(house3))).max() <= 2
