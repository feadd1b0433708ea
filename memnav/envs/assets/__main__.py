"""``python -m memnav.envs.assets export --seed 3 --out house.glb`` (or ``--scene ID``):
writes a scene's visual geometry as a textured GLB; ``info --scene ID`` loads any scene id
and prints its size, floor height and navigable area; ``generate --seeds 0-71 --out DIR``
writes procedural houses made with other options (``--mesh-furniture DIR``, ``--config
house.json``) as HouseSpec files, a directory that is itself a scene source.

Outputs are written only once the scene (or every house) has built: a failure leaves
nothing behind. ``export --out`` naming an existing directory writes ``<scene>.glb`` into
it; ``generate --out`` an existing directory adds its files to it. A bad input ends in one
``error:`` line (``MEMNAV_DEBUG=1`` or ``--debug``: the traceback)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from memnav.cli_errors import one_line_errors
from memnav.envs import gl
from memnav.envs.assets.export import export_glb
from memnav.envs.assets.generate import house_config, parse_seeds, write_houses
from memnav.envs.builder import make_data
from memnav.envs.scene import Scene
from memnav.envs.scene_ids import load_model, procedural_scene_id


def glb_path(out: str | Path, scene_id: str) -> Path:
    """Where ``export`` writes: ``out``, or ``out/<scene>.glb`` when ``out`` is a directory."""
    out = Path(out)
    if not out.is_dir():
        return out
    name = Path(scene_id.replace(":", "_")).stem or "scene"
    return out / f"{name}.glb"


@one_line_errors
def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m memnav.envs.assets", description=__doc__)
    sub = p.add_subparsers(dest="which", required=True)
    e = sub.add_parser("export", help="a scene -> GLB")
    src = e.add_mutually_exclusive_group(required=True)
    src.add_argument("--seed", type=int, help="a procedural house")
    src.add_argument("--scene", help="any scene id (house JSON, MJCF, mesh, manifest)")
    e.add_argument("--out", required=True,
                   help="the .glb to write, or an existing directory to write <scene>.glb into")
    e.add_argument("--texture-size", type=int, default=256, help="pixels per texture side")
    i = sub.add_parser("info", help="load a scene and describe it")
    i.add_argument("--scene", required=True)
    g = sub.add_parser("generate", help="procedural houses with options -> HouseSpec files")
    g.add_argument("--seeds", required=True, help="A-B (inclusive), a comma list, or one seed")
    g.add_argument("--out", required=True, help="directory for house_<seed>.json")
    g.add_argument("--config", help="JSON object of HouseConfig fields (memnav.envs.layout)")
    g.add_argument("--mesh-furniture", help="directory of mesh furniture (OBJ/STL/GLB/...)")
    g.add_argument("--mesh-furniture-prob", type=float,
                   help="per room, the probability of placing one mesh piece (default 0.5)")
    args = p.parse_args(argv)
    if args.which == "generate":
        cfg = house_config(args.config, mesh_furniture=args.mesh_furniture,
                           mesh_furniture_prob=args.mesh_furniture_prob)
        paths = write_houses(parse_seeds(args.seeds), args.out, cfg)
        print(f"{len(paths)} houses -> {args.out}")
        return
    gl.select_backend()
    scene_id = procedural_scene_id(args.seed) if getattr(args, "seed", None) is not None \
        else args.scene
    if args.which == "export":
        loaded = load_model(scene_id)
        out = export_glb(loaded.model, make_data(loaded.model), glb_path(args.out, scene_id),
                         args.texture_size)
        print(f"{scene_id} -> {out} ({out.stat().st_size / 1e6:.1f} MB)")
        return
    scene = Scene.load(scene_id)
    g = scene.grid
    print(f"{scene_id}: {scene.model.ngeom} geoms, {scene.model.nmesh} meshes, "
          f"{scene.model.nmat} materials; floor at z = {scene.floor_z:.2f} m; "
          f"navigable area {g.island.sum() * g.res ** 2:.1f} m^2; rooms: "
          f"{len(scene.spec.rooms) if scene.spec else 'n/a'}")


if __name__ == "__main__":
    main(sys.argv[1:])
