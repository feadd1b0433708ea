"""A built house (any MuJoCo model of visual geoms) -> a textured glTF binary (GLB).

Every geom becomes world-space triangles (primitives through ``trimesh.creation``), grouped
into one mesh per material so an importer can split them back. Textures come from the model
itself; UVs are triplanar in metres divided by the material's tile size for ``texuniform``
materials — what MuJoCo shows for memnav houses, so wallpaper, floors and fabrics keep their
scale — and the mesh's own UVs otherwise. glTF is y-up: the z-up MuJoCo world is
rotated by -90 degrees about x on the way out (``up_axis="y"`` brings it back).
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import trimesh
from PIL import Image

from memnav.atomic import write_bytes_atomic
from memnav.envs.builder import CUBE

Z_UP_TO_Y_UP = trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0])


def _primitive(model: mujoco.MjModel, g: int) -> trimesh.Trimesh | None:
    size, kind = model.geom_size[g], model.geom_type[g]
    T = mujoco.mjtGeom
    if kind == T.mjGEOM_BOX:
        return trimesh.creation.box(extents=2 * size[:3])
    if kind == T.mjGEOM_CYLINDER:
        return trimesh.creation.cylinder(radius=size[0], height=2 * size[1], sections=24)
    if kind == T.mjGEOM_CAPSULE:
        return trimesh.creation.capsule(radius=size[0], height=2 * size[1], count=[24, 12])
    if kind == T.mjGEOM_SPHERE:
        return trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    if kind == T.mjGEOM_ELLIPSOID:
        m = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        m.apply_scale(size[:3])
        return m
    if kind == T.mjGEOM_MESH:
        mesh = int(model.geom_dataid[g])
        vadr, fadr = model.mesh_vertadr[mesh], model.mesh_faceadr[mesh]
        verts = model.mesh_vert[vadr:vadr + model.mesh_vertnum[mesh]]
        faces = model.mesh_face[fadr:fadr + model.mesh_facenum[mesh]]
        return trimesh.Trimesh(verts.copy(), faces.copy(), process=False)
    return None  # planes and height fields are not exported


def triplanar_uv(mesh: trimesh.Trimesh, metres: float) -> trimesh.Trimesh:
    """Unmerged copy of ``mesh`` with UVs from each face's dominant axis, in tiles."""
    m = mesh.copy()
    m.unmerge_vertices()
    axis = np.abs(m.face_normals).argmax(1)
    other = np.array([[1, 2], [0, 2], [0, 1]])[axis]  # (F, 2) axes spanning each face
    uv = np.empty((len(m.vertices), 2))
    for k in range(3):
        idx = m.faces[:, k]
        uv[idx] = np.take_along_axis(m.vertices[idx], other, 1) / metres
    m.visual = trimesh.visual.TextureVisuals(uv=uv)
    return m


def _texture(model: mujoco.MjModel, mat: int) -> np.ndarray | None:
    """The RGB image of material ``mat`` (a cube texture's first face), or None."""
    tex = int(model.mat_texid[mat][int(mujoco.mjtTextureRole.mjTEXROLE_RGB)])
    if tex < 0:
        return None
    w, h, c = model.tex_width[tex], model.tex_height[tex], model.tex_nchannel[tex]
    a = model.tex_adr[tex]
    img = model.tex_data[a:a + w * h * c].reshape(h, w, c)[..., :3]
    if model.tex_type[tex] == mujoco.mjtTexture.mjTEXTURE_CUBE and h >= 6 * w:
        img = img[:w]
    return np.ascontiguousarray(img)


