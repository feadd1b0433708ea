"""ImageNav episodes: sampling by geodesic distance and the dataset format.

Scene ids and the train/val/test house splits are ``memnav.envs.scene_ids``.

On disk an episode follows the public image-goal-nav-dataset (Habitat) layout: a JSON list of
``{"episode_id", "scene_id", "start_position", "start_rotation", "info": {"geodesic_distance",
"difficulty"}, "goals": [{"position", "radius", "rotation"}], "shortest_paths",
"start_room"}``, optionally wrapped as ``{"episodes": [...]}`` (Habitat's wrapper), gzipped
when the name ends in ``.gz``.

Files read are written back losslessly: an ``Episode`` read from a file keeps the object it
came from (``Episode.source``), and ``save_episodes`` writes that object back with only what
changed replaced. ``episode_id`` keeps its JSON type, positions keep all three coordinates
(Habitat's height y is data: memnav takes floor heights from its scenes), ``start_rotation``
and ``goals[].rotation`` are kept as written (a quaternion and its negation are the same
rotation: one that is re-written has ``w >= 0`` up to the ``yaw`` range), ``goals[].radius``
stays as given (``null`` means the env's ``success_distance``), and keys memnav does not use
stay verbatim at episode and goal level. What memnav knows and the source lacked (a goal
heading other than Habitat's default, a difficulty other than the geodesic's bin, a shortest
path, a start room) goes under one episode key ``"memnav"``, a name Habitat does not use.

Goal heading: a file without ``goals[0].rotation`` (the public dataset has none) gets the
heading Habitat's ``ImageGoalSensor`` derives from the id: ``seed = abs(hash(episode_id)) %
2**32``, ``angle = numpy.random.RandomState(seed).uniform(0, 2 pi)``, a rotation by
``angle`` about Habitat's up axis (``goal_heading_angle``). For integer ids ``hash`` is the
id itself, so memnav shows the same goal view as Habitat. Python salts ``hash`` of strings
per process, so for string ids Habitat's heading is not reproducible even by Habitat; memnav
then seeds with ``zlib.crc32(episode_id.encode("utf-8"))``, stable across runs.

Frames: memnav works in MuJoCo's z-up frame (x east, y north, z up; yaw CCW from +x).
Habitat is y-up with agents looking down -z. Positions map as ``(x_h, y_h, z_h) =
(x, z, -y)`` (a proper rotation), so the floor is ``y_h = 0``. A Habitat heading is a
rotation by ``theta`` about +y_h stored as quaternion ``[x, y, z, w] = [0, sin(theta/2), 0,
cos(theta/2)]``; its forward vector ``(-sin theta, 0, -cos theta)`` is ``(cos yaw, sin yaw)``
in MuJoCo, hence ``yaw = theta + pi/2``.

Checks at load: ``episode_id``s are unique in a file, and rotations are unit quaternions
about the up axis (``ROTATION_TOLERANCE``). Whether starts and goals lie on a scene's
navigable island needs its grid: ``check_navigable`` (the env runs it once per scene build).
"""

from __future__ import annotations

import copy
import gzip
import json
import logging
import math
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from memnav.atomic import check_output_file, write_bytes_atomic
from memnav.cli_errors import one_line_errors
from memnav.envs.assets.sources import resolve_scenes
from memnav.envs.navgrid import NavGrid, steepest_neighbour
from memnav.envs.scene import Scene
from memnav.envs.scene_ids import SceneSplits
from memnav.values import is_number, is_positive, is_vector

log = logging.getLogger("memnav.episodes")

DIFFICULTIES: dict[str, tuple[float, float]] = {
    "easy": (1.5, 3.0), "medium": (3.0, 5.0), "hard": (5.0, 10.0), "extra": (10.0, 15.0)}
FORMATS = ("imagenav", "habitat")
ROTATION_TOLERANCE = 1e-2
"""How far a rotation's norm may be from 1. Habitat writes unit quaternions (float
precision); 1e-2 still takes a hand-written one rounded to two decimals ([0, 0.71, 0,
0.71] is 4e-3 off) and refuses a zero or unnormalised one, which is not a rotation."""


