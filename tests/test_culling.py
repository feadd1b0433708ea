"""Render culling: by room visibility and per-view frustum, without changing what is drawn."""

from dataclasses import replace

import numpy as np
import pytest

from memnav.envs.house import Door, HouseSpec, Room
from memnav.envs.render import CameraConfig, PanoramaRenderer
from memnav.envs.scene import Scene
from memnav.envs.visibility import geom_rooms, visible_rooms


def _row_of_rooms(n: int, doors: list[tuple[int, int, float]], width: float = 0.8) -> HouseSpec:
    """``n`` rooms 3 m x 3 m in a row along x; doors (a, b, y), ``width`` wide, on their
    shared walls."""
    rooms = [Room("living", 3.0 * i, 0.0, 3.0 * (i + 1), 3.0, "wood_planks_00", "plaster_00")
             for i in range(n)]
    ds = [Door(a, b, "y", 3.0 * max(a, b), y, width, 2.1) for a, b, y in doors]
    return HouseSpec(seed=None, footprint=[3.0 * n, 3.0], wall_height=2.6, wall_thickness=0.12,
                     rooms=rooms, doors=ds, furniture=[], lights=[],
                     exterior_material="plaster_00", ceiling_material="plaster_00")


def test_rooms_see_through_aligned_doors_and_not_through_walls():
    """Four rooms in a row, doors at x = 3, 6, 9 and heights y = 1.5, 2.5, 0.6 (0.8 m wide).
    Two doors always let a line through (from a door's edge it can aim at any point of the next
    one), so each room sees two rooms on; the line through all three would have to climb from
    door 1 to door 2 and fall to door 3: rooms 0 and 3 do not see each other. A wall without a
    door hides everything behind it."""
    row = visible_rooms(_row_of_rooms(4, [(0, 1, 1.5), (1, 2, 2.5), (2, 3, 0.6)]))
    assert row[0] == {0, 1, 2} and row[3] == {1, 2, 3}
    assert row[1] == row[2] == {0, 1, 2, 3}
    walled = visible_rooms(_row_of_rooms(3, [(0, 1, 1.5)]))
    assert walled[0] == walled[1] == {0, 1} and walled[2] == {2}


def test_a_line_cannot_turn_a_corner_twice():
    """Rooms 0 1 / 3 2 in a 2 x 2 grid, doors 0-1 (x = 3), 1-2 (y = 3), 2-3 (x = 3): a sight line
    from room 0 through doors 0-1 and 1-2 runs right and up, and would have to turn back left
    to pass door 2-3, so room 3 is hidden from room 0 (and room 0 from room 3); rooms 1 and 2
    see everything."""
    rooms = [Room("living", x0, y0, x0 + 3, y0 + 3, "wood_planks_00", "plaster_00")
             for x0, y0 in ((0, 0), (3, 0), (3, 3), (0, 3))]
    doors = [Door(0, 1, "y", 3.0, 1.5, 0.8, 2.1), Door(1, 2, "x", 4.5, 3.0, 0.8, 2.1),
             Door(2, 3, "y", 3.0, 4.5, 0.8, 2.1)]
    spec = HouseSpec(seed=None, footprint=[6.0, 6.0], wall_height=2.6, wall_thickness=0.12,
                     rooms=rooms, doors=doors, furniture=[], lights=[],
                     exterior_material="plaster_00", ceiling_material="plaster_00")
    seen = visible_rooms(spec)
    assert seen[0] == {0, 1, 2} and seen[3] == {1, 2, 3}
    assert seen[1] == seen[2] == {0, 1, 2, 3}


def test_rays_dropped_at_their_wall_see_what_rays_marched_to_the_end_see(monkeypatch):
    """Marching blocks of steps and dropping the rays that met a wall gives the rooms of
    marching every ray over every step (one block), on generated houses."""
    from memnav.envs import visibility
    from memnav.envs.layout import generate_house

    specs = [generate_house(seed) for seed in (0, 5, 11)]
    blocked = [visibility.visible_through_doors(s) for s in specs]
    monkeypatch.setattr(visibility, "CAST_BLOCK", 100_000)
    assert [visibility.visible_through_doors(s) for s in specs] == blocked
    assert any(len(seen) > 2 for rooms in blocked for through in rooms
               for seen in through.values())  # some rooms see beyond their door's two


def test_geoms_belong_to_their_rooms():
    scene = Scene.load("house_000005")
    rooms = geom_rooms(scene.model, scene.spec)
    names = [scene.model.geom(g).name for g in range(scene.model.ngeom)]
    for g, name in enumerate(names):
        if name.startswith(("floor_", "wall_", "batch_")):
            assert rooms[g] == int(name.split("_")[1])
        elif name.startswith("furniture_"):
            assert rooms[g] == scene.spec.furniture[int(name.split("_")[1])].room
        else:
            assert rooms[g] == -1, name
    assert (rooms >= 0).sum() > 0.9 * len(rooms)


@pytest.mark.parametrize("scene_id", ["house_000005", "house_000011", "house_000003",
                                      "assets/scenes/corridor_house.json"])
def test_culled_panoramas_equal_unculled_ones(scene_id):
    """At random poses (and headings) in several houses, the culled renderer draws at least
    99.9 % of pixels identically (in practice all) and draws fewer geoms."""
    scene = Scene.load(scene_id)
    cam = CameraConfig(views=4, height=64, width=64)
    full = PanoramaRenderer(scene.model, replace(cam, cull=False), scene.data, scene.spec)
    culled = PanoramaRenderer(scene.model, cam, scene.data, scene.spec)
    rng = np.random.default_rng(0)
    free = np.argwhere(scene.grid.island)
    same = total = 0
    drawn = []
    try:
        for _ in range(25):
            x, y = scene.grid.to_world(*free[rng.integers(len(free))])
            yaw = rng.uniform(0, 2 * np.pi)
            a, b = full.render(x, y, yaw), culled.render(x, y, yaw)
            eq = (a == b).all(-1)
            same, total = same + eq.sum(), total + eq.size
            drawn.append(culled.scene.ngeom)  # the last view's geoms
        assert culled._table is not None and full._table is None
        assert same / total >= 0.999
        assert np.mean(drawn) < full.scene.ngeom
    finally:
        full.close()
        culled.close()


def test_scenes_without_rooms_are_culled_by_frustum_only(tmp_path):
    """A mesh scene (no HouseSpec) draws the same with frustum culling on."""
    scene = Scene.load("assets/scenes/two_rooms.xml")
    assert scene.spec is None
    cam = CameraConfig(views=4, height=48, width=48)
    full = PanoramaRenderer(scene.model, replace(cam, cull=False), scene.data)
    culled = PanoramaRenderer(scene.model, cam, scene.data)
    try:
        free = np.argwhere(scene.grid.island)
        for k in range(0, len(free), max(1, len(free) // 8)):
            x, y = scene.grid.to_world(*free[k])
            assert np.array_equal(full.render(x, y, 0.3 * k), culled.render(x, y, 0.3 * k))
    finally:
        full.close()
        culled.close()
