"""Procedural house generation: ``(seed, HouseConfig) -> HouseSpec``.

Steps, each from the same seeded generator so a seed always gives the same house:
footprint -> recursive splits into rooms (optionally a corridor first) -> room types ->
doors (a random spanning tree of the adjacency graph plus a few loops) -> materials ->
furniture (against walls, away from doors, keeping every room traversable) -> lights.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from scipy import ndimage

from memnav.envs import furniture as F
from memnav.envs import materials as M
from memnav.envs.assets.furniture_meshes import cached_library
from memnav.envs.house import Door, Furniture, HouseSpec, Light, Room, shared_wall

SNAP = 0.05  # layout grid in metres; keeps JSON readable


@dataclass(frozen=True)
class HouseConfig:
    """Ranges the generator samples from (metres unless stated)."""

    size: tuple[float, float] = (6.0, 20.0)
    """Footprint side length range."""
    rooms: tuple[int, int] = (3, 9)
    """Number of rooms range (a small footprint may fit fewer)."""
    min_room: float = 2.5
    """Minimum side of a (non-corridor) room."""
    max_room_area: float = 35.0
    """Large footprints get at least area / max_room_area rooms (up to ``rooms[1]``)."""
    corridor_prob: float = 0.35
    """Probability of a corridor splitting the house when it is large enough."""
    corridor_width: tuple[float, float] = (1.2, 1.6)
    door_width: tuple[float, float] = (0.8, 1.2)
    door_height: tuple[float, float] = (2.0, 2.2)
    wall_height: tuple[float, float] = (2.5, 3.0)
    wall_thickness: tuple[float, float] = (0.10, 0.15)
    loop_prob: float = 0.35
    """Probability that each non-tree adjacency also gets a door (loops in the graph)."""
    furniture: float = 1.0
    """Scales each catalogue slot's probability (0 gives empty houses)."""
    light_intensity: tuple[float, float] = (0.45, 0.85)
    light_temperature: tuple[float, float] = (2700.0, 6500.0)
    """Colour temperature range of room lights, in kelvin."""
    agent_radius: float = 0.18
    """Used to keep furniture from cutting rooms apart."""
    mesh_furniture: str | None = None
    """A directory of mesh assets (``memnav.envs.assets.furniture_meshes``) placed besides
    the primitive furniture."""
    mesh_furniture_prob: float = 0.5
    """Per room: probability of trying to place one mesh piece."""

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, tuple):
                if len(v) != 2 or v[0] > v[1]:
                    raise ValueError(f"HouseConfig.{f.name}: expected (lo, hi) with lo <= hi, "
                                     f"got {v!r}")
                if f.name != "rooms" and v[0] <= 0:
                    raise ValueError(f"HouseConfig.{f.name}: must be > 0, got {v!r}")
        if self.rooms[0] < 1:
            raise ValueError(f"HouseConfig.rooms: need at least 1 room, got {self.rooms!r}")
        if self.min_room <= 0:
            raise ValueError(f"HouseConfig.min_room: must be > 0, got {self.min_room!r}")
        if self.size[0] < self.min_room:
            raise ValueError(f"HouseConfig.size: {self.size[0]} is below min_room {self.min_room}")


def _snap(v: float) -> float:
    return round(round(v / SNAP) * SNAP, 4)


def _uniform(rng: np.random.Generator, r: tuple[float, float]) -> float:
    return float(rng.uniform(r[0], r[1]))


def _between(rng: np.random.Generator, a: float, b: float) -> float:
    """A uniform draw from [a, b]; where a size check passed with equality, float error can
    put ``b`` a hair below ``a`` (houses 228 and 1403 failed so), and the draw is ``a``."""
    return float(rng.uniform(a, max(a, b)))


# ----------------------------------------------------------------------------- rooms


Rect = tuple[float, float, float, float]