def _mesh_uv(model: mujoco.MjModel, g: int, mesh: trimesh.Trimesh) -> trimesh.Trimesh | None:
    """The mesh geom's own texture coordinates (unmerged per face), if it has any."""
    if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH:
        return None
    k = int(model.geom_dataid[g])
    n = model.mesh_texcoordnum[k]
    if n == 0:
        return None
    fadr, nf = model.mesh_faceadr[k], model.mesh_facenum[k]
    tc = model.mesh_texcoord[model.mesh_texcoordadr[k]:model.mesh_texcoordadr[k] + n]
    ftc = model.mesh_facetexcoord[fadr:fadr + nf]
    verts = mesh.vertices[mesh.faces].reshape(-1, 3)
    uv = tc[ftc].reshape(-1, 2).copy()
    uv[:, 1] = 1.0 - uv[:, 1]  # MuJoCo: origin top-left; trimesh/glTF writer: bottom-left
    out = trimesh.Trimesh(verts, np.arange(len(verts)).reshape(-1, 3), process=False)
    out.visual = trimesh.visual.TextureVisuals(uv=uv)
    return out


def model_to_scene(model: mujoco.MjModel, data: mujoco.MjData, texture_size: int = 256,
                   groups: tuple[int, ...] = (0, 1, 2)) -> trimesh.Scene:
    """A y-up ``trimesh.Scene`` with one textured (or coloured) mesh per material.

    Textured materials keep their image (downscaled to ``texture_size``); ``texuniform``
    ones (memnav houses) get triplanar UVs in tiles of ``1 / texrepeat`` metres, others
    (imported scans) keep the mesh's own UVs. Untextured geoms keep their colour."""
    parts: dict[str, list[trimesh.Trimesh]] = {}
    looks: dict[str, tuple[np.ndarray | None, np.ndarray]] = {}
    for g in range(model.ngeom):
        if model.geom_group[g] not in groups or model.geom_rgba[g][3] == 0:
            continue
        mesh = _primitive(model, g)
        if mesh is None:
            continue
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = data.geom_xmat[g].reshape(3, 3), data.geom_xpos[g]
        mat = int(model.geom_matid[g])
        image = _texture(model, mat) if mat >= 0 else None
        if image is None:
            rgba = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]
            name = "colour_" + "".join(f"{int(round(255 * c)):02x}" for c in rgba[:3])
            looks[name] = (None, rgba)
            mesh.apply_transform(T)
        else:
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_MATERIAL, mat).removesuffix(CUBE)
            looks[name] = (image, model.mat_rgba[mat])
            own = None if model.mat_texuniform[mat] else _mesh_uv(model, g, mesh)
            if own is not None:
                own.apply_transform(T)
                mesh = own
            else:
                mesh.apply_transform(T)
                metres = 1.0 / max(float(model.mat_texrepeat[mat][0]), 1e-6)
                mesh = triplanar_uv(mesh, metres)
        parts.setdefault(name, []).append(mesh)
    scene = trimesh.Scene()
    for name, meshes in parts.items():
        mesh = trimesh.util.concatenate(meshes)
        image, rgba = looks[name]
        if image is None:
            material = trimesh.visual.material.PBRMaterial(
                name=name, baseColorFactor=(np.asarray(rgba) * 255).astype(np.uint8),
                metallicFactor=0.0, roughnessFactor=0.8)
            mesh.visual = trimesh.visual.TextureVisuals(material=material)
        else:
            img = Image.fromarray(image)
            if max(img.size) > texture_size:
                img = img.resize((texture_size, texture_size), Image.Resampling.LANCZOS)
            mesh.visual.material = trimesh.visual.material.PBRMaterial(
                name=name, baseColorTexture=img, metallicFactor=0.0, roughnessFactor=0.8)
        mesh.apply_transform(Z_UP_TO_Y_UP)
        scene.add_geometry(mesh, node_name=name, geom_name=name)
    return scene


def export_glb(model: mujoco.MjModel, data: mujoco.MjData, path: Path,
               texture_size: int = 256) -> Path:
    """Writes the model's visual geometry as a GLB, atomically: the file appears, complete,
    only once the whole scene has been converted."""
    blob = model_to_scene(model, data, texture_size).export(file_type="glb")
    return write_bytes_atomic(path, blob)
