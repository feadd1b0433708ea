"""The up-axis rule on a corpus of stage shapes built here: a flat slab, uneven terrain, ramps,
a split level and a room with wall cabinets, each stored in all six orientations as a .glb
(read y-up by glTF's convention, so five of the six must be turned). Each must come back
upright (the axis it was stored with) with the navigable area worked out from its shape."""

import logging
import math
import re
from typing import Callable

import numpy as np
import pytest
import trimesh
from trimesh.transformations import translation_matrix as move

from memnav.bench.scan import sheet
from memnav.envs.assets.mesh_scene import UP_AXES, MeshSceneConfig, _plausible, up_rotation
from memnav.envs.navgrid import GridConfig
from memnav.envs.scene import Scene

R = GridConfig().agent_radius


def _grown(w: float, d: float, m: float) -> float:
    """Area of a w x d rectangle grown by m (its Minkowski sum with a disk)."""
    return w * d + 2 * m * (w + d) + math.pi * m * m


def _quad(a, b, c, d) -> trimesh.Trimesh:
    """A one-sided quad a-b-c-d, facing (b - a) x (d - a)."""
    return trimesh.Trimesh([a, b, c, d], [[0, 1, 2], [0, 2, 3]], process=False)


# --- shapes: z-up, floor at z = 0; each with its expected navigable area for a margin m

def slab() -> trimesh.Trimesh:
    """A scanned 8 x 6 m slab: its top and its 0.2 m edges (a scan sees no underside)."""
    edges = [_quad((x0, y0, 0), (x0, y0, -0.2), (x1, y1, -0.2), (x1, y1, 0))
             for (x0, y0), (x1, y1) in [((-4, -3), (4, -3)), ((4, -3), (4, 3)),
                                        ((4, 3), (-4, 3)), ((-4, 3), (-4, -3))]]
    return trimesh.util.concatenate([sheet((-4, -3, 0), (8, 0, 0), (0, 6, 0), 4), *edges])


def slab_area(m: float) -> float:
    return (8 - 2 * m) * (6 - 2 * m)


