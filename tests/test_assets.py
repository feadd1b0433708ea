"""Scene assets: GLB round trip, MJCF scenes, mesh import (up axis, scale, bad input)."""

import json
import logging
from pathlib import Path

import numpy as np
import pytest
import trimesh

from memnav.bench.scan import sheet
from memnav.envs.assets.sources import resolve_scenes
from memnav.envs.assets.export import export_glb
from memnav.envs.assets.mesh_scene import MeshSceneConfig, mesh_spec, up_rotation
from memnav.envs.builder import make_data
from memnav.envs.navgrid import NavGrid
from memnav.envs.scene import Scene
from memnav.envs.scene_ids import load_model


def _cells(grid: NavGrid) -> set:
    ij = np.argwhere(grid.island)
    world = ij[:, ::-1] * grid.res + grid.origin  # (x, y) of cell corners
    return set(map(tuple, np.round(world / grid.res).astype(int)))


@pytest.fixture(scope="module")
def round_trip(tmp_path_factory):
    path = tmp_path_factory.mktemp("glb") / "house.glb"
    original = Scene.load("house_000003")
    export_glb(original.model, original.data, path)
    return original, Scene.load(str(path))


def test_glb_round_trip_keeps_the_navigation_grid(round_trip):
    original, imported = round_trip
    assert imported.spec is None and imported.model.nmesh > 0
    a, b = _cells(original.grid), _cells(imported.grid)
    assert len(a & b) / len(a | b) >= 0.95
    rng = np.random.default_rng(0)
    cells = np.argwhere(original.grid.island)
    for _ in range(10):
        p, q = (original.grid.to_world(*map(int, cells[rng.integers(len(cells))]))
                for _ in range(2))
        d0, d1 = original.grid.geodesic(p, q), imported.grid.geodesic(p, q)
        if d0 > 1.0:
            assert abs(d1 - d0) / d0 < 0.03, (p, q, d0, d1)


def test_glb_scene_renders_textured_walls(round_trip):
    from memnav.envs.render import CameraConfig, PanoramaRenderer

    _, scene = round_trip
    x, y = scene.grid.to_world(*map(int, np.argwhere(scene.grid.island)[100]))
    with PanoramaRenderer(scene.model, CameraConfig(views=4, height=32, width=32),
                          scene.data) as r:
        pano = r.render(x, y, 0.0)
    assert pano.std() > 10 and scene.model.ntex > 5  # textures survived, not flat grey


def test_mjcf_scene_loads_renders_and_connects_its_rooms():
    from memnav.envs.render import CameraConfig, PanoramaRenderer

    scene = Scene.load("assets/scenes/two_rooms.xml")
    area = scene.grid.island.sum() * scene.grid.res ** 2
    assert 15 < area < 32  # 8 x 4 m minus walls, furniture and the agent's radius
    d = scene.grid.geodesic((1.0, 1.0), (7.0, 1.0))  # west room -> east room via the door
    assert np.isfinite(d) and d > 6.0
    with PanoramaRenderer(scene.model, CameraConfig(views=4, height=32, width=32),
                          scene.data) as r:
        assert r.render(1.0, 1.0, 0.0).std() > 5


def _room(h=2.5) -> trimesh.Trimesh:
    """A 4 x 3 m room (floor + four 5 cm walls), z-up, with a pillar in the middle."""
    parts = [trimesh.creation.box(extents=(4, 3, 0.05), transform=trimesh.transformations
                                  .translation_matrix((2, 1.5, -0.025)))]
    for ext, c in [((4.1, 0.05, h), (2, -0.025, h / 2)), ((4.1, 0.05, h), (2, 3.025, h / 2)),
                   ((0.05, 3.1, h), (-0.025, 1.5, h / 2)), ((0.05, 3.1, h), (4.025, 1.5, h / 2)),
                   ((0.4, 0.4, h), (2, 1.5, h / 2))]:
        parts.append(trimesh.creation.box(extents=ext, transform=trimesh.transformations
                                          .translation_matrix(c)))
    return trimesh.util.concatenate(parts)


def _scan_room(floor: float = 1.0, ceiling: bool = False, table: bool = False,
               h: float = 2.5) -> trimesh.Trimesh:
    """A scan-like 4 x 3 m z-up room of inward-facing surfaces: ``floor`` is the share of
    the floor scanned (the rest hidden under furniture), optionally a ceiling and a table."""
    parts = [sheet((0, 0, 0), (4, 0, 0), (0, 3 * floor, 0)),
             sheet((0, 0, 0), (0, 0, h), (4, 0, 0)), sheet((0, 3, 0), (4, 0, 0), (0, 0, h)),
             sheet((0, 0, 0), (0, 3, 0), (0, 0, h)), sheet((4, 0, 0), (0, 0, h), (0, 3, 0))]
    if ceiling:
        parts.append(sheet((0, 0, h), (0, 3, 0), (4, 0, 0)))  # facing down
    if table:  # a top and its four sides, seen from the room
        parts += [sheet((1.5, 1, 0.75), (1, 0, 0), (0, 1, 0), 4),
                  sheet((1.5, 1, 0.05), (1, 0, 0), (0, 0, 0.7), 4),
                  sheet((1.5, 2, 0.05), (0, 0, 0.7), (1, 0, 0), 4),
                  sheet((1.5, 1, 0.05), (0, 0, 0.7), (0, 1, 0), 4),
                  sheet((2.5, 1, 0.05), (0, 1, 0), (0, 0, 0.7), 4)]
    room = trimesh.util.concatenate(parts)
    room.merge_vertices()
    return room


