"""Open scenes (a Habitat test stage: a floor slab with a box and a table, no walls), the up
axis read in all six orientations, Habitat stage configs, and meshes too small to stand on."""

import json
import logging

import numpy as np
import pytest
import trimesh
from trimesh.transformations import translation_matrix as move

from memnav.bench.scan import sheet
from memnav.envs.assets.mesh_scene import UP_AXES, up_rotation
from memnav.envs.assets.sources import resolve_scenes
from memnav.envs.episodes import from_habitat_position
from memnav.envs.navgrid import GridConfig
from memnav.envs.scene import Scene

SLAB, BOX, TABLE = (10.5, 10.8), ((1.0, 1.0), (2.5, 2.0)), ((1.6, 0.9), (-2.0, -1.5))


def _stage() -> trimesh.Trimesh:
    """habitat-sim's kind of test stage, z-up: a 0.2 m slab whose top is the floor at z = 0,
    a 2 m box and a four-legged table (top at 0.75 m) standing on it."""
    (bw, bd), (bx, by) = BOX
    (tw, td), (tx, ty) = TABLE
    parts = [trimesh.creation.box((*SLAB, 0.2), transform=move((0, 0, -0.1))),
             trimesh.creation.box((bw, bd, 2.0), transform=move((bx, by, 1.0))),
             trimesh.creation.box((tw, td, 0.05), transform=move((tx, ty, 0.75)))]
    parts += [trimesh.creation.box((0.06, 0.06, 0.725), transform=move(
        (tx + sx * (tw / 2 - 0.05), ty + sy * (td / 2 - 0.05), 0.3625)))
        for sx in (-1, 1) for sy in (-1, 1)]
    return trimesh.util.concatenate(parts)


def _expected_area(margin: float) -> float:
    """The slab shrunk by ``margin`` at its edges minus box and table grown by it."""
    (w, d), m = SLAB, margin
    return ((w - 2 * m) * (d - 2 * m) - (BOX[0][0] + 2 * m) * (BOX[0][1] + 2 * m)
            - (TABLE[0][0] + 2 * m) * (TABLE[0][1] + 2 * m))


def _margins(res: float) -> tuple[float, float]:
    """Bounds on the margin the grid keeps from obstacles and floor edges: the agent's
    radius, give or take the cells that rasterising a boundary half-covers (floor edges
    come out up to ~1.2 cells more lenient than obstacles)."""
    r = GridConfig().agent_radius
    return r + res, r - 1.5 * res


def _as_file(mesh: trimesh.Trimesh, up: str) -> trimesh.Trimesh:
    """What a tool that stores ``up`` as its up axis would write."""
    out = mesh.copy()
    out.apply_transform(np.linalg.inv(up_rotation(up)))
    return out


def _check_stage(scene: Scene) -> None:
    g = scene.grid
    area = g.island.sum() * g.res ** 2
    # the whole slab minus box, table and the agent's radius (within rasterising's rounding)
    assert _expected_area(_margins(g.res)[0]) < area < _expected_area(_margins(g.res)[1])
    assert abs(scene.floor_z) < 1e-6
    assert g.is_navigable(4.9, 5.1) and g.is_navigable(-4.9, -5.1)  # the slab's far corners
    assert not g.is_navigable(5.4, 0.0)  # off the slab
    assert not g.is_navigable(*TABLE[1]) and not g.is_navigable(*BOX[1])
    assert not g.is_navigable(TABLE[1][0] + 0.85, TABLE[1][1])  # the table's margin


@pytest.mark.parametrize("up", UP_AXES)
def test_an_open_stage_reads_upright_and_navigable_in_every_orientation(tmp_path, caplog, up):
    path = tmp_path / f"stage_{up.replace('-', 'neg')}.glb"
    trimesh.Scene([_as_file(_stage(), up)]).export(path)
    with caplog.at_level(logging.WARNING):
        scene = Scene.load(str(path))
    _check_stage(scene)
    turned = [r.getMessage() for r in caplog.records if "reading it" in r.getMessage()]
    if up == "y":  # glTF's own convention: nothing to say
        assert not turned
    else:  # the axis chosen and how to override it
        assert len(turned) == 1 and f"reading it {up!r}-up" in turned[0]
        assert "set up_axis" in turned[0]


@pytest.mark.parametrize("up", UP_AXES)
def test_an_empty_floor_plane_reads_upright_in_every_orientation(tmp_path, up):
    plane = sheet((-2, -2, 0), (4, 0, 0), (0, 4, 0), 4)  # one-sided, facing +z
    path = tmp_path / f"plane_{up.replace('-', 'neg')}.glb"
    trimesh.Scene([_as_file(plane, up)]).export(path)
    g = Scene.load(str(path)).grid
    lo, hi = _margins(g.res)
    assert (4 - 2 * lo) ** 2 < g.island.sum() * g.res ** 2 < (4 - 2 * hi) ** 2
    assert g.is_navigable(1.5, 1.5) and g.is_navigable(-1.5, -1.5)


