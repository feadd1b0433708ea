import math

import mujoco
import numpy as np
import pytest

from memnav.envs.builder import build_model, make_data
from memnav.envs.layout import generate_house
from memnav.envs.navgrid import GridConfig, NavGrid


def _scene(boxes):
    """An MJCF world of static boxes given as (x0, y0, x1, y1), 2 m tall."""
    geoms = "".join(
        f'<geom type="box" pos="{(a + c) / 2} {(b + d) / 2} 1" size="{(c - a) / 2} {(d - b) / 2} 1"/>'
        for a, b, c, d in boxes)
    model = mujoco.MjModel.from_xml_string(f"<mujoco><worldbody>{geoms}</worldbody></mujoco>")
    return model, make_data(model)


def _room(w, d, t=0.1):
    return [(-t, -t, w + t, 0), (-t, d, w + t, d + t), (-t, 0, 0, d), (w, 0, w + t, d)]


EXACT = GridConfig(agent_radius=0.0)


def test_straight_corridor():
    grid = NavGrid.from_model(*_scene(_room(10.0, 1.0)), GridConfig(agent_radius=0.18))
    assert grid.geodesic((1.0, 0.5), (9.0, 0.5)) == pytest.approx(8.0, rel=0.02)


def test_l_shaped_corridor_around_a_corner():
    # corridor along x (y in [0, 1]) turning north at x in [9, 10]; inner corner at (9, 1)
    boxes = [(-0.1, -0.1, 10.1, 0), (-0.1, 0, 0, 1), (0, 1, 9, 1.1), (10, 0, 10.1, 10),
             (8.9, 1.1, 9, 10), (9, 10, 10, 10.1)]
    grid = NavGrid.from_model(*_scene(boxes), EXACT)
    start, goal, corner = (1.0, 0.5), (9.5, 9.0), (9.0, 1.1)
    expected = math.dist(start, corner) + math.dist(corner, goal)
    assert grid.geodesic(start, goal) == pytest.approx(expected, rel=0.02)


def test_detour_around_a_wall():
    boxes = _room(10.0, 10.0) + [(4.95, 0.0, 5.05, 6.0)]
    grid = NavGrid.from_model(*_scene(boxes), EXACT)
    expected = 2 * math.hypot(1.95, 3.0) + 0.1
    assert grid.geodesic((3.0, 3.0), (7.0, 3.0)) == pytest.approx(expected, rel=0.02)
    assert math.dist((3.0, 3.0), (7.0, 3.0)) < expected - 2  # the wall really is in the way


def test_a_cached_distance_field_equals_a_fresh_one_and_cannot_be_changed():
    from memnav.envs.navgrid import FIELD_CACHE

    boxes = _room(10.0, 10.0) + [(4.95, 0.0, 5.05, 6.0)]
    grid = NavGrid.from_model(*_scene(boxes), EXACT)
    fresh = NavGrid.from_model(*_scene(boxes), EXACT)
    first = grid.distance_field(3.0, 3.0)
    again = grid.distance_field(3.01, 3.01)  # the same cell: the kept field
    assert np.shares_memory(first.data, again.data)
    want = fresh.distance_field(3.0, 3.0)
    assert np.array_equal(again.mask, want.mask)
    assert np.array_equal(again.filled(np.inf), want.filled(np.inf))
    with pytest.raises(ValueError, match="read-only"):
        again[10, 10] = 0.0
    # a bounded cache: the oldest cells' fields are dropped, and march again equal
    for k in range(FIELD_CACHE):
        grid.distance_field(1.0 + 0.1 * k, 8.0)
    assert len(grid._fields) == FIELD_CACHE and (grid.to_cell(3.0, 3.0)) not in grid._fields
    assert np.array_equal(grid.distance_field(3.0, 3.0).filled(np.inf), want.filled(np.inf))
    assert grid.geodesic((3.0, 3.0), (7.0, 3.0)) == fresh.geodesic((3.0, 3.0), (7.0, 3.0))


def test_grid_from_a_house_blocks_walls_and_opens_doors():
    spec = generate_house(5)
    model = build_model(spec)
    grid = NavGrid.from_model(model, make_data(model))
    for door in spec.doors:
        assert grid.is_navigable(door.x, door.y), "doorways are passable"
    room = spec.rooms[0]
    assert not grid.is_navigable(room.x1, room.y0 + 0.05)  # inside the wall corner
    # every room has navigable floor on the one island
    for r in spec.rooms:
        i0, j0 = grid.to_cell(r.x0, r.y0)
        i1, j1 = grid.to_cell(r.x1, r.y1)
        assert grid.island[i0:i1, j0:j1].mean() > 0.2
    field = grid.distance_field(*spec.rooms[0].centre)
    assert np.isfinite(field.compressed()).all() and field.compressed().min() >= 0


def test_off_island_and_empty_scenes_are_clear_errors():
    grid = NavGrid.from_model(*_scene(_room(4.0, 4.0)))
    with pytest.raises(ValueError, match="not on the navigable island"):
        grid.distance_field(-5.0, -5.0)
    with pytest.raises(ValueError, match="no navigable area"):
        NavGrid.from_model(*_scene(_room(0.3, 0.3)))


def test_open_scene_may_use_outdoor_space():
    scene = _scene([(0.0, 0.0, 1.0, 1.0)])  # one block, no walls around
    with pytest.raises(ValueError, match="no navigable area"):
        NavGrid.from_model(*scene)
    grid = NavGrid.from_model(*scene, enclosed_only=False)
    assert grid.is_navigable(-0.22, 0.5) and not grid.is_navigable(0.5, 0.5)