@dataclass
class Episode:
    """One start/goal pair in memnav's frame; ``geodesic_distance`` in metres."""

    episode_id: str | int
    """As the file has it (the public dataset's ids are integers); generated ids are strings."""
    scene_id: str
    start: tuple[float, float, float]
    """(x, y, yaw) in memnav's frame."""
    goal: tuple[float, float, float]
    geodesic_distance: float
    difficulty: str
    goal_radius: float | None = 1.0
    """The success distance of this episode; None: the env's ``success_distance``."""
    shortest_path: list[tuple[float, float]] | None = None
    start_room: int | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    """Episode keys memnav does not use, written back verbatim."""
    start_height: float = 0.0
    """Habitat's y of the start (data only: the env stands on its scene's floor)."""
    goal_height: float = 0.0
    source: dict[str, Any] | None = field(default=None, repr=False, compare=False)
    """The object read from a file, written back with only what changed replaced."""


# ----------------------------------------------------------------------------- frames


def to_habitat_position(x: float, y: float, z: float = 0.0) -> list[float]:
    return [float(x), float(z), float(-y)]


def from_habitat_position(p: list[float]) -> tuple[float, float, float]:
    return float(p[0]), float(-p[2]), float(p[1])


def yaw_to_habitat_rotation(yaw: float) -> list[float]:
    theta = yaw - math.pi / 2
    return [0.0, math.sin(theta / 2), 0.0, math.cos(theta / 2)]


def habitat_rotation_to_yaw(q: list[float]) -> float:
    """The yaw of a unit quaternion ``[x, y, z, w]`` about Habitat's up axis; ``ValueError``
    for any other (a zero quaternion, a norm off 1 by over ``ROTATION_TOLERANCE``, NaN)."""
    qx, qy, qz, qw = (float(v) for v in q)
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if not abs(norm - 1.0) <= ROTATION_TOLERANCE:  # NaN fails too
        raise ValueError(f"rotation {q!r} is not a unit quaternion (norm {norm:.4g})")
    if abs(qx) > 1e-3 or abs(qz) > 1e-3:
        raise ValueError(f"rotation {q!r} is not about the up axis")
    theta = 2 * math.atan2(qy, qw)
    return (theta + math.pi / 2 + math.pi) % (2 * math.pi) - math.pi


# ----------------------------------------------------------------------------- sampling


def _shortest_path(field: np.ma.MaskedArray, grid: NavGrid, cell: tuple[int, int],
                   max_len: int = 10_000) -> list[tuple[float, float]]:
    """Steepest descent over 8-neighbours of a distance field, from ``cell`` to its seed."""
    values = field.filled(np.inf)
    i, j = cell
    path = [grid.to_world(i, j)]
    for _ in range(max_len):
        nxt = steepest_neighbour(values, i, j)
        if nxt is None:
            break
        i, j = nxt
        path.append(grid.to_world(i, j))
    return path[::6] + [path[-1]] if len(path) > 6 else path