def _split(rng: np.random.Generator, rect: Rect, min_room: float) -> tuple[Rect, Rect] | None:
    x0, y0, x1, y1 = rect
    w, d = x1 - x0, y1 - y0
    can_x, can_y = w >= 2 * min_room, d >= 2 * min_room
    if not (can_x or can_y):
        return None
    along_x = can_x and (not can_y or (w > d * 1.15) or (w >= d / 1.15 and rng.random() < 0.5))
    lo, hi = (x0, x1) if along_x else (y0, y1)
    cut = _snap(_between(rng, lo + min_room, hi - min_room))
    cut = min(max(cut, lo + min_room), max(lo + min_room, hi - min_room))
    if along_x:
        return (x0, y0, cut, y1), (cut, y0, x1, y1)
    return (x0, y0, x1, cut), (x0, cut, x1, y1)


def _rooms(rng: np.random.Generator, cfg: HouseConfig, w: float, d: float
           ) -> tuple[list[Rect], int | None]:
    """Recursively split the footprint; returns rectangles and the corridor's index."""
    target = int(rng.integers(cfg.rooms[0], cfg.rooms[1] + 1))
    target = min(max(target, math.ceil(w * d / cfg.max_room_area)), cfg.rooms[1])
    pending: list[Rect] = [(0.0, 0.0, w, d)]
    corridor: Rect | None = None
    long_side = max(w, d)
    cw = _snap(_uniform(rng, cfg.corridor_width))
    if target >= 4 and rng.random() < cfg.corridor_prob and long_side >= 4 * cfg.min_room + cw:
        # a corridor across the short side, with rooms on both of its sides
        lo = 2 * cfg.min_room
        start = _snap(_between(rng, lo, long_side - lo - cw))
        if w >= d:
            pending = [(0.0, 0.0, start, d), (start + cw, 0.0, w, d)]
            corridor = (start, 0.0, start + cw, d)
        else:
            pending = [(0.0, 0.0, w, start), (0.0, start + cw, w, d)]
            corridor = (0.0, start, w, start + cw)
    done: list[Rect] = []
    count = len(pending) + (corridor is not None)
    while pending:
        if count >= target:
            done += pending
            break
        pending.sort(key=lambda r: (r[2] - r[0]) * (r[3] - r[1]))
        rect = pending.pop()  # the largest
        halves = _split(rng, rect, cfg.min_room)
        if halves is None:
            done.append(rect)
            continue
        pending += list(halves)
        count += 1
    rects = done + ([corridor] if corridor else [])
    return rects, (len(rects) - 1 if corridor else None)


def _room_types(rng: np.random.Generator, rects: list[Rect], corridor: int | None) -> list[str]:
    idx = [i for i in range(len(rects)) if i != corridor]
    by_area = sorted(idx, key=lambda i: (rects[i][2] - rects[i][0]) * (rects[i][3] - rects[i][1]))
    types = ["bedroom"] * len(rects)
    if corridor is not None:
        types[corridor] = "corridor"
    if not by_area:
        return types
    types[by_area[-1]] = "living"
    rest = by_area[:-1]
    if rest:
        types[rest[0]] = "bathroom"  # the smallest
        rest = rest[1:]
    order = ["kitchen", "bedroom", "office", "dining", "bedroom", "storage", "bedroom"]
    rng.shuffle(rest)
    for k, i in enumerate(rest):
        types[i] = order[k % len(order)]
    return types


# ----------------------------------------------------------------------------- doors


