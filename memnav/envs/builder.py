"""HouseSpec -> MuJoCo model, assembled by composition with ``mujoco.MjSpec``.

Walls are a few boxes: every room edge is one half-thickness "skin" box on that room's side
(so each room shows its own wallpaper), split only where a door opens and topped by a
lintel; the footprint gets exterior skins. Floors are one box per room, the ceiling one box.
Materials are shared across geoms and repeat per metre (``texuniform``). All geoms are
visual only: the agent is a kinematic camera, so nothing is simulated.

Static batching (``VisualConfig.batch_furniture``): the box parts of a room's furniture that
share a look (a material, or a colour) are one UV-mapped mesh, ``batch_<room>_<k>``, textured
per metre like the walls, so a room costs a few draw calls rather than one per part; round
parts (cylinders, spheres, ellipsoids) stay primitives with cube-mapped materials.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import mujoco
import numpy as np

from memnav.envs import furniture as F
from memnav.envs import materials as M
from memnav.envs.assets.furniture_meshes import normalised_parts
from memnav.envs.assets.mesh_scene import add_parts
from memnav.envs.house import HouseSpec

# MuJoCo's classic renderer holds at most this many textures in one context.
MAX_MATERIALS = 1000

GROUP_STRUCTURE, GROUP_FURNITURE, GROUP_CEILING = 0, 1, 2
FLOOR_THICKNESS = 0.05

_GEOM = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
}


@dataclass(frozen=True)
class VisualConfig:
    """Global look of a built house."""

    headlight_ambient: float = 0.28
    """Ambient light carried by the camera's headlight (keeps dark corners visible)."""
    headlight_diffuse: float = 0.3
    headlight_specular: float = 0.05
    offscreen: tuple[int, int] = (1024, 1024)
    """Default offscreen buffer (width, height); renderers enlarge it as they need."""
    batch_furniture: bool = True
    """Merge each room's furniture boxes of one look into one mesh (fewer draw calls)."""


def _box(body, name: str, lo: tuple[float, float, float], hi: tuple[float, float, float],
         material: str, group: int) -> None:
    """Adds an axis-aligned box spanning ``lo``..``hi`` (world coordinates)."""
    centre = [(a + b) / 2 for a, b in zip(lo, hi)]
    half = [(b - a) / 2 for a, b in zip(lo, hi)]
    if min(half) <= 0:
        return
    body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=centre, size=half,
                  material=material, group=group, contype=0, conaffinity=0)


Box = tuple[tuple[float, float, float], tuple[float, float, float]]


def room_wall_boxes(spec: HouseSpec, i: int) -> list[Box]:
    """The four skins of room ``i`` as (lo, hi) boxes, open at doors, lintels above them."""
    room = spec.rooms[i]
    boxes: list[Box] = []
    t, h = spec.wall_thickness / 2, spec.wall_height
    doors = [d for d in spec.doors if i in (d.a, d.b)]
    # (edge name, axis the edge runs along, fixed coordinate, skin side range, along range)
    edges = [
        ("s", "x", room.y0, (room.y0, room.y0 + t), (room.x0, room.x1)),
        ("n", "x", room.y1, (room.y1 - t, room.y1), (room.x0, room.x1)),
        ("w", "y", room.x0, (room.x0, room.x0 + t), (room.y0 + t, room.y1 - t)),
        ("e", "y", room.x1, (room.x1 - t, room.x1), (room.y0 + t, room.y1 - t)),
    ]
    for name, axis, line, (c0, c1), (lo, hi) in edges:
        gaps = sorted(
            ((d.x if axis == "x" else d.y) - d.width / 2,
             (d.x if axis == "x" else d.y) + d.width / 2, d.height)
            for d in doors if d.axis == axis and abs((d.y if axis == "x" else d.x) - line) < 1e-3)
        pieces, start = [], lo
        for g0, g1, gh in gaps:
            pieces.append((start, g0, 0.0, h))
            pieces.append((g0, g1, gh, h))  # lintel
            start = g1
        pieces.append((start, hi, 0.0, h))
        for k, (a, b, z0, z1) in enumerate(pieces):
            if axis == "x":
                lo3, hi3 = (a, c0, z0), (b, c1, z1)
            else:
                lo3, hi3 = (c0, a, z0), (c1, b, z1)
            if b - a > 1e-6 and z1 - z0 > 1e-6:
                boxes.append((lo3, hi3))
    return boxes


