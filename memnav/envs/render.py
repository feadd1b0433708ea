"""Panoramic offscreen rendering: ``v`` views side by side, one scene update, one read.

A panorama is ``v`` pinhole views at one position, each with horizontal FOV ``360/v`` so
they tile the circle: view ``i`` looks at ``yaw - i * 360/v`` (left to right in the strip).
All views are drawn into viewports of one offscreen buffer and read back with a single
``mjr_readPixels``; the headlight is moved with each view. The house is static, so the
MuJoCo scene is updated once per model; only cameras and the nearest lights change.

Culling (``CameraConfig.cull``): each view draws only the geoms whose bounding sphere meets
its frustum, and — given the house's ``HouseSpec`` (procedural houses, HouseSpec files) — that
belong to the camera's room, to a room seen through one of its doors inside the frustum
(``memnav.envs.visibility``), or to everywhere (ceiling, exterior). The scene is filled once
per house; a view writes the kept geoms' records from a pristine copy into it
(``_GeomTable``), so a large house costs about what one view of it shows, and what is drawn
does not change.
"""

from __future__ import annotations

import ctypes
import math
import os
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from memnav.envs import gl
from memnav.envs.builder import GROUP_CEILING, make_data
from memnav.envs.house import HouseSpec
from memnav.envs.visibility import geom_rooms, visible_through_doors

_DOOR_MARGIN = 0.5
"""A camera this close (metres) to a door also sees what that door's rooms see."""
_LIGHT_FIELDS = ("ambient", "attenuation", "bulbradius", "castshadow", "cutoff", "diffuse",
                 "dir", "exponent", "headlight", "id", "intensity", "pos", "range", "softness",
                 "specular", "texid", "type")


@dataclass(frozen=True)
class CameraConfig:
    """The agent's panoramic camera."""

    views: int = 4
    """Number of views tiling 360 degrees."""
    height: int = 128
    """Pixels per view, vertically."""
    width: int = 128
    """Pixels per view, horizontally."""
    camera_height: float = 1.25
    """Camera height above the floor, metres."""
    shadows: bool = False
    """Shadow mapping (about 3x slower on CPU)."""
    max_lights: int = 8
    """Lights drawn per frame, headlight included (fixed-function OpenGL draws 8): the
    house lights nearest the camera are kept."""
    znear: float = 0.03
    zfar: float = 60.0
    msaa: int = 0
    """Multisampling of the offscreen buffer (MuJoCo's offsamples); 0 is fastest on CPU."""
    cull: bool = True
    """Draw only the rooms visible from the camera's room (houses given with their
    ``HouseSpec``); the pixels of what is visible do not change."""

    def __post_init__(self):
        for name in ("views", "height", "width", "max_lights"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"CameraConfig.{name}: must be >= 1, got {getattr(self, name)!r}")
        if not 0 < self.znear < self.zfar:
            raise ValueError(f"CameraConfig: need 0 < znear < zfar, got {self.znear}, {self.zfar}")
        if self.camera_height <= 0:
            raise ValueError(f"CameraConfig.camera_height: must be > 0, got {self.camera_height}")

    @property
    def hfov(self) -> float:
        """Horizontal field of view of one view, radians."""
        return 2 * math.pi / self.views