def test_an_enclosed_house_keeps_its_inside_only(tmp_path):
    """Walls around the slab: the strip outside them stays out, as in any house."""
    walls = [trimesh.creation.box(e, transform=move(c)) for e, c in [
        ((8.0, 0.1, 2.5), (0, -3.0, 1.25)), ((8.0, 0.1, 2.5), (0, 3.0, 1.25)),
        ((0.1, 6.0, 2.5), (-4.0, 0, 1.25)), ((0.1, 6.0, 2.5), (4.0, 0, 1.25))]]
    trimesh.util.concatenate([_stage(), *walls]).export(tmp_path / "walled.ply")
    g = Scene.load(str(tmp_path / "walled.ply")).grid
    assert g.is_navigable(0.0, 0.0) and not g.is_navigable(4.5, 0.0)
    assert not g.open and g.island.sum() * g.res ** 2 < 8 * 6
    # a room on a 30 m lawn with a shed far off: the lawn in the raster outweighs the room,
    # which stays what is navigable
    lawn = trimesh.creation.box((30, 30, 0.1), transform=move((0, 0, -0.05)))
    shed = trimesh.creation.box((1, 1, 1), transform=move((9, 0, 0.5)))
    trimesh.util.concatenate([lawn, shed, *walls]).export(tmp_path / "yard.ply")
    g = Scene.load(str(tmp_path / "yard.ply")).grid
    assert not g.open and g.is_navigable(0.0, 0.0) and not g.is_navigable(6.0, 0.0)
    assert g.island.sum() * g.res ** 2 < 8 * 6


def test_an_upright_room_with_high_cabinets_keeps_its_conventional_axis(tmp_path, caplog):
    """Top-heavy furniture (wall cabinets, a ceiling) is no reason to turn a y-up glTF."""
    room = [trimesh.creation.box(e, transform=move(c)) for e, c in [
        ((4, 3, 0.05), (0, 0, -0.025)), ((4, 3, 0.05), (0, 0, 2.625)),  # floor, ceiling
        ((4, 0.05, 2.6), (0, 1.5, 1.3)), ((4, 0.05, 2.6), (0, -1.5, 1.3)),
        ((0.05, 3, 2.6), (2, 0, 1.3)), ((0.05, 3, 2.6), (-2, 0, 1.3)),
        ((3.0, 0.4, 0.8), (0, 1.25, 2.0)), ((0.3, 0.3, 0.6), (0, 0, 2.2)),  # cabinets, lamp
        ((0.6, 0.6, 0.4), (1.0, -0.5, 0.2))]]  # a low table
    trimesh.Scene([_as_file(trimesh.util.concatenate(room), "y")]).export(tmp_path / "r.glb")
    with caplog.at_level(logging.WARNING):
        scene = Scene.load(str(tmp_path / "r.glb"))
    assert abs(scene.floor_z) < 1e-6 and not any("reading it" in r.getMessage()
                                                 for r in caplog.records)
    assert scene.grid.is_navigable(-1.0, 0.0) and not scene.grid.is_navigable(1.0, -0.5)


def _config(path, **doc):
    path.write_text(json.dumps(doc))
    return str(path)


def test_habitat_stage_configs_are_scenes(tmp_path, caplog):
    trimesh.Scene([_stage()]).export(tmp_path / "stage_z.glb")
    z = _config(tmp_path / "z.stage_config.json", render_asset="stage_z.glb", up=[0, 0, 1],
                front=[0, 1, 0], requires_lighting=True, collision_asset="stage_z.glb")
    with caplog.at_level(logging.WARNING):
        _check_stage(Scene.load(z))  # an explicit up: no turning
    msgs = [r.getMessage() for r in caplog.records]
    assert not any("reading it" in m for m in msgs)
    assert sum("ignoring stage-config keys ['collision_asset', 'requires_lighting']" in m
               for m in msgs) == 1
    # y-up at half size, scaled back by the config
    small = _as_file(_stage(), "y")
    small.apply_scale(0.5)
    (tmp_path / "assets").mkdir()
    trimesh.Scene([small]).export(tmp_path / "assets" / "half.glb")
    (tmp_path / "stages").mkdir()
    y = _config(tmp_path / "stages" / "half.stage_config.json", render_asset="../assets/half.glb",
                up=[0, 1, 0], front=[0, 0, -1], scale=2)
    _check_stage(Scene.load(y))
    y3 = _config(tmp_path / "stages" / "cm.stage_config.json", render_asset="../assets/half.glb",
                 up=[0, 1, 0], front=[0, 0, -1], scale=[0.5, 0.5, 0.5], units_to_meters=4.0)
    _check_stage(Scene.load(y3))
    # a directory of them is a source; the mesh a config names is listed through it only
    assert resolve_scenes(str(tmp_path)) == (z,)
    assert resolve_scenes(str(tmp_path / "stages")) == (y3, y)