def _doors(rng: np.random.Generator, cfg: HouseConfig, rooms: list[Room], t: float
           ) -> list[Door]:
    margin = 0.2 + t
    cands = []
    for i in range(len(rooms)):
        for j in range(i + 1, len(rooms)):
            wall = shared_wall(rooms[i], rooms[j])
            if wall and wall[3] - wall[2] >= cfg.door_width[0] + 2 * margin:
                cands.append((i, j, wall))
    rng.shuffle(cands)
    parent = list(range(len(rooms)))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    corridor = {i for i, r in enumerate(rooms) if r.type == "corridor"}
    chosen = []
    # corridors exist to connect: give their edges priority in the spanning tree
    cands.sort(key=lambda c: not (c[0] in corridor or c[1] in corridor))
    for i, j, wall in cands:
        ri, rj = find(i), find(j)
        if ri != rj:
            parent[ri] = rj
            chosen.append((i, j, wall))
        elif rng.random() < cfg.loop_prob or (i in corridor or j in corridor):
            chosen.append((i, j, wall))
    doors = []
    for i, j, (axis, line, lo, hi) in chosen:
        room_for = hi - lo - 2 * margin
        width = round(math.floor(min(_uniform(rng, cfg.door_width), room_for) / SNAP + 1e-6)
                      * SNAP, 4)
        a, b = lo + margin + width / 2, hi - margin - width / 2
        c = _snap(_between(rng, a, b))  # a door as wide as its wall: b may round below a
        c = min(max(c, a), max(a, b))
        x, y = (c, line) if axis == "x" else (line, c)
        doors.append(Door(a=i, b=j, axis=axis, x=round(x, 4), y=round(y, 4), width=width,
                          height=_snap(_uniform(rng, cfg.door_height))))
    return doors


def is_connected(n_rooms: int, doors: list[Door]) -> bool:
    """Whether the door graph joins all rooms."""
    adj = {i: set() for i in range(n_rooms)}
    for d in doors:
        adj[d.a].add(d.b)
        adj[d.b].add(d.a)
    seen, stack = {0}, [0]
    while stack:
        for nb in adj[stack.pop()] - seen:
            seen.add(nb)
            stack.append(nb)
    return len(seen) == n_rooms


# ----------------------------------------------------------------------------- materials


FLOORS = {
    "living": ["wood_planks", "parquet_herringbone", "parquet_basketweave", "carpet", "terrazzo"],
    "bedroom": ["carpet", "carpet_pattern", "wood_planks", "parquet_basketweave", "cork"],
    "office": ["wood_planks", "carpet", "linoleum", "concrete", "cork"],
    "kitchen": ["tiles_square", "tiles_checker", "tiles_hex", "linoleum", "terrazzo", "stone_slabs"],
    "bathroom": ["tiles_square", "tiles_hex", "tiles_mosaic", "marble"],
    "dining": ["wood_planks", "parquet_herringbone", "marble", "stone_slabs", "terrazzo"],
    "corridor": ["wood_planks", "stone_slabs", "tiles_checker", "concrete", "linoleum"],
    "storage": ["concrete", "linoleum"],
}
WALLS = {
    "living": ["plaster", "wallpaper_stripes", "wallpaper_damask", "brick", "wood_panel",
               "wallpaper_waves", "stone_wall"],
    "bedroom": ["wallpaper_floral", "wallpaper_dots", "wallpaper_stripes", "plaster",
                "wallpaper_diamonds", "wallpaper_plaid"],
    "office": ["plaster", "wood_panel", "wallpaper_grid", "wallpaper_chevron", "brick"],
    "kitchen": ["tiles_subway", "tiles_square", "plaster", "tiles_hex", "painted"],
    "bathroom": ["tiles_subway", "tiles_mosaic", "tiles_square", "marble"],
    "dining": ["wallpaper_damask", "wood_panel", "plaster", "wallpaper_chevron", "stucco"],
    "corridor": ["plaster", "stucco", "wallpaper_stripes", "wood_panel", "concrete"],
    "storage": ["concrete", "plaster", "cork"],
}


def _pick(rng: np.random.Generator, families: list[str], avoid: set[str] = frozenset()) -> str:
    options = [f for f in families if f not in avoid] or families
    return M.material_name(str(rng.choice(options)), int(rng.integers(M.VARIANTS)))


# ----------------------------------------------------------------------------- furniture


def _footprint(x: float, y: float, yaw: float, w: float, d: float) -> Rect:
    """World AABB of a w x d item rotated by a multiple of 90 degrees."""
    quarter = int(round(yaw / (math.pi / 2))) % 2
    hx, hy = (d / 2, w / 2) if quarter else (w / 2, d / 2)
    return (x - hx, y - hy, x + hx, y + hy)


