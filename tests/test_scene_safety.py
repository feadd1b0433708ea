"""Users' scene files that could harm or mislead: meshes with non-finite vertices (dropped,
warned, refused when nothing is left) and MJCF files reaching outside their folder (refused
unless the user allows it)."""

import logging
import os

import numpy as np
import pytest
import trimesh

from memnav.bench.scan import sheet
from memnav.envs.assets import load_file
from memnav.envs.assets.fingerprint import scene_files
from memnav.envs.assets.mesh_scene import MeshSceneConfig, mesh_spec
from memnav.envs.assets.mjcf import ALLOW_ENV
from memnav.envs.scene_ids import load_model

# --- non-finite vertices


def _floor_with_bad_vertices() -> tuple[trimesh.Trimesh, int]:
    """A 4 x 4 m floor (25 vertices, 32 triangles) with a NaN and an inf vertex inside it,
    and how many triangles use them."""
    m = sheet((-2, -2, 0), (4, 0, 0), (0, 4, 0), 4)
    v = m.vertices.copy()
    v[12], v[13] = (np.nan, 0, 0), (0, np.inf, 0)  # the centre and a neighbour
    return trimesh.Trimesh(v, m.faces, process=False), int(np.isin(m.faces, [12, 13]).any(1).sum())


@pytest.mark.parametrize("name", ["floor.glb", "floor.ply", "floor.obj"])
def test_non_finite_vertices_are_dropped_with_a_warning(tmp_path, caplog, name):
    mesh, bad = _floor_with_bad_vertices()
    path = tmp_path / name
    (trimesh.Scene([mesh]) if name.endswith(".glb") else mesh).export(path)
    with caplog.at_level(logging.WARNING):
        spec, floor = mesh_spec(path, MeshSceneConfig(up_axis="z"))
    model = spec.compile()
    assert np.isfinite(model.mesh_vert).all() and model.mesh_facenum.sum() == 32 - bad
    said = [r.getMessage() for r in caplog.records if "not finite" in r.getMessage()]
    assert said == [f"{path}: dropped 2 vertices that are not finite (NaN/inf) and the {bad} "
                    "faces using them"]
    assert abs(floor) < 1e-9


def test_a_mesh_with_nothing_finite_is_refused(tmp_path):
    bad = trimesh.Trimesh(np.full((4, 3), np.nan), [[0, 1, 2], [0, 2, 3]], process=False)
    trimesh.Scene([bad]).export(tmp_path / "nan.glb")
    with pytest.raises(ValueError, match=r"nan\.glb: no triangles left: all 2 faces use "
                                         r"vertices that are not finite \(NaN/inf\)$"):
        mesh_spec(tmp_path / "nan.glb")


def test_a_node_placed_at_nan_is_dropped_with_a_warning(tmp_path, caplog):
    floor = sheet((-2, -2, 0), (4, 0, 0), (0, 4, 0), 4)
    scene = trimesh.Scene()
    scene.add_geometry(floor, node_name="floor")
    scene.add_geometry(floor.copy(), node_name="lost", transform=np.diag([np.nan, 1, 1, 1]))
    scene.export(tmp_path / "two.glb")
    with caplog.at_level(logging.WARNING), np.errstate(invalid="ignore"):
        spec, _ = mesh_spec(tmp_path / "two.glb", MeshSceneConfig(up_axis="z"))
    assert spec.compile().mesh_facenum.sum() == 32
    assert any("two.glb: node 'lost': dropped its 32 faces" in r.getMessage()
               for r in caplog.records)


# --- MJCF references outside the scene's folder