def exterior_boxes(spec: HouseSpec) -> list[Box]:
    """The outside half of the footprint's walls (no exterior doors)."""
    t, h = spec.wall_thickness / 2, spec.wall_height
    w, d = spec.footprint
    return [((-t, -t, 0), (w + t, 0, h)), ((-t, d, 0), (w + t, d + t, h)),
            ((-t, 0, 0), (0, d, h)), ((w, 0, 0), (w + t, d, h))]


def box_mesh(boxes: list[Box]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Triangles of a union of boxes with per-face normals and UVs in metres.

    MuJoCo projects 2D textures of primitives onto the xy plane, which streaks vertical
    faces; explicit UVs (along-face coordinates in metres) tile wallpaper correctly.
    Returns (vertices (N,3), faces (M,3), texcoords (N,2), normals (N,3)).
    """
    verts, faces, uvs, normals = [], [], [], []
    # per axis: the two in-face axes and the sign of (e_a x e_b) along the axis
    for lo, hi in boxes:
        lo, hi = [float(v) for v in lo], [float(v) for v in hi]
        for axis, (a, b), orient in ((0, (1, 2), 1.0), (1, (0, 2), -1.0), (2, (0, 1), 1.0)):
            for side, c in ((-1.0, lo[axis]), (1.0, hi[axis])):
                n = [0.0, 0.0, 0.0]
                n[axis] = side
                k = len(verts)
                for pa, pb in ((lo[a], lo[b]), (hi[a], lo[b]), (hi[a], hi[b]), (lo[a], hi[b])):
                    p = [0.0, 0.0, 0.0]
                    p[axis], p[a], p[b] = c, pa, pb
                    verts.append(p)
                    uvs.append((pa, pb))
                    normals.append(n)
                quad = [k, k + 1, k + 2, k + 3]
                # (corner 1 - corner 0) x (corner 2 - corner 0) . n, written out: plain floats
                # instead of a dozen small numpy calls per face (a house has ~100 boxes)
                if (hi[a] - lo[a]) * (hi[b] - lo[b]) * orient * side < 0:
                    quad = quad[::-1]  # counter-clockwise seen from outside
                faces += [(quad[0], quad[1], quad[2]), (quad[0], quad[2], quad[3])]
    return np.array(verts), np.array(faces, np.int32), np.array(uvs), np.array(normals)


def _mesh_geom(mj: mujoco.MjSpec, name: str, boxes: list[Box], material: str, group: int,
               mesh_arrays=None, rgba=None) -> None:
    verts, faces, uvs, normals = mesh_arrays if mesh_arrays is not None else box_mesh(boxes)
    mesh = mj.add_mesh(name=name)
    mesh.uservert = verts.ravel().tolist()
    mesh.userface = faces.ravel().tolist()
    mesh.usertexcoord = uvs.ravel().tolist()
    mesh.usernormal = normals.ravel().tolist()
    mesh.userfacetexcoord = faces.ravel().tolist()
    mesh.userfacenormal = faces.ravel().tolist()
    mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
    look = {"material": material} if material else {"rgba": list(rgba)}
    mj.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name,
                          group=group, contype=0, conaffinity=0, **look)


CUBE = ":cube"  # suffix of the cube-mapped copy of a material, used on furniture
CUBE_SIZE = 128  # furniture is small in view: 6 faces at 128 px keep uploads cheap


def _add_materials(mj: mujoco.MjSpec, flat: list[str], cube: list[str]) -> None:
    """2D materials tile per metre (floors, ceilings, UV-mapped walls); cube-mapped ones
    wrap primitives of any shape (furniture)."""
    total = len(flat) + len(cube)
    if total > MAX_MATERIALS:
        raise ValueError(f"house uses {total} materials; MuJoCo's renderer holds at most "
                         f"{MAX_MATERIALS} textures per model: reuse materials across rooms")
    for name, is_cube in [(n, False) for n in flat] + [(n, True) for n in cube]:
        family, _ = M.parse_material(name)
        fam = M.FAMILIES[family]
        img = M.texture(name)
        if is_cube:
            img = cv2.resize(img, (CUBE_SIZE, CUBE_SIZE), interpolation=cv2.INTER_AREA)
        full = name + CUBE if is_cube else name
        kind = mujoco.mjtTexture.mjTEXTURE_CUBE if is_cube else mujoco.mjtTexture.mjTEXTURE_2D
        tex = mj.add_texture(name=full, type=kind, width=img.shape[1],
                             height=img.shape[0] * (6 if is_cube else 1), nchannel=3)
        tex.data = (np.tile(img, (6, 1, 1)) if is_cube else img).tobytes()
        mat = mj.add_material(name=full, texuniform=not is_cube,
                              texrepeat=[1.0 / fam.metres, 1.0 / fam.metres],
                              specular=fam.specular, shininess=fam.shininess,
                              reflectance=fam.reflectance)
        mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = full


def _placed_box_mesh(part: F.Part, x: float, y: float, yaw: float):
    """``box_mesh`` of one box part of an item at (x, y, yaw): world vertices and normals,
    UVs in metres along the part's own faces."""
    lo = tuple(c - h for c, h in zip(part.pos, part.size))
    hi = tuple(c + h for c, h in zip(part.pos, part.size))
    verts, faces, uvs, normals = box_mesh([(lo, hi)])
    c, s_ = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
    return verts @ rot.T + np.array([x, y, 0.0]), faces, uvs, normals @ rot.T


def _batched_furniture(mj: mujoco.MjSpec, spec: HouseSpec) -> set[tuple[int, int]]:
    """One mesh per (room, look) of the furniture's box parts; returns the (item, part)
    indices it drew."""
    groups: dict[tuple[int, object], list] = {}
    done = set()
    for i, item in enumerate(spec.furniture):
        if item.kind == "mesh":
            continue
        mats = item.materials
        for k, part in enumerate(F.parts(item.kind, item.size)):
            if part.type != "box":
                continue
            look = tuple(part.rgba) if part.rgba else mats[min(part.mat, len(mats) - 1)]
            groups.setdefault((item.room, look), []).append(
                _placed_box_mesh(part, item.x, item.y, item.yaw))
            done.add((i, k))
    for n, ((room, look), meshes) in enumerate(groups.items()):
        offset, faces = 0, []
        for v, f, _, _ in meshes:
            faces.append(f + offset)
            offset += len(v)
        arrays = (np.concatenate([m[0] for m in meshes]), np.concatenate(faces),
                  np.concatenate([m[2] for m in meshes]), np.concatenate([m[3] for m in meshes]))
        material = look if isinstance(look, str) else None
        _mesh_geom(mj, f"batch_{room}_{n}", [], material, GROUP_FURNITURE, arrays,
                   rgba=None if material else look)
    return done


def _furniture(mj: mujoco.MjSpec, spec: HouseSpec, batched: set[tuple[int, int]]) -> None:
    for i, item in enumerate(spec.furniture):
        yaw = item.yaw
        body = mj.worldbody.add_body(name=f"furniture_{i}", pos=[item.x, item.y, 0.0],
                                     quat=[math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)])
        if item.kind == "mesh":  # an asset file (memnav.envs.assets.furniture_meshes)
            m = item.mesh
            parts = normalised_parts(m["path"], m.get("up_axis", "z"), float(m.get("scale", 1.0)))
            add_parts(mj, parts, f"furniture_{i}", body, group=GROUP_FURNITURE)
            continue
        mats = item.materials
        for k, part in enumerate(F.parts(item.kind, item.size)):
            if (i, k) in batched:
                continue
            kwargs = {"rgba": list(part.rgba)} if part.rgba else {
                "material": mats[min(part.mat, len(mats) - 1)] + CUBE}
            body.add_geom(name=f"furniture_{i}_{k}", type=_GEOM[part.type], pos=list(part.pos),
                          size=list(part.size) + [0.0] * (3 - len(part.size)),
                          group=GROUP_FURNITURE, contype=0, conaffinity=0, **kwargs)


