import copy
import json
import math

import numpy as np
import pytest
from scipy import ndimage

from memnav.envs import furniture as F
from memnav.envs.house import HouseSpec, shared_wall
from memnav.envs.layout import HouseConfig, generate_house, is_connected

SEEDS = range(12)


def test_same_seed_same_spec():
    assert generate_house(11).to_json() == generate_house(11).to_json()


def test_different_seeds_differ_in_layout_and_materials():
    specs = [generate_house(s) for s in range(8)]
    layouts = {json.dumps([[r.x0, r.y0, r.x1, r.y1] for r in s.rooms]) for s in specs}
    mats = {tuple(s.materials_used()) for s in specs}
    assert len(layouts) == len(specs) and len(mats) == len(specs)


@pytest.mark.parametrize("seed", SEEDS)
def test_generated_house_respects_config(seed):
    cfg = HouseConfig()
    s = generate_house(seed, cfg)
    w, d = s.footprint
    assert cfg.size[0] <= w <= cfg.size[1] and cfg.size[0] <= d <= cfg.size[1]
    assert cfg.rooms[0] <= len(s.rooms) <= cfg.rooms[1]
    assert cfg.wall_height[0] <= s.wall_height <= cfg.wall_height[1]
    assert cfg.wall_thickness[0] <= s.wall_thickness <= cfg.wall_thickness[1]
    # rooms tile the footprint: areas add up (validation already rejects overlaps)
    assert math.isclose(sum(r.width * r.depth for r in s.rooms), w * d, rel_tol=1e-6)
    for r in s.rooms:
        short = min(r.width, r.depth)
        if r.type == "corridor":
            assert cfg.corridor_width[0] - 0.05 <= short <= cfg.corridor_width[1] + 0.05
        else:
            assert short >= cfg.min_room - 1e-6
    for dr in s.doors:
        assert cfg.door_width[0] - 1e-6 <= dr.width <= cfg.door_width[1] + 1e-6
    assert is_connected(len(s.rooms), s.doors)
    assert len(s.lights) == len(s.rooms)
    for r in s.rooms:
        assert r.floor_material.rsplit("_", 1)[0] != r.wall_material.rsplit("_", 1)[0]
    assert all(len(v) == 3 for v in (s.lights[0].pos, s.lights[0].diffuse))


def test_houses_have_loops_corridors_and_all_room_types():
    specs = [generate_house(s) for s in range(40)]
    assert any(len(s.doors) >= len(s.rooms) for s in specs), "some door graphs have loops"
    types = {r.type for s in specs for r in s.rooms}
    assert {"living", "kitchen", "bedroom", "bathroom", "corridor"} <= types
    kinds = {f.kind for s in specs for f in s.furniture}
    assert {"bed", "sofa", "dining_set", "shelves", "plant", "lamp", "toilet"} <= kinds


def _raster(spec: HouseSpec, res: float = 0.05, radius: float = 0.18) -> np.ndarray:
    """Free space from the spec alone: walls minus door openings, minus furniture."""
    w, d = spec.footprint
    nx, ny = int(round(w / res)), int(round(d / res))
    free = np.ones((ny, nx), bool)
    xs = (np.arange(nx) + 0.5) * res
    ys = (np.arange(ny) + 0.5) * res
    X, Y = np.meshgrid(xs, ys)
    t = spec.wall_thickness / 2
    wall = np.zeros_like(free)
    for r in spec.rooms:
        for x in (r.x0, r.x1):
            wall |= (np.abs(X - x) <= t) & (Y >= r.y0 - t) & (Y <= r.y1 + t)
        for y in (r.y0, r.y1):
            wall |= (np.abs(Y - y) <= t) & (X >= r.x0 - t) & (X <= r.x1 + t)
    for dr in spec.doors:
        if dr.axis == "x":
            wall &= ~((np.abs(X - dr.x) <= dr.width / 2) & (np.abs(Y - dr.y) <= t + res))
        else:
            wall &= ~((np.abs(Y - dr.y) <= dr.width / 2) & (np.abs(X - dr.x) <= t + res))
    obst = wall.copy()
    for f in spec.furniture:
        if f.kind in F.NON_BLOCKING:
            continue
        quarter = int(round(f.yaw / (math.pi / 2))) % 2
        hx, hy = (f.size[1] / 2, f.size[0] / 2) if quarter else (f.size[0] / 2, f.size[1] / 2)
        obst |= (np.abs(X - f.x) <= hx) & (np.abs(Y - f.y) <= hy)
    r = int(math.ceil(radius / res))
    yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
    return ~ndimage.binary_dilation(obst, structure=(xx ** 2 + yy ** 2) <= r * r)


@pytest.mark.parametrize("seed", SEEDS)
def test_every_room_is_reachable_through_doors(seed):
    spec = generate_house(seed)
    free = _raster(spec)
    labels, _ = ndimage.label(free)
    biggest = np.bincount(labels.ravel())[1:].argmax() + 1
    res = 0.05
    for i, r in enumerate(spec.rooms):
        sub = labels[int(r.y0 / res):int(r.y1 / res), int(r.x0 / res):int(r.x1 / res)]
        share = (sub == biggest).mean()
        assert share > 0.25, f"seed {seed}: room {i} ({r.type}) mostly cut off ({share:.2f})"