def _overlaps(a: Rect, b: Rect, gap: float = 0.0) -> bool:
    return (a[0] < b[2] + gap and b[0] < a[2] + gap and a[1] < b[3] + gap and b[1] < a[3] + gap)


class _RoomRaster:
    """A 5 cm raster of one room's floor, to check furniture keeps it traversable."""

    RES = 0.05

    def __init__(self, room: Room, inset: float, radius: float, door_pts: list[tuple[float, float]]):
        self.room, self.radius = room, radius
        self.x0, self.y0 = room.x0 + inset, room.y0 + inset
        nx = max(1, int(round((room.x1 - inset - self.x0) / self.RES)))
        ny = max(1, int(round((room.y1 - inset - self.y0) / self.RES)))
        self.free = np.ones((ny, nx), bool)
        r = int(math.ceil(radius / self.RES))
        self.free[:r] = self.free[-r:] = False
        self.free[:, :r] = self.free[:, -r:] = False
        self.doors = [self._cell(p) for p in door_pts]
        for cy, cx in self.doors:  # the doorway itself is open despite the wall margin
            self.free[max(cy - r, 0):cy + r + 1, max(cx - r, 0):cx + r + 1] = True
        self.base = int(self.free.sum())

    def _cell(self, p: tuple[float, float]) -> tuple[int, int]:
        cx = int((p[0] - self.x0) / self.RES)
        cy = int((p[1] - self.y0) / self.RES)
        return (min(max(cy, 0), self.free.shape[0] - 1), min(max(cx, 0), self.free.shape[1] - 1))

    def blocked(self, rect: Rect) -> np.ndarray:
        out = self.free.copy()
        r = self.radius
        i0, j0 = self._cell((rect[0] - r, rect[1] - r))
        i1, j1 = self._cell((rect[2] + r, rect[3] + r))
        out[i0:i1 + 1, j0:j1 + 1] = False
        return out

    def still_traversable(self, free: np.ndarray, keep: float = 0.7) -> bool:
        labels, _ = ndimage.label(free)
        ids = {int(labels[c]) for c in self.doors}
        if not self.doors:
            ids = {int(np.bincount(labels.ravel())[1:].argmax() + 1)} if labels.max() else {0}
        if 0 in ids or len(ids) != 1:
            return False
        return (labels == ids.pop()).sum() >= keep * self.base


def _furnish(rng: np.random.Generator, cfg: HouseConfig, spec_rooms: list[Room],
             doors: list[Door], t: float) -> list[Furniture]:
    items: list[Furniture] = []
    inset = t / 2 + 0.02
    for ri, room in enumerate(spec_rooms):
        room_doors = [d for d in doors if ri in (d.a, d.b)]
        # keep-out boxes in front of doors, and door points just inside the room
        keep_out, door_pts = [], []
        for d in room_doors:
            cx, cy = room.centre
            if d.axis == "x":  # wall of constant y: room is above or below
                s = 1.0 if cy > d.y else -1.0
                keep_out.append((d.x - d.width / 2 - 0.25, min(d.y, d.y + s * 1.1),
                                 d.x + d.width / 2 + 0.25, max(d.y, d.y + s * 1.1)))
                door_pts.append((d.x, d.y + s * (inset + 0.25)))
            else:
                s = 1.0 if cx > d.x else -1.0
                keep_out.append((min(d.x, d.x + s * 1.1), d.y - d.width / 2 - 0.25,
                                 max(d.x, d.x + s * 1.1), d.y + d.width / 2 + 0.25))
                door_pts.append((d.x + s * (inset + 0.25), d.y))
        raster = _RoomRaster(room, inset, cfg.agent_radius, door_pts)
        free = raster.free
        placed: list[Rect] = []
        box = (room.x0 + inset, room.y0 + inset, room.x1 - inset, room.y1 - inset)
        for slot in F.CATALOGUE[room.type]:
            if rng.random() >= slot.prob * cfg.furniture:
                continue
            w, d = _snap(_uniform(rng, slot.w)), _snap(_uniform(rng, slot.d))
            h = round(_uniform(rng, slot.h), 3)
            found = _place(rng, slot, w, d, box, keep_out, placed, raster, free)
            if found is None:
                continue
            (x, y, yaw), rect, free = found
            if slot.kind not in F.NON_BLOCKING:
                placed.append(rect)
            mats = [_pick(rng, [fam]) for fam in slot.materials]
            items.append(Furniture(kind=slot.kind, room=ri, x=round(x, 4), y=round(y, 4),
                                   yaw=round(yaw, 6), size=[w, d, h], materials=mats))
        if cfg.mesh_furniture and rng.random() < cfg.mesh_furniture_prob:
            piece = _mesh_piece(rng, cfg, room, ri, box, keep_out, placed, raster, free)
            if piece is not None:
                items.append(piece)
    return items