def generate_episodes(grid: NavGrid, scene_id: str, counts: dict[str, int],
                      rng: np.random.Generator, goals_per_start: int = 10,
                      max_starts: int = 5000, patience: int = 40, goal_radius: float = 1.0,
                      with_paths: bool = False, room_of=None, skip_unfillable: bool = False,
                      floor_height: float = 0.0) -> list[Episode]:
    """Samples ``counts[difficulty]`` episodes on ``grid``'s island.

    Each random start's geodesic field (one fast-marching solve) serves up to
    ``goals_per_start`` goals, each drawn uniformly among island cells in a bin that still
    needs episodes. Raises ``ValueError`` naming the scene and bin when the island is too
    small to fill it (no start in ``patience`` consecutive tries had a goal in the bin),
    instead of sampling forever; with ``skip_unfillable`` it logs that and drops the bin.
    ``room_of(x, y)`` optionally labels the start room; ``floor_height`` (the scene's
    ``floor_z``) is the episodes' height in the file (Habitat's y).
    """
    for name in counts:
        if name not in DIFFICULTIES:
            raise ValueError(f"difficulty {name!r}: expected one of {sorted(DIFFICULTIES)}")
    need = {k: int(v) for k, v in counts.items() if v > 0}
    out: list[Episode] = []
    cells = np.argwhere(grid.island)
    longest, starts = 0.0, 0
    misses = {k: 0 for k in need}  # consecutive starts that had no goal in a bin

    def fail(names: list[str], why: str) -> ValueError:
        bins = ", ".join(f"{k} ({DIFFICULTIES[k][0]}-{DIFFICULTIES[k][1]} m, {need[k]} left)"
                         for k in names)
        return ValueError(f"scene {scene_id}: cannot fill {bins}: {why}; longest geodesic "
                          f"found {longest:.2f} m over {starts} starts")

    while need:
        if starts >= max_starts:
            raise fail(list(need), f"gave up after max_starts={max_starts}")
        starts += 1
        si, sj = cells[rng.integers(len(cells))]
        sx, sy = grid.to_world(int(si), int(sj))
        field = grid.distance_field(sx, sy)
        values = field.filled(-1.0)
        longest = max(longest, float(values.max()))
        taken = 0
        for name in list(need):
            lo, hi = DIFFICULTIES[name]
            cand = np.argwhere((values >= lo) & (values < hi))
            if not len(cand):
                misses[name] += 1
                if misses[name] >= patience:
                    err = fail([name], f"no start had a goal that far in {patience} tries "
                                       "(the house is too small for this bin)")
                    if not skip_unfillable:
                        raise err
                    log.warning("%s; skipping the bin", err)
                    del need[name]
                continue
            misses[name] = 0
            k = min(need[name], max(1, goals_per_start // len(need)), len(cand))
            for gi, gj in cand[rng.choice(len(cand), size=k, replace=False)]:
                gx, gy = grid.to_world(int(gi), int(gj))
                path = _shortest_path(field, grid, (int(gi), int(gj)))[::-1] if with_paths \
                    else None
                out.append(Episode(
                    episode_id="", scene_id=scene_id,
                    start=(sx, sy, float(rng.uniform(-math.pi, math.pi))),
                    goal=(gx, gy, float(rng.uniform(-math.pi, math.pi))),
                    geodesic_distance=float(values[gi, gj]), difficulty=name,
                    goal_radius=goal_radius, shortest_path=path,
                    start_room=room_of(sx, sy) if room_of else None,
                    start_height=floor_height, goal_height=floor_height))
                taken += 1
            need[name] -= k
            if need[name] <= 0:
                del need[name]
            if taken >= goals_per_start:
                break
    rng.shuffle(out)
    for k, ep in enumerate(out):
        ep.episode_id = f"{scene_id}:{k:06d}"
    return out


# ----------------------------------------------------------------------------- file format


def goal_heading_angle(episode_id: str | int) -> float:
    """Habitat's goal heading for an episode without one (radians about Habitat's up axis,
    in [0, 2 pi)): ``ImageGoalSensor``'s rule, with a stable seed for string ids (module
    docstring)."""
    if isinstance(episode_id, str):
        seed = zlib.crc32(episode_id.encode("utf-8"))
    else:
        seed = abs(hash(episode_id)) % 2 ** 32
    return float(np.random.RandomState(seed).uniform(0, 2 * np.pi))


def default_goal_yaw(episode_id: str | int) -> float:
    """``goal_heading_angle`` as a yaw in memnav's frame."""
    angle = goal_heading_angle(episode_id)
    return habitat_rotation_to_yaw([0.0, math.sin(angle / 2), 0.0, math.cos(angle / 2)])


def _path_dicts(path: list[tuple[float, float]] | None) -> list | None:
    return None if path is None else [[to_habitat_position(x, y) for x, y in path]]


def episode_to_dict(ep: Episode) -> dict[str, Any]:
    """The file object of ``ep``: its source with what changed replaced (module docstring),
    or memnav's full layout for a generated episode."""
    if ep.source is not None:
        return _updated_source(ep)
    return {
        "episode_id": ep.episode_id,
        "scene_id": ep.scene_id,
        "start_position": to_habitat_position(ep.start[0], ep.start[1], ep.start_height),
        "start_rotation": yaw_to_habitat_rotation(ep.start[2]),
        "info": {"geodesic_distance": ep.geodesic_distance, "difficulty": ep.difficulty},
        "goals": [{"position": to_habitat_position(ep.goal[0], ep.goal[1], ep.goal_height),
                   "radius": ep.goal_radius,
                   "rotation": yaw_to_habitat_rotation(ep.goal[2])}],
        "shortest_paths": _path_dicts(ep.shortest_path),
        "start_room": ep.start_room,
        **ep.extra,
    }


def _same_yaw(a: float, b: float) -> bool:
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi) < 1e-6


def _same_position(v: Any, x: float, y: float, h: float) -> bool:
    return isinstance(v, list) and len(v) == 3 and np.allclose(
        from_habitat_position(v), (x, y, h), rtol=0, atol=1e-6)


def _updated_source(ep: Episode) -> dict[str, Any]:
    out = copy.deepcopy(ep.source)
    # what memnav knows and the source lacked; keys of a source's own "memnav" object that
    # memnav does not write are kept
    added = {k: v for k, v in (out.pop("memnav", None) or {}).items() if k not in _OURS}
    out["episode_id"] = ep.episode_id
    if str(out.get("scene_id")) != ep.scene_id:
        out["scene_id"] = ep.scene_id
    if not _same_position(out.get("start_position"), ep.start[0], ep.start[1], ep.start_height):
        out["start_position"] = to_habitat_position(ep.start[0], ep.start[1], ep.start_height)
    if not _same_yaw(habitat_rotation_to_yaw(out["start_rotation"]), ep.start[2]):
        out["start_rotation"] = yaw_to_habitat_rotation(ep.start[2])
    goal = out["goals"][0]
    if not _same_position(goal.get("position"), ep.goal[0], ep.goal[1], ep.goal_height):
        goal["position"] = to_habitat_position(ep.goal[0], ep.goal[1], ep.goal_height)
    if goal.get("radius") != ep.goal_radius:
        goal["radius"] = ep.goal_radius
    if goal.get("rotation") is not None:
        if not _same_yaw(habitat_rotation_to_yaw(goal["rotation"]), ep.goal[2]):
            goal["rotation"] = yaw_to_habitat_rotation(ep.goal[2])
    elif not _same_yaw(default_goal_yaw(ep.episode_id), ep.goal[2]):
        added["goal_rotation"] = yaw_to_habitat_rotation(ep.goal[2])
    info = out.setdefault("info", {})
    if info.get("geodesic_distance") != ep.geodesic_distance:
        info["geodesic_distance"] = ep.geodesic_distance
    if "difficulty" in info:
        info["difficulty"] = ep.difficulty
    elif ep.difficulty not in _bins_of(ep.geodesic_distance):
        added["difficulty"] = ep.difficulty
    # Habitat's shortest_paths hold ShortestPathPoint objects and its start_room a name:
    # memnav's own path and room index stay under "memnav" when they differ from the file's
    theirs = _read_path(out.get("shortest_paths"))
    if ep.shortest_path is not None and ep.shortest_path != theirs:
        added["shortest_path"] = _path_dicts(ep.shortest_path)[0]
    elif ep.shortest_path is None and theirs is not None:
        out["shortest_paths"] = None  # dropped by the user
    if ep.start_room is not None and ep.start_room != out.get("start_room"):
        added["start_room"] = ep.start_room
    for k in [k for k in out if k not in _KNOWN and k not in ep.extra]:
        del out[k]  # an unknown key the user removed from ``extra``
    out.update(ep.extra)
    if added:
        out["memnav"] = added
    return out


_KNOWN = {"episode_id", "scene_id", "start_position", "start_rotation", "info", "goals",
          "shortest_paths", "start_room", "memnav"}
_OURS = {"goal_rotation", "difficulty", "shortest_path", "start_room"}
"""The keys memnav writes in an episode's "memnav" object."""


def _read_path(paths: Any) -> list[tuple[float, float]] | None:
    """memnav's shortest path from ``shortest_paths``: the first path's points, each a
    position or a Habitat ``ShortestPathPoint`` object (``{"position", ...}``)."""
    if not paths:
        return None
    if not isinstance(paths, list) or not isinstance(paths[0], list):
        raise ValueError("shortest_paths: expected a list of paths (lists of points)")
    pts = [p.get("position") if isinstance(p, dict) else p for p in paths[0]]
    return [from_habitat_position(_vec(p, 3, "shortest_paths"))[:2] for p in pts]


def episode_from_dict(d: Any, where: str) -> Episode:
    """Parses one dataset episode; ``ValueError`` names ``where`` (file and index) and id."""
    if not isinstance(d, dict):
        raise ValueError(f"{where}: expected an object, got {type(d).__name__}")
    eid = d.get("episode_id", "?")
    where = f"{where} (episode_id {eid!r})"
    try:
        for key in ("episode_id", "scene_id", "start_position", "start_rotation", "goals"):
            if key not in d:
                raise ValueError(f"missing field {key!r}")
        if isinstance(eid, bool) or not isinstance(eid, (str, int)):
            raise ValueError(f"episode_id: expected a string or an integer, got {eid!r}")
        ours = d.get("memnav") or {}
        if not isinstance(ours, dict):
            raise ValueError(f"memnav: expected an object, got {ours!r}")
        sx, sy, sh = from_habitat_position(_vec(d["start_position"], 3, "start_position"))
        yaw = _yaw(d["start_rotation"], "start_rotation")
        goals = d["goals"]
        if not isinstance(goals, list) or not goals or not isinstance(goals[0], dict):
            raise ValueError("goals: expected a non-empty list of objects")
        g = goals[0]
        gx, gy, gh = from_habitat_position(_vec(g.get("position"), 3, "goals[0].position"))
        if g.get("rotation") is not None:
            gyaw = _yaw(g["rotation"], "goals[0].rotation")
        elif ours.get("goal_rotation") is not None:
            gyaw = _yaw(ours["goal_rotation"], "memnav.goal_rotation")
        else:  # the public dataset has none: Habitat's heading from the id
            gyaw = default_goal_yaw(eid)
        radius = g.get("radius")
        if radius is not None and not is_positive(radius):
            raise ValueError(f"goals[0].radius: expected a positive number or null, got "
                             f"{radius!r}")
        info = d.get("info") or {}
        if not isinstance(info, dict):
            raise ValueError(f"info: expected an object, got {info!r}")
        geo = info.get("geodesic_distance")
        if not (is_number(geo) and geo >= 0):
            raise ValueError("info.geodesic_distance: expected a finite number >= 0, got "
                             f"{geo!r}")
        diff = info.get("difficulty") or ours.get("difficulty") or difficulty_of(geo)
        if diff not in DIFFICULTIES:
            raise ValueError(f"info.difficulty: unknown {diff!r}")
        path = _read_path([ours["shortest_path"]]) if ours.get("shortest_path") else \
            _read_path(d.get("shortest_paths"))
        room = ours["start_room"] if ours.get("start_room") is not None else d.get("start_room")
        return Episode(
            episode_id=eid, scene_id=str(d["scene_id"]), start=(sx, sy, yaw),
            goal=(gx, gy, gyaw), geodesic_distance=float(geo), difficulty=diff,
            goal_radius=None if radius is None else float(radius), shortest_path=path,
            start_room=room, extra={k: v for k, v in d.items() if k not in _KNOWN},
            start_height=sh, goal_height=gh, source=copy.deepcopy(d))
    except (ValueError, TypeError) as e:
        raise ValueError(f"{where}: {e}") from None


def _vec(v: Any, n: int, name: str) -> list[float]:
    if not is_vector(v, n):
        raise ValueError(f"{name}: expected {n} finite numbers, got {v!r}")
    return list(v)


def _yaw(v: Any, name: str) -> float:
    """``habitat_rotation_to_yaw`` of field ``name``, its errors naming the field."""
    q = _vec(v, 4, name)
    try:
        return habitat_rotation_to_yaw(q)
    except ValueError as e:
        raise ValueError(f"{name}: {e}") from None


def _bins_of(geodesic: float) -> list[str]:
    return [name for name, (lo, hi) in DIFFICULTIES.items() if lo <= geodesic < hi][:1]


def difficulty_of(geodesic: float) -> str:
    for name, (lo, hi) in DIFFICULTIES.items():
        if lo <= geodesic < hi:
            return name
    raise ValueError(f"geodesic distance {geodesic!r} is outside every difficulty bin")


# ----------------------------------------------------------------------------- navigability


def nearest_navigable(grid: NavGrid, x: float, y: float) -> float:
    """Distance (m) from (x, y) to the nearest island cell centre (a scan of the island:
    for error messages only)."""
    i, j = np.nonzero(grid.island)
    cx = grid.origin[0] + (j + 0.5) * grid.res
    cy = grid.origin[1] + (i + 0.5) * grid.res
    return float(np.hypot(cx - x, cy - y).min())


def off_island(grid: NavGrid, ep: Episode) -> str | None:
    """What keeps ``ep`` from being served on its scene's ``grid``: ``"episode 'e7': start
    (x, y) is off the navigable island of scene 's' (nearest navigable cell 0.40 m away)"``
    (or its goal), None when both lie on the island. The env's reset says this;
    ``check_navigable`` prefixes the file."""
    for what, (x, y, _) in (("start", ep.start), ("goal", ep.goal)):
        if not grid.is_navigable(x, y):
            how = "is off" if what == "start" else "is unreachable: off"
            return (f"episode {ep.episode_id!r}: {what} ({x:.2f}, {y:.2f}) {how} the navigable "
                    f"island of scene {ep.scene_id!r} (nearest navigable cell "
                    f"{nearest_navigable(grid, x, y):.2f} m away)")
    return None


def check_navigable(episodes: list[Episode], grid: NavGrid, where: str | Path) -> None:
    """Raises a one-line ``ValueError`` naming ``where`` (the episodes file) for the first
    of ``episodes`` (one scene's, on its ``grid``) whose start or goal is off the navigable
    island, and how many more are. Two vectorised lookups: cheap for thousands."""
    if not episodes:
        return
    pts = np.array([(e.start[0], e.start[1], e.goal[0], e.goal[1]) for e in episodes])
    bad = np.flatnonzero(~(grid.navigable(pts[:, 0], pts[:, 1])
                           & grid.navigable(pts[:, 2], pts[:, 3])))
    if len(bad):
        more = f"; {len(bad) - 1} more episodes of this scene likewise" if len(bad) > 1 else ""
        raise ValueError(f"{where}: {off_island(grid, episodes[bad[0]])}{more}")


class EpisodeList(list):
    """The episodes of a file, and the other keys of its Habitat wrapper
    (``{"episodes": [...], ...}``; None for a plain list), which ``save_episodes`` writes
    back (filter it in place, ``eps[:] = [...]``, to keep them)."""

    wrapper: dict[str, Any] | None = None


def save_episodes(episodes: Iterable[Episode], path: str | Path, format: str = "imagenav"
                  ) -> Path:
    """Writes episodes atomically; ``format`` 'imagenav' (a JSON list) or 'habitat'
    (``{"episodes": [...]}``, with the other keys of the wrapper an ``EpisodeList`` was
    read from); gzip when ``path`` ends in ``.gz``."""
    if format not in FORMATS:
        raise ValueError(f"format: expected one of {FORMATS}, got {format!r}")
    path = Path(path)
    items = [episode_to_dict(e) for e in episodes]
    wrapper = getattr(episodes, "wrapper", None) or {"episodes": None}
    payload = items if format == "imagenav" else {
        k: items if k == "episodes" else copy.deepcopy(v) for k, v in wrapper.items()}
    data = json.dumps(payload).encode()
    return write_bytes_atomic(path, gzip.compress(data) if path.suffix == ".gz" else data)


def load_episodes(path: str | Path) -> EpisodeList:
    """Reads either format (plain or gzipped); errors name the file and the episode. Refuses
    duplicate ``episode_id``s (``1`` and ``"1"`` count as one: results and logs print ids
    as text)."""
    path = Path(path)
    try:
        raw = path.read_bytes()
        if raw[:2] == b"\x1f\x8b":
            raw = gzip.decompress(raw)
        data = json.loads(raw)
    except FileNotFoundError:
        raise ValueError(f"{path}: no such episode file") from None
    except (OSError, EOFError, gzip.BadGzipFile) as e:
        raise ValueError(f"{path}: truncated or corrupt gzip data ({e})") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{path}: not valid JSON ({e})") from None
    wrapper = None
    if isinstance(data, dict):
        if "episodes" not in data:
            raise ValueError(f"{path}: expected a list of episodes or {{\"episodes\": [...]}}")
        wrapper = {k: (None if k == "episodes" else v) for k, v in data.items()}
        data = data["episodes"]
    if not isinstance(data, list):
        raise ValueError(f"{path}: expected a list of episodes, got {type(data).__name__}")
    if not data:
        raise ValueError(f"{path}: no episodes in this file")
    out = EpisodeList(episode_from_dict(d, f"{path}: episode {i}") for i, d in enumerate(data))
    first: dict[str, int] = {}
    for i, e in enumerate(out):
        j = first.setdefault(str(e.episode_id), i)
        if j != i:
            raise ValueError(f"{path}: episode {i} (episode_id {e.episode_id!r}): duplicate "
                             f"episode_id, also episode {j} (episode_id "
                             f"{out[j].episode_id!r})")
    out.wrapper = wrapper
    return out


@one_line_errors
def main(argv: list[str] | None = None) -> None:
    """``python -m memnav.envs.episodes --split train --per-level 3000 --out FILE``; a bad
    input ends in one ``error:`` line (``memnav.cli_errors``)."""
    import argparse
    import time

    from tqdm import tqdm

    p = argparse.ArgumentParser(description="Generate an ImageNav episode dataset for a split.")
    p.add_argument("--split", default="train", choices=["train", "val", "test"])
    p.add_argument("--scenes", help="use only the first N scenes of the split, or any scene "
                   "source instead of the split: ids, files, a directory, procedural:A-B")
    p.add_argument("--per-level", type=int, default=None,
                   help="episodes per difficulty per scene (paper: 3000 train, 100 test)")
    p.add_argument("--levels", nargs="+", default=list(DIFFICULTIES))
    p.add_argument("--format", default="imagenav", choices=FORMATS)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, required=True, help="e.g. data/train.json.gz")
    args = p.parse_args(argv)
    check_output_file(args.out)  # before the episodes are generated, not after
    per_level = args.per_level or (3000 if args.split == "train" else 100)
    if args.scenes is None or args.scenes.isdigit():
        n = int(args.scenes) if args.scenes else None
        scene_ids = SceneSplits().scene_ids(args.split)[:n]
    else:
        scene_ids = list(resolve_scenes(args.scenes.split(",")))
    rng = np.random.default_rng([args.seed, ["train", "val", "test"].index(args.split)])
    episodes: list[Episode] = []
    t0 = time.perf_counter()
    for scene_id in tqdm(scene_ids, desc=f"{args.split} scenes"):
        scene = Scene.load(scene_id)
        episodes += generate_episodes(scene.grid, scene_id, {k: per_level for k in args.levels},
                                      rng, goals_per_start=20, room_of=scene.room_of,
                                      skip_unfillable=True, floor_height=scene.floor_z)
    save_episodes(episodes, args.out, args.format)
    print(f"{len(episodes)} episodes over {len(scene_ids)} scenes in "
          f"{time.perf_counter() - t0:.0f} s -> {args.out}")


if __name__ == "__main__":
    main()
