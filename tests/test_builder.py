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
    assert model3.nmat == len(flat) + len(cube) == model3.ntex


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
