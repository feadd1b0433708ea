"""Navigation grid: occupancy from the compiled MuJoCo model, geodesic distance by FMM.

The raster is built from geometry (``MjModel`` + ``MjData``), not from a HouseSpec, so any
scene that compiles — procedural, MJCF or imported meshes — gets a grid. Every geom whose
z-extent meets the agent's height band is projected onto the floor plane; the free space is
then eroded by the agent radius and the largest connected island is kept for sampling.
With ``floor_support`` (mesh scenes: scans have openings onto unscanned space) free cells
also need floor triangles under them, like a navmesh. Geodesic distances come from
scikit-fmm's fast marching on that island.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

import cv2
import mujoco
import numpy as np
import skfmm
from scipy import ndimage


@dataclass(frozen=True)
class GridConfig:
    """How geometry becomes a navigation raster."""

    resolution: float = 0.05
    """Cell size in metres."""
    agent_radius: float = 0.18
    """Free cells are at least this far from any obstacle."""
    height_band: tuple[float, float] = (0.1, 1.5)
    """Geometry between these heights (metres above the floor) blocks the agent."""
    floor_tolerance: float = 0.15
    """With floor support (scans): upward faces this close to the floor height are floor."""
    floor_gap: float = 0.1
    """With floor support: scan holes in the floor narrower than about twice this (at least
    two cells) are closed (unscanned specks under furniture); wider ones are holes."""

    def __post_init__(self):
        if self.resolution <= 0 or self.agent_radius < 0:
            raise ValueError(f"GridConfig: resolution must be > 0 and agent_radius >= 0, got "
                             f"{self.resolution}, {self.agent_radius}")
        if not self.height_band[0] < self.height_band[1]:
            raise ValueError(f"GridConfig.height_band: need lo < hi, got {self.height_band}")


_SEGMENTS = 24  # polygon sides for round primitives
MIN_AREA = 0.5
"""An island smaller than this (m^2) is no navigable area: the agent could not move. (Not
in ``GridConfig``: its fields key the expert datasets and walk caches.)"""
OPEN_FRACTION = 0.5
ENCLOSED_AREA = 4.0
"""With floor support, a scene is open (a stage, a scan whose walls open onto unscanned
space), and all of its floor navigable rather than only its enclosed part, when its largest
enclosed free region (out of reach of the raster's border) is both under ``ENCLOSED_AREA``
m^2 and under ``OPEN_FRACTION`` of all its free floor: a room is enclosed whatever stands
outside it, while the inside of a hollow box on a stage is not a house."""
FIELD_CACHE = 24
"""Distance fields kept per grid (~0.7 MB each for a 9-room house at 5 cm): a protocol's
12 episodes per house, start and goal, when its stream is replayed."""
MAX_OPEN_SPAN = 200.0
"""An open scene's raster spans its floor, but at most this many metres (a ground plane far
larger than the scene is cut to the obstacles' bounds plus the rest of this span)."""


def _local_outline(model: mujoco.MjModel, g: int) -> np.ndarray | None:
    """Points of geom ``g`` in its local frame whose hull bounds it (None: skip)."""
    size = model.geom_size[g]
    kind = model.geom_type[g]
    ang = np.linspace(0, 2 * np.pi, _SEGMENTS, endpoint=False)
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * size
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER or kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        r, h = size[0], size[1] + (size[0] if kind == mujoco.mjtGeom.mjGEOM_CAPSULE else 0)
        ring = np.stack([r * np.cos(ang), r * np.sin(ang)], 1)
        return np.concatenate([np.c_[ring, np.full(len(ring), z)] for z in (-h, h)])
    if kind in (mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_ELLIPSOID):
        rx, ry, rz = (size[0],) * 3 if kind == mujoco.mjtGeom.mjGEOM_SPHERE else size
        ring = np.stack([rx * np.cos(ang), ry * np.sin(ang)], 1)
        return np.concatenate([np.c_[ring, np.full(len(ring), z)] for z in (-rz, 0.0, rz)])
    return None  # planes, height fields: floors, never obstacles here


class NavGrid:
    """A boolean navigability raster with world <-> cell conversion and geodesics.

    ``free[i, j]`` is cell row ``i`` (y), column ``j`` (x); cell centres sit at
    ``origin + (j + 0.5, i + 0.5) * resolution``. ``island`` is the largest connected
    free component not connected to the raster's border (the outdoors; for a scan whose walls
    open onto unscanned space, where nothing is enclosed, its floor bounds it), where
    episodes are sampled; ``enclosed_only=False`` lets open scenes (no outer walls) use
    outdoor space.
    """

    def __init__(self, occupied: np.ndarray, origin: tuple[float, float], config: GridConfig,
                 enclosed_only: bool = True, support: np.ndarray | None = None):
        self.config = config
        self.res = config.resolution
        self.origin = np.asarray(origin, float)
        self.occupied = occupied
        r = config.agent_radius / self.res
        k = int(math.ceil(r))
        yy, xx = np.mgrid[-k:k + 1, -k:k + 1]
        disk = (xx ** 2 + yy ** 2) <= r * r
        self.free = ~ndimage.binary_dilation(occupied, structure=disk) if k else ~occupied
        self.support = support
        outdoors = None  # with floor support: judged on the free space before it
        if support is not None:  # scans: stand only on floor, a radius away from its edges
            before, _ = ndimage.label(self.free)
            outdoors = np.isin(before, _border_labels(before))
            g = max(1, int(round(config.floor_gap / self.res)))
            closed = ndimage.binary_closing(np.pad(support, g), structure=np.ones((3, 3)),
                                            iterations=g)[g:-g, g:-g]
            self.free &= ndimage.binary_erosion(closed, structure=disk) if k else closed
        labels, n = ndimage.label(self.free)
        self.open = False
        """Whether the scene has no enclosure: its floor alone bounds it (mesh scenes)."""
        if outdoors is not None:
            inside = np.bincount(labels.ravel(), minlength=n + 1)
            inside[0] = 0
            inside[np.unique(labels[outdoors])] = 0
            # walls with openings onto unscanned space, or no walls at all (a stage): if less
            # than half the floor is enclosed, the floor alone bounds the scene, as a navmesh
            largest = inside.max(initial=0)
            if largest * self.res ** 2 < ENCLOSED_AREA and largest < OPEN_FRACTION * \
                    self.free.sum():
                outdoors[:] = False
                self.open = True
        sizes = np.bincount(labels.ravel(), minlength=n + 1)
        sizes[0] = 0
        # space connected to the raster's border is outside the building: never sampled,
        # unless the scene is open everywhere (no enclosing walls at all)
        inner = sizes.copy()
        inner[_border_labels(labels) if outdoors is None else np.unique(labels[outdoors])] = 0
        if enclosed_only or inner.any():
            sizes = inner
        if sizes.max(initial=0) * self.res ** 2 < MIN_AREA:
            raise ValueError("scene has no navigable area inside it at this height band and "
                             f"agent radius {config.agent_radius} m (largest free region "
                             f"{sizes.max(initial=0) * self.res ** 2:.2f} m^2, less than "
                             f"{MIN_AREA} m^2)")
        self.island = labels == int(sizes.argmax())
        self._fields: OrderedDict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = OrderedDict()
        self._clearance: np.ndarray | None = None

    @property
    def clearance(self) -> np.ndarray:
        """Each island cell's Euclidean distance (in cells) to the nearest cell off the
        island, computed once (read-only): the mover slides along its gradient, the expert
        keeps its distance from walls by it."""
        if self._clearance is None:
            self._clearance = ndimage.distance_transform_edt(self.island)
            self._clearance.flags.writeable = False
        return self._clearance

    # ------------------------------------------------------------------ construction

    @classmethod
    def from_model(cls, model: mujoco.MjModel, data: mujoco.MjData,
                   config: GridConfig | None = None, floor_z: float = 0.0,
                   enclosed_only: bool = True, floor_support: bool = False) -> "NavGrid":
        """Rasterises every geom meeting the height band (world poses from ``data``).
        ``floor_support`` (scans, whose walls have openings to unscanned space): free
        cells also need mesh floor under them, as on a navmesh."""
        cfg = config or GridConfig()
        z_lo, z_hi = floor_z + cfg.height_band[0], floor_z + cfg.height_band[1]
        hulls, segments, floors = [], [], []
        for g in range(model.ngeom):
            pos, rot = data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3)
            if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
                tris = _mesh_triangles(model, int(model.geom_dataid[g])) @ rot.T + pos
                for tri in _band_triangles(tris, z_lo, z_hi):
                    segments.append(tri[:, :2])
                if floor_support:
                    floors.append(_floor_triangles(tris, floor_z, cfg.floor_tolerance))
                continue
            local = _local_outline(model, g)
            if local is None:
                continue
            world = local @ rot.T + pos
            if world[:, 2].max() < z_lo or world[:, 2].min() > z_hi:
                continue
            hulls.append(world[:, :2])
        floors = [t for t in floors if len(t)]
        # the raster spans the obstacles (a ground plane under an export must not make it
        # huge); floors only where there is nothing else, or where the scene is open
        flat = [f[:, :, :2].reshape(-1, 2) for f in floors]
        pts = np.concatenate(hulls + segments if hulls or segments else flat) \
            if hulls or segments or flat else np.zeros((1, 2))
        grid = cls._rasterise(hulls, segments, floors if floor_support else None, pts, cfg,
                              enclosed_only)
        if grid.open and flat:
            wide = np.concatenate([pts, *flat])
            lo, hi = pts.min(0), pts.max(0)
            room = np.maximum(0.0, (MAX_OPEN_SPAN - (hi - lo)) / 2)
            wide = np.clip(wide, lo - room, hi + room)
            if (wide.min(0) < lo).any() or (wide.max(0) > hi).any():
                grid = cls._rasterise(hulls, segments, floors, wide, cfg, enclosed_only)
        return grid

    @classmethod
    def _rasterise(cls, hulls: list, segments: list, floors: list | None, pts: np.ndarray,
                   cfg: GridConfig, enclosed_only: bool) -> "NavGrid":
        """The grid over the bounds of ``pts``: convex ``hulls`` and band ``segments``
        (triangles) occupied; ``floors`` (triangles; None: no floor support) support."""
        margin = cfg.agent_radius + 2 * cfg.resolution
        lo = pts.min(0) - margin
        hi = pts.max(0) + margin
        shape = tuple(int(math.ceil(v / cfg.resolution)) for v in (hi - lo)[::-1])
        occ = np.zeros(shape, np.uint8)
        scale = (1 << 4) / cfg.resolution  # cv2 sub-pixel drawing, 4 fractional bits

        def px(p: np.ndarray) -> np.ndarray:
            return np.round((p - lo) * scale - 0.5 * (1 << 4)).astype(np.int32)

        for h in hulls:
            cv2.fillConvexPoly(occ, cv2.convexHull(px(h)), 1, lineType=cv2.LINE_8, shift=4)
        # vertical faces project to lines: draw outline and fill (pixels converted at once)
        for poly in (px(np.stack(segments)) if segments else []):
            poly = poly.reshape(-1, 1, 2)
            cv2.fillPoly(occ, [poly], 1, lineType=cv2.LINE_8, shift=4)
            cv2.polylines(occ, [poly], True, 1, lineType=cv2.LINE_8, shift=4)
        support = None
        if floors is not None:
            support = np.zeros(shape, np.uint8)
            for tri in (px(np.concatenate(floors)[:, :, :2]) if floors else []):
                cv2.fillConvexPoly(support, tri, 1, lineType=cv2.LINE_8, shift=4)
            support = support.astype(bool)
        return cls(occ.astype(bool), (float(lo[0]), float(lo[1])), cfg, enclosed_only, support)

    # ------------------------------------------------------------------ coordinates

    def to_cell(self, x: float, y: float) -> tuple[int, int]:
        j = int(math.floor((x - self.origin[0]) / self.res))
        i = int(math.floor((y - self.origin[1]) / self.res))
        return i, j

    def to_world(self, i: int, j: int) -> tuple[float, float]:
        return (float(self.origin[0] + (j + 0.5) * self.res),
                float(self.origin[1] + (i + 0.5) * self.res))

    def inside(self, i: int, j: int) -> bool:
        return 0 <= i < self.free.shape[0] and 0 <= j < self.free.shape[1]

    def is_navigable(self, x: float, y: float) -> bool:
        """Whether (x, y) lies in a cell of the sampling island."""
        i, j = self.to_cell(x, y)
        return self.inside(i, j) and bool(self.island[i, j])

    def navigable(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``is_navigable`` over arrays of points (bool, their shape)."""
        j = np.floor((np.asarray(x) - self.origin[0]) / self.res).astype(int)
        i = np.floor((np.asarray(y) - self.origin[1]) / self.res).astype(int)
        h, w = self.island.shape
        ok = (i >= 0) & (i < h) & (j >= 0) & (j < w)
        out = np.zeros(ok.shape, bool)
        out[ok] = self.island[i[ok], j[ok]]
        return out

    # ------------------------------------------------------------------ geodesics

    def distance_field(self, x: float, y: float) -> np.ma.MaskedArray:
        """Geodesic distance (metres) from (x, y) to every island cell; masked elsewhere.

        The field depends only on (x, y)'s cell: the last ``FIELD_CACHE`` cells' fields are
        kept (read-only), so an episode stream replayed (blind walkers, several methods on
        the same episodes) marches each start and goal once."""
        i, j = self.to_cell(x, y)
        if not (self.inside(i, j) and self.island[i, j]):
            raise ValueError(f"point ({x:.3f}, {y:.3f}) is not on the navigable island")
        kept = self._fields.get((i, j))
        if kept is None:
            phi = np.ones(self.free.shape)
            phi[i, j] = -1.0
            phi = np.ma.MaskedArray(phi, mask=~self.island)
            # skfmm measures from the zero level set half a cell around the seed
            field = skfmm.distance(phi, dx=self.res, order=2) + 0.5 * self.res
            kept = (np.ma.getdata(field), np.ma.getmaskarray(field))
            for a in kept:
                a.flags.writeable = False
            self._fields[(i, j)] = kept
            while len(self._fields) > FIELD_CACHE:
                self._fields.popitem(last=False)
        else:
            self._fields.move_to_end((i, j))
        return np.ma.MaskedArray(kept[0], mask=kept[1], copy=False)

    def geodesic(self, a: tuple[float, float], b: tuple[float, float]) -> float:
        """Geodesic distance between two points on the island (inf if unreachable)."""
        field = self.distance_field(*a)
        i, j = self.to_cell(*b)
        if not self.inside(i, j) or field.mask[i, j]:
            return math.inf
        return float(field[i, j])


def steepest_neighbour(values: np.ndarray, i: int, j: int) -> tuple[int, int] | None:
    """The 8-neighbour of cell (i, j) with the smallest value below its own, or None at a
    minimum: one step of descent along a distance field."""
    h, w = values.shape
    best, nxt = values[i, j], None
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            a, b = i + di, j + dj
            if (di or dj) and 0 <= a < h and 0 <= b < w and values[a, b] < best:
                best, nxt = values[a, b], (a, b)
    return nxt


def _mesh_triangles(model: mujoco.MjModel, mesh: int) -> np.ndarray:
    vadr, fadr = model.mesh_vertadr[mesh], model.mesh_faceadr[mesh]
    verts = model.mesh_vert[vadr:vadr + model.mesh_vertnum[mesh]]
    faces = model.mesh_face[fadr:fadr + model.mesh_facenum[mesh]]
    return verts[faces]  # (F, 3, 3) in the geom frame


def _border_labels(labels: np.ndarray) -> np.ndarray:
    """The components (labels > 0) that reach the raster's border."""
    border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    return border[border > 0]


def _floor_triangles(tris: np.ndarray, floor_z: float, tolerance: float) -> np.ndarray:
    """Near-horizontal triangles (within ~45 degrees, either winding: scans are not
    consistently wound) lying within ``tolerance`` of the floor height."""
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    up = np.abs(n[:, 2]) > 0.7 * np.linalg.norm(n, axis=1)
    near = np.abs(tris[:, :, 2] - floor_z).max(1) <= tolerance
    return tris[up & near]


def _band_triangles(tris: np.ndarray, z_lo: float, z_hi: float) -> np.ndarray:
    """Triangles whose z-range meets [z_lo, z_hi]."""
    z = tris[:, :, 2]
    return tris[(z.max(1) >= z_lo) & (z.min(1) <= z_hi)]