def test_auto_up_axis_does_not_stand_a_scan_on_its_head(tmp_path, caplog):
    # a full ceiling and a floor 60 % hidden: floors alone would pick the ceiling
    trimesh.Scene([_scan_room(floor=0.6, ceiling=True)]).export(tmp_path / "empty.glb")
    assert abs(Scene.load(str(tmp_path / "empty.glb")).floor_z) < 1e-6
    # a scan stored upside down (a -z-up file): its table says which way is up
    flipped = _scan_room(floor=0.6, ceiling=True, table=True)
    flipped.apply_transform(trimesh.transformations.rotation_matrix(np.pi, [1, 0, 0]))
    trimesh.Scene([flipped]).export(tmp_path / "flipped.glb")
    with caplog.at_level(logging.WARNING):
        scene = Scene.load(str(tmp_path / "flipped.glb"))
    assert any("reading it '-z'-up" in r.getMessage() for r in caplog.records)
    assert abs(scene.floor_z) < 1e-6
    assert scene.grid.geodesic((0.5, 0.5), (3.5, 2.5)) > 3.7  # around the table, not over it


def test_y_up_scan_is_converted(tmp_path):
    z_up = tmp_path / "room_z.ply"
    y_up = tmp_path / "room_y.ply"
    _room().export(z_up)
    m = _room()
    m.apply_transform(np.linalg.inv(up_rotation("y")))  # what a y-up scanner would write
    m.export(y_up)
    ga = Scene.load(str(z_up)).grid  # .ply: 'auto' means z-up
    spec, floor = mesh_spec(y_up, MeshSceneConfig(up_axis="y"))
    model = spec.compile()
    gb = NavGrid.from_model(model, make_data(model), floor_z=floor)
    a, b = _cells(ga), _cells(gb)
    assert abs(floor) < 1e-6 and len(a & b) / len(a | b) > 0.98
    # read with the wrong axis, the room stands on a wall: 3 m "tall" on a 4 x 2.55 m base
    with pytest.raises(ValueError, match=r"room_y\.ply: no plausible floor with "
                                         r"up_axis='z'.*looks '-?y'-up"):
        mesh_spec(y_up, MeshSceneConfig(up_axis="z"))


def test_auto_up_axis_turns_a_z_up_glb_scan(tmp_path, caplog):
    # Gibson and Matterport .glb scans are z-up, against glTF's y-up convention
    trimesh.Scene([_room()]).export(tmp_path / "gibson_like.glb")
    _room().export(tmp_path / "room_z.ply")
    with caplog.at_level(logging.WARNING):
        scan = Scene.load(str(tmp_path / "gibson_like.glb"))
    assert any("gibson_like.glb: no plausible floor read 'y'-up" in r.getMessage()
               and "reading it 'z'-up" in r.getMessage() for r in caplog.records)
    a, b = _cells(scan.grid), _cells(Scene.load(str(tmp_path / "room_z.ply")).grid)
    assert abs(scan.floor_z) < 1e-6 and len(a & b) / len(a | b) > 0.98
    with pytest.raises(ValueError, match=r"gibson_like\.glb: no plausible floor with "
                                         r"up_axis='y'.*looks 'z'-up"):
        mesh_spec(tmp_path / "gibson_like.glb", MeshSceneConfig(up_axis="y"))


def test_manifest_sets_scale_and_rejects_unknown_fields(tmp_path):
    mesh = _room()
    mesh.apply_scale(100.0)  # a scan in centimetres
    mesh.export(tmp_path / "room_cm.ply")
    manifest = tmp_path / "room.json"
    manifest.write_text(json.dumps({"format": "memnav.scene/1", "scene": "room_cm.ply",
                                    "up_axis": "z", "scale": 0.01}))
    scene = Scene.load(str(manifest))
    area = scene.grid.island.sum() * scene.grid.res ** 2
    assert 6 < area < 12  # 12 m^2 minus the pillar and the agent's radius
    manifest.write_text(json.dumps({"format": "memnav.scene/1", "scene": "room_cm.ply",
                                    "upaxis": "z"}))
    with pytest.raises(ValueError, match=r"room\.json: unknown field\(s\) \['upaxis'\]"):
        load_model(str(manifest))
    manifest.write_text(json.dumps({"format": "memnav.scene/1", "scene": "room.json"}))
    with pytest.raises(ValueError, match=r"room\.json: a memnav.scene/1 manifest names a mesh "
                                         r".* or MJCF \.xml file, not 'room\.json'"):
        load_model(str(manifest))  # itself: an error, not endless recursion


