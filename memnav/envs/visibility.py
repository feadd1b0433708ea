"""Which rooms of a house a camera can see from each room: the renderer draws only those.

A house's rooms are axis-aligned rectangles whose walls block sight except at doors, so room
``s`` can be seen from room ``r`` only along a line through one of ``r``'s doors. On a floor
raster (rooms' interiors and door openings free, walls blocked), rays from a grid of points in
``r`` through samples along each of its door openings are marched on from the door until they
hit a wall; every room they cross is visible through that door. A view of the renderer then
draws, besides the camera's room, only what the doors inside its frustum show. Door openings
count as open to any height (lintels ignored), and a door's two rooms always see each other:
the sets err on the side of drawing.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from memnav.envs.house import HouseSpec


def _raster(spec: HouseSpec, cell: float) -> tuple[np.ndarray, float]:
    """Labels per cell: room index inside a room's interior, -1 in door openings, -2 walls."""
    t = spec.wall_thickness / 2
    w, d = spec.footprint
    pad = spec.wall_thickness
    nx, ny = int(math.ceil((w + 2 * pad) / cell)), int(math.ceil((d + 2 * pad) / cell))
    labels = np.full((nx, ny), -2, np.int16)
    to = lambda v: int(round((v + pad) / cell))  # noqa: E731
    for i, r in enumerate(spec.rooms):
        labels[to(r.x0 + t):to(r.x1 - t), to(r.y0 + t):to(r.y1 - t)] = i
    for door in spec.doors:
        if door.axis == "x":  # a wall of constant y
            xs, ys = (door.x - door.width / 2, door.x + door.width / 2), (door.y - t, door.y + t)
        else:
            xs, ys = (door.x - t, door.x + t), (door.y - door.width / 2, door.y + door.width / 2)
        labels[to(xs[0]):to(xs[1]), to(ys[0]) - 1:to(ys[1]) + 1] = -1
    return labels, pad


def visible_through_doors(spec: HouseSpec, cell: float = 0.05, spacing: float = 0.5,
                          door_spacing: float = 0.15) -> list[dict[int, frozenset[int]]]:
    """For each room, for each of its doors (index into ``spec.doors``), the rooms seen from
    anywhere inside the room through that door (the door's two rooms included).

    Args:
        spec: the house.
        cell: raster resolution, metres.
        spacing: grid of camera positions sampled in each room, metres.
        door_spacing: samples along each door opening, metres.
    """
    labels, pad = _raster(spec, cell)
    t = spec.wall_thickness / 2
    reach = math.hypot(*spec.footprint) + 1.0
    steps = np.arange(0.0, reach, cell)
    out = []
    for i, r in enumerate(spec.rooms):
        xs = np.arange(r.x0 + t + 0.05, r.x1 - t - 0.05 + 1e-9, spacing)
        ys = np.arange(r.y0 + t + 0.05, r.y1 - t - 0.05 + 1e-9, spacing)
        points = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)
        through = {}
        for k, door in enumerate(spec.doors):
            if i not in (door.a, door.b):
                continue
            seen = {door.a, door.b}
            u = np.linspace(-door.width / 2, door.width / 2,
                            max(2, int(math.ceil(door.width / door_spacing)) + 1))
            tgt = np.stack([door.x + u, np.full_like(u, door.y)], -1) if door.axis == "x" \
                else np.stack([np.full_like(u, door.x), door.y + u], -1)
            if len(points):
                seen |= _cast(labels, pad, cell, steps, points, tgt)
            through[k] = frozenset(seen)
        out.append(through)
    return out


CAST_BLOCK = 32
"""Steps marched together along every ray still alive; rays that met a wall are dropped after
each block (most meet one within a few metres), so a house's casts cost 0.1 s instead of the
0.24 s of marching every ray to the house's far end."""


def _cast(labels: np.ndarray, pad: float, cell: float, steps: np.ndarray, points: np.ndarray,
          tgt: np.ndarray) -> set[int]:
    """Rooms crossed by rays from ``points`` through door samples ``tgt``, marched from the
    door on (a room is convex: the part from a point in it to its door lies inside it), one ray
    per (door sample, direction to 0.5 degree), until a wall."""
    vec = tgt[None, :, :] - points[:, None, :]
    angle = np.round(np.degrees(np.arctan2(vec[..., 1], vec[..., 0])) * 2).astype(int)
    pairs = np.unique(np.stack([np.broadcast_to(np.arange(len(tgt)), angle.shape), angle], -1)
                      .reshape(-1, 2), axis=0)
    origin = tgt[pairs[:, 0]]
    theta = np.radians(pairs[:, 1] / 2.0)
    direction = np.stack([np.cos(theta), np.sin(theta)], -1)
    shape = np.array(labels.shape)
    seen: set[int] = set()
    for s0 in range(0, len(steps), CAST_BLOCK):
        pts = origin[:, None, :] + direction[:, None, :] * steps[None, s0:s0 + CAST_BLOCK, None]
        ij = np.floor((pts + pad) / cell).astype(np.int32)
        inside = ((ij >= 0) & (ij < shape)).all(-1)
        lab = np.where(inside, labels[np.clip(ij[..., 0], 0, shape[0] - 1),
                                      np.clip(ij[..., 1], 0, shape[1] - 1)], -2)
        blocked = lab == -2
        hit = blocked.any(1)
        first = np.where(hit, blocked.argmax(1), lab.shape[1])
        alive = np.arange(lab.shape[1])[None, :] < first[:, None]
        seen |= set(np.unique(lab[alive & (lab >= 0)]).tolist())
        origin, direction = origin[~hit], direction[~hit]  # those march on
        if not len(origin):
            break
    return seen


def visible_rooms(spec: HouseSpec, **kwargs) -> list[frozenset[int]]:
    """For each room, the rooms visible from anywhere inside it (itself included): the union
    over its doors of ``visible_through_doors``."""
    return [frozenset({i}.union(*through.values()))
            for i, through in enumerate(visible_through_doors(spec, **kwargs))]


def geom_rooms(model: mujoco.MjModel, spec: HouseSpec) -> np.ndarray:
    """The room each geom of a built house belongs to (``memnav.envs.builder``'s names:
    ``floor_<i>``, ``wall_<i>``, ``batch_<i>_<k>``, ``furniture_<j>...`` of
    ``spec.furniture[j].room``); -1 for geoms seen from everywhere (ceiling, exterior) and any
    other geom."""
    rooms = np.full(model.ngeom, -1, np.int32)
    for g in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        kind, _, rest = name.partition("_")
        index = rest.split("_")[0]
        if not index.isdigit():
            continue
        if kind in ("floor", "wall", "batch"):
            rooms[g] = int(index)
        elif kind == "furniture" and int(index) < len(spec.furniture):
            rooms[g] = spec.furniture[int(index)].room
    return rooms