def _stl(path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    trimesh.creation.box((0.2, 0.2, 0.2)).export(path)


def _png(path) -> None:
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    Image.new("RGB", (4, 4), (90, 90, 90)).save(path)


def _world(folder, body: str, compiler: str = "", name: str = "scene.xml"):
    """An MJCF world in ``folder``: a floor plane, ``body`` inside <mujoco>."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text(f'<mujoco>{compiler}{body}<worldbody><geom type="plane" size="3 3 0.1"/>'
                    "</worldbody></mujoco>")
    return path


@pytest.fixture
def outside(tmp_path, monkeypatch):
    """A folder beside the scene's (``shared/``) holding a mesh, a texture and an MJCF part."""
    monkeypatch.delenv(ALLOW_ENV, raising=False)
    _stl(tmp_path / "shared" / "chair.stl")
    _png(tmp_path / "shared" / "wood.png")
    (tmp_path / "shared" / "part.xml").write_text(
        '<mujoco><asset><mesh name="p" file="chair.stl"/></asset></mujoco>')
    return tmp_path / "shared"


MESH = '<asset><mesh name="c" file="{}"/></asset>'


@pytest.mark.parametrize("body, compiler, attr, target", [
    ('<include file="../shared/part.xml"/>', "", "<include file='../shared/part.xml'>",
     "part.xml"),
    (MESH.format("../shared/chair.stl"), "", "<mesh file='../shared/chair.stl'>", "chair.stl"),
    (MESH.format("{abs}/chair.stl"), "", "<mesh file='{abs}/chair.stl'>", "chair.stl"),
    (MESH.format("chair.stl"), '<compiler meshdir="../shared"/>', "<mesh file='chair.stl'>",
     "chair.stl"),
    (MESH.format("chair.stl"), '<compiler assetdir="{abs}"/>', "<mesh file='chair.stl'>",
     "chair.stl"),
    ('<asset><texture name="w" type="2d" file="wood.png"/></asset>',
     '<compiler texturedir="../shared"/>', "<texture file='wood.png'>", "wood.png"),
    ('<asset><texture name="s" type="cube" fileright="../shared/wood.png" '
     'fileleft="../shared/wood.png" fileup="../shared/wood.png" filedown="../shared/wood.png" '
     'filefront="../shared/wood.png" fileback="../shared/wood.png"/></asset>', "",
     "<texture fileright='../shared/wood.png'>", "wood.png"),
])
def test_mjcf_references_outside_the_folder_are_refused(tmp_path, outside, body, compiler,
                                                         attr, target):
    body, compiler, attr = (s.replace("{abs}", str(outside)) for s in (body, compiler, attr))
    path = _world(tmp_path / "scene", body, compiler)
    with pytest.raises(ValueError) as e:
        load_file(path)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(f"{path}: {attr} resolves to ")
    assert f"{outside / target}, outside the scene's folder {path.parent}" in msg
    assert f"set {ALLOW_ENV}=1" in msg
    assert load_file(path, allow_outside=True).model.nbody  # the user's call: it loads


def test_an_included_file_and_a_symlink_cannot_lead_out(tmp_path, outside):
    scene = tmp_path / "scene"
    (scene / "parts").mkdir(parents=True)
    # an included file (inside) whose mesh lies outside: named with the included file
    (scene / "parts" / "a.xml").write_text(
        '<mujoco><asset><mesh name="a" file="../../shared/chair.stl"/></asset></mujoco>')
    path = _world(scene, '<include file="parts/a.xml"/>')
    with pytest.raises(ValueError, match=rf"^{path}: {scene / 'parts' / 'a.xml'}: <mesh file="
                                         r"'\.\./\.\./shared/chair\.stl'> resolves to "):
        load_file(path)
    # a symlink inside pointing out counts as outside
    os.symlink(outside / "chair.stl", scene / "linked.stl")
    path = _world(scene, MESH.format("linked.stl"), name="linked.xml")
    with pytest.raises(ValueError, match=rf"<mesh file='linked\.stl'> resolves to "
                                         rf"{outside / 'chair.stl'}, outside"):
        load_file(path)
    # a sub-model (<model file>) is checked too
    (scene / "sub.xml").write_text(
        f'<mujoco><asset><mesh name="x" file="{outside / "chair.stl"}"/></asset></mujoco>')
    path = _world(scene, '<asset><model name="m" file="sub.xml"/></asset>', name="outer.xml")
    with pytest.raises(ValueError, match=rf"{scene / 'sub.xml'}: <mesh file="):
        load_file(path)


def test_mjcf_inside_its_folder_loads_and_its_files_are_followed(tmp_path, outside):
    scene = tmp_path / "scene"
    _stl(scene / "meshes" / "chair.stl")
    _stl(scene / "parts" / "lamp.stl")  # beside the included file that names it
    _png(scene / "tex" / "wood.png")
    (scene / "parts" / "a.xml").write_text(
        '<mujoco><asset><mesh name="l" file="lamp.stl"/></asset></mujoco>')
    # "--" in a comment: ElementTree cannot parse it, MuJoCo can; references still checked
    path = _world(scene, '<!-- a -- b --><include file="parts/a.xml"/><asset>'
                  '<mesh name="c" file="chair.stl"/><texture name="w" type="2d" file="wood.png"/>'
                  '</asset>', '<compiler meshdir="meshes" texturedir="./tex/"/>')
    assert load_file(path).model.nmesh == 2
    assert sorted(p.name for p in scene_files(str(path))) == [
        "a.xml", "chair.stl", "lamp.stl", "scene.xml", "wood.png"]
    bad = _world(scene, '<!-- a -- b -->' + MESH.format("../shared/chair.stl"), name="bad.xml")
    with pytest.raises(ValueError, match="<mesh file='../shared/chair.stl'> resolves to"):
        load_file(bad)


def test_the_environment_allows_outside_references_for_every_entry_point(tmp_path, outside,
                                                                          monkeypatch):
    path = _world(tmp_path / "scene", MESH.format("../shared/chair.stl"))
    with pytest.raises(ValueError, match="outside the scene's folder"):
        load_model(str(path))  # a scene id, as every entry point takes it
    monkeypatch.setenv(ALLOW_ENV, "1")
    assert load_model(str(path)).model.nmesh == 1
    with pytest.raises(ValueError, match="outside the scene's folder"):
        load_file(path, allow_outside=False)  # an explicit no wins over the environment
    monkeypatch.setenv(ALLOW_ENV, "sure")
    with pytest.raises(ValueError, match=rf"^{ALLOW_ENV}='sure': expected 1 "):
        load_file(path)