def test_bad_mesh_input_is_named(tmp_path, caplog):
    broken = tmp_path / "broken.glb"
    broken.write_bytes(b"glTF not really")
    with pytest.raises(ValueError, match="broken.glb: cannot read"):
        mesh_spec(broken)
    with pytest.raises(ValueError, match="missing.obj: no such mesh file"):
        mesh_spec(tmp_path / "missing.obj")
    _room().export(tmp_path / "room.ply")
    with pytest.raises(ValueError, match=r"room\.ply: .* triangles exceed max_faces=10"):
        mesh_spec(tmp_path / "room.ply", MeshSceneConfig(max_faces=10, decimate=False))
    sphere = trimesh.creation.icosphere(subdivisions=5)  # 20k triangles: "enormous" at 2k
    big = trimesh.util.concatenate([_room(), sphere.apply_translation((1, 1, 1))])
    big.export(tmp_path / "big.ply")
    with caplog.at_level(logging.WARNING):
        spec, _ = mesh_spec(tmp_path / "big.ply", MeshSceneConfig(max_faces=2000))
    assert spec.compile().mesh_facenum.sum() <= 2000
    assert any("big.ply: decimated" in r.getMessage() for r in caplog.records)
    # an OBJ whose material names a texture file that is not there
    room = _room()
    (tmp_path / "room.mtl").write_text("newmtl plaster\nmap_Kd plaster.png\n")
    lines = ["mtllib room.mtl", "usemtl plaster"]
    lines += [f"v {x} {y} {z}" for x, y, z in room.vertices]
    lines += [f"vt {x % 1} {y % 1}" for x, y, _ in room.vertices]
    lines += [f"f {a + 1}/{a + 1} {b + 1}/{b + 1} {c + 1}/{c + 1}" for a, b, c in room.faces]
    (tmp_path / "room.obj").write_text("\n".join(lines) + "\n")
    with caplog.at_level(logging.WARNING):
        spec, _ = mesh_spec(tmp_path / "room.obj", MeshSceneConfig(up_axis="z"))
    assert spec.compile().nmesh == 1
    assert any("room.obj" in r.getMessage() and "no texture" in r.getMessage()
               for r in caplog.records)
    # a .gltf whose image file is gone (scans often ship as .gltf + loose textures)
    from PIL import Image

    v = room.vertices
    room.visual = trimesh.visual.TextureVisuals(uv=np.c_[v[:, 0] / 4, v[:, 2] / 2.5],
                                                image=Image.new("RGB", (8, 8), (120, 90, 60)))
    for name, data in trimesh.Scene([room]).export(file_type="gltf").items():
        (tmp_path / name).write_bytes(data)
    gltf = json.loads((tmp_path / "model.gltf").read_text())
    gltf["images"] = [{"uri": "plaster.png", "mimeType": "image/png"}]
    (tmp_path / "model.gltf").write_text(json.dumps(gltf))
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        spec, _ = mesh_spec(tmp_path / "model.gltf", MeshSceneConfig(up_axis="z"))
    assert spec.compile().ntex == 0
    assert any("model.gltf" in r.getMessage() and "no texture" in r.getMessage()
               for r in caplog.records)


