"""Mesh scenes (GLB/glTF/OBJ/PLY/STL scans or exports) -> a MuJoCo model of visual geoms.

The file is read with trimesh; every node's geometry is moved to world space, rotated from
its up axis to MuJoCo's z-up (glTF is y-up by convention, but Gibson and Matterport .glb
scans are z-up: 'auto' checks the floor and turns such a file), scaled, and split by
material: one MuJoCo mesh + material per source material, its base-colour texture
converted to a MuJoCo 2D texture (capped at ``texture_size``) and its UVs flipped to MuJoCo's
convention. Untextured materials keep their base colour. The navigation grid then comes
from this geometry like any other scene; ``floor_z`` (the lowest large upward-facing surface)
sets its height band.

Bad input is named: a file trimesh cannot read, glTF compression it cannot decode
(``memnav.envs.assets.gltf``: required Draco/meshopt refused, Basis textures warned), vertices
that are not finite (NaN/inf: dropped with the faces using them, warned with how many; no
triangles left is an error), a scene with no triangles, a mesh above
``max_faces`` (decimated when ``decimate`` and a simplifier is installed, else refused), a
missing texture (warned: the base colour is used), no plausible floor for the chosen up axis
(``_plausible``: enough faces up, not standing on a wall, nothing hanging below the floor; an
error suggesting the axis whose floor is plausible; with 'auto', a warning and that axis).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import mujoco
import numpy as np
import trimesh

from memnav.envs.assets.gltf import check_extensions
from memnav.values import is_positive, is_vector

log = logging.getLogger(__name__)

UP_AXES = ("x", "y", "z", "-x", "-y", "-z")


@dataclass(frozen=True)
class MeshSceneConfig:
    """How to read a mesh scene."""

    up_axis: str = "auto"
    """The file's up axis ('y' for glTF exports, 'z' for Gibson/Matterport scans and
    OBJ/PLY/STL); 'auto': the format's convention (.glb/.gltf y, others z), or else the
    axis with a plausible floor (warned)."""
    front_axis: str | None = None
    """The file's front axis, which becomes memnav's +y (Habitat's -z), as a Habitat stage
    config's ``front`` says; None: the smallest turn taking ``up_axis`` to +z (for 'y' that
    makes -z the front, Habitat's default). Needs an explicit ``up_axis``."""
    scale: float | tuple[float, float, float] = 1.0
    """Metres per file unit; three values scale the file's x, y, z axes apart."""
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Metres the scene is moved by (memnav's frame, after turning and scaling): a Habitat
    stage config's ``origin``."""
    max_faces: int = 2_000_000
    """Above this many triangles in all, decimate (or refuse)."""
    decimate: bool = True
    texture_size: int = 1024
    """Textures larger than this (either side) are downscaled."""
    max_colours: int = 64
    """Meshes coloured per vertex or face (Replica/ScanNet PLY scans, exported CAD) become
    one part per colour; a mesh with more colours gets this many (k-means). Parts of equal
    colour from different meshes are merged."""
    headlight_ambient: float = 0.6
    """Scans carry baked lighting and have no lights: a bright ambient headlight shows it."""
    min_floor_fraction: float = 0.05
    """A plausible floor: at least this fraction of the surface area faces up."""
    check_up_axis: bool = True
    """Also refuse scenes taller than their narrower horizontal side (a y-up scan read as
    z-up stands on a wall) or with things hanging below the floor (over 1 % of the surface
    more than 0.3 m below it, mostly not facing up: a stage read upside down; lower ground
    facing up is terrain or a lower level, and allowed); turn off for towers and
    stairwells."""

    def __post_init__(self):
        if self.up_axis != "auto":
            up_rotation(self.up_axis, self.front_axis)  # names the allowed values
        elif self.front_axis is not None:
            raise ValueError(f"MeshSceneConfig.front_axis={self.front_axis!r} needs an explicit "
                             "up_axis, not 'auto'")
        scale = self.scale if isinstance(self.scale, (list, tuple)) else None
        if scale is not None:
            if len(scale) != 3 or not all(is_positive(v) for v in scale):
                raise ValueError("MeshSceneConfig.scale: expected a positive number or three, "
                                 f"got {self.scale!r}")
            object.__setattr__(self, "scale", tuple(float(v) for v in scale))
        off = self.offset
        if not is_vector(off, 3):
            raise ValueError(f"MeshSceneConfig.offset: expected three numbers, got {off!r}")
        object.__setattr__(self, "offset", tuple(float(v) for v in off))
        for name in ("max_faces", "texture_size", "max_colours") + (() if scale else ("scale",)):
            v = getattr(self, name)
            if not is_positive(v):
                raise ValueError(f"MeshSceneConfig.{name}: must be a positive number, got {v!r}")

    @property
    def scale3(self) -> tuple[float, float, float]:
        s = self.scale
        return tuple(s) if isinstance(s, tuple) else (float(s),) * 3


def _axis(name: str) -> np.ndarray:
    v = np.zeros(3)
    v["xyz".index(name[-1])] = -1.0 if name.startswith("-") else 1.0
    return v


def up_rotation(up: str, front: str | None = None) -> np.ndarray:
    """4x4 rotation taking the ``up`` axis to +z (right-handed) and, if given, the ``front``
    axis to +y; without ``front``, the smallest such turn."""
    if up not in UP_AXES:
        raise ValueError(f"up_axis: expected one of {UP_AXES} or 'auto', got {up!r}")
    v = _axis(up)
    if front is not None:
        if front not in UP_AXES:
            raise ValueError(f"front_axis: expected one of {UP_AXES}, got {front!r}")
        f = _axis(front)
        if abs(f @ v) > 0.5:
            raise ValueError(f"front_axis {front!r} must be perpendicular to up_axis {up!r}")
        out = np.eye(4)
        out[:3, :3] = np.stack([np.cross(f, v), f, v])  # rows: right, front, up
        return out
    z = np.array([0.0, 0.0, 1.0])
    if np.allclose(v, z):
        return np.eye(4)
    if np.allclose(v, -z):
        return trimesh.transformations.rotation_matrix(np.pi, [1, 0, 0])
    axis = np.cross(v, z)
    return trimesh.transformations.rotation_matrix(np.pi / 2, axis)


def _facing_up(mesh: trimesh.Trimesh) -> np.ndarray:
    """Faces whose normal points up (+z) within ~25 degrees."""
    return mesh.face_normals[:, 2] > 0.9


def _floor_fraction(mesh: trimesh.Trimesh) -> float:
    """Share of the area facing up."""
    area = mesh.area_faces
    up = _facing_up(mesh)
    return float(area[up].sum() / max(area.sum(), 1e-12))


def floor_height(mesh: trimesh.Trimesh) -> float:
    """Height of the floor: the lowest z holding >= 20 % of the upward-facing area
    (area-weighted histogram, 5 cm bins)."""
    up = _facing_up(mesh)
    z = mesh.triangles_center[up, 2]
    a = mesh.area_faces[up]
    lo, hi = z.min(), z.max()
    bins = max(1, int(math.ceil((hi - lo) / 0.05)))
    hist, edges = np.histogram(z, bins=bins, range=(lo, hi + 1e-9), weights=a)
    k = int(np.flatnonzero(hist >= 0.2 * hist.max())[0])
    sel = (z >= edges[k]) & (z <= edges[k + 1])
    return float(np.average(z[sel], weights=a[sel]))


@dataclass
class _Part:
    name: str
    mesh: trimesh.Trimesh
    image: np.ndarray | None  # (H, W, 3) uint8
    rgba: tuple[float, float, float, float]


def colour_groups(face_colours: np.ndarray, max_colours: int) -> tuple[np.ndarray, np.ndarray]:
    """(labels per face, RGBA in 0..1 per label): the distinct colours, or ``max_colours``
    k-means centres (OpenCV) when there are more."""
    c = np.asarray(face_colours, np.uint8)[:, :4]
    unique, labels = np.unique(c, axis=0, return_inverse=True)
    if len(unique) <= max_colours:
        return labels.ravel(), unique / 255.0
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 20, 0.5)
    cv2.setRNGSeed(0)
    _, labels, centres = cv2.kmeans(c.astype(np.float32), max_colours, None, criteria, 2,
                                    cv2.KMEANS_PP_CENTERS)
    return labels.ravel(), np.clip(centres / 255.0, 0, 1)


def _colour_pieces(mesh: trimesh.Trimesh, vis, cfg: MeshSceneConfig):
    """(colour key, sub-mesh, rgba) per colour of a face- or vertex-coloured mesh."""
    if vis.kind is None:  # no colours stored: one part in the default grey
        return [("colour_default", mesh, (0.7, 0.7, 0.7, 1.0))]
    labels, rgba = colour_groups(vis.face_colors, cfg.max_colours)
    out = []
    for k in np.unique(labels):
        faces = np.flatnonzero(labels == k)
        sub = mesh.submesh([faces], append=True, repair=False)
        colour = tuple(float(v) for v in rgba[k])
        out.append(("colour_" + "_".join(f"{v:.3f}" for v in colour), sub, colour))
    return out


def _visual(geom: trimesh.Trimesh, name: str, path: Path, cfg: MeshSceneConfig):
    """(image or None, rgba, uv or None) of a textured or plain material."""
    vis = geom.visual
    rgba = (0.7, 0.7, 0.7, 1.0)
    mat = getattr(vis, "material", None)
    image = None
    if mat is not None:
        factor = getattr(mat, "baseColorFactor", None)
        if factor is None:
            factor = getattr(mat, "diffuse", None)
        if factor is not None:
            f = np.asarray(factor, float)
            rgba = tuple((f / 255 if f.max() > 1 else f).tolist()[:4] + [1.0] * (4 - len(f)))
        img = getattr(mat, "baseColorTexture", None) or getattr(mat, "image", None)
        if img is not None:
            img = img.convert("RGB")
            if max(img.size) > cfg.texture_size:
                s = cfg.texture_size / max(img.size)
                img = img.resize((max(1, int(img.size[0] * s)), max(1, int(img.size[1] * s))))
            image = np.asarray(img, np.uint8)
        elif getattr(vis, "uv", None) is not None:
            log.warning("%s: material %r has UVs but no texture image (missing file?); "
                        "using its base colour", path, name)
    uv = getattr(vis, "uv", None)
    if image is None:
        uv = None
    return image, rgba, uv


def _load_finite(path: Path) -> tuple[trimesh.Scene, int]:
    """The file as a trimesh scene without the vertices that are not finite (NaN/inf) and
    the faces using them, and how many faces that dropped, warned (trimesh's processing
    drops them silently; glTF is not processed, and MuJoCo would refuse the whole file)."""
    gltf = path.suffix.lower() in (".glb", ".gltf")
    if gltf:
        check_extensions(path)
    try:
        scene = trimesh.load(str(path), force="scene", process=False)
    except Exception as e:  # trimesh raises many types for broken files
        raise ValueError(f"{path}: cannot read as a mesh scene ({type(e).__name__}: {e})") from e
    vertices = faces = 0
    for geom in scene.geometry.values():
        if not isinstance(geom, trimesh.Trimesh):
            continue
        bad = ~np.isfinite(geom.vertices).all(axis=1)
        if bad.any():
            vertices += int(bad.sum())
            faces += int(bad[geom.faces].any(axis=1).sum()) if len(geom.faces) else 0
            geom.remove_infinite_values()
        if not gltf:
            geom.process()  # as trimesh.load does by default: merge duplicate vertices
    if vertices:
        log.warning("%s: dropped %d vertices that are not finite (NaN/inf) and the %d faces "
                    "using them", path, vertices, faces)
    return scene, faces


def _parts(path: Path, cfg: MeshSceneConfig) -> list[_Part]:
    scene, dropped = _load_finite(path)
    T = trimesh.transformations.translation_matrix(cfg.offset) @ up_rotation(
        _read_up(path, cfg), cfg.front_axis) @ np.diag([*cfg.scale3, 1.0])
    pieces: dict[str, list[trimesh.Trimesh]] = {}
    looks: dict[str, tuple] = {}  # first node's image and colour per material
    for node in scene.graph.nodes_geometry:
        transform, geom_name = scene.graph[node]
        geom = scene.geometry[geom_name]
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            continue
        mesh = geom.copy()
        mesh.apply_transform(T @ transform)
        if not np.isfinite(mesh.vertices).all():  # a NaN node transform, or an overflow
            log.warning("%s: node %r: dropped its %d faces, placed at coordinates that are not "
                        "finite (NaN/inf)", path, node, len(mesh.faces))
            dropped += len(mesh.faces)
            continue
        plain = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
        if isinstance(geom.visual, trimesh.visual.ColorVisuals):
            for key, piece, rgba in _colour_pieces(plain, geom.visual, cfg):
                pieces.setdefault(key, []).append(piece)
                looks.setdefault(key, (None, rgba))
            continue
        material = getattr(geom.visual, "material", None)
        name = getattr(material, "name", None) or geom_name
        image, rgba, uv = _visual(geom, name, path, cfg)
        # one part per source material; the object's id keeps same-named materials apart
        key = f"{name}#{id(material)}"
        if uv is not None:
            plain.visual = trimesh.visual.TextureVisuals(uv=np.asarray(uv))
        pieces.setdefault(key, []).append(plain)
        looks.setdefault(key, (image, rgba))
    if not pieces:
        raise ValueError(f"{path}: no triangles found" if not dropped else f"{path}: no "
                         f"triangles left: all {dropped} faces use vertices that are not finite "
                         "(NaN/inf)")
    return [_Part(k, trimesh.util.concatenate(v) if len(v) > 1 else v[0], *looks[k])
            for k, v in pieces.items()]


def _check_size(parts: list[_Part], path: Path, cfg: MeshSceneConfig) -> list[_Part]:
    total = sum(len(p.mesh.faces) for p in parts)
    if total <= cfg.max_faces:
        return parts
    if not cfg.decimate:
        raise ValueError(f"{path}: {total:,} triangles exceed max_faces={cfg.max_faces:,}; "
                         "decimate it first or raise max_faces")
    try:
        out = []
        for p in parts:
            target = max(4, int(len(p.mesh.faces) * cfg.max_faces / total))
            small = p.mesh.simplify_quadric_decimation(face_count=target)
            out.append(_Part(p.name, _carry_uv(p.mesh, small), p.image, p.rgba))
    except (ImportError, ValueError) as e:
        raise ValueError(f"{path}: {total:,} triangles exceed max_faces={cfg.max_faces:,} and "
                         f"cannot be decimated here ({e}); decimate it first") from e
    done = sum(len(p.mesh.faces) for p in out)
    log.warning("%s: decimated from %d to %d triangles%s (textures re-mapped from the nearest "
                "original triangles)", path, total, done,
                f", short of max_faces={cfg.max_faces} (sharp or thin parts resist)"
                if done > cfg.max_faces else "")
    return out


def _carry_uv(full: trimesh.Trimesh, small: trimesh.Trimesh) -> trimesh.Trimesh:
    """``small`` (a decimation of ``full``, which drops vertex attributes) textured again:
    each new triangle takes the UV chart of the (non-degenerate) original triangle nearest
    its centre, its corners mapped through that triangle's barycentric coordinates, so its
    three UVs come from one chart. A new triangle larger than the chart's piece around it
    extrapolates the chart's mapping. Corners get their own vertices (UVs are per corner)."""
    uv = getattr(full.visual, "uv", None)
    if uv is None:
        return small
    from scipy.spatial import cKDTree

    uv = np.asarray(uv, float)
    valid = np.flatnonzero(full.area_faces > 1e-12)  # zero-area triangles have no chart
    if len(valid) == 0:
        return small
    _, nearest = cKDTree(full.triangles_center[valid]).query(small.triangles_center)
    src = valid[nearest]
    tri = full.triangles[src]  # (F, 3, 3) source triangle per new triangle
    corners = small.triangles  # (F, 3, 3)
    out_uv = np.empty((len(corners), 3, 2))
    for k in range(3):  # barycentric coordinates of each corner, extrapolated in-plane
        bary = trimesh.triangles.points_to_barycentric(tri, corners[:, k])
        out_uv[:, k] = np.einsum("fi,fij->fj", bary, uv[full.faces[src]])
    out_uv = np.nan_to_num(out_uv, nan=0.0, posinf=0.0, neginf=0.0)
    out = trimesh.Trimesh(corners.reshape(-1, 3), np.arange(3 * len(corners)).reshape(-1, 3),
                          process=False)
    out.visual = trimesh.visual.TextureVisuals(uv=out_uv.reshape(-1, 2))
    return out


def _plausible(mesh: trimesh.Trimesh, cfg: MeshSceneConfig) -> bool:
    """A floor facing up, not standing on a wall (too tall), and not hanging: things below
    the floor mean the 'floor' is a slab's underside or a roof (read upside down)."""
    if _floor_fraction(mesh) < cfg.min_floor_fraction:
        return False
    ext = mesh.extents
    return not (cfg.check_up_axis and (ext[2] > min(ext[0], ext[1]) or _hangs(mesh)))


def _hangs(mesh: trimesh.Trimesh) -> bool:
    """Whether things hang below the floor (``floor_height``): over 1 % of the area lies
    more than 0.3 m below it and does not face up, and outweighs what there does face up.
    Read upside down, a stage's furniture hangs under its slab's underside showing its
    sides and (turned) tops (a box faces down as much as up, and sideways besides); the
    low ground of uneven terrain, a sunken floor or a lower level faces up (its banks and
    risers are the lesser part)."""
    up = _facing_up(mesh)
    if not up.any():
        return False
    low = mesh.triangles_center[:, 2] < floor_height(mesh) - 0.3
    area = mesh.area_faces
    hanging, ground = area[low & ~up].sum(), area[low & up].sum()
    return bool(hanging >= 0.01 * max(mesh.area, 1e-12) and hanging > ground)


def _read_up(path: Path, cfg: MeshSceneConfig) -> str:
    """The up axis a file is first read with: ``cfg.up_axis``, or for 'auto' its format's
    convention (glTF: y; OBJ/PLY/STL: z)."""
    if cfg.up_axis != "auto":
        return cfg.up_axis
    return "y" if path.suffix.lower() in (".glb", ".gltf") else "z"


def _floor_score(mesh: trimesh.Trimesh) -> float:
    """Share of the area facing up within 0.25 m of the bottom (ranks different axes)."""
    up = _facing_up(mesh)
    low = mesh.triangles_center[:, 2] < mesh.bounds[0, 2] + 0.25
    return float(mesh.area_faces[up & low].sum() / max(mesh.area, 1e-12))


def _bottom_heavy(mesh: trimesh.Trimesh) -> float:
    """(area below mid-height - area above) / area between, leaving out the lowest and
    highest 0.3 m (floor, ceiling): furniture stands on floors, so an upright scene is
    bottom-heavy and the same scene upside down top-heavy; an empty room scores ~0. This
    tells ``a`` from ``-a``, which floors cannot: a ceiling read upside down faces up too."""
    z = mesh.triangles_center[:, 2]
    lo, hi = mesh.bounds[:, 2]
    mid = (lo + hi) / 2
    inner = (z > lo + 0.3) & (z < hi - 0.3)
    area = mesh.area_faces
    below, above = area[inner & (z < mid)].sum(), area[inner & (z >= mid)].sum()
    return float((below - above) / max(below + above, 1e-12))


def _orient(parts: list[_Part], path: Path, cfg: MeshSceneConfig) -> float:
    """Checks the floor and returns its height.

    With ``up_axis='auto'`` a file whose format convention gives no plausible floor
    (``_plausible``: Gibson and Matterport .glb scans are z-up, unlike glTF's y; a stage
    read upside down has its furniture hanging below its slab's underside) is turned to the
    axis that gives one, with a warning naming it and how to override it. With an explicit
    axis that is an error naming the axis that looks right."""
    whole = trimesh.util.concatenate([p.mesh for p in parts])
    up = _read_up(path, cfg)
    if _plausible(whole, cfg):
        return floor_height(whole)
    move = trimesh.transformations.translation_matrix(cfg.offset)
    back = np.linalg.inv(move @ up_rotation(up, cfg.front_axis))  # the file's frame (scaled)
    options = []
    for a in UP_AXES:
        turn = move @ up_rotation(a) @ back
        trial = whole.copy().apply_transform(turn)
        if a != up and _plausible(trial, cfg):
            # bottom-heavy first, then a positive axis (an empty room's tie), then the floor
            rank = (_bottom_heavy(trial) <= 0.05, a.startswith("-"), -_floor_score(trial))
            options.append((rank, a, turn))
    options.sort(key=lambda o: o[0])
    if cfg.up_axis == "auto" and options:
        _, a, turn = options[0]
        log.warning("%s: no plausible floor read %r-up (its format's convention); reading it "
                    "%r-up instead (to override, set up_axis in a memnav.scene/1 manifest or "
                    "'up' in a .stage_config.json)", path, up, a)
        for p in parts:
            p.mesh.apply_transform(turn)
        return floor_height(trimesh.util.concatenate([p.mesh for p in parts]))
    ext = whole.extents
    hint = (f"the file looks {options[0][1]!r}-up: set up_axis accordingly"
            if options else "no axis gives one either")
    raise ValueError(f"{path}: no plausible floor with up_axis={cfg.up_axis!r} "
                     f"({100 * _floor_fraction(whole):.1f} % of the surface faces up, "
                     f"{ext[2]:.1f} m tall on a {ext[0]:.1f} x {ext[1]:.1f} m footprint); {hint} "
                     "(or check_up_axis=False for tall or split-level scenes)")


def add_parts(mj: mujoco.MjSpec, parts, prefix: str, body, group: int = 0) -> None:
    """Adds each part as a visual-only mesh geom of ``body`` (textured when it has a
    texture and UVs, else in its base colour); names start with ``prefix``."""
    for k, p in enumerate(parts):
        name = f"{prefix}_{k}"
        mesh = mj.add_mesh(name=name)
        verts = np.asarray(p.mesh.vertices, float)
        if len(verts) < 4:  # MuJoCo wants 4 vertices: a lone triangle gets an unused one
            verts = np.vstack([verts, np.repeat(verts.mean(0, keepdims=True), 4 - len(verts), 0)])
        mesh.uservert = verts.ravel().tolist()
        mesh.userface = np.asarray(p.mesh.faces, np.int32).ravel().tolist()
        mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
        kwargs = {"rgba": list(p.rgba)}
        uv = getattr(p.mesh.visual, "uv", None)
        if p.image is not None and uv is not None:
            uv = np.asarray(uv, float).copy()
            uv[:, 1] = 1.0 - uv[:, 1]  # trimesh: origin bottom-left; MuJoCo: top-left
            mesh.usertexcoord = uv.ravel().tolist()
            mesh.userfacetexcoord = np.asarray(p.mesh.faces, np.int32).ravel().tolist()
            h, w = p.image.shape[:2]
            tex = mj.add_texture(name=name, type=mujoco.mjtTexture.mjTEXTURE_2D, width=w,
                                 height=h, nchannel=3)
            tex.data = np.ascontiguousarray(p.image).tobytes()
            mat = mj.add_material(name=name, specular=0.1, shininess=0.2)
            mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = name
            kwargs = {"material": name}
        body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name,
                      contype=0, conaffinity=0, group=group, **kwargs)


def mesh_spec(path: str | Path, config: MeshSceneConfig | None = None
              ) -> tuple[mujoco.MjSpec, float]:
    """The ``MjSpec`` of a mesh scene and its floor height (metres, z-up)."""
    cfg = config or MeshSceneConfig()
    path = Path(path)
    if not path.exists():
        raise ValueError(f"{path}: no such mesh file")
    parts = _check_size(_parts(path, cfg), path, cfg)
    floor_z = _orient(parts, path, cfg)
    mj = mujoco.MjSpec()
    mj.modelname = path.stem
    mj.visual.global_.offwidth = mj.visual.global_.offheight = 1024
    mj.visual.headlight.ambient = [cfg.headlight_ambient] * 3
    mj.visual.headlight.diffuse = [0.3] * 3
    add_parts(mj, parts, "part", mj.worldbody)
    return mj, floor_z
