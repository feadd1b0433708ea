"""Furniture catalogue: each kind is a composition of MuJoCo primitives.

Every kind lives in a local frame whose footprint is centred on the origin, with the back
against a wall at local ``y = -depth/2`` and the front facing ``+y``; ``z = 0`` is the floor.
``parts(kind, size)`` expands a (width, depth, height) box into primitives that fill it, so
one JSON line (kind, pose, size, materials) describes a whole piece.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Part:
    """One primitive: MuJoCo geom type, centre, MuJoCo half-size, and its look."""

    type: str  # 'box' | 'cylinder' | 'sphere' | 'ellipsoid'
    pos: tuple[float, float, float]
    size: tuple[float, ...]
    mat: int = 0  # index into the item's materials (0 primary, 1 secondary)
    rgba: tuple[float, float, float, float] | None = None  # overrides mat when set


WHITE = (0.93, 0.93, 0.92, 1.0)
BLACK = (0.05, 0.05, 0.06, 1.0)
GREENS = ((0.16, 0.42, 0.18, 1.0), (0.22, 0.5, 0.2, 1.0), (0.12, 0.33, 0.14, 1.0))
SHADE = (0.96, 0.9, 0.75, 1.0)


def _box(cx, cy, cz, hx, hy, hz, mat=0, rgba=None) -> Part:
    return Part("box", (cx, cy, cz), (hx, hy, hz), mat, rgba)


def _legs(w, d, h, r=0.025, inset=0.05, mat=0) -> list[Part]:
    return [Part("cylinder", (sx * (w / 2 - inset), sy * (d / 2 - inset), h / 2), (r, h / 2), mat)
            for sx in (-1, 1) for sy in (-1, 1)]


def table(w, d, h):
    top = 0.035
    return [_box(0, 0, h - top / 2, w / 2, d / 2, top / 2)] + _legs(w, d, h - top)


def chair(w, d, h, cx=0.0, cy=0.0, facing=1.0):
    """A chair whose back is on the -facing side (facing=+1 looks toward +y)."""
    seat = 0.45
    back_y = cy - facing * (d / 2 - 0.025)
    legs = [Part(p.type, (p.pos[0] + cx, p.pos[1] + cy, p.pos[2]), p.size, 0)
            for p in _legs(w, d, seat - 0.03, r=0.018, inset=0.03)]
    return legs + [_box(cx, cy, seat - 0.015, w / 2, d / 2, 0.015, 1),
                   _box(cx, back_y, (seat + h) / 2, w / 2, 0.025, (h - seat) / 2, 0)]


def bed(w, d, h):
    frame, mattress = 0.3, 0.2
    return [_box(0, 0, frame / 2, w / 2, d / 2, frame / 2),
            _box(0, 0.03, frame + mattress / 2, w / 2 - 0.03, d / 2 - 0.06, mattress / 2, 1),
            _box(0, -d / 2 + 0.04, h / 2, w / 2, 0.04, h / 2),
            Part("ellipsoid", (0, -d / 2 + 0.3, frame + mattress + 0.05),
                 (min(0.3, w / 3), 0.16, 0.07), 0, WHITE)]


def sofa(w, d, h):
    seat, arm = 0.42, 0.15
    return [_box(0, 0.05, seat / 2, w / 2 - arm, d / 2 - 0.05, seat / 2, 0),
            _box(0, -d / 2 + 0.1, h / 2, w / 2, 0.1, h / 2, 0),
            _box(-w / 2 + arm / 2, 0, 0.3, arm / 2, d / 2, 0.3, 0),
            _box(w / 2 - arm / 2, 0, 0.3, arm / 2, d / 2, 0.3, 0),
            _box(0, 0.08, seat + 0.05, w / 2 - arm - 0.02, d / 2 - 0.15, 0.05, 1)]


def shelves(w, d, h):
    side = 0.02
    boards = max(3, int(h / 0.38))
    parts = [_box(-w / 2 + side / 2, 0, h / 2, side / 2, d / 2, h / 2),
             _box(w / 2 - side / 2, 0, h / 2, side / 2, d / 2, h / 2),
             _box(0, -d / 2 + 0.01, h / 2, w / 2, 0.01, h / 2, 1)]
    parts += [_box(0, 0, (k + 0.5) * h / boards, w / 2 - side, d / 2, 0.012)
              for k in range(boards)]
    # a few "books" per shelf so shelves read as shelves
    for k in range(boards - 1):
        z = (k + 0.5) * h / boards + 0.012
        for j, x in enumerate(np.linspace(-w / 2 + 0.1, w / 2 - 0.2, 4)):
            bh = 0.16 + 0.04 * ((k + j) % 3)
            parts.append(_box(float(x), 0, z + bh / 2, 0.06, d / 2 - 0.04, bh / 2, 1))
    return parts


def cabinet(w, d, h):
    return [_box(0, 0, h / 2, w / 2, d / 2, h / 2),
            _box(0, d / 2 + 0.005, h / 2, w / 2 - 0.03, 0.006, h / 2 - 0.03, 1),
            _box(w / 4, d / 2 + 0.02, h * 0.7, 0.05, 0.012, 0.012, 0, BLACK)]


def wardrobe(w, d, h):
    return [_box(0, 0, h / 2, w / 2, d / 2, h / 2),
            _box(-w / 4, d / 2 + 0.005, h / 2, w / 4 - 0.02, 0.006, h / 2 - 0.04, 1),
            _box(w / 4, d / 2 + 0.005, h / 2, w / 4 - 0.02, 0.006, h / 2 - 0.04, 1),
            _box(-0.04, d / 2 + 0.02, h / 2, 0.01, 0.012, 0.12, 0, BLACK),
            _box(0.04, d / 2 + 0.02, h / 2, 0.01, 0.012, 0.12, 0, BLACK)]


def plant(w, d, h):
    r = min(w, d) / 2
    pot = min(0.4, h * 0.35)
    return [Part("cylinder", (0, 0, pot / 2), (r * 0.6, pot / 2), 0),
            Part("ellipsoid", (0, 0, pot + (h - pot) / 2), (r, r, (h - pot) / 2), 0, GREENS[0]),
            Part("sphere", (r * 0.4, r * 0.3, h * 0.75), (r * 0.5,), 0, GREENS[1]),
            Part("sphere", (-r * 0.4, -r * 0.2, h * 0.6), (r * 0.45,), 0, GREENS[2])]


def lamp(w, d, h):
    r = min(w, d) / 2
    return [Part("cylinder", (0, 0, 0.015), (r * 0.7, 0.015), 0),
            Part("cylinder", (0, 0, h / 2), (0.015, h / 2), 0),
            Part("cylinder", (0, 0, h - 0.15), (r, 0.15), 0, SHADE)]


def desk(w, d, h):
    top = 0.035
    return ([_box(0, 0, h - top / 2, w / 2, d / 2, top / 2)] + _legs(w, d, h - top)
            + [_box(w / 2 - 0.25, 0, h * 0.6, 0.2, d / 2 - 0.05, h * 0.2, 1)])


def desk_set(w, d, h):
    """A desk against the wall with its chair in front."""
    desk_d = d - 0.5
    parts = [Part(p.type, (p.pos[0], p.pos[1] - d / 2 + desk_d / 2, p.pos[2]), p.size, p.mat,
                  p.rgba) for p in desk(w, desk_d, h)]
    return parts + chair(0.45, 0.45, 0.9, cx=0.0, cy=d / 2 - 0.25, facing=-1.0)


def dining_set(w, d, h):
    """A table with chairs on both long sides; (w, d) includes the chairs."""
    table_d = d - 1.0
    parts = table(w, table_d, h)
    n = max(1, int((w - 0.2) / 0.6))
    for x in np.linspace(-w / 2 + w / (2 * n), w / 2 - w / (2 * n), n):
        parts += chair(0.42, 0.42, 0.9, cx=float(x), cy=table_d / 2 + 0.25, facing=-1.0)
        parts += chair(0.42, 0.42, 0.9, cx=float(x), cy=-table_d / 2 - 0.25, facing=1.0)
    return parts


def counter(w, d, h):
    return [_box(0, 0, (h - 0.04) / 2, w / 2, d / 2 - 0.02, (h - 0.04) / 2, 0),
            _box(0, 0, h - 0.02, w / 2, d / 2, 0.02, 1),
            _box(w / 4, -d / 2 + 0.25, h + 0.01, 0.25, 0.18, 0.012, 0, (0.6, 0.62, 0.65, 1.0))]


def fridge(w, d, h):
    return [_box(0, 0, h / 2, w / 2, d / 2, h / 2, 0, WHITE),
            _box(0, d / 2 + 0.004, h * 0.72, w / 2 - 0.02, 0.004, 0.005, 0, BLACK),
            _box(w / 2 - 0.08, d / 2 + 0.03, h * 0.55, 0.012, 0.015, 0.25, 0, BLACK)]


def stove(w, d, h):
    parts = [_box(0, 0, h / 2, w / 2, d / 2, h / 2, 0, WHITE),
             _box(0, 0.02, h * 0.45, w / 2 - 0.05, 0.006 + d / 2 - 0.02, h * 0.25, 0, BLACK)]
    parts += [Part("cylinder", (sx * w / 4, sy * d / 4, h + 0.005), (0.08, 0.005), 0, BLACK)
              for sx in (-1, 1) for sy in (-1, 1)]
    return parts


def toilet(w, d, h):
    return [_box(0, -d / 2 + 0.09, h * 0.75, w / 2, 0.09, h * 0.25, 0, WHITE),
            Part("cylinder", (0, 0.06, 0.2), (w * 0.35, 0.2), 0, WHITE),
            Part("ellipsoid", (0, 0.08, 0.41), (w * 0.45, d * 0.38, 0.03), 0, WHITE)]


def bathtub(w, d, h):
    t = 0.07
    return [_box(0, 0, 0.04, w / 2, d / 2, 0.04, 0, WHITE),
            _box(0, -d / 2 + t / 2, h / 2, w / 2, t / 2, h / 2, 0, WHITE),
            _box(0, d / 2 - t / 2, h / 2, w / 2, t / 2, h / 2, 0, WHITE),
            _box(-w / 2 + t / 2, 0, h / 2, t / 2, d / 2, h / 2, 0, WHITE),
            _box(w / 2 - t / 2, 0, h / 2, t / 2, d / 2, h / 2, 0, WHITE),
            _box(0, 0, 0.1, w / 2 - t, d / 2 - t, 0.02, 1)]


def vanity(w, d, h):
    return cabinet(w, d, h) + [
        Part("ellipsoid", (0, 0.02, h + 0.04), (w * 0.3, d * 0.3, 0.05), 0, WHITE),
        _box(0, -d / 2 + 0.03, h + 0.45, w * 0.4, 0.01, 0.3, 0, (0.75, 0.82, 0.86, 1.0))]


def tv_stand(w, d, h):
    tv_w = min(w - 0.1, 1.4)
    return [_box(0, 0, h / 2, w / 2, d / 2, h / 2),
            _box(0, -0.05, h + 0.04, 0.12, 0.08, 0.04, 0, BLACK),
            _box(0, -0.05, h + 0.08 + tv_w * 0.28, tv_w / 2, 0.025, tv_w * 0.28, 0, BLACK)]


def armchair(w, d, h):
    return sofa(w, d, h)


def rug(w, d, h):
    return [_box(0, 0, h / 2, w / 2, d / 2, h / 2, 0)]


KINDS = {
    "table": table, "bed": bed, "sofa": sofa, "armchair": armchair, "shelves": shelves,
    "cabinet": cabinet, "wardrobe": wardrobe, "nightstand": cabinet, "plant": plant,
    "lamp": lamp, "desk_set": desk_set, "dining_set": dining_set, "counter": counter,
    "fridge": fridge, "stove": stove, "toilet": toilet, "bathtub": bathtub, "vanity": vanity,
    "tv_stand": tv_stand, "rug": rug, "chair": chair,
}

# Kinds that never block the agent (they stay below the navigation height band).
NON_BLOCKING = frozenset({"rug"})


def parts(kind: str, size: list[float] | tuple[float, float, float]) -> list[Part]:
    if kind not in KINDS:
        raise ValueError(f"unknown furniture kind {kind!r}; one of {sorted(KINDS)}")
    w, d, h = (float(s) for s in size)
    return KINDS[kind](w, d, h)


@dataclass(frozen=True)
class Slot:
    """How a room type furnishes itself: a kind, where it goes and its size range."""

    kind: str
    place: str  # 'wall' (back to a wall), 'corner' (near a wall end) or 'centre'
    prob: float
    w: tuple[float, float]
    d: tuple[float, float]
    h: tuple[float, float]
    materials: tuple[str, ...] = ("wood_grain",)  # families of primary, secondary material


_SOFT = ("wood_grain", "fabric_weave")
CATALOGUE: dict[str, list[Slot]] = {
    "living": [Slot("rug", "centre", 0.7, (1.6, 2.6), (1.2, 2.0), (0.01, 0.01), ("carpet",)),
               Slot("sofa", "wall", 0.95, (1.6, 2.3), (0.8, 0.95), (0.8, 0.95), ("fabric_weave", "fabric_weave")),
               Slot("armchair", "wall", 0.5, (0.8, 0.95), (0.8, 0.9), (0.8, 0.95), ("leather", "leather")),
               Slot("tv_stand", "wall", 0.8, (1.2, 1.8), (0.4, 0.5), (0.45, 0.6)),
               Slot("shelves", "wall", 0.6, (0.8, 1.2), (0.3, 0.4), (1.6, 2.0), _SOFT[:1] + ("painted",)),
               Slot("table", "centre", 0.5, (0.9, 1.2), (0.5, 0.7), (0.4, 0.45)),
               Slot("plant", "corner", 0.8, (0.4, 0.6), (0.4, 0.6), (0.8, 1.5), ("painted",)),
               Slot("lamp", "corner", 0.6, (0.35, 0.45), (0.35, 0.45), (1.4, 1.7), ("brushed_metal",))],
    "kitchen": [Slot("counter", "wall", 1.0, (1.8, 3.0), (0.6, 0.65), (0.88, 0.92), ("painted", "marble")),
                Slot("fridge", "wall", 0.9, (0.6, 0.8), (0.65, 0.7), (1.7, 1.9), ("painted",)),
                Slot("stove", "wall", 0.8, (0.6, 0.75), (0.6, 0.65), (0.88, 0.92), ("painted",)),
                Slot("cabinet", "wall", 0.6, (0.8, 1.4), (0.4, 0.5), (0.8, 1.0), ("painted", "wood_grain")),
                Slot("dining_set", "centre", 0.5, (1.2, 1.6), (1.8, 2.0), (0.74, 0.76)),
                Slot("plant", "corner", 0.4, (0.3, 0.4), (0.3, 0.4), (0.5, 0.8), ("painted",))],
    "bedroom": [Slot("bed", "wall", 1.0, (1.4, 1.8), (1.9, 2.1), (0.9, 1.1), ("wood_grain", "fabric_weave")),
                Slot("nightstand", "wall", 0.7, (0.4, 0.5), (0.35, 0.45), (0.5, 0.6), ("wood_grain", "painted")),
                Slot("wardrobe", "wall", 0.8, (1.0, 1.8), (0.55, 0.62), (1.9, 2.2), ("wood_grain", "painted")),
                Slot("desk_set", "wall", 0.3, (1.0, 1.3), (1.1, 1.2), (0.74, 0.76)),
                Slot("rug", "centre", 0.4, (1.2, 1.8), (0.8, 1.4), (0.01, 0.01), ("carpet",)),
                Slot("plant", "corner", 0.4, (0.3, 0.5), (0.3, 0.5), (0.6, 1.2), ("painted",)),
                Slot("lamp", "corner", 0.4, (0.3, 0.4), (0.3, 0.4), (1.3, 1.6), ("brushed_metal",))],
    "bathroom": [Slot("toilet", "wall", 1.0, (0.38, 0.42), (0.65, 0.7), (0.75, 0.8), ("painted",)),
                 Slot("vanity", "wall", 0.9, (0.6, 1.0), (0.45, 0.5), (0.8, 0.85), ("painted", "wood_grain")),
                 Slot("bathtub", "wall", 0.6, (1.5, 1.7), (0.7, 0.8), (0.55, 0.6), ("painted", "tiles_mosaic")),
                 Slot("plant", "corner", 0.3, (0.25, 0.35), (0.25, 0.35), (0.4, 0.7), ("painted",))],
    "office": [Slot("desk_set", "wall", 1.0, (1.2, 1.6), (1.2, 1.3), (0.74, 0.76)),
               Slot("shelves", "wall", 0.9, (0.8, 1.4), (0.3, 0.4), (1.8, 2.1), ("wood_grain", "painted")),
               Slot("cabinet", "wall", 0.6, (0.6, 1.0), (0.45, 0.5), (0.7, 1.0), ("painted", "brushed_metal")),
               Slot("armchair", "wall", 0.4, (0.8, 0.9), (0.8, 0.9), (0.8, 0.9), ("leather", "leather")),
               Slot("plant", "corner", 0.6, (0.4, 0.5), (0.4, 0.5), (0.8, 1.4), ("painted",))],
    "dining": [Slot("dining_set", "centre", 1.0, (1.4, 2.2), (1.9, 2.1), (0.74, 0.76)),
               Slot("cabinet", "wall", 0.8, (1.2, 1.8), (0.45, 0.5), (0.8, 1.0), ("wood_grain", "painted")),
               Slot("shelves", "wall", 0.4, (0.8, 1.2), (0.3, 0.4), (1.6, 2.0), ("wood_grain", "painted")),
               Slot("plant", "corner", 0.7, (0.4, 0.6), (0.4, 0.6), (0.8, 1.5), ("painted",)),
               Slot("lamp", "corner", 0.4, (0.3, 0.4), (0.3, 0.4), (1.4, 1.7), ("brushed_metal",))],
    "corridor": [Slot("plant", "corner", 0.5, (0.3, 0.4), (0.3, 0.4), (0.6, 1.2), ("painted",)),
                 Slot("cabinet", "wall", 0.3, (0.6, 1.0), (0.3, 0.35), (0.8, 1.0), ("wood_grain", "painted"))],
    "storage": [Slot("shelves", "wall", 1.0, (0.8, 1.4), (0.35, 0.45), (1.8, 2.1), ("brushed_metal", "painted")),
                Slot("shelves", "wall", 0.7, (0.8, 1.4), (0.35, 0.45), (1.8, 2.1), ("wood_grain", "painted")),
                Slot("cabinet", "wall", 0.5, (0.6, 1.0), (0.45, 0.5), (0.8, 1.0), ("painted",))],
}