def terrain_height(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """A plain (-5 <= x <= 4, y <= 8.5, 2 cm ripples) with a basin sinking west of it to
    -0.8 m (in its north half down a steep bank into a trough) and hills rising east and
    north of it to about +0.8 m. Both leave the plain at 0.4 m per metre, so the first
    0.5 m cell beside it is off the floor (dropping past the floor tolerance, or rising into
    the agent's height band)."""
    d = np.clip(-5 - x, 0, None)  # into the basin
    south = -0.4 * np.minimum(d, 1) - 0.095 * np.clip(d - 1, 0, 4)
    north = -0.4 * np.minimum(d, 1) - 0.05 * np.clip(d - 1, 0, 1.5) + 0.1 * np.clip(d - 3, 0, 2) \
        - 0.3 * np.clip((d - 2.5) / 0.5, 0, 1)  # a bank, then a trough's far side
    e, f = np.clip(x - 4, 0, None), np.clip(y - 8.5, 0, None)  # into the hills
    east = 0.4 * np.minimum(e, 1) + 0.056 * np.clip(e - 1, 0, 5) * (1 + 0.3 * np.sin(1.1 * y))
    hills = np.maximum(east, 0.4 * np.minimum(f, 1) + 0.2 * np.clip(f - 1, 0, 1))
    return np.where(y > 0.1, north, south) + hills + 0.02 * np.sin(1.3 * x + 0.4) * np.sin(1.7 * y)


def terrain(step: float = 0.5) -> trimesh.Trimesh:
    """20 x 20 m of single-sided ground sampled every ``step`` metres."""
    n = int(round(20 / step))
    g = sheet((-10, -10, 0), (20, 0, 0), (0, 20, 0), n)
    g.vertices[:, 2] = terrain_height(g.vertices[:, 0], g.vertices[:, 1])
    return g


def terrain_area(m: float) -> float:
    return (9 - 2 * m) * (18.5 - 2 * m)


WEDGES = (((-3, -2.5), (2.0, 1.5), 0.4, "x"), ((1.5, 0), (1.5, 3.0), 0.6, "y"))
"""Ramps on the ramp stage: corner, (size along x, along y), top height, rising along."""


def _wedge(corner, size, h: float, along: str) -> trimesh.Trimesh:
    (x, y), (w, d) = corner, size
    base = [(x, y, 0), (x + w, y, 0), (x + w, y + d, 0), (x, y + d, 0)]
    high = [1, 2] if along == "x" else [2, 3]  # corners at the high end
    top = [(p[0], p[1], h) for k, p in enumerate(base) if k in high]
    return trimesh.convex.convex_hull(np.array(base + top, float))


def ramps() -> trimesh.Trimesh:
    """A CAD stage: a 10 x 8 m slab (0.2 m thick) with two ramps standing on it."""
    return trimesh.util.concatenate([trimesh.creation.box((10, 8, 0.2), transform=move(
        (0, 0, -0.1))), *(_wedge(*w) for w in WEDGES)])


def ramps_area(m: float) -> float:
    # a ramp is in the height band all over (it rises from the floor): an obstacle
    return (10 - 2 * m) * (8 - 2 * m) - sum(_grown(*size, m) for _, size, _, _ in WEDGES)


def split_level() -> trimesh.Trimesh:
    """A scanned 8 x 6 m floor with a sunken 2 x 2 m level 0.5 m down (-0.5 <= x <= 3,
    |y| <= 1, 9 % of the floor area), reached by a ramp from x = -0.5 to 1."""
    main = [sheet(o, u, v, 2) for o, u, v in [
        ((-4, -3, 0), (3.5, 0, 0), (0, 6, 0)), ((3, -3, 0), (1, 0, 0), (0, 6, 0)),
        ((-0.5, 1, 0), (3.5, 0, 0), (0, 2, 0)), ((-0.5, -3, 0), (3.5, 0, 0), (0, 2, 0))]]
    low = [sheet((1, -1, -0.5), (2, 0, 0), (0, 2, 0), 2),
           sheet((-0.5, -1, 0), (1.5, 0, -0.5), (0, 2, 0), 2)]  # the ramp faces up too
    walls = [_quad((3, -1, 0), (3, 1, 0), (3, 1, -0.5), (3, -1, -0.5)),  # facing -x
             _quad((-0.5, 1, 0), (1, 1, -0.5), (3, 1, -0.5), (3, 1, 0)),  # facing -y
             _quad((-0.5, -1, 0), (3, -1, 0), (3, -1, -0.5), (1, -1, -0.5))]  # facing +y
    return trimesh.util.concatenate(main + low + walls)


def split_level_area(m: float) -> float:
    # the sunken part and its ramp are no floor at the main floor's height: a hole in it
    return (8 - 2 * m) * (6 - 2 * m) - _grown(3.5, 2, m)


TABLE = ((0.6, 0.6, 0.4), (1.0, -0.5))


def room() -> trimesh.Trimesh:
    """A 4 x 3 m room without a ceiling (a stage): 2.6 m walls, wall cabinets from 1.6 m
    up (above the agent's height band) on two walls, and a low table."""
    (tw, td, th), (tx, ty) = TABLE
    return trimesh.util.concatenate([trimesh.creation.box(e, transform=move(c)) for e, c in [
        ((4, 3, 0.05), (0, 0, -0.025)),
        ((4, 0.05, 2.6), (0, 1.5, 1.3)), ((4, 0.05, 2.6), (0, -1.5, 1.3)),
        ((0.05, 3, 2.6), (2, 0, 1.3)), ((0.05, 3, 2.6), (-2, 0, 1.3)),
        ((3.0, 0.4, 0.8), (0, 1.275, 2.0)), ((0.4, 2.0, 0.7), (1.775, 0, 2.05)),
        ((tw, td, th), (tx, ty, th / 2))]])


def room_area(m: float) -> float:
    (tw, td, _), _ = TABLE
    return (3.95 - 2 * m) * (2.95 - 2 * m) - _grown(tw, td, m)


SHAPES: dict[str, tuple[Callable[[], trimesh.Trimesh], Callable[[float], float]]] = {
    "slab": (slab, slab_area), "terrain": (terrain, terrain_area), "ramps": (ramps, ramps_area),
    "split_level": (split_level, split_level_area), "room": (room, room_area)}


def _margins(res: float) -> tuple[float, float]:
    """Bounds on the margin the grid keeps from obstacles and floor edges: the agent's
    radius, give or take the cells rasterising a boundary half-covers (as in
    test_stage_scenes)."""
    return R + res, R - 1.5 * res


def test_the_terrain_is_what_the_issue_describes():
    """20 x 20 m, single-sided, heights within +-0.8 m, ~98 % facing up, and over 1 % of
    it steep ground more than 0.3 m below the plain (what a rule counting everything low
    as hanging would refuse)."""
    t = terrain()
    up = t.face_normals[:, 2] > 0.9
    assert np.allclose(t.extents[:2], 20) and np.abs(t.vertices[:, 2]).max() <= 0.8
    assert 0.975 < t.area_faces[up].sum() / t.area < 0.99
    low = t.triangles_center[:, 2] < -0.3
    assert t.area_faces[low & ~up].sum() / t.area > 0.01


@pytest.mark.parametrize("shape", SHAPES)
def test_only_the_true_up_gives_a_plausible_floor(shape):
    """Each of the six readings judged alone: sideways stands on a wall (too tall), upside
    down faces nothing up (scans) or hangs its furniture under the slab (CAD stages)."""
    mesh = SHAPES[shape][0]()
    cfg = MeshSceneConfig()
    plausible = [a for a in UP_AXES if _plausible(mesh.copy().apply_transform(up_rotation(a)), cfg)]
    assert plausible == ["z"]


@pytest.mark.parametrize("up", UP_AXES)
@pytest.mark.parametrize("shape", SHAPES)
def test_every_stage_shape_reads_upright_in_every_orientation(tmp_path, caplog, shape, up):
    make, expected = SHAPES[shape]
    stored = make()
    stored.apply_transform(np.linalg.inv(up_rotation(up)))  # as a tool storing ``up`` writes it
    path = tmp_path / f"{shape}_{up.replace('-', 'neg')}.glb"
    trimesh.Scene([stored]).export(path)
    with caplog.at_level(logging.WARNING):
        scene = Scene.load(str(path))
    turned = [m for r in caplog.records if (m := re.search(r"reading it '(-?[xyz])'-up",
                                                           r.getMessage()))]
    assert len(turned) <= 1 and (turned[0][1] if turned else "y") == up  # y: glTF's own
    assert abs(scene.floor_z) < 0.02
    g = scene.grid
    area = g.island.sum() * g.res ** 2
    lo, hi = (expected(m) for m in _margins(g.res))
    assert lo < area < hi, f"{shape}, {up}-up: {area:.2f} m^2 navigable, not {lo:.2f}-{hi:.2f}"