def test_decimating_a_textured_scan_keeps_its_texture(tmp_path, caplog):
    from PIL import Image

    from memnav.envs.render import CameraConfig, PanoramaRenderer

    room = _scan_room()
    v = room.vertices
    uv = np.c_[(v[:, 0] + v[:, 1]) / 2.0, v[:, 2] / 1.25]  # affine: exact after decimation
    checker = (np.indices((256, 256)).sum(0) // 32 % 2 * 180 + 40).astype(np.uint8)
    image = Image.fromarray(np.stack([checker, checker // 2 + 60, 255 - checker], -1))
    room.visual = trimesh.visual.TextureVisuals(uv=uv, image=image)
    room.export(tmp_path / "scan.glb")
    cfg = MeshSceneConfig(up_axis="z")
    full = mesh_spec(tmp_path / "scan.glb", cfg)[0].compile()
    with caplog.at_level(logging.WARNING):
        small = mesh_spec(tmp_path / "scan.glb", MeshSceneConfig(up_axis="z", max_faces=
                          len(room.faces) // 4))[0].compile()
    assert small.mesh_facenum.sum() <= len(room.faces) // 4 and small.ntex == 1
    assert any("scan.glb: decimated" in r.getMessage() for r in caplog.records)
    cam = CameraConfig(views=4, height=48, width=48)
    views = []
    for model in (full, small):
        with PanoramaRenderer(model, cam, make_data(model)) as r:
            views.append(np.stack([r.render(x, y, 0.4) for x, y in ((1.0, 0.8), (3.0, 2.2))])
                         .astype(float))
    assert views[0].std() > 30  # the checker is seen
    assert np.abs(views[0] - views[1]).mean() < 0.1 * views[0].std()


def test_carried_uvs_are_exact_for_an_affine_chart_and_skip_degenerate_triangles():
    from memnav.envs.assets.mesh_scene import _carry_uv

    # the chart maps (x, y) -> (x, y); a zero-area triangle sits right where we query
    full = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 2, 0], [2, 2, 0], [2, 2, 0]],
                           [[0, 1, 2], [3, 4, 5]], process=False)
    full.visual = trimesh.visual.TextureVisuals(uv=np.r_[full.vertices[:3, :2],
                                                         np.full((3, 2), 0.5)])
    small = trimesh.Trimesh([[2, 2, 0], [2.1, 2, 0], [2, 2.1, 0]], [[0, 1, 2]], process=False)
    uv = _carry_uv(full, small).visual.uv
    assert np.isfinite(uv).all() and np.allclose(uv, small.vertices[:, :2])
    with pytest.raises(ValueError, match="MeshSceneConfig.max_colours: must be a positive"):
        MeshSceneConfig(max_colours=0)


def _with_extensions(glb: bytes, used: list[str], required: bool = True) -> bytes:
    """A GLB whose JSON chunk declares ``extensionsUsed`` (and ``extensionsRequired``),
    as compressed exports do."""
    import struct

    (length,) = struct.unpack("<I", glb[12:16])
    doc = json.loads(glb[20:20 + length])
    doc["extensionsUsed"] = used
    if required:
        doc["extensionsRequired"] = used
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    rest = glb[20 + length:]
    return (struct.pack("<4sII", b"glTF", 2, 12 + 8 + len(text) + len(rest))
            + struct.pack("<II", len(text), 0x4E4F534A) + text + rest)


def test_compressed_gltf_is_named(tmp_path, caplog):
    glb = trimesh.Scene([_room()]).export(file_type="glb")
    (tmp_path / "draco.glb").write_bytes(_with_extensions(glb, ["KHR_draco_mesh_compression"]))
    with pytest.raises(ValueError, match=r"draco\.glb: meshes are Draco-compressed.*decompress"):
        mesh_spec(tmp_path / "draco.glb")
    # merely used (not required): the file carries uncompressed fallback data
    (tmp_path / "fallback.glb").write_bytes(
        _with_extensions(glb, ["KHR_draco_mesh_compression"], required=False))
    assert mesh_spec(tmp_path / "fallback.glb", MeshSceneConfig(up_axis="z"))[0].compile().ngeom
    (tmp_path / "scan.basis.glb").write_bytes(_with_extensions(glb, ["KHR_texture_basisu"]))
    with caplog.at_level(logging.WARNING):
        spec, _ = mesh_spec(tmp_path / "scan.basis.glb", MeshSceneConfig(up_axis="z"))
    assert spec.compile().ngeom > 0  # the geometry still loads
    assert any("scan.basis.glb: textures are KTX2/Basis Universal" in r.getMessage()
               for r in caplog.records)


def test_scene_without_navigable_area_is_named(tmp_path):
    slab = trimesh.creation.box(extents=(3, 3, 0.05))
    block = trimesh.creation.box(extents=(3, 3, 1.0))  # filling the floor, up to 1 m
    block.apply_translation((0, 0, 0.5))
    trimesh.util.concatenate([slab, block]).export(tmp_path / "slab.ply")
    with pytest.raises(ValueError, match=r"scene .*slab\.ply: scene has no navigable area"):
        Scene.load(str(tmp_path / "slab.ply"))


def test_scan_with_openings_is_navigable_over_its_floor_only(tmp_path):
    # a scanned room whose east wall has a 1 m opening onto unscanned space (no floor there),
    # and a 1 x 0.8 m hole in its floor (a stairwell): Habitat-style navmesh semantics
    h = 2.5
    floor = [sheet((0, 0, 0), (4, 0, 0), (0, 1, 0)), sheet((0, 1.8, 0), (4, 0, 0), (0, 1.2, 0)),
             sheet((0, 1, 0), (2.5, 0, 0), (0, 0.8, 0)), sheet((3.5, 1, 0), (0.5, 0, 0), (0, 0.8, 0))]
    walls = [sheet((0, 0, 0), (0, 0, h), (4, 0, 0)), sheet((0, 3, 0), (4, 0, 0), (0, 0, h)),
             sheet((0, 0, 0), (0, 3, 0), (0, 0, h)),
             sheet((4, 0, 0), (0, 0, h), (0, 1, 0)), sheet((4, 2, 0), (0, 0, h), (0, 1, 0))]
    trimesh.util.concatenate(floor + walls).export(tmp_path / "leaky.ply")
    g = Scene.load(str(tmp_path / "leaky.ply")).grid
    assert g.is_navigable(1.0, 0.5) and g.is_navigable(3.0, 2.4)
    assert not g.is_navigable(4.5, 1.5)  # through the opening: no floor, not navigable
    assert not g.is_navigable(3.0, 1.4) and not g.is_navigable(3.0, 1.0)  # hole and its rim
    assert g.is_navigable(1.0, 1.4)  # beside the hole the floor goes on
    # the rim is an agent radius wide; the rest of the 12 m^2 stays, minus walls and hole
    assert 6.0 < g.island.sum() * g.res ** 2 < 10.5
    # an enclosed export standing on a large ground plane: the lawn is floor, but outdoors
    ground = trimesh.creation.box(extents=(30, 30, 0.05))
    ground.apply_translation((2, 1.5, -0.03))
    trimesh.util.concatenate([_room(), ground]).export(tmp_path / "yard.ply")
    g = Scene.load(str(tmp_path / "yard.ply")).grid
    assert g.is_navigable(1.0, 0.8) and not g.is_navigable(10.0, 10.0)
    assert g.island.sum() * g.res ** 2 < 12 and max(g.free.shape) * g.res < 6  # raster: the room


def test_scene_sources_expand(tmp_path):
    from memnav.envs.assets.sources import resolve_scenes
    from memnav.envs.imagenav import ImageNavConfig

    assert resolve_scenes("procedural:3-5") == ("house_000003", "house_000004", "house_000005")
    assert resolve_scenes("split:val:2") == ("house_100000", "house_100001")
    (tmp_path / "a.json").write_text("{}")
    (tmp_path / "b.xml").write_text("<mujoco/>")
    (tmp_path / "notes.txt").write_text("")
    listed = resolve_scenes([str(tmp_path), "house_000001", "house_000001"])
    assert listed == (str(tmp_path / "a.json"), str(tmp_path / "b.xml"), "house_000001")
    assert ImageNavConfig(scenes=("procedural:0-1",)).scenes == ("house_000000", "house_000001")
    with pytest.raises(ValueError, match="'procedural:5-3': empty seed range"):
        resolve_scenes("procedural:5-3")
    with pytest.raises(ValueError, match="no such file"):
        resolve_scenes(str(tmp_path / "gone.glb"))
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="no scene files"):
        resolve_scenes(str(tmp_path / "empty"))


def test_a_glb_scene_runs_the_task(round_trip, tmp_path):
    from memnav.envs.imagenav import ImageNavConfig, ImageNavEnv
    from memnav.envs.render import CameraConfig
    from memnav.eval.agents import OracleAgent
    from memnav.eval.harness import run_episodes

    path = tmp_path / "house.glb"
    export_glb(round_trip[1].model, round_trip[1].data, path)  # re-export the import: stable
    env = ImageNavEnv(ImageNavConfig(scenes=(str(path),), episodes_per_scene=3,
                                     difficulties=("easy", "medium"),
                                     camera=CameraConfig(views=4, height=32, width=32)))
    try:
        results = run_episodes(OracleAgent(), env, 3, seed=0)
    finally:
        env.close()
    assert all(r["success"] for r in results) and results[0]["scene_id"] == str(path)


@pytest.fixture(scope="module")
def mesh_library(tmp_path_factory):
    lib = tmp_path_factory.mktemp("meshes")
    cabinet = trimesh.creation.box(extents=(0.8, 0.45, 1.2))
    cabinet.visual.face_colors = [120, 80, 50, 255]
    cabinet.export(lib / "cabinet.obj")
    # an L-shaped corner desk in centimetres, y-up, with a sidecar saying so
    top = trimesh.creation.box(extents=(140, 3, 60), transform=trimesh.transformations
                               .translation_matrix((0, 73, 0)))
    wing = trimesh.creation.box(extents=(60, 3, 100), transform=trimesh.transformations
                                .translation_matrix((40, 73, 70)))
    legs = [trimesh.creation.box(extents=(4, 72, 4), transform=trimesh.transformations
                                 .translation_matrix((x, 36, z)))
            for x, z in ((-68, -28), (68, -28), (-68, 28), (68, 118))]
    trimesh.util.concatenate([top, wing, *legs]).export(lib / "corner_desk.stl")
    (lib / "corner_desk.stl.json").write_text(json.dumps({"up_axis": "y", "scale": 0.01,
                                                          "place": "corner"}))
    return lib


def test_mesh_library_sizes(mesh_library):
    from memnav.envs.assets.furniture_meshes import load_library

    assets = {a.path.rsplit("/", 1)[1]: a for a in load_library(mesh_library)}
    assert np.allclose(assets["cabinet.obj"].size, (0.8, 0.45, 1.2), atol=1e-6)
    # y-up cm -> z-up m: 1.4 wide, 1.5 deep (top -30..30 cm, wing to 120 cm), 0.745 tall
    assert np.allclose(assets["corner_desk.stl"].size, (1.4, 1.5, 0.745), atol=1e-6)
    assert assets["corner_desk.stl"].place == "corner"
    bad = mesh_library.parent / "bad_lib"
    bad.mkdir()
    (bad / "x.obj").write_text("v 0 0 0\n")
    (bad / "x.obj.json").write_text('{"upaxis": "y"}')
    with pytest.raises(ValueError, match=r"x\.obj\.json: unknown field"):
        load_library(bad)


@pytest.mark.parametrize("library", ["made here", "shipped"])
def test_mesh_furniture_keeps_every_room_connected(mesh_library, library):
    from memnav.envs.builder import build_model
    from memnav.envs.layout import HouseConfig, generate_house

    lib = mesh_library if library == "made here" else Path(__file__).parents[1] / "assets/furniture"
    cfg = HouseConfig(mesh_furniture=str(lib), mesh_furniture_prob=1.0)
    placed = 0
    for seed in range(6):
        spec = generate_house(seed, cfg)
        meshes = [f for f in spec.furniture if f.kind == "mesh"]
        placed += len(meshes)
        model = build_model(spec)
        assert sum(model.geom_group == 1) > 0
        grid = NavGrid.from_model(model, make_data(model))
        for r, room in enumerate(spec.rooms):  # every room keeps island cells: none cut off
            i0, j0 = grid.to_cell(room.x0, room.y0)
            i1, j1 = grid.to_cell(room.x1, room.y1)
            assert grid.island[i0:i1, j0:j1].sum() * grid.res ** 2 > 0.5, (seed, r)
        again = type(spec).from_json(spec.to_json())  # the HouseSpec round trip keeps them
        assert [f.mesh for f in again.furniture if f.kind == "mesh"] == [f.mesh for f in meshes]
    assert placed >= 6


def test_a_mesh_scene_feeds_reachability_walks_and_ppo(round_trip, tmp_path):
    import torch

    from memnav.envs.random_walk import WalkConfig, collect, load
    from memnav.envs.render import CameraConfig
    from memnav.lit.ppo import PPOModule

    path = tmp_path / "house.glb"
    export_glb(round_trip[0].model, round_trip[0].data, path)
    walk = load(collect(str(path), WalkConfig(steps=20), CameraConfig(views=4, height=32,
                                                                       width=32), tmp_path))
    assert walk.observations.shape == (21, 4, 32, 32, 3) and walk.observations.std() > 5
    torch.manual_seed(0)
    m = PPOModule(model=dict(backbone="small", size=32, hidden=32, augment=False),
                  ppo=dict(num_envs=2, rollout_steps=4, ppo_epochs=1, num_minibatches=1),
                  task=dict(scenes=[str(path)], episodes_per_scene=2, difficulties=("easy",)),
                  workers=dict(vector_context="sync"))
    assert m.env_config().scenes == (str(path),)
    m._start_envs()
    ro = m.collect()
    assert ro.rgb.shape[:2] == (4, 2)
    m.teardown("fit")
    # evaluation on the scan: the same harness, the scene given as a source
    from memnav.eval.__main__ import main as eval_main

    eval_main(["baselines", "--source", str(path), "--episodes-per-scene", "4", "--methods",
               "oracle", "random", "--out", str(tmp_path / "eval")])
    summary = json.loads((tmp_path / "eval" / "summary.json").read_text())
    assert summary["results"]["oracle"]["overall"]["success"]["mean"] == 1.0
    episodes = json.loads((tmp_path / "eval" / "oracle" / "episodes.json").read_text())
    assert {e["scene_id"] for e in episodes["episodes"]} == {str(path)}


@pytest.mark.parametrize("path", resolve_scenes(str(Path(__file__).parents[1] / "assets/scenes")),
                         ids=lambda p: Path(p).name)
def test_every_shipped_scene_loads_with_all_rooms_reachable(path):
    scene = Scene.load(path)
    g = scene.grid
    assert g.island.sum() * g.res ** 2 > 10
    for r, room in enumerate(scene.spec.rooms if scene.spec else []):
        i0, j0 = g.to_cell(room.x0, room.y0)
        i1, j1 = g.to_cell(room.x1, room.y1)
        assert g.island[i0:i1, j0:j1].sum() * g.res ** 2 > 0.5, f"{path}: room {r} cut off"


def test_a_lightless_scene_renders_its_own_colours(tmp_path):
    """Scans and exports have no lights: only the headlight. (MuJoCo 4's headlight.active
    reads 2; counting it as two lights once drew a stale slot that washed out such scenes.)"""
    from memnav.envs.render import CameraConfig, PanoramaRenderer

    room = _room()
    room.visual.face_colors = [60, 120, 200, 255]  # blue > green > red
    room.export(tmp_path / "blue.ply")
    scene = Scene.load(str(tmp_path / "blue.ply"))
    with PanoramaRenderer(scene.model, CameraConfig(views=4, height=32, width=32),
                          scene.data) as r:
        mean = r.render(1.0, 0.8, 0.3).reshape(-1, 3).mean(0)
        assert r.scene.nlight == 1 and r.scene.lights[0].headlight
    assert mean[2] > 1.4 * mean[1] and mean[1] > 1.4 * mean[0] and mean.max() < 230


def test_colour_coded_meshes_become_one_part_per_colour(tmp_path):
    room = _room()
    up = room.face_normals[:, 2] > 0.9
    colours = np.where(up[:, None], [[150, 100, 60, 255]], [[220, 220, 210, 255]])
    room.visual.face_colors = colours
    room.export(tmp_path / "two.ply")
    model = mesh_spec(tmp_path / "two.ply", MeshSceneConfig(up_axis="z"))[0].compile()
    got = sorted(tuple(np.round(c * 255).astype(int)) for c in model.geom_rgba)
    assert got == [(150, 100, 60, 255), (220, 220, 210, 255)]
    # a vertex-coloured scan (Replica, ScanNet): thousands of colours -> max_colours parts
    rng = np.random.default_rng(0)
    scan = _room().subdivide().subdivide()
    scan.visual.vertex_colors = np.c_[rng.integers(0, 256, (len(scan.vertices), 3)),
                                      np.full(len(scan.vertices), 255)]
    scan.export(tmp_path / "scan.ply")
    model = mesh_spec(tmp_path / "scan.ply", MeshSceneConfig(up_axis="z", max_colours=8)
                      )[0].compile()
    assert model.ngeom == 8 and len(np.unique(model.geom_rgba, axis=0)) == 8
    assert model.mesh_facenum.sum() == len(scan.faces)  # every face kept, none twice


def test_generated_houses_with_mesh_furniture_are_a_movable_scene_source(tmp_path):
    import shutil

    from memnav.envs.assets.__main__ import main as assets_main
    from memnav.envs.assets.generate import house_config, parse_seeds

    root = Path(__file__).parents[1]
    lib = tmp_path / "project" / "furniture"
    shutil.copytree(root / "assets" / "furniture", lib)
    out = tmp_path / "project" / "houses"
    assets_main(["generate", "--seeds", "0-2", "--mesh-furniture", str(lib),
                 "--mesh-furniture-prob", "1", "--out", str(out)])
    ids = resolve_scenes(str(out))
    assert [Path(i).name for i in ids] == [f"house_00000{k}.json" for k in range(3)]
    stored = [f["mesh"]["path"] for i in ids for f in json.loads(Path(i).read_text())["furniture"]
              if f["kind"] == "mesh"]
    assert stored and all(p.startswith("../furniture/") for p in stored)
    moved = tmp_path / "elsewhere"
    shutil.move(str(tmp_path / "project"), moved)  # houses and meshes move together
    scene = Scene.load(str(moved / "houses" / "house_000001.json"))
    assert any(f.kind == "mesh" for f in scene.spec.furniture)
    assert scene.model.nmesh > Scene.load("house_000001").model.nmesh  # the pieces were built
    # written through a symlinked directory, the relative paths still resolve
    (tmp_path / "real").mkdir()
    (tmp_path / "l1" / "l2").mkdir(parents=True)
    (tmp_path / "l1" / "l2" / "link").symlink_to(tmp_path / "real")
    assets_main(["generate", "--seeds", "1", "--mesh-furniture", str(moved / "furniture"),
                 "--mesh-furniture-prob", "1", "--out", str(tmp_path / "l1" / "l2" / "link")])
    assert Scene.load(str(tmp_path / "l1" / "l2" / "link" / "house_000001.json")).model.nmesh > 0
    assert parse_seeds("4,1-2,2") == [4, 1, 2]
    with pytest.raises(ValueError, match=r"unknown field\(s\) \['mesh_furnitur'\]"):
        house_config(None, mesh_furnitur="x")
    with pytest.raises(ValueError, match="--seeds: empty range '5-3'"):
        parse_seeds("5-3")


def test_shipped_furniture_library_keeps_its_colours():
    from memnav.envs.assets.furniture_meshes import load_library, normalised_parts

    root = Path(__file__).parents[1] / "assets" / "furniture"
    assets = {Path(a.path).name: a for a in load_library(root)}
    assert set(assets) == {"bookshelf.glb", "floor_lamp.glb", "plant.obj", "stool.stl"}
    assert np.allclose(assets["bookshelf.glb"].size, (0.9, 0.3, 1.8), atol=0.01)  # y-up read
    assert np.allclose(assets["stool.stl"].size[2], 0.45, atol=0.01)  # cm via its sidecar
    plant = normalised_parts(assets["plant.obj"].path, "z", 1.0)
    assert len(plant) == 2  # pot and leaves keep their own colours
    assert len(normalised_parts(assets["bookshelf.glb"].path, "y", 1.0)) >= 5


def test_a_directory_lists_a_manifested_scan_once(tmp_path):
    _room().export(tmp_path / "scan.ply")
    (tmp_path / "scan.json").write_text(json.dumps({"format": "memnav.scene/1",
                                                    "scene": "scan.ply", "up_axis": "z"}))
    _room().export(tmp_path / "other.ply")
    (tmp_path / "other.ply.json").write_text("{}")  # a furniture sidecar, not a scene
    assert [Path(p).name for p in resolve_scenes(str(tmp_path))] == ["other.ply", "scan.json"]
    # a manifest named like a sidecar is still a manifest: its scan is listed through it
    (tmp_path / "scan.json").rename(tmp_path / "scan.ply.json")
    assert [Path(p).name for p in resolve_scenes(str(tmp_path))] == ["other.ply", "scan.ply.json"]


def test_walk_cache_notices_an_edited_scene_file(tmp_path):
    from memnav.envs.assets.fingerprint import scene_fingerprint
    from memnav.envs.random_walk import WalkConfig, collect
    from memnav.envs.render import CameraConfig

    path = tmp_path / "studio.json"
    path.write_text((Path(__file__).parents[1] / "assets/scenes/studio.json").read_text())
    walk, cam = WalkConfig(steps=2), CameraConfig(views=1, height=16, width=16)
    first = collect(str(path), walk, cam, tmp_path / "cache", progress=False)
    assert collect(str(path), walk, cam, tmp_path / "cache", progress=False) == first
    before = scene_fingerprint(str(path))
    d = json.loads(path.read_text())
    assert d["rooms"][0]["floor_material"] != d["rooms"][1]["floor_material"]
    d["rooms"][0]["floor_material"] = d["rooms"][1]["floor_material"]  # the user re-floors
    path.write_text(json.dumps(d))
    assert scene_fingerprint(str(path)) != before
    assert collect(str(path), walk, cam, tmp_path / "cache", progress=False) != first
    assert scene_fingerprint("house_000001") == ""  # procedural: the id says everything


def test_scene_files_follow_what_loading_reads(tmp_path):
    from memnav.envs.assets.fingerprint import scene_files

    # an OBJ -> its MTL -> the texture; a manifest naming it; a glTF -> buffer and image
    (tmp_path / "wood.png").write_bytes(b"png")
    (tmp_path / "room.mtl").write_text("newmtl wood\nmap_Kd wood.png\n")
    (tmp_path / "room.obj").write_text("mtllib room.mtl\nv 0 0 0\n")
    (tmp_path / "room.json").write_text(json.dumps({"format": "memnav.scene/1",
                                                    "scene": "room.obj"}))
    (tmp_path / "self.json").write_text(json.dumps({"format": "memnav.scene/1",
                                                    "scene": "self.json"}))  # no recursion
    (tmp_path / "a.bin").write_bytes(b"bin")
    (tmp_path / "s.gltf").write_text(json.dumps({"buffers": [{"uri": "a.bin"}],
                                                 "images": [{"uri": "wood.png"},
                                                            {"uri": "data:image/png;base64,x"}]}))
    # MJCF: meshdir, an include, a cube texture's per-face files
    (tmp_path / "m").mkdir()
    (tmp_path / "m" / "chair.stl").write_bytes(b"stl")
    (tmp_path / "sky.png").write_bytes(b"sky")
    (tmp_path / "part.xml").write_text('<mujoco><asset><mesh file="chair.stl"/></asset></mujoco>')
    (tmp_path / "w.xml").write_text(
        '<mujoco><compiler meshdir="m"/><include file="part.xml"/><asset>'
        '<texture type="cube" fileright="sky.png" fileleft="sky.png"/></asset></mujoco>')
    names = {k: [p.name for p in scene_files(str(tmp_path / k))]
             for k in ("room.json", "s.gltf", "self.json", "w.xml")}
    assert names["room.json"] == ["room.json", "room.obj", "room.mtl", "wood.png"]
    assert names["s.gltf"] == ["s.gltf", "a.bin", "wood.png"]
    assert names["self.json"] == ["self.json"]
    # the included file's mesh is found under the including model's meshdir, as MuJoCo does
    assert sorted(names["w.xml"]) == ["chair.stl", "part.xml", "sky.png", "w.xml"]
    assert scene_files("house_000003") == []


def test_reachability_data_takes_scene_sources_for_every_split():
    from memnav.lit.reach_data import ReachabilityData

    scenes = str(Path(__file__).parents[1] / "assets" / "scenes")
    dm = ReachabilityData(scenes="procedural:5-6", val_source=scenes, test_source=["house_000009"])
    assert dm.train_ids == ["house_000005", "house_000006"]
    assert dm.val_ids == list(resolve_scenes(scenes)) and dm.test_ids == ["house_000009"]
    assert ReachabilityData(train_scenes=1, val_scenes=1).val_ids == ["house_100000"]


@pytest.mark.parametrize("bases,fragment,section,fields,kept", [
    (["configs/reachability_cpu.yaml"], "configs/scenes/reachability_shipped.yaml", "data",
     ("scenes", "val_source", "test_source"), "size"),
    (["configs/ppo/cpu.yaml", "configs/ppo/variants/ep_memory.yaml"],
     "configs/scenes/ppo_shipped.yaml", "model", ("task.scenes", "evaluation.source"),
     "model.size")])
def test_scene_config_fragments_merge_into_the_run_config(bases, fragment, section, fields, kept):
    import subprocess
    import sys

    import yaml

    def get(d, dotted):
        for k in dotted.split("."):
            d = d[k]
        return d

    def leaves(d, prefix=""):
        return {p for k, v in d.items()
                for p in (leaves(v, f"{prefix}{k}.") if isinstance(v, dict) else {prefix + k})}

    root = Path(__file__).parents[1]
    configs = [a for c in [*bases, fragment] for a in ("--config", c)]
    out = subprocess.run([sys.executable, "-m", "memnav.lit", "fit", *configs, "--print_config"],
                         capture_output=True, text=True, timeout=120, cwd=root)
    assert out.returncode == 0, out.stderr[-2000:]
    merged = yaml.safe_load(out.stdout)[section]["init_args"]
    wanted = yaml.safe_load((root / fragment).read_text())[section]["init_args"]
    assert leaves(wanted) == set(fields)
    for f in fields:  # the fragment's sources win, the base config's other options stay
        assert get(merged, f) == get(wanted, f)
        ids = resolve_scenes(get(merged, f))
        assert ids and all(i.startswith("house_") or (root / i).exists() for i in ids)
    base = yaml.safe_load((root / bases[0]).read_text())[section]["init_args"]
    assert get(merged, kept) == get(base, kept)


def test_export_and_info_commands_reproduce_the_shipped_glb(tmp_path, capsys):
    from memnav.envs.assets.__main__ import main as assets_main

    out = tmp_path / "house.glb"
    assets_main(["export", "--seed", "3", "--out", str(out)])
    assets_main(["info", "--scene", str(out)])
    printed = capsys.readouterr().out
    assert "house_000003 -> " in printed and "navigable area" in printed
    shipped = Scene.load(str(Path(__file__).parents[1] / "assets/scenes/house_seed3.glb"))
    fresh = Scene.load(str(out))
    assert (fresh.model.nmesh, fresh.model.nmat) == (shipped.model.nmesh, shipped.model.nmat)
    a, b = _cells(fresh.grid), _cells(shipped.grid)
    assert len(a & b) / len(a | b) > 0.99