def build_spec(spec: HouseSpec, visual: VisualConfig | None = None) -> mujoco.MjSpec:
    """Composes the MjSpec: layout -> geometry -> materials -> lights."""
    vis = visual or VisualConfig()
    mj = mujoco.MjSpec()
    mj.modelname = f"memnav_house_{spec.seed}" if spec.seed is not None else "memnav_house"
    g = mj.visual.global_
    g.offwidth, g.offheight = vis.offscreen
    mj.visual.headlight.ambient = [vis.headlight_ambient] * 3
    mj.visual.headlight.diffuse = [vis.headlight_diffuse] * 3
    mj.visual.headlight.specular = [vis.headlight_specular] * 3
    mj.visual.quality.shadowsize = 1024
    flat = [spec.exterior_material, spec.ceiling_material]
    for r in spec.rooms:
        flat += [r.floor_material, r.wall_material]
    cube = [m for f in spec.furniture for m in f.materials]
    if vis.batch_furniture:  # batched boxes tile their materials per metre, as walls do
        flat += cube
    _add_materials(mj, list(dict.fromkeys(flat)), list(dict.fromkeys(cube)))
    world = mj.worldbody
    w, d = spec.footprint
    t = spec.wall_thickness / 2
    for i, room in enumerate(spec.rooms):
        _box(world, f"floor_{i}", (room.x0, room.y0, -FLOOR_THICKNESS), (room.x1, room.y1, 0.0),
             room.floor_material, GROUP_STRUCTURE)
        _mesh_geom(mj, f"wall_{i}", room_wall_boxes(spec, i), room.wall_material,
                   GROUP_STRUCTURE)
    _mesh_geom(mj, "exterior", exterior_boxes(spec), spec.exterior_material, GROUP_STRUCTURE)
    _box(world, "ceiling", (-t, -t, spec.wall_height), (w + t, d + t, spec.wall_height + 0.05),
         spec.ceiling_material, GROUP_CEILING)
    batched = _batched_furniture(mj, spec) if vis.batch_furniture else set()
    _furniture(mj, spec, batched)
    for i, light in enumerate(spec.lights):
        # a spot light with a 180-degree cutoff is an omnidirectional point light in
        # MuJoCo's classic renderer (its mjLIGHT_POINT type draws nothing there)
        world.add_light(name=f"light_{i}", type=mujoco.mjtLightType.mjLIGHT_SPOT, cutoff=180.0,
                        pos=list(light.pos), dir=[0, 0, -1], diffuse=list(light.diffuse),
                        specular=[0.1, 0.1, 0.1], ambient=[0, 0, 0],
                        attenuation=list(light.attenuation), castshadow=False)
    return mj


def build_model(spec: HouseSpec, visual: VisualConfig | None = None) -> mujoco.MjModel:
    """Compiles a HouseSpec into an MjModel."""
    return build_spec(spec, visual).compile()


def geom_counts(model: mujoco.MjModel) -> dict[str, int]:
    """Geoms per kind (by name prefix)."""
    counts: dict[str, int] = {}
    for i in range(model.ngeom):
        kind = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i).split("_")[0]
        counts[kind] = counts.get(kind, 0) + 1
    return counts


def make_data(model: mujoco.MjModel) -> mujoco.MjData:
    """MjData with world poses computed (the scene is static, so once is enough)."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)  # geom and light poses (mj_camlight) for rendering
    return data


__all__ = ["build_model", "build_spec", "make_data", "geom_counts", "VisualConfig", "MAX_MATERIALS"]
