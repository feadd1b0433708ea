import mujoco
import numpy as np
import pytest

from memnav.envs import builder
from memnav.envs.builder import build_model, geom_counts, make_data, room_wall_boxes
from memnav.envs.layout import generate_house


def test_walls_are_a_few_boxes_per_room(house3, model3):
    counts = geom_counts(model3)
    assert counts["wall"] == len(house3.rooms)  # one UV-mapped mesh of boxes per room
    assert counts["floor"] == len(house3.rooms) and counts["ceiling"] == 1
    for i, _ in enumerate(house3.rooms):
        n_doors = sum(i in (d.a, d.b) for d in house3.doors)
        assert len(room_wall_boxes(house3, i)) == 4 + 2 * n_doors  # split + lintel per door
    assert model3.ngeom < 400


def test_model_is_static_and_visual_only(model3):
    assert model3.nv == 0 and model3.nu == 0
    assert not model3.geom_contype.any() and not model3.geom_conaffinity.any()
    assert model3.nlight == len(generate_house(3).lights)


def test_materials_are_shared(house3, model3):
    # one MuJoCo material per distinct (material, mapping), however many geoms use it
    flat = {house3.exterior_material, house3.ceiling_material}
    for r in house3.rooms:
        flat |= {r.floor_material, r.wall_material}
    cube = {m for f in house3.furniture for m in f.materials}
    # batched furniture boxes tile their materials per metre: a flat copy of each too
    assert model3.nmat == len(flat | cube) + len(cube) == model3.ntex


def _ray(model, data, start, direction):
    geomid = np.array([-1], np.int32)
    dist = mujoco.mj_ray(model, data, np.asarray(start, float), np.asarray(direction, float),
                         None, 1, -1, geomid)
    return dist, int(geomid[0])


def test_doors_are_open_and_walls_closed(house3, model3):
    data = make_data(model3)
    door = house3.doors[0]
    t = house3.wall_thickness
    n = np.array([0.0, 1.0, 0.0]) if door.axis == "x" else np.array([1.0, 0.0, 0.0])
    centre = np.array([door.x, door.y, 1.0])
    dist, _ = _ray(model3, data, centre - 0.3 * n, n)  # through the doorway
    assert dist == -1 or dist > 0.3 + t
    along = np.array([1.0, 0.0, 0.0]) if door.axis == "x" else np.array([0.0, 1.0, 0.0])
    beside = centre + along * (door.width / 2 + 0.1) - 0.3 * n
    dist, geom = _ray(model3, data, beside, n)  # just beside the opening: wall
    assert 0.3 - t / 2 - 1e-3 <= dist <= 0.3 + 1e-3
    assert mujoco.mj_id2name(model3, mujoco.mjtObj.mjOBJ_GEOM, geom).startswith("wall")
    above = centre + np.array([0, 0, door.height + 0.1 - 1.0]) - 0.3 * n
    dist, geom = _ray(model3, data, above, n)  # the lintel
    assert 0 < dist <= 0.3 + 1e-3


def test_material_limit_has_a_clear_error(monkeypatch, house3):
    monkeypatch.setattr(builder, "MAX_MATERIALS", 5)
    with pytest.raises(ValueError, match=r"house uses \d+ materials.*at most 5"):
        build_model(house3)


def test_furniture_bodies_sit_on_the_floor(house3, model3):
    data = make_data(model3)
    for i in range(model3.ngeom):
        name = mujoco.mj_id2name(model3, mujoco.mjtObj.mjOBJ_GEOM, i)
        if name.startswith("furniture"):
            # lowest point of the geom's bounding box is at or above the floor
            assert data.geom_xpos[i, 2] - model3.geom_aabb[i, 5] >= -1e-3, name
        elif name.startswith("batch"):  # a mesh: its lowest vertex
            mesh = model3.geom_dataid[i]
            adr, num = model3.mesh_vertadr[mesh], model3.mesh_vertnum[mesh]
            world = data.geom_xpos[i] + model3.mesh_vert[adr:adr + num] @ \
                data.geom_xmat[i].reshape(3, 3).T
            assert world[:, 2].min() >= -1e-3, name


@pytest.mark.parametrize("seed", [3, 5])
def test_static_batching_keeps_the_geometry_in_fewer_geoms(seed):
    """A room's furniture boxes of one look become one mesh: far fewer geoms, the same shapes
    (the navigation raster is identical, and rays through the house hit at the same
    distances)."""
    from memnav.envs.builder import VisualConfig
    from memnav.envs.navgrid import NavGrid

    spec = generate_house(seed)
    plain, batched = (build_model(spec, VisualConfig(batch_furniture=b)) for b in (False, True))
    from memnav.envs import furniture as F

    counts = geom_counts(batched)
    boxes = [(item.room, p.rgba or item.materials[min(p.mat, len(item.materials) - 1)])
             for item in spec.furniture if item.kind != "mesh"
             for p in F.parts(item.kind, item.size) if p.type == "box"]
    assert counts["batch"] == len(set(boxes)) < len(boxes)  # one mesh per (room, look)
    assert counts.get("furniture", 0) == geom_counts(plain)["furniture"] - len(boxes)
    names = [mujoco.mj_id2name(batched, mujoco.mjtObj.mjOBJ_GEOM, g) for g in range(batched.ngeom)]
    assert all(int(n.split("_")[1]) < len(spec.rooms) for n in names if n.startswith("batch"))
    grids = [NavGrid.from_model(m, make_data(m)) for m in (plain, batched)]
    # the navigable island is the same; a mesh's raster differs from a box's only at cell edges
    # of furniture (a few cells, none reachable)
    assert np.array_equal(grids[0].island, grids[1].island)
    assert (grids[0].free != grids[1].free).mean() < 0.01
    rng = np.random.default_rng(seed)
    w, d = spec.footprint
    hits = 0
    for _ in range(300):
        start = np.array([rng.uniform(0.2, w - 0.2), rng.uniform(0.2, d - 0.2),
                          rng.uniform(0.05, 2.0)])
        a = rng.uniform(0, 2 * np.pi)
        direction = np.array([np.cos(a), np.sin(a), rng.uniform(-0.5, 0.5)])
        d0 = _ray(plain, make_data(plain), start, direction)[0]
        d1 = _ray(batched, make_data(batched), start, direction)[0]
        assert d0 == pytest.approx(d1, abs=1e-4)  # mesh vertices are float32
        hits += d0 > 0
    assert hits > 200


def test_box_meshes_face_outward_with_uvs_in_metres_along_their_faces():
    """Every triangle of ``box_mesh`` winds counter-clockwise seen from outside (its edges'
    cross product points along its vertices' normal, away from the box), and each vertex's
    UV is its two in-face coordinates."""
    rng = np.random.default_rng(0)
    boxes = []
    for _ in range(20):
        lo = rng.uniform(-3, 3, 3)
        boxes.append((tuple(lo), tuple(lo + rng.uniform(0.05, 2, 3))))
    verts, faces, uvs, normals = builder.box_mesh(boxes)
    assert verts.shape == (20 * 24, 3) and faces.shape == (20 * 12, 3)
    tri = verts[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n = normals[faces[:, 0]]
    assert np.all(np.einsum("ij,ij->i", cross, n) > 0)
    centre = np.repeat([(np.add(lo, hi) / 2) for lo, hi in boxes], 12, 0)
    assert np.all(np.einsum("ij,ij->i", tri.mean(1) - centre, n) > 0)  # n points away
    axis = np.abs(normals).argmax(1)
    for k in range(len(verts)):
        assert tuple(uvs[k]) == tuple(np.delete(verts[k], axis[k]))