def _mesh_piece(rng, cfg: HouseConfig, room: Room, ri: int, box: Rect, keep_out, placed,
                raster, free) -> Furniture | None:
    """One asset from the mesh library, placed by the same rules as primitive pieces."""
    assets = [a for a in cached_library(cfg.mesh_furniture)
              if a.rooms is None or room.type in a.rooms]
    if not assets:
        return None
    asset = assets[int(rng.integers(len(assets)))]
    w, d, h = asset.size
    slot = F.Slot("mesh", asset.place, 1.0, (w, w), (d, d), (h, h))
    found = _place(rng, slot, w, d, box, keep_out, placed, raster, free)
    if found is None:
        return None
    (x, y, yaw), rect, _ = found
    placed.append(rect)
    return Furniture(kind="mesh", room=ri, x=round(x, 4), y=round(y, 4), yaw=round(yaw, 6),
                     size=[round(w, 4), round(d, 4), round(h, 4)], materials=[],
                     mesh={"path": asset.path, "up_axis": asset.up_axis, "scale": asset.scale})


def _place(rng: np.random.Generator, slot: F.Slot, w: float, d: float, box: Rect,
           keep_out: list[Rect], placed: list[Rect], raster: _RoomRaster, free: np.ndarray
           ) -> tuple[tuple[float, float, float], Rect, np.ndarray] | None:
    """Tries a few poses for one piece: inside the room, clear of door zones and other
    pieces, and leaving the room traversable. Returns (pose, footprint, free raster)."""
    for _ in range(12):
        pose = _sample_pose(rng, slot.place, w, d, box)
        if pose is None:
            continue
        rect = _footprint(*pose, w, d)
        if rect[0] < box[0] - 1e-6 or rect[1] < box[1] - 1e-6 or rect[2] > box[2] + 1e-6 \
                or rect[3] > box[3] + 1e-6 or any(_overlaps(rect, k) for k in keep_out):
            continue
        if slot.kind in F.NON_BLOCKING:  # rugs may lie under other furniture
            return pose, rect, free
        if any(_overlaps(rect, p, 0.08) for p in placed):
            continue
        trial = raster.blocked(rect) & free
        if raster.still_traversable(trial):
            return pose, rect, trial
    return None


def _sample_pose(rng: np.random.Generator, place: str, w: float, d: float, box: Rect
                 ) -> tuple[float, float, float] | None:
    x0, y0, x1, y1 = box
    if place == "centre":
        yaw = float(rng.choice([0.0, math.pi / 2]))
        r = _footprint(0, 0, yaw, w, d)
        mx, my = (x1 - x0) - (r[2] - r[0]), (y1 - y0) - (r[3] - r[1])
        if mx < 1.6 or my < 1.6:  # keep a walkable ring around centre pieces
            return None
        cx = 0.5 * (x0 + x1) + rng.uniform(-0.15, 0.15) * mx
        cy = 0.5 * (y0 + y1) + rng.uniform(-0.15, 0.15) * my
        return cx, cy, yaw
    side = int(rng.integers(4))  # 0 south, 1 north, 2 west, 3 east: back against that wall
    yaw = (0.0, math.pi, -math.pi / 2, math.pi / 2)[side]
    length = (x1 - x0) if side < 2 else (y1 - y0)
    if length < w:
        return None
    if place == "corner":
        s = float(rng.choice([0.0, 1.0]))
        along = w / 2 + s * (length - w) + (0.02 if s == 0 else -0.02)
    else:
        along = _between(rng, w / 2, length - w / 2)
    if side == 0:
        return x0 + along, y0 + d / 2, yaw
    if side == 1:
        return x0 + along, y1 - d / 2, yaw
    if side == 2:
        return x0 + d / 2, y0 + along, yaw
    return x1 - d / 2, y0 + along, yaw


