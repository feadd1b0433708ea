"""Preview a house: ``python -m memnav.envs.preview --seed 3 --out DIR``.

Writes ``DIR/house.json`` (the HouseSpec), ``DIR/overhead.png`` (the whole house from above,
ceiling removed), ``DIR/panoramas.png`` (panorama strips from random free points, one row
each) and ``DIR/materials.png`` (swatches of the materials the house uses). ``--scene`` takes
any scene id (HouseSpec JSON, MJCF, mesh, manifest) or source (a directory,
``procedural:A-B``, ...: one sub-folder per scene); scenes without a HouseSpec get
``overhead.png`` (cut above door height, walls shaded from the grid), ``panoramas.png`` from
random navigable points and ``map.png`` (the navigation grid).

Nothing is written until the scene has built and rendered: the files go to a temporary
folder beside ``--out``, moved there at the end (none left behind on failure). An existing
``--out`` directory is written into: the preview's own files are replaced (those of another
kind of preview removed, so the folder never mixes two scenes); other files stay. A bad
input ends in one ``error:`` line (``MEMNAV_DEBUG=1`` or ``--debug``: the traceback).
"""

from __future__ import annotations

import argparse
import logging
import math
import time
from pathlib import Path

import cv2
import numpy as np

from memnav.atomic import staged_directory
from memnav.cli_errors import one_line_errors
from memnav.envs import gl
from memnav.envs import materials as M
from memnav.envs.assets.sources import resolve_scenes
from memnav.envs.builder import build_model
from memnav.envs.house import HouseSpec
from memnav.envs.render import CameraConfig, PanoramaRenderer
from memnav.envs.scene import Scene
from memnav.envs.scene_ids import is_procedural, load_scene, procedural_scene_id
from memnav.envs.topdown import draw_map

PREVIEW_FILES = ("house.json", "overhead.png", "panoramas.png", "materials.png", "map.png")
"""Every file a preview may write (one scene's preview replaces them as a set)."""
CUT_HEIGHT = 2.0
"""Overhead views of scenes without a ceiling group are cut this high above the floor (m)."""


def free_points(spec: HouseSpec, n: int, rng: np.random.Generator, clearance: float = 0.35
                ) -> list[tuple[float, float, float]]:
    """Random (x, y, yaw) inside rooms, ``clearance`` metres from walls and furniture."""
    pts = []
    for _ in range(200 * n):
        if len(pts) == n:
            break
        room = spec.rooms[int(rng.integers(len(spec.rooms)))]
        x = rng.uniform(room.x0 + clearance, room.x1 - clearance)
        y = rng.uniform(room.y0 + clearance, room.y1 - clearance)
        blocked = False
        for f in spec.furniture:
            r = 0.5 * math.hypot(f.size[0], f.size[1]) + clearance
            if f.kind != "rug" and math.hypot(x - f.x, y - f.y) < r:
                blocked = True
                break
        if not blocked:
            pts.append((float(x), float(y), float(rng.uniform(-math.pi, math.pi))))
    return pts


def label(img: np.ndarray, text: str) -> np.ndarray:
    out = img.copy()
    cv2.putText(out, text, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1,
                cv2.LINE_AA)
    return out