def test_doors_lie_on_shared_walls():
    for seed in SEEDS:
        s = generate_house(seed)
        for dr in s.doors:
            axis, line, lo, hi = shared_wall(s.rooms[dr.a], s.rooms[dr.b])
            assert axis == dr.axis
            along = dr.x if axis == "x" else dr.y
            assert lo <= along - dr.width / 2 and along + dr.width / 2 <= hi


def test_json_round_trip(tmp_path):
    spec = generate_house(5)
    path = tmp_path / "house.json"
    spec.to_json(path)
    back = HouseSpec.load(path)
    assert back == spec
    assert back.to_json() == spec.to_json()


def _bad(mutate):
    d = generate_house(4).to_dict()
    mutate(d)
    return d


@pytest.mark.parametrize("mutate, field", [
    (lambda d: d["rooms"][0].__setitem__("x1", d["rooms"][0]["x0"]), r"rooms\[0\]: width"),
    (lambda d: d["rooms"][1].__setitem__("y1", d["rooms"][1]["y0"] - 1), r"rooms\[1\]: depth"),
    (lambda d: d.__setitem__("wall_height", -2.5), "wall_height: must be > 0"),
    (lambda d: d.__setitem__("wall_thickness", 0), "wall_thickness: must be > 0"),
    (lambda d: d["footprint"].__setitem__(0, 0.0), r"footprint\[0\]"),
    (lambda d: d["rooms"][0].__setitem__("floor_material", "lava_00"),
     r"rooms\[0\].floor_material: unknown material 'lava_00'"),
    (lambda d: d.__setitem__("ceiling_material", "plaster_77"), "ceiling_material"),
    (lambda d: d["rooms"].append(dict(d["rooms"][0])), r"rooms\[\d+\]: overlaps rooms\[0\]"),
    (lambda d: d["doors"][0].__setitem__("x", d["doors"][0]["x"] + 0.5)
     if d["doors"][0]["axis"] == "y" else d["doors"][0].__setitem__("y", d["doors"][0]["y"] + 0.5),
     r"doors\[0\]: centre is"),
    (lambda d: d["doors"][0].__setitem__("b", 99), r"doors\[0\].b: no room 99"),
    (lambda d: d["furniture"][0].__setitem__("size", [1.0, -1.0, 1.0]), r"furniture\[0\].size\[1\]"),
    (lambda d: d["rooms"][0].__setitem__("type", "ballroom"), r"rooms\[0\].type"),
    (lambda d: d["rooms"][0].__setitem__("colour", "red"), r"rooms\[0\]: unknown field"),
    (lambda d: d.pop("rooms"), "missing field 'rooms'"),
])
def test_bad_input_names_the_field(mutate, field):
    with pytest.raises(ValueError, match=field):
        HouseSpec.from_dict(_bad(mutate), source="house.json")


def test_malformed_json_names_the_file(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{"rooms": [')
    with pytest.raises(ValueError, match="broken.json: malformed JSON"):
        HouseSpec.load(path)


def test_bad_config_is_rejected():
    with pytest.raises(ValueError, match="HouseConfig.size"):
        HouseConfig(size=(10.0, 5.0))
    with pytest.raises(ValueError, match="seed"):
        generate_house(-1)


def test_furniture_parts_fill_their_box():
    for kind in F.KINDS:
        w, d, h = 1.6, 2.0, 0.9
        parts = F.parts(kind, [w, d, h])
        assert parts, kind
        for p in parts:
            ext = p.size if p.type in ("box", "ellipsoid") else (
                (p.size[0], p.size[0], p.size[1]) if p.type == "cylinder" else p.size * 3)
            assert abs(p.pos[0]) + ext[0] <= w / 2 + 1e-6, (kind, p)
            assert abs(p.pos[1]) + ext[1] <= d / 2 + 0.05, (kind, p)  # handles may protrude
            assert p.pos[2] - ext[2] >= -1e-6, (kind, p)
    with pytest.raises(ValueError, match="unknown furniture kind"):
        F.parts("throne", [1, 1, 1])


def test_spec_is_not_mutated_by_validation():
    spec = generate_house(2)
    before = copy.deepcopy(spec.to_dict())
    HouseSpec.from_dict(spec.to_dict())
    assert spec.to_dict() == before


def test_every_seed_of_the_first_train_val_test_houses_generates():
    """Training on many houses reads far past the 72 default train seeds: every seed must
    build. house_000228 (a door as wide as its wall) and house_001403 (a corridor that just
    fits) drew from intervals that float error had made empty; 228 stopped a 240-house
    collection."""
    seeds = [*range(600), 1403, *range(100_000, 100_100), *range(200_000, 200_100)]
    for seed in seeds:
        spec = generate_house(seed)
        for dr in spec.doors:
            axis, line, lo, hi = shared_wall(spec.rooms[dr.a], spec.rooms[dr.b])
            along = dr.x if axis == "x" else dr.y
            # within the wall (the margin may give way to a wall-wide door by rounding)
            assert lo - 1e-3 <= along - dr.width / 2 and along + dr.width / 2 <= hi + 1e-3, seed
