"""Render benchmark: our one-pass panoramas against a bare ``mujoco.Renderer`` floor.

The floor renders the same house with a plain ``mujoco.Renderer`` loop: ``v`` separate
``H x W`` renders (scene update + render + read) per panorama. Rounds alternate between
ours and the floor so both see the same machine load; rates are medians over rounds.
Also measured: new-house latency (generate + compile + first render), peak RSS, and
aggregate throughput of N worker processes.
"""

from __future__ import annotations

import datetime as _dt
import math
import multiprocessing as mp
import os
import platform
import resource
import statistics
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from memnav.bench.peer import MiniworldPeer
from memnav.bench.report import report
from memnav.envs import materials as M
from memnav.envs.builder import build_model, make_data
from memnav.envs.layout import generate_house
from memnav.envs.preview import free_points
from memnav.envs.render import CameraConfig, PanoramaRenderer


def _poses(seed: int, n: int = 64) -> list[tuple[float, float, float]]:
    return free_points(generate_house(seed), n, np.random.default_rng(0))


def island_poses(grid, rng: np.random.Generator, n: int = 64) -> list[tuple[float, float, float]]:
    """``n`` random poses (x, y, yaw) on a grid's navigable island."""
    cells = np.argwhere(grid.island)
    return [(*grid.to_world(*map(int, cells[k])), float(rng.uniform(-3, 3)))
            for k in rng.integers(len(cells), size=n)]


def _timed(fn, poses, seconds: float) -> float:
    """Calls ``fn(pose)`` over cycling poses for ``seconds``; returns calls per second."""
    n, t0 = 0, time.perf_counter()
    while True:
        fn(poses[n % len(poses)])
        n += 1
        dt = time.perf_counter() - t0
        if dt >= seconds:
            return n / dt


class FloorRenderer:
    """The bare-MuJoCo floor: one mujoco.Renderer, ``views`` separate renders per panorama."""

    def __init__(self, model: mujoco.MjModel, cam: CameraConfig):
        self.cam = cam
        model.vis.global_.fovy = math.degrees(cam.hfov) * cam.height / cam.width
        model.vis.quality.offsamples = cam.msaa  # same buffer as ours: a fair floor
        self.data = make_data(model)
        self.renderer = mujoco.Renderer(model, cam.height, cam.width)
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.distance = 1.0
        self.camera.elevation = 0.0

    def render(self, pose) -> np.ndarray:
        x, y, yaw = pose
        views = []
        for i in range(self.cam.views):
            a = yaw - i * self.cam.hfov
            self.camera.lookat[:] = (x + math.cos(a), y + math.sin(a), self.cam.camera_height)
            self.camera.azimuth = math.degrees(a)
            self.renderer.update_scene(self.data, self.camera)
            self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.cam.shadows
            views.append(self.renderer.render())
        return np.stack(views)

    def close(self) -> None:
        self.renderer.close()


def new_house_latency(renderer: PanoramaRenderer, seeds: list[int]) -> dict[str, float]:
    """Median seconds to generate, compile and first-render a house with a warm context."""
    gen, comp, first = [], [], []
    for seed in seeds:
        t0 = time.perf_counter()
        spec = generate_house(seed)
        t1 = time.perf_counter()
        model = build_model(spec)
        t2 = time.perf_counter()
        renderer.set_model(model)
        x, y = spec.rooms[0].centre
        renderer.render(x, y, 0.0)
        t3 = time.perf_counter()
        gen.append(t1 - t0)
        comp.append(t2 - t1)
        first.append(t3 - t2)
    total = [a + b + c for a, b, c in zip(gen, comp, first)]
    # and once with an empty material cache: every texture generated from scratch
    saved = os.environ.get("MEMNAV_CACHE")
    with tempfile.TemporaryDirectory() as empty:
        os.environ["MEMNAV_CACHE"] = empty
        M.texture.cache_clear()
        t0 = time.perf_counter()
        spec = generate_house(seeds[-1] + 1)
        renderer.set_model(build_model(spec))
        renderer.render(*spec.rooms[0].centre, 0.0)
        cold = time.perf_counter() - t0
    M.texture.cache_clear()
    if saved is None:
        os.environ.pop("MEMNAV_CACHE")
    else:
        os.environ["MEMNAV_CACHE"] = saved
    return {"new_house_cold_cache_s": cold, "generate_s": statistics.median(gen),
            "compile_s": statistics.median(comp),
            "first_render_s": statistics.median(first), "new_house_s": statistics.median(total),
            "new_house_max_s": max(total)}