def write_preview(spec: HouseSpec, out: Path, n_panoramas: int = 4, seed: int = 0,
                  camera: CameraConfig | None = None) -> dict[str, Path]:
    """Renders the preview images of ``spec`` into ``out`` (staged: written only once the
    house has built and rendered); returns the paths written."""
    out = Path(out)
    names = {"house": "house.json", "overhead": "overhead.png", "panoramas": "panoramas.png",
             "materials": "materials.png"}
    model = build_model(spec)
    with PanoramaRenderer(model, camera) as renderer:
        overhead = renderer.render_overhead(pixels_per_metre=48)
        rng = np.random.default_rng(seed)
        (x0, x1), (y0, y1) = renderer.bounds()
        rows = []
        for k, (x, y, yaw) in enumerate(free_points(spec, n_panoramas, rng)):
            pano = renderer.render(x, y, yaw)
            rows.append(label(np.concatenate(list(pano), axis=1),
                              f"#{k} x={x:.1f} y={y:.1f} yaw={math.degrees(yaw):.0f}"))
            # mark where each strip was taken, with an arrow along view 0
            u = int((x - x0) / (x1 - x0) * overhead.shape[1])
            v = int((y1 - y) / (y1 - y0) * overhead.shape[0])
            tip = (int(u + 18 * math.cos(yaw)), int(v - 18 * math.sin(yaw)))
            cv2.arrowedLine(overhead, (u, v), tip, (255, 40, 40), 2, cv2.LINE_AA, tipLength=0.4)
            cv2.putText(overhead, str(k), (u + 4, v + 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                        (255, 40, 40), 1, cv2.LINE_AA)
        gl_name = renderer.gl_renderer
    sheet = M.contact_sheet(spec.materials_used(), cols=8)
    with staged_directory(out, PREVIEW_FILES) as tmp:
        spec.to_json(tmp / names["house"], base=out)
        _imwrite(tmp / names["overhead"], overhead)
        if rows:
            _imwrite(tmp / names["panoramas"], np.concatenate(rows, axis=0))
        else:
            del names["panoramas"]
        _imwrite(tmp / names["materials"], sheet)
    logging.getLogger("memnav.preview").info("rendered with %s", gl_name)
    return {key: out / name for key, name in names.items()}


def _imwrite(path: Path, rgb: np.ndarray) -> None:
    if not cv2.imwrite(str(path), rgb[..., ::-1]):
        raise OSError(f"{path}: OpenCV could not write the image")


def shade_obstacles(img: np.ndarray, bounds, grid, alpha: float = 0.6) -> None:
    """Darkens, in place, the pixels of an overhead image (spanning ``bounds``) whose grid
    cell is occupied: cut walls show as solid bands, not as the floor under them."""
    (x0, x1), (y0, y1) = bounds
    h, w = img.shape[:2]
    x = x0 + (np.arange(w) + 0.5) * (x1 - x0) / w
    y = y1 - (np.arange(h) + 0.5) * (y1 - y0) / h
    j = np.floor((x - grid.origin[0]) / grid.res).astype(int)
    i = np.floor((y - grid.origin[1]) / grid.res).astype(int)
    rows, cols = grid.occupied.shape
    occ = grid.occupied[np.clip(i, 0, rows - 1)[:, None], np.clip(j, 0, cols - 1)[None, :]] > 0
    occ &= ((i >= 0) & (i < rows))[:, None] & ((j >= 0) & (j < cols))[None, :]
    img[occ] = (img[occ] * (1 - alpha) + 40 * alpha).astype(np.uint8)


def write_scene_preview(scene_id: str, out: Path, n_panoramas: int = 4, seed: int = 0,
                        camera: CameraConfig | None = None) -> dict[str, Path]:
    """Preview of any scene id: overhead view, panoramas at random navigable points, map
    (staged, as ``write_preview``)."""
    out = Path(out)
    names = {"overhead": "overhead.png", "panoramas": "panoramas.png", "map": "map.png"}
    scene = Scene.load(scene_id)
    cells = np.argwhere(scene.grid.island)
    rng = np.random.default_rng(seed)
    with PanoramaRenderer(scene.model, camera, scene.data, scene.spec) as renderer:
        # no HouseSpec, so no separate ceiling group: cut the view above door height
        overhead = renderer.render_overhead(pixels_per_metre=48, cut_z=scene.floor_z + CUT_HEIGHT)
        shade_obstacles(overhead, renderer.bounds(), scene.grid)
        rows = []
        for k in rng.choice(len(cells), size=min(n_panoramas, len(cells)), replace=False):
            x, y = scene.grid.to_world(*map(int, cells[k]))
            yaw = float(rng.uniform(-math.pi, math.pi))
            rows.append(label(np.concatenate(list(renderer.render(x, y, yaw)), axis=1),
                              f"x={x:.1f} y={y:.1f} yaw={math.degrees(yaw):.0f}"))
    with staged_directory(out, PREVIEW_FILES) as tmp:
        _imwrite(tmp / names["overhead"], overhead)
        if rows:
            _imwrite(tmp / names["panoramas"], np.concatenate(rows, axis=0))
        else:
            del names["panoramas"]
        _imwrite(tmp / names["map"], draw_map(scene.grid))
    return {key: out / name for key, name in names.items()}


def _is_house_json(path: Path) -> bool:
    import json

    if path.suffix.lower() != ".json" or not path.exists():
        return False
    try:
        d = json.loads(path.read_text())
    except ValueError:
        return True  # HouseSpec.load names the file and the JSON error
    return not isinstance(d, dict) or d.get("format", "memnav.house/1") == "memnav.house/1"


@one_line_errors
def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    src = p.add_mutually_exclusive_group()
    src.add_argument("--seed", type=int, default=3, help="procedural house seed")
    src.add_argument("--scene", help="any scene id or source instead of a seed: a HouseSpec "
                     "JSON, an MJCF .xml, a mesh (.glb/.obj/...), a scene manifest, a "
                     "directory, procedural:A-B, split:NAME:N (several: one folder each)")
    p.add_argument("--out", type=Path, default=Path("runs/preview"),
                   help="output directory (an existing one is written into)")
    p.add_argument("--panoramas", type=int, default=4, help="number of panorama strips")
    p.add_argument("--size", type=int, default=128, help="pixels per view side")
    args = p.parse_args(argv)
    if args.out.exists() and not args.out.is_dir():
        raise ValueError(f"--out {args.out}: is a file; a preview is a folder of pictures, "
                         "name a directory (an existing one is written into)")
    if args.panoramas < 0:
        raise ValueError(f"--panoramas: must be >= 0, got {args.panoramas}")
    logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")
    camera = CameraConfig(height=args.size, width=args.size)
    gl.select_backend()  # a MUJOCO_GL that cannot work fails here, before anything is built
    if args.scene is None:
        _report(*_preview_one(procedural_scene_id(args.seed), args.out, args.panoramas, camera))
        return
    ids = resolve_scenes(args.scene)
    if len(ids) == 1:
        _report(*_preview_one(ids[0], args.out, args.panoramas, camera))
        return
    done = []
    with staged_directory(args.out, PREVIEW_FILES) as tmp:  # several scenes: a folder each
        for scene_id in ids:
            name = Path(scene_id).name.replace(".", "_")
            line, paths = _preview_one(scene_id, tmp / name, args.panoramas, camera)
            done.append((line, {k: args.out / name / v.name for k, v in paths.items()}))
    for line, paths in done:
        _report(line, paths)


def _preview_one(scene_id: str, out: Path, n_panoramas: int, camera: CameraConfig
                 ) -> tuple[str, dict[str, Path]]:
    """Previews one scene into ``out``; returns its summary line and the paths written."""
    t0 = time.perf_counter()
    if not is_procedural(scene_id) and not _is_house_json(Path(scene_id)):
        paths = write_scene_preview(scene_id, out, n_panoramas, camera=camera)
        return f"scene {scene_id} ({time.perf_counter() - t0:.1f} s)", paths
    spec = load_scene(scene_id)
    paths = write_preview(spec, out, n_panoramas, camera=camera)
    return (f"{scene_id}: house with {len(spec.rooms)} rooms, {len(spec.doors)} doors, "
            f"{len(spec.furniture)} pieces of furniture ({time.perf_counter() - t0:.1f} s)",
            paths)


def _report(line: str, paths: dict[str, Path]) -> None:
    print(line)
    for name, path in paths.items():
        print(f"  {name:10s} {path}")


if __name__ == "__main__":
    main()