# ----------------------------------------------------------------------------- lights


def kelvin_to_rgb(k: float) -> tuple[float, float, float]:
    """Approximate RGB of a black body (Tanner Helland's fit), normalised to max 1."""
    t = k / 100.0
    r = 255.0 if t <= 66 else 329.7 * (t - 60) ** -0.1332
    g = 99.47 * math.log(t) - 161.1 if t <= 66 else 288.1 * (t - 60) ** -0.0755
    b = 255.0 if t >= 66 else (0.0 if t <= 19 else 138.5 * math.log(t - 10) - 305.0)
    rgb = np.clip(np.array([r, g, b]) / 255.0, 0, 1)
    return tuple(float(c) for c in rgb / rgb.max())


def _lights(rng: np.random.Generator, cfg: HouseConfig, rooms: list[Room], height: float
            ) -> list[Light]:
    lights = []
    for i, r in enumerate(rooms):
        cx, cy = r.centre
        colour = np.array(kelvin_to_rgb(_uniform(rng, cfg.light_temperature)))
        inten = _uniform(rng, cfg.light_intensity)
        # large rooms get brighter lights with slower falloff
        area = r.width * r.depth
        att = 0.12 / max(1.0, area / 12.0)
        lights.append(Light(room=i, pos=[round(cx, 3), round(cy, 3), round(height - 0.2, 3)],
                            diffuse=[round(float(c), 4) for c in colour * inten],
                            attenuation=[1.0, 0.0, round(att, 4)]))
    return lights


# ----------------------------------------------------------------------------- main


def generate_house(seed: int, config: HouseConfig | None = None) -> HouseSpec:
    """A deterministic house for ``seed``; the same (seed, config) gives the same spec."""
    cfg = config or HouseConfig()
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed: expected a non-negative integer, got {seed!r}")
    rng = np.random.default_rng(int(seed))
    w, d = _snap(_uniform(rng, cfg.size)), _snap(_uniform(rng, cfg.size))
    t = round(_uniform(rng, cfg.wall_thickness), 3)
    height = round(_uniform(rng, cfg.wall_height), 3)
    rects, corridor = _rooms(rng, cfg, w, d)
    types = _room_types(rng, rects, corridor)
    rooms: list[Room] = []
    used_walls: set[str] = set()
    for rect, typ in zip(rects, types):
        floor = _pick(rng, FLOORS[typ])
        # neighbouring rooms differ in wallpaper, and no room has the same floor and walls
        wall = _pick(rng, WALLS[typ], avoid=used_walls | {floor.rsplit("_", 1)[0]})
        used_walls.add(wall.rsplit("_", 1)[0])
        rooms.append(Room(type=typ, x0=rect[0], y0=rect[1], x1=rect[2], y1=rect[3],
                          floor_material=floor, wall_material=wall))
    doors = _doors(rng, cfg, rooms, t)
    if not is_connected(len(rooms), doors):  # cannot happen with a tiling, but never ship it
        raise RuntimeError(f"seed {seed}: generated rooms are not connected by doors")
    items = _furnish(rng, cfg, rooms, doors, t)
    lights = _lights(rng, cfg, rooms, height)
    ext = _pick(rng, ["brick", "stucco", "concrete", "wood_panel", "stone_wall"])
    ceiling = M.material_name("plaster", int(rng.integers(M.VARIANTS)))
    return HouseSpec(seed=int(seed), footprint=[w, d], wall_height=height, wall_thickness=t,
                     rooms=rooms, doors=doors, furniture=items, lights=lights,
                     exterior_material=ext, ceiling_material=ceiling)
