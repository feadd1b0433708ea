"""HouseSpec: the hand-editable description of a house, and its JSON format.

A house is a rectangle footprint tiled by axis-aligned rooms. Doors sit on the wall shared by
two rooms; walls themselves are derived (see ``builder.py``), so editing a layout means
editing rooms, doors, furniture and lights only. Coordinates are metres in MuJoCo's frame:
x east, y north, z up, floor at z = 0.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from memnav.envs import furniture as F
from memnav.envs import materials

FORMAT = "memnav.house/1"
EPS = 1e-6

FURNITURE_KINDS = (*sorted(F.KINDS), "mesh")
"""What ``Furniture.kind`` may be: a primitive composition (``furniture.KINDS``) or a mesh."""

ROOM_TYPES = ("living", "kitchen", "bedroom", "bathroom", "office", "dining", "corridor",
              "storage")


@dataclass
class Room:
    """An axis-aligned room [x0, x1] x [y0, y1] (wall centre lines)."""

    type: str
    x0: float
    y0: float
    x1: float
    y1: float
    floor_material: str
    wall_material: str

    @property
    def width(self) -> float:
        return self.x1 - self.x0

    @property
    def depth(self) -> float:
        return self.y1 - self.y0

    @property
    def centre(self) -> tuple[float, float]:
        return (0.5 * (self.x0 + self.x1), 0.5 * (self.y0 + self.y1))


@dataclass
class Door:
    """A doorway between rooms ``a`` and ``b``, centred at (x, y) on their shared wall.

    ``axis`` is the direction the wall runs: 'x' for a wall of constant y, 'y' for one of
    constant x.
    """

    a: int
    b: int
    axis: str
    x: float
    y: float
    width: float
    height: float


@dataclass
class Furniture:
    """One piece of furniture; ``builder`` expands ``kind`` into primitives.

    ``size`` is the (width along local x, depth along local y, height) bounding box, ``yaw``
    the rotation about z in radians, ``materials`` the primary and secondary materials.
    """

    kind: str
    room: int
    x: float
    y: float
    yaw: float
    size: list[float]
    materials: list[str]
    mesh: dict | None = None
    """``kind == "mesh"``: the asset (``path``, ``up_axis``, ``scale``) placed at ``x, y, yaw``
    (``memnav.envs.assets.furniture_meshes``); ``materials`` may then be empty."""


@dataclass
class Light:
    """A point light (per room) with RGB diffuse colour, already scaled by intensity."""

    room: int
    pos: list[float]
    diffuse: list[float]
    attenuation: list[float] = field(default_factory=lambda: [1.0, 0.0, 0.08])


@dataclass
class HouseSpec:
    """Everything needed to build one house; serialises to JSON losslessly."""

    seed: int | None
    footprint: list[float]
    wall_height: float
    wall_thickness: float
    rooms: list[Room]
    doors: list[Door]
    furniture: list[Furniture]
    lights: list[Light]
    exterior_material: str
    ceiling_material: str
    format: str = FORMAT

    # ------------------------------------------------------------------ JSON

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def to_json(self, path: str | Path | None = None, base: str | Path | None = None) -> str:
        """The JSON text; written to ``path`` if given, with mesh-furniture paths made
        relative to the file's directory (so a folder of houses and meshes can move), or to
        ``base``: the folder the file will be moved to (a staged write)."""
        d = self.to_dict()
        if path is not None:
            base = Path(base if base is not None else Path(path).parent).resolve()
            for f in d["furniture"]:
                if f.get("mesh"):
                    f["mesh"]["path"] = os.path.relpath(Path(f["mesh"]["path"]).resolve(), base)
        text = json.dumps(d, indent=1, sort_keys=True)
        if path is not None:
            Path(path).write_text(text)
        return text

    @classmethod
    def from_dict(cls, d: Any, source: str = "house", base: Path | None = None) -> "HouseSpec":
        """Builds and validates a spec; ``ValueError`` names ``source`` and the field.
        Relative mesh-furniture paths are taken from ``base`` (a file's directory)."""
        if not isinstance(d, dict):
            raise ValueError(f"{source}: expected a JSON object, got {type(d).__name__}")
        if d.get("format", FORMAT) != FORMAT:
            raise ValueError(f"{source}: format: expected {FORMAT!r}, got {d.get('format')!r}")
        try:
            spec = cls(
                seed=d.get("seed"),
                footprint=list(_req(d, "footprint", source)),
                wall_height=_req(d, "wall_height", source),
                wall_thickness=_req(d, "wall_thickness", source),
                rooms=[_build(Room, r, f"{source}: rooms[{i}]")
                       for i, r in enumerate(_req(d, "rooms", source))],
                doors=[_build(Door, r, f"{source}: doors[{i}]")
                       for i, r in enumerate(_req(d, "doors", source))],
                furniture=[_build(Furniture, r, f"{source}: furniture[{i}]")
                           for i, r in enumerate(d.get("furniture", []))],
                lights=[_build(Light, r, f"{source}: lights[{i}]")
                        for i, r in enumerate(d.get("lights", []))],
                exterior_material=_req(d, "exterior_material", source),
                ceiling_material=_req(d, "ceiling_material", source),
            )
        except TypeError as e:  # e.g. iterating a number where a list was expected
            raise ValueError(f"{source}: {e}") from e
        if base is not None:  # new dicts: the caller's data stays as it was
            for f in spec.furniture:
                path = f.mesh.get("path") if isinstance(f.mesh, dict) else None
                if isinstance(path, str) and path and not Path(path).is_absolute():
                    f.mesh = {**f.mesh, "path": str((Path(base) / path).resolve())}
        validate(spec, source)
        return spec

    @classmethod
    def from_json(cls, text: str, source: str = "house", base: Path | None = None
                  ) -> "HouseSpec":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise ValueError(f"{source}: malformed JSON: {e}") from e
        return cls.from_dict(data, source, base)

    @classmethod
    def load(cls, path: str | Path) -> "HouseSpec":
        path = Path(path)
        return cls.from_json(path.read_text(), source=str(path), base=path.parent)

    def materials_used(self) -> list[str]:
        """Distinct material names in first-use order."""
        names = [self.exterior_material, self.ceiling_material]
        for r in self.rooms:
            names += [r.floor_material, r.wall_material]
        for f in self.furniture:
            names += f.materials
        return list(dict.fromkeys(names))


def _req(d: dict, key: str, source: str) -> Any:
    if key not in d:
        raise ValueError(f"{source}: missing field {key!r}")
    return d[key]


def _build(kind: type, d: Any, where: str):
    if not isinstance(d, dict):
        raise ValueError(f"{where}: expected an object, got {type(d).__name__}")
    names = set(kind.__dataclass_fields__)
    unknown = set(d) - names
    if unknown:
        raise ValueError(f"{where}: unknown field(s) {sorted(unknown)}")
    try:
        return kind(**d)
    except TypeError as e:
        raise ValueError(f"{where}: {e}") from e


def _positive(value: Any, where: str) -> None:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        raise ValueError(f"{where}: expected a finite number, got {value!r}")
    if value <= 0:
        raise ValueError(f"{where}: must be > 0, got {value!r}")


def _number(value: Any, where: str) -> None:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        raise ValueError(f"{where}: expected a finite number, got {value!r}")


def _material(name: Any, where: str) -> None:
    if not isinstance(name, str):
        raise ValueError(f"{where}: expected a material name, got {name!r}")
    try:
        materials.parse_material(name)
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None


def validate(spec: HouseSpec, source: str = "house") -> None:
    """Checks geometry and references; raises ``ValueError`` naming the offending field."""
    if len(spec.footprint) != 2:
        raise ValueError(f"{source}: footprint: expected [width, depth], got {spec.footprint!r}")
    for i, v in enumerate(spec.footprint):
        _positive(v, f"{source}: footprint[{i}]")
    _positive(spec.wall_height, f"{source}: wall_height")
    _positive(spec.wall_thickness, f"{source}: wall_thickness")
    _material(spec.exterior_material, f"{source}: exterior_material")
    _material(spec.ceiling_material, f"{source}: ceiling_material")
    if not spec.rooms:
        raise ValueError(f"{source}: rooms: a house needs at least one room")
    fw, fd = spec.footprint
    for i, r in enumerate(spec.rooms):
        where = f"{source}: rooms[{i}]"
        if r.type not in ROOM_TYPES:
            raise ValueError(f"{where}.type: unknown room type {r.type!r}; one of {ROOM_TYPES}")
        for k in ("x0", "y0", "x1", "y1"):
            _number(getattr(r, k), f"{where}.{k}")
        if r.width <= 0:
            raise ValueError(f"{where}: width x1 - x0 must be > 0, got {r.width!r}")
        if r.depth <= 0:
            raise ValueError(f"{where}: depth y1 - y0 must be > 0, got {r.depth!r}")
        if r.x0 < -EPS or r.y0 < -EPS or r.x1 > fw + EPS or r.y1 > fd + EPS:
            raise ValueError(f"{where}: extends outside the footprint [0, {fw}] x [0, {fd}]")
        _material(r.floor_material, f"{where}.floor_material")
        _material(r.wall_material, f"{where}.wall_material")
        for j in range(i):
            o = spec.rooms[j]
            ox = min(r.x1, o.x1) - max(r.x0, o.x0)
            oy = min(r.y1, o.y1) - max(r.y0, o.y0)
            if ox > EPS and oy > EPS:
                raise ValueError(f"{where}: overlaps rooms[{j}] by {ox:.3f} x {oy:.3f} m")
    for i, d in enumerate(spec.doors):
        _validate_door(spec, d, f"{source}: doors[{i}]")
    for i, f in enumerate(spec.furniture):
        where = f"{source}: furniture[{i}]"
        _room_index(spec, f.room, f"{where}.room")
        _number(f.x, f"{where}.x")
        _number(f.y, f"{where}.y")
        _number(f.yaw, f"{where}.yaw")
        if len(f.size) != 3:
            raise ValueError(f"{where}.size: expected [w, d, h], got {f.size!r}")
        for k, v in enumerate(f.size):
            _positive(v, f"{where}.size[{k}]")
        if f.kind not in FURNITURE_KINDS:
            raise ValueError(f"{where}.kind: unknown furniture kind {f.kind!r}; one of "
                             f"{list(FURNITURE_KINDS)}")
        _furniture_in_room(spec, f, where)
        if f.kind == "mesh":
            if not isinstance(f.mesh, dict) or not f.mesh.get("path"):
                raise ValueError(f"{where}.mesh: a mesh piece needs mesh.path")
            if not Path(f.mesh["path"]).exists():
                raise ValueError(f"{where}.mesh.path: no such file {f.mesh['path']!r}")
        elif not f.materials:
            raise ValueError(f"{where}.materials: at least one material is needed")
        for k, m in enumerate(f.materials):
            _material(m, f"{where}.materials[{k}]")
    for i, light in enumerate(spec.lights):
        where = f"{source}: lights[{i}]"
        _room_index(spec, light.room, f"{where}.room")
        if len(light.pos) != 3 or len(light.diffuse) != 3 or len(light.attenuation) != 3:
            raise ValueError(f"{where}: pos, diffuse and attenuation need 3 numbers each")
        _light_in_room(spec, light, where)
        for k, v in enumerate(light.diffuse):
            _number(v, f"{where}.diffuse[{k}]")
            if v < 0:
                raise ValueError(f"{where}.diffuse[{k}]: must be >= 0, got {v!r}")


def _room_index(spec: HouseSpec, idx: Any, where: str) -> None:
    if isinstance(idx, bool) or not isinstance(idx, int) or not 0 <= idx < len(spec.rooms):
        raise ValueError(f"{where}: no room {idx!r} (house has {len(spec.rooms)})")


def _extent(lo: float, hi: float) -> str:
    return f"[{lo:.2f}, {hi:.2f}]"


def _outside(spec: HouseSpec, room: int, axis: str, lo: float, hi: float, slack: float
             ) -> str | None:
    """Why the interval [lo, hi] along ``axis`` ('x' or 'y') is not inside rooms[room] widened
    by ``slack`` (None: it is): the footprint is named first, as the bigger mistake."""
    k = 0 if axis == "x" else 1
    size = spec.footprint[k]
    if lo < -slack - EPS or hi > size + slack + EPS:
        return f"outside the footprint [0, {size:g}] along {axis}"
    r = spec.rooms[room]
    r_lo, r_hi = (r.x0, r.x1) if axis == "x" else (r.y0, r.y1)
    if lo < r_lo - slack - EPS or hi > r_hi + slack + EPS:
        return f"outside its room, rooms[{room}] {_extent(r_lo, r_hi)} along {axis}"
    return None


def _furniture_in_room(spec: HouseSpec, f: Furniture, where: str) -> None:
    """A piece stands in its own room: its centre inside the room's wall centre lines, its
    (rotated) footprint at most into the walls' thickness, never beyond them (into the next
    room, or floating outside the house)."""
    c, s = abs(math.cos(f.yaw)), abs(math.sin(f.yaw))
    half = (0.5 * (f.size[0] * c + f.size[1] * s), 0.5 * (f.size[0] * s + f.size[1] * c))
    for k, axis in enumerate("xy"):
        centre = f.x if axis == "x" else f.y
        for lo, hi, slack, what in ((centre, centre, 0.0, "its centre"),
                                    (centre - half[k], centre + half[k],
                                     0.5 * spec.wall_thickness, "its footprint " +
                                     _extent(centre - half[k], centre + half[k]))):
            why = _outside(spec, f.room, axis, lo, hi, slack)
            if why:
                fix = ("move it inside the house" if "footprint" in why else
                       f"move it into rooms[{f.room}], or set its room to the one it is in")
                raise ValueError(f"{where}.{axis}: {f.kind} at {axis} = {centre:g}: {what} is "
                                 f"{why}; {fix}")


def _light_in_room(spec: HouseSpec, light: Light, where: str) -> None:
    """A light hangs inside its room, above the floor and at most at the ceiling."""
    for k, v in enumerate(light.pos):
        _number(v, f"{where}.pos[{k}]")
    for k, axis in enumerate("xy"):
        why = _outside(spec, light.room, axis, light.pos[k], light.pos[k], 0.0)
        if why:
            raise ValueError(f"{where}.pos[{k}]: {axis} = {light.pos[k]:g} is {why}")
    z = light.pos[2]
    if not 0 < z <= spec.wall_height + EPS:
        raise ValueError(f"{where}.pos[2]: z = {z:g} is outside the room's height "
                         f"(0, wall_height {spec.wall_height:g}]")


def _validate_door(spec: HouseSpec, d: Door, where: str) -> None:
    n = len(spec.rooms)
    for k in ("a", "b"):
        idx = getattr(d, k)
        if not isinstance(idx, int) or not 0 <= idx < n:
            raise ValueError(f"{where}.{k}: no room {idx!r} (house has {n})")
    if d.a == d.b:
        raise ValueError(f"{where}: a door must join two different rooms, got {d.a} twice")
    if d.axis not in ("x", "y"):
        raise ValueError(f"{where}.axis: expected 'x' or 'y', got {d.axis!r}")
    _positive(d.width, f"{where}.width")
    _positive(d.height, f"{where}.height")
    if d.height > spec.wall_height:
        raise ValueError(f"{where}.height: {d.height} exceeds wall_height {spec.wall_height}")
    span = shared_wall(spec.rooms[d.a], spec.rooms[d.b])
    if span is None or span[0] != d.axis:
        raise ValueError(f"{where}: rooms {d.a} and {d.b} share no wall running along "
                         f"{d.axis!r}")
    _, line, lo, hi = span
    along, across = (d.x, d.y) if d.axis == "x" else (d.y, d.x)
    if abs(across - line) > 1e-3:
        raise ValueError(f"{where}: centre is {abs(across - line):.3f} m off the shared wall")
    if along - d.width / 2 < lo - EPS or along + d.width / 2 > hi + EPS:
        raise ValueError(f"{where}: opening [{along - d.width / 2:.2f}, "
                         f"{along + d.width / 2:.2f}] exceeds the shared wall [{lo:.2f}, {hi:.2f}]")


def shared_wall(a: Room, b: Room) -> tuple[str, float, float, float] | None:
    """The wall two rooms share: (axis, line coordinate, lo, hi), or None."""
    tol = 1e-4
    for x in ((a.x1, b.x0), (a.x0, b.x1)):
        if abs(x[0] - x[1]) < tol:
            lo, hi = max(a.y0, b.y0), min(a.y1, b.y1)
            if hi - lo > tol:
                return ("y", x[0], lo, hi)
    for y in ((a.y1, b.y0), (a.y0, b.y1)):
        if abs(y[0] - y[1]) < tol:
            lo, hi = max(a.x0, b.x0), min(a.x1, b.x1)
            if hi - lo > tol:
                return ("x", y[0], lo, hi)
    return None