def test_stage_config_defaults_are_habitat_sims_by_asset_and_origin_moves_it(tmp_path):
    """Without up/front, habitat-sim reads a .glb as z-up (front +y), other meshes y-up
    (front -z); ``origin`` (Habitat's world frame) moves the stage."""
    trimesh.Scene([_stage()]).export(tmp_path / "z.glb")
    _check_stage(Scene.load(_config(tmp_path / "a.stage_config.json", render_asset="z.glb")))
    _as_file(_stage(), "y").export(tmp_path / "y.ply")
    _check_stage(Scene.load(_config(tmp_path / "b.stage_config.json", render_asset="y.ply")))
    # Habitat's (x, y, z) = (1, 0, 2) is memnav's (1, -2, 0)
    moved = Scene.load(_config(tmp_path / "c.stage_config.json", render_asset="z.glb",
                               origin=[1.0, 0.0, 2.0])).grid
    (tx, ty), (bx, by) = TABLE[1], BOX[1]
    assert not moved.is_navigable(tx + 1, ty - 2) and not moved.is_navigable(bx + 1, by - 2)
    assert moved.is_navigable(tx, ty) and moved.is_navigable(5.9, -7.0)
    with pytest.raises(ValueError, match=r"up \[0, 0, 1\] and front \[0, 0, -1\] \(habitat-sim's "
                                         r"default for a \.ply mesh\) must be perpendicular"):
        Scene.load(_config(tmp_path / "d.stage_config.json", render_asset="y.ply", up=[0, 0, 1]))


@pytest.mark.parametrize("doc, message", [
    ({"up": [0, 0, 1]}, "render_asset: expected the stage's mesh file"),
    ({"render_asset": "gone.glb"}, "render_asset 'gone.glb': no such file"),
    ({"render_asset": "s.glb", "up": [0, 0.7, 0.7]}, r"up: expected an axis-aligned vector"),
    ({"render_asset": "s.glb", "up": [0, 0, 1], "front": [0, 0, -1]},
     r"up \[0, 0, 1\] and front \[0, 0, -1\] must be perpendicular"),
    ({"render_asset": "s.glb", "origin": [0, 1]}, "origin: expected three numbers"),
    ({"render_asset": "s.glb", "scale": [1, 0, 1]}, "scale: expected a positive number or three"),
    ({"render_asset": "s.glb", "units_to_meters": -1}, "units_to_meters: expected a positive"),
])
def test_bad_stage_configs_name_file_and_key(tmp_path, doc, message):
    trimesh.Scene([_stage()]).export(tmp_path / "s.glb")
    path = _config(tmp_path / "bad.stage_config.json", **doc)
    with pytest.raises(ValueError, match=r"bad\.stage_config\.json: " + message):
        Scene.load(path)


def test_stage_axes_land_where_habitat_puts_them():
    """Habitat turns a stage so that its ``up`` is world +y and its ``front`` world -z;
    memnav's turn of the same file, read through the episode frame map, agrees."""
    rng = np.random.default_rng(0)
    axes = {a: np.eye(3)["xyz".index(a[-1])] * (-1 if a[0] == "-" else 1) for a in UP_AXES}
    for up in UP_AXES:
        for front in UP_AXES:
            if up[-1] == front[-1]:
                continue
            u, f = axes[up], axes[front]
            habitat = np.stack([np.cross(f, u), u, -f])  # rows: where x_h, y_h, z_h come from
            ours = up_rotation(up, front)[:3, :3]
            assert np.linalg.det(ours) == pytest.approx(1.0)
            for p in rng.normal(size=(3, 3)):
                assert np.allclose(from_habitat_position(list(habitat @ p)), ours @ p)
    assert np.allclose(up_rotation("y", "-z"), up_rotation("y"))  # Habitat's default frame


@pytest.mark.parametrize("mesh, name", [
    (trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]), "tri.ply"),
    (trimesh.Trimesh([[0, 0, 0], [0.3, 0, 0], [0.3, 0.3, 0], [0, 0.3, 0]],
                     [[0, 1, 2], [0, 2, 3]]), "quad.obj"),
])
def test_a_mesh_too_small_to_stand_on_has_no_navigable_area(tmp_path, mesh, name):
    mesh.export(tmp_path / name)
    with pytest.raises(ValueError, match=rf"scene \S*{name}: scene has no navigable area"):
        Scene.load(str(tmp_path / name))



def test_preview_of_a_lone_triangle_is_one_line_and_writes_nothing(tmp_path, capsys):
    from memnav.envs import preview

    trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]).export(tmp_path / "tri.ply")
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as e:
        preview.main(["--scene", str(tmp_path / "tri.ply"), "--out", str(out)])
    assert e.value.code == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ")
    assert "tri.ply" in lines[0] and "no navigable area" in lines[0]
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["tri.ply"]