def peak_rss_mb() -> float:
    """This process's peak resident memory (VmHWM; ru_maxrss survives exec on Linux)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _worker(seed: int, cam: CameraConfig, seconds: float, start, queue) -> None:
    spec = generate_house(seed)
    poses = _poses(seed)
    with PanoramaRenderer(build_model(spec), cam, spec=spec) as r:
        r.render(*poses[0])
        start.wait()
        rate = _timed(lambda p: r.render(*p), poses, seconds)
        queue.put((rate, peak_rss_mb()))


def multi_process(seed: int, cam: CameraConfig, workers: int, seconds: float
                  ) -> tuple[float, float]:
    """Aggregate panoramas/s of ``workers`` spawned processes rendering concurrently, and
    the largest peak RSS (MB) of one of them."""
    ctx = mp.get_context("spawn")
    start, queue = ctx.Barrier(workers + 1), ctx.Queue()
    procs = [ctx.Process(target=_worker, args=(seed + k, cam, seconds, start, queue))
             for k in range(workers)]
    for p in procs:
        p.start()
    start.wait(timeout=300)
    results = [queue.get(timeout=300) for _ in procs]
    for p in procs:
        p.join(timeout=60)
    return float(sum(r for r, _ in results)), float(max(m for _, m in results))


def run(args) -> dict:
    cam = CameraConfig(views=args.views, height=args.size, width=args.size)
    spec = generate_house(args.seed)
    poses = _poses(args.seed)
    t0 = time.perf_counter()
    ours = PanoramaRenderer(build_model(spec), cam, spec=spec)
    ours.render(*poses[0])
    cold = time.perf_counter() - t0
    large_spec = generate_house(args.large_seed)
    large = PanoramaRenderer(build_model(large_spec), cam, spec=large_spec)
    large_poses = _poses(args.large_seed)
    large.render(*large_poses[0])
    floor = FloorRenderer(build_model(spec), cam)
    floor.render(poses[0])
    peer = MiniworldPeer(cam.width, cam.height) if args.peer == "miniworld" else None
    ours_rates, floor_rates, large_rates, peer_rates = [], [], [], []
    try:
        for _ in range(args.rounds):
            ours_rates.append(_timed(lambda p: ours.render(*p), poses, args.seconds))
            floor_rates.append(_timed(floor.render, poses, args.seconds))
            large_rates.append(_timed(lambda p: large.render(*p), large_poses, args.seconds))
            if peer is not None:
                peer_rates.append(peer.rate(args.seconds))
    finally:
        if peer is not None:
            peer.close()
    floor.close()
    large.close()
    latency = new_house_latency(ours, [args.seed + 100 + k for k in range(5)])
    result = {
        "date": _dt.date.today().isoformat(),
        "machine": f"{platform.node()} {platform.machine()} {os.cpu_count()} CPUs",
        "gl_backend": ours.backend,
        "gl_renderer": ours.gl_renderer,
        "mujoco": mujoco.__version__,
        "house_seed": args.seed,
        "views": cam.views, "height": cam.height, "width": cam.width,
        "panoramas_per_s": statistics.median(ours_rates),
        "floor_panoramas_per_s": statistics.median(floor_rates),
        "frames_per_s": statistics.median(ours_rates) * cam.views,
        "large_house_seed": args.large_seed, "large_house_rooms": len(large_spec.rooms),
        "house_rooms": len(spec.rooms),
        "large_house_panoramas_per_s": statistics.median(large_rates),
        "large_house_ratio": statistics.median(large_rates) / statistics.median(ours_rates),
        "cold_start_s": cold,
        **latency,
    }
    result["ratio"] = result["panoramas_per_s"] / result["floor_panoramas_per_s"]
    if peer_rates:  # frames: ours are views x panoramas, the peer's one image per step
        result.update(peer="miniworld FourRooms", peer_frames_per_s=statistics.median(peer_rates))
        result["peer_ratio"] = result["frames_per_s"] / result["peer_frames_per_s"]
    ours.close()
    result["bench_process_rss_mb"] = peak_rss_mb()
    workers = {n: multi_process(args.seed, cam, n, args.seconds * 2)
               for n in sorted(set(args.workers) | {1})}
    result["workers"] = {str(n): rate for n, (rate, _) in workers.items()}
    result["rss_mb"] = workers[1][1]  # one renderer process, from a fresh interpreter
    report(_rows(result), result, args.json)
    return result


def _rows(r: dict) -> list[tuple[str, str]]:
    return [
        ("GL renderer", f"{r['gl_backend']}: {r['gl_renderer']}"),
        ("panoramas/s (ours, one pass)", f"{r['panoramas_per_s']:.1f}"),
        ("panoramas/s (floor, mujoco.Renderer x v)", f"{r['floor_panoramas_per_s']:.1f}"),
        ("ratio (target >= 1.0)", f"{r['ratio']:.2f}"),
        (f"panoramas/s, {r['large_house_rooms']}-room house (seed {r['large_house_seed']})",
         f"{r['large_house_panoramas_per_s']:.1f}"),
        (f"large-house ratio vs {r['house_rooms']} rooms (target >= 0.8)",
         f"{r['large_house_ratio']:.2f}"),
        (f"frames/s ({r['height']}x{r['width']})", f"{r['frames_per_s']:.0f}"),
        ("new house: generate + compile + render", f"{r['new_house_s'] * 1000:.0f} ms "
         f"(gen {r['generate_s'] * 1000:.0f}, compile {r['compile_s'] * 1000:.0f}, "
         f"render {r['first_render_s'] * 1000:.0f}; max {r['new_house_max_s'] * 1000:.0f})"),
        ("new house with an empty material cache", f"{r['new_house_cold_cache_s'] * 1000:.0f} ms"),
        ("cold start (context + first panorama)", f"{r['cold_start_s']:.2f} s"),
        ("peak RSS of one renderer process", f"{r['rss_mb']:.0f} MB"),
    ] + [(f"{n} worker process(es), total panoramas/s", f"{v:.1f}")
         for n, v in r["workers"].items()] + ([
        (f"peer: {r['peer']} frames/s ({r['height']}x{r['width']})",
         f"{r['peer_frames_per_s']:.0f}"),
        ("peer ratio, our frames/s / the peer's (target >= 1.0)", f"{r['peer_ratio']:.2f}"),
    ] if "peer_ratio" in r else [])
