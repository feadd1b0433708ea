"""Choosing and creating the offscreen OpenGL context (EGL on GPUs, OSMesa on CPUs).

PyOpenGL fixes its platform the first time it is imported, so a failed EGL attempt cannot
fall back to OSMesa in the same process. When ``MUJOCO_GL`` is unset we therefore probe each
backend in a short subprocess, then export the choice (``MUJOCO_GL``/``PYOPENGL_PLATFORM``)
so worker processes inherit it without probing again. Contexts are created lazily by the
process that renders: a context made before ``fork`` deadlocks the children.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys

from memnav.cli_errors import MemnavError

log = logging.getLogger("memnav.render")

BACKENDS = ("egl", "osmesa", "glfw")
HEADLESS = ("egl", "osmesa")
"""The backends that need no display (``glfw`` opens a window, so it needs one)."""
INSTALL_HINT = (
    "no OpenGL backend works on this machine. On Debian/Ubuntu install Mesa's EGL "
    "(apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1) or OSMesa "
    "(apt-get install libosmesa6); with an NVIDIA GPU, the driver's libEGL_nvidia. Then "
    "set MUJOCO_GL=egl or MUJOCO_GL=osmesa to skip auto-detection."
)

# Processes that created a GL context; inherited through fork, so a child can tell.
_CONTEXT_PIDS: set[int] = set()

FORK_ERROR = (
    "this process was forked from process {parent}, which had already created an OpenGL "
    "context; EGL/Mesa state does not survive fork and rendering here would hang. Create "
    "renderers only in the worker processes (memnav's vector env does), or use the "
    "'spawn' start method."
)

_PROBE = """
import sys
from memnav.envs.gl import create_context, renderer_string
ctx = create_context(sys.argv[1], 8, 8)
print(renderer_string())
ctx.free()
"""


def _context_class(backend: str):
    if backend == "egl":
        from mujoco.egl import GLContext
    elif backend == "osmesa":
        from mujoco.osmesa import GLContext
    elif backend == "glfw":
        from mujoco.glfw import GLContext
    else:
        raise ValueError(f"MUJOCO_GL={backend!r}: expected one of {BACKENDS}")
    return GLContext


def create_context(backend: str, width: int, height: int):
    """Creates and makes current a GL context of ``backend`` (PyOpenGL platform set first).

    Raises ``RuntimeError`` in a process forked after its parent made a context, instead of
    the deadlock that would follow.
    """
    inherited = _CONTEXT_PIDS - {os.getpid()}
    if inherited:
        raise RuntimeError(FORK_ERROR.format(parent=min(inherited)))
    if backend in ("egl", "osmesa"):
        current = os.environ.get("PYOPENGL_PLATFORM")
        if current and current != backend and "OpenGL" in sys.modules:
            raise RuntimeError(f"PyOpenGL is already initialised for {current!r}; cannot use "
                               f"MUJOCO_GL={backend!r} in this process")
        os.environ["PYOPENGL_PLATFORM"] = backend
    ctx = _context_class(backend)(width, height)
    ctx.make_current()
    _CONTEXT_PIDS.add(os.getpid())
    return ctx


def make_current(ctx) -> None:
    """Makes ``ctx`` current in this thread unless it already is: a switch costs ~0.5 ms on
    Mesa, a tenth of a 64^2 panorama. Asked of EGL itself (another context — a
    ``mujoco.Renderer``, the user's — may have been made current since); other backends
    switch every time."""
    if _is_current_egl(ctx):
        return
    ctx.make_current()


def _is_current_egl(ctx) -> bool:
    mod = type(ctx).__module__
    if not mod.startswith("mujoco.egl") or not getattr(ctx, "_context", None):
        return False
    from OpenGL import EGL

    current = EGL.eglGetCurrentContext()
    return bool(current) and current.address == ctx._context.address


def has_context_here() -> bool:
    """Whether this process (or a parent it was forked from) created a GL context: then
    workers must be spawned, not forked."""
    return bool(_CONTEXT_PIDS)


def renderer_string() -> str:
    """The current context's GL_RENDERER, e.g. 'llvmpipe (LLVM 15...)' or an NVIDIA GPU."""
    from OpenGL import GL

    name = GL.glGetString(GL.GL_RENDERER)
    version = GL.glGetString(GL.GL_VERSION)
    return f"{name.decode() if name else '?'} / OpenGL {version.decode() if version else '?'}"


def _probe(backend: str, timeout: float = 60.0) -> str | None:
    env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
    try:
        out = subprocess.run([sys.executable, "-c", _PROBE, backend], env=env, timeout=timeout,
                             capture_output=True, text=True)
    except subprocess.TimeoutExpired:
        log.warning("probing MUJOCO_GL=%s timed out after %.0f s", backend, timeout)
        return None
    if out.returncode != 0:
        log.debug("MUJOCO_GL=%s unavailable: %s", backend, out.stderr.strip()[-500:])
        return None
    return out.stdout.strip().splitlines()[-1] if out.stdout.strip() else "?"


class NoBackendError(MemnavError, RuntimeError):
    """No OpenGL backend works here (``INSTALL_HINT`` says what to install)."""


def has_display() -> bool:
    """Whether a window system is reachable: always on macOS and Windows, on Linux only
    with ``DISPLAY`` (X11) or ``WAYLAND_DISPLAY`` set."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def requested_backend() -> str | None:
    """``MUJOCO_GL`` if set (None if not), refused at once when it cannot work here
    (unknown, or ``glfw`` without a display), naming the backends that render headless.
    Cheap (no probing): commands check it before they write anything, so the failure does
    not come later from deep inside a renderer."""
    chosen = os.environ.get("MUJOCO_GL", "").strip().lower()
    if not chosen:
        return None
    if chosen not in BACKENDS:
        raise ValueError(f"MUJOCO_GL={chosen!r}: expected one of {BACKENDS}")
    if chosen == "glfw" and not has_display():
        use = " or ".join(f"MUJOCO_GL={b}" for b in HEADLESS)
        raise ValueError(f"MUJOCO_GL=glfw needs a display and DISPLAY is not set (a "
                         f"headless machine): use {use}, which render without one, or "
                         f"unset MUJOCO_GL to pick one")
    return chosen


def select_backend() -> str:
    """The backend this process renders with: ``MUJOCO_GL`` if set (and usable here:
    ``requested_backend``), else EGL, else OSMesa."""
    chosen = requested_backend()
    if chosen:
        return chosen
    for backend in ("egl", "osmesa"):
        name = _probe(backend)
        if name is not None:
            log.info("auto-selected MUJOCO_GL=%s (%s)", backend, name)
            os.environ["MUJOCO_GL"] = backend
            os.environ["PYOPENGL_PLATFORM"] = backend
            return backend
    raise NoBackendError(INSTALL_HINT)