class _GeomTable:
    """The raw records of an ``MjvScene``'s geoms as a numpy ``(maxgeom, stride)`` byte array,
    so that a subset of a pristine copy is written back in one assignment (per-field copies
    through the bindings cost ~25 us a geom). ``mjvGeom`` holds no pointers. The record start
    is found from two marker values written into geom 1's ``dataid`` and ``objid`` (the 2nd and
    4th ints of the struct); ``None`` from ``locate`` where that fails (then nothing is culled)."""

    def __init__(self, scene: mujoco.MjvScene, base: int, stride: int):
        self.scene = scene  # keeps the memory alive
        buf = (ctypes.c_uint8 * (stride * scene.maxgeom)).from_address(base)
        self.rows = np.ctypeslib.as_array(buf).reshape(scene.maxgeom, stride)

    @classmethod
    def locate(cls, scene: mujoco.MjvScene) -> "_GeomTable | None":
        if scene.maxgeom < 2:
            return None
        g = scene.geoms
        addr = lambda a: a.__array_interface__["data"][0]  # noqa: E731
        stride = addr(g[1].size) - addr(g[0].size)
        if stride <= 0:
            return None
        saved = (g[1].dataid, g[1].objid)
        g[1].dataid, g[1].objid = 0x5EEDC0DE, 0x0BADF00D
        try:
            start = addr(g[1].size) - stride  # inside geom 0's record: readable
            window = np.ctypeslib.as_array((ctypes.c_uint8 * (2 * stride)).from_address(start))
            ints = window[: len(window) // 4 * 4]
            hits = [o for o in range(0, len(window) - 16, 4)
                    if ints[o:o + 4].view(np.int32)[0] == 0x5EEDC0DE
                    and ints[o + 8:o + 12].view(np.int32)[0] == 0x0BADF00D]
        finally:
            g[1].dataid, g[1].objid = saved
        if len(hits) != 1:
            return None
        base = start + hits[0] - 4 - stride  # geom 1's record starts 4 bytes before dataid
        return cls(scene, base, stride)


class PanoramaRenderer:
    """Renders uint8 ``(views, H, W, 3)`` panoramas of a MuJoCo model.

    The GL context is created on first use in the calling process (and again after a
    ``fork``), so a renderer may be built in a parent and used in workers. Call ``close()``
    (or use it as a context manager) to free GL resources; ``set_model`` switches houses
    while keeping the context.
    """

    def __init__(self, model: mujoco.MjModel, config: CameraConfig | None = None,
                 data: mujoco.MjData | None = None, spec: HouseSpec | None = None):
        self.config = config or CameraConfig()
        self._ctx = None
        self._pid: int | None = None
        self._con: mujoco.MjrContext | None = None
        self._backend: str | None = None
        self.gl_renderer: str | None = None
        c = self.config
        self._buffer = np.empty((c.height, c.views * c.width, 3), np.uint8)
        self._rects = [mujoco.MjrRect(i * c.width, 0, c.width, c.height) for i in range(c.views)]
        self._full = mujoco.MjrRect(0, 0, c.views * c.width, c.height)
        self._door_cache: list[tuple[HouseSpec, Any]] = []
        self._set_model(model, data, spec)

    # ------------------------------------------------------------------ lifecycle

    def _set_model(self, model: mujoco.MjModel, data: mujoco.MjData | None,
                   spec: HouseSpec | None = None) -> None:
        c = self.config
        self.model = model
        self.spec = spec if c.cull else None
        self._table: _GeomTable | None = None  # set when the scene is filled
        self._through = self._doors_of(spec) if self.spec is not None else None
        self._geom_room = geom_rooms(model, spec) if self.spec is not None else None
        if self.spec is not None:  # door openings as spheres, for the per-view frustum test
            d = spec.doors
            self._door_centre = np.array([[x.x, x.y, x.height / 2] for x in d]).reshape(-1, 3)
            self._door_radius = np.array([math.hypot(x.width / 2, x.height / 2) for x in d])
        self.data = data if data is not None else make_data(model)
        g = model.vis.global_
        g.offwidth = max(g.offwidth, c.views * c.width)
        g.offheight = max(g.offheight, c.height)
        model.vis.quality.offsamples = c.msaa
        self.scene = mujoco.MjvScene(model, maxgeom=model.ngeom + 64)
        self.option = mujoco.MjvOption()
        self._scene_ready = False

    def _doors_of(self, spec: HouseSpec):
        """``visible_through_doors(spec)`` (~0.15 s), kept for the last few houses: an env
        that returns to a house it holds built skips it (the spec is held, so ids are unique)."""
        for k, (held, through) in enumerate(self._door_cache):
            if held is spec:
                self._door_cache.append(self._door_cache.pop(k))
                return through
        through = visible_through_doors(spec)
        self._door_cache = (self._door_cache + [(spec, through)])[-4:]
        return through

    def set_model(self, model: mujoco.MjModel, data: mujoco.MjData | None = None,
                  spec: HouseSpec | None = None) -> None:
        """Switches to another house (``spec``: its HouseSpec, for culling by room), keeping
        the GL context."""
        self._free_mjr()
        self._set_model(model, data, spec)

    def _ensure_context(self) -> None:
        if self._ctx is not None and self._pid != os.getpid():
            # Inherited through fork: the parent's context must not be touched here.
            self._ctx, self._con = None, None
        if self._ctx is None:
            self._backend = gl.select_backend()
            c = self.config
            self._ctx = gl.create_context(self._backend, c.views * c.width, c.height)
            self._pid = os.getpid()
            self.gl_renderer = gl.renderer_string()
            gl.log.info("rendering with MUJOCO_GL=%s on %s", self._backend, self.gl_renderer)
        else:
            gl.make_current(self._ctx)
        if self._con is None:
            self._con = mujoco.MjrContext(self.model, mujoco.mjtFontScale.mjFONTSCALE_100)
            mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._con)
            self._scene_ready = False

    def _free_mjr(self) -> None:
        if self._con is not None and self._pid == os.getpid():
            gl.make_current(self._ctx)
            self._con.free()
        self._con = None

    def close(self) -> None:
        """Frees the MuJoCo render context and the GL context (idempotent)."""
        if self._ctx is not None and self._pid == os.getpid():
            self._free_mjr()
            self._ctx.free()
        self._ctx, self._con = None, None

    def __enter__(self) -> "PanoramaRenderer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:  # interpreter shutdown: GL libraries may already be gone
            pass

    @property
    def backend(self) -> str | None:
        return self._backend

    # ------------------------------------------------------------------ scene

    def _update_scene(self, option: mujoco.MjvOption | None = None) -> None:
        cam = mujoco.MjvCamera()
        mujoco.mjv_defaultFreeCamera(self.model, cam)
        mujoco.mjv_updateScene(self.model, self.data, option or self.option, None, cam,
                               mujoco.mjtCatBit.mjCAT_ALL, self.scene)
        flags = self.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.config.shadows
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = False
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        # the headlight, if on, is lights[0] (vis.headlight.active reads 2 in MuJoCo 4, so
        # it is not a count: taking it for one turned a stale slot into a blinding light)
        head = int(self.scene.nlight > 0 and bool(self.scene.lights[0].headlight))
        self._head = head
        self._house_lights = [
            {f: np.copy(getattr(self.scene.lights[i], f)) for f in _LIGHT_FIELDS}
            for i in range(head, self.scene.nlight)]
        self._light_pos = np.array([l["pos"][:2] for l in self._house_lights]).reshape(-1, 2)
        self._light_set: tuple[int, ...] | None = None
        self._scene_ready = option is None
        self._table = None
        if self._scene_ready and self.config.cull:
            self._prepare_culling()

    def _prepare_culling(self) -> None:
        """The full scene's geom records and what culling tests: bounding spheres and rooms."""
        scene, n = self.scene, self.scene.ngeom
        self._table = _GeomTable.locate(scene)
        if self._table is None:
            gl.log.warning("cannot address MuJoCo's scene geoms: rendering without culling")
            return
        self._pristine = self._table.rows[:n].copy()
        geoms = [scene.geoms[k] for k in range(n)]
        self._centre = np.array([g.pos for g in geoms]).reshape(n, 3)
        radius = np.array([g.modelrbound for g in geoms], float)
        is_geom = np.array([g.objtype == mujoco.mjtObj.mjOBJ_GEOM for g in geoms])
        # no finite bound (infinite planes) or not a model geom: always drawn
        self._always = ~is_geom | ~(radius > 0) | ~np.isfinite(radius)
        self._radius = np.where(self._always, 0.0, radius)
        self._room = np.full(n, -1)
        if self._geom_room is not None:
            ids = np.array([g.objid for g in geoms])
            self._room[is_geom] = self._geom_room[ids[is_geom]]

    def _rooms_at(self, x: float, y: float) -> list[int] | None:
        """The rooms whose doors the camera at (x, y) looks through: its room and, within
        ``_DOOR_MARGIN`` of a door, that door's rooms; None outside every room or without a
        HouseSpec (then rooms do not cull)."""
        spec = self.spec
        if spec is None:
            return None
        here = [i for i, r in enumerate(spec.rooms) if r.x0 <= x <= r.x1 and r.y0 <= y <= r.y1]
        if not here:
            return None
        near = [k for d in spec.doors if math.hypot(d.x - x, d.y - y) < d.width / 2 + _DOOR_MARGIN
                for k in (d.a, d.b)]
        return sorted(set(here + near))

    def _view_rooms(self, rooms: list[int], pos: np.ndarray, yaw: float) -> set[int]:
        """What one view can show of the house: ``rooms``, and what each of their doors inside
        the view's frustum lets it see."""
        doors = self._spheres_in_frustum(self._door_centre, self._door_radius, pos, yaw)
        out = set(rooms)
        for r in rooms:
            for k, seen in self._through[r].items():
                if doors[k]:
                    out |= seen
        return out

    def _spheres_in_frustum(self, centre: np.ndarray, radius: np.ndarray, pos: np.ndarray,
                            yaw: float) -> np.ndarray:
        """Which spheres meet the frustum of the view at ``pos`` facing ``yaw`` (a
        conservative test: a sphere outside one of its six planes cannot be seen)."""
        c = self.config
        d = centre - pos
        fwd = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        right = np.array([math.sin(yaw), -math.cos(yaw), 0.0])
        xc, yc, zc = d @ right, d[:, 2], d @ fwd
        a = c.hfov / 2
        b = math.atan(math.tan(a) * c.height / c.width)
        r = radius
        return ((xc * math.cos(a) - zc * math.sin(a) <= r)
                & (-xc * math.cos(a) - zc * math.sin(a) <= r)
                & (yc * math.cos(b) - zc * math.sin(b) <= r)
                & (-yc * math.cos(b) - zc * math.sin(b) <= r)
                & (zc >= c.znear - r) & (zc <= c.zfar + r))

    def _cull(self, rooms: list[int] | None, pos: np.ndarray, yaw: float) -> None:
        """Writes the view's geoms into the scene: those in its frustum and, with ``rooms``
        (the camera's), in a room the view can see."""
        if self._table is None:
            return
        keep = self._spheres_in_frustum(self._centre, self._radius, pos, yaw) | self._always
        if rooms is not None:
            seen = list(self._view_rooms(rooms, pos, yaw))
            keep &= np.isin(self._room, seen) | (self._room < 0)
        rows = self._pristine[keep]
        self._table.rows[:len(rows)] = rows
        self.scene.ngeom = len(rows)

    def _uncull(self) -> None:
        """Restores the full scene (overhead views, and before a new scene update)."""
        if self._table is not None:
            self._table.rows[:len(self._pristine)] = self._pristine
            self.scene.ngeom = len(self._pristine)

    def _cull_lights(self, x: float, y: float) -> None:
        """Keeps the ``max_lights - headlight`` house lights nearest to (x, y)."""
        keep = self.config.max_lights - self._head
        n = len(self._house_lights)
        if n <= keep:
            chosen = tuple(range(n))
        else:
            d = np.hypot(self._light_pos[:, 0] - x, self._light_pos[:, 1] - y)
            chosen = tuple(sorted(np.argsort(d, kind="stable")[:keep].tolist()))
        if chosen == self._light_set:
            return
        for slot, idx in enumerate(chosen):
            dst = self.scene.lights[self._head + slot]
            for f, v in self._house_lights[idx].items():
                setattr(dst, f, v)
        self.scene.nlight = self._head + len(chosen)
        self._light_set = chosen

    def _set_view(self, pos: np.ndarray, yaw: float) -> None:
        c = self.config
        fwd = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        half_w = c.znear * math.tan(c.hfov / 2)
        half_h = half_w * c.height / c.width
        for cam in self.scene.camera:
            cam.pos[:] = pos
            cam.forward[:] = fwd
            cam.up[:] = (0.0, 0.0, 1.0)
            cam.orthographic = 0
            cam.frustum_near, cam.frustum_far = c.znear, c.zfar
            cam.frustum_center = 0.0
            cam.frustum_width = half_w
            cam.frustum_top, cam.frustum_bottom = half_h, -half_h
        if self._head:
            head = self.scene.lights[0]
            head.pos[:] = pos
            head.dir[:] = fwd

    def _prepare(self, x: float, y: float) -> tuple[np.ndarray, list[int] | None]:
        self._ensure_context()
        if not self._scene_ready:
            self._update_scene()
        self._cull_lights(x, y)
        return np.array([x, y, self.config.camera_height], np.float64), self._rooms_at(x, y)

    def view_yaws(self, yaw: float) -> np.ndarray:
        """Yaw of each view for agent heading ``yaw`` (view 0 looks straight ahead)."""
        return yaw - np.arange(self.config.views) * self.config.hfov

    # ------------------------------------------------------------------ rendering

    def render(self, x: float, y: float, yaw: float, out: np.ndarray | None = None) -> np.ndarray:
        """The panorama at (x, y) facing ``yaw`` (radians): uint8 ``(v, H, W, 3)``."""
        pos, rooms = self._prepare(x, y)
        for rect, view_yaw in zip(self._rects, self.view_yaws(yaw)):
            self._set_view(pos, float(view_yaw))
            self._cull(rooms, pos, float(view_yaw))
            mujoco.mjr_render(rect, self.scene, self._con)
        mujoco.mjr_readPixels(self._buffer, None, self._full, self._con)
        return self._unpack(self._buffer, out)

    def render_per_view(self, x: float, y: float, yaw: float) -> np.ndarray:
        """Reference path: each view rendered and read on its own (slower, for tests)."""
        pos, rooms = self._prepare(x, y)
        c = self.config
        views = np.empty((c.views, c.height, c.width, 3), np.uint8)
        one = mujoco.MjrRect(0, 0, c.width, c.height)
        for i, view_yaw in enumerate(self.view_yaws(yaw)):
            self._set_view(pos, float(view_yaw))
            self._cull(rooms, pos, float(view_yaw))
            mujoco.mjr_render(one, self.scene, self._con)
            mujoco.mjr_readPixels(views[i], None, one, self._con)
            views[i] = views[i][::-1]
        return views

    def _unpack(self, buf: np.ndarray, out: np.ndarray | None) -> np.ndarray:
        c = self.config
        pano = buf[::-1].reshape(c.height, c.views, c.width, 3).transpose(1, 0, 2, 3)
        if out is None:
            return np.ascontiguousarray(pano)
        np.copyto(out, pano)
        return out

    def render_overhead(self, pixels_per_metre: float = 40.0, max_size: int = 2048,
                        show_ceiling: bool = False, cut_z: float | None = None) -> np.ndarray:
        """An orthographic top-down image of the whole house (RGB, north up).

        The ceiling group is hidden unless ``show_ceiling``; ``cut_z`` (world height) also
        clips everything above it, for scenes whose ceiling is not a separate group (scans,
        MJCF worlds)."""
        self._ensure_context()
        xs, ys = self.bounds()
        w_m, h_m = xs[1] - xs[0], ys[1] - ys[0]
        scale = min(pixels_per_metre, max_size / max(w_m, h_m))
        w_px, h_px = int(math.ceil(w_m * scale)), int(math.ceil(h_m * scale))
        mujoco.mjr_resizeOffscreen(max(w_px, self.model.vis.global_.offwidth),
                                   max(h_px, self.model.vis.global_.offheight), self._con)
        option = mujoco.MjvOption()
        option.geomgroup[GROUP_CEILING] = int(show_ceiling)
        self._uncull()
        self._update_scene(option)
        self.scene.nlight = self._head  # overhead: headlight only, even illumination
        top = float(self.model.stat.center[2] + 2 * self.model.stat.extent)
        for cam in self.scene.camera:
            cam.pos[:] = (0.5 * (xs[0] + xs[1]), 0.5 * (ys[0] + ys[1]), top)
            cam.forward[:] = (0.0, 0.0, -1.0)
            cam.up[:] = (0.0, 1.0, 0.0)
            cam.orthographic = 1
            near = 0.01 if cut_z is None else max(0.01, top - cut_z)
            cam.frustum_near, cam.frustum_far = near, top + 1.0
            cam.frustum_center = 0.0
            cam.frustum_width = w_m / 2
            cam.frustum_top, cam.frustum_bottom = h_m / 2, -h_m / 2
        if self._head:
            self.scene.lights[0].pos[:] = self.scene.camera[0].pos
            self.scene.lights[0].dir[:] = (0.0, 0.0, -1.0)
        rect = mujoco.MjrRect(0, 0, w_px, h_px)
        img = np.empty((h_px, w_px, 3), np.uint8)
        mujoco.mjr_render(rect, self.scene, self._con)
        mujoco.mjr_readPixels(img, None, rect, self._con)
        self._scene_ready = False  # the next panorama restores the normal scene
        return img[::-1].copy()

    def bounds(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """World x/y extent of all geoms, from their local bounding boxes."""
        m, d = self.model, self.data
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        pts = []
        for i in range(m.ngeom):
            mesh = m.geom_dataid[i] if m.geom_type[i] == mujoco.mjtGeom.mjGEOM_MESH else -1
            if mesh >= 0:  # exact: mesh vertices (the aabb lives in the inertia frame)
                adr, num = m.mesh_vertadr[mesh], m.mesh_vertnum[mesh]
                local = m.mesh_vert[adr:adr + num]
            elif m.geom_type[i] == mujoco.mjtGeom.mjGEOM_PLANE:
                if m.geom_size[i, 0] <= 0 or m.geom_size[i, 1] <= 0:
                    continue  # an infinite plane bounds nothing
                local = signs * np.r_[m.geom_size[i, :2], 0.0]
            else:
                local = m.geom_aabb[i, :3] + signs * m.geom_aabb[i, 3:]
            pts.append(d.geom_xpos[i] + local @ d.geom_xmat[i].reshape(3, 3).T)
        pts = np.concatenate(pts)[:, :2]
        lo, hi = pts.min(0), pts.max(0)
        return (float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1]))
