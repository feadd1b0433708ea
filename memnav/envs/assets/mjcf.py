"""The files an MJCF model reads, and keeping a shared scene's MJCF inside its folder.

MuJoCo resolves an ``<include file=...>`` and an asset's ``file*=`` attributes (``file``,
a cube texture's ``fileright``, ...) against the main model's directory, joined for meshes,
height fields, skins and flexcomps with the compiler's ``meshdir``, for textures
``texturedir``, else ``assetdir``; ``<compiler>`` settings hold for the whole model
wherever they stand (an included file's too; the last wins). What is not found there is
looked for beside the file that names it (an included file's own directory, without the
compiler's). ``mjcf_refs`` lists every reference with each place MuJoCo may look (for an
element not listed here, such as a sub-model's ``<model file=...>``, every directory set);
``fingerprint`` follows them.

A scene folder may come from someone else: ``check_inside`` refuses, before MuJoCo compiles
it, an MJCF whose references reach outside its own folder (``../..``, an absolute path, a
symlink pointing out, a ``meshdir`` elsewhere), in one line naming the file, the attribute
and the resolved path, unless the user allows it: ``load_file(..., allow_outside=True)``,
or ``MEMNAV_ALLOW_OUTSIDE_SCENE=1`` in the environment (for every entry point). A setting
inside the scene's files would let the folder's author allow it, so there is none.
"""

from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

ALLOW_ENV = "MEMNAV_ALLOW_OUTSIDE_SCENE"
_DIRS = {"mesh": "meshdir", "hfield": "meshdir", "skin": "meshdir", "flexcomp": "meshdir",
         "texture": "texturedir"}
_TAG = re.compile(r"<\s*([\w:.-]+)([^<>]*)>")
_ATTR = re.compile(r"""([\w:.-]+)\s*=\s*(?:"([^"]*)"|'([^']*)')""")


@dataclass(frozen=True)
class MjcfRef:
    """One file attribute of an MJCF model."""

    source: Path
    """The MJCF file holding it (the main model or an included file)."""
    tag: str
    attr: str
    value: str
    paths: tuple[Path, ...]
    """Where MuJoCo may read it, in the order it looks."""


def _elements(path: Path) -> list[ET.Element]:
    """Every element of an MJCF file in document order. MuJoCo's parser is laxer than
    ElementTree (e.g. "--" inside comments): then comments are cut and tags read one by
    one, so a malformed file still has its references checked."""
    try:
        return list(ET.parse(path).getroot().iter())
    except ET.ParseError:
        text = re.sub(r"<!--.*?-->", "", path.read_text(errors="replace"), flags=re.S)
        return [ET.Element(tag, {k: a if a or not b else b for k, a, b in _ATTR.findall(rest)})
                for tag, rest in _TAG.findall(text) if not tag.startswith(("?", "!"))]


def _expand(path: Path, base: Path, out: list[tuple[Path, ET.Element]],
            stack: tuple[Path, ...] = ()) -> None:
    """(file, element) pairs of ``path`` with its includes expanded in place, as MuJoCo
    merges them; an include that is not there, or includes itself, is left to MuJoCo."""
    if not path.is_file() or path.resolve() in stack:
        return
    for el in _elements(path):
        out.append((path, el))
        if el.tag == "include" and el.get("file"):
            for p in (base / el.get("file"), path.parent / el.get("file")):
                if p.is_file():
                    _expand(p, base, out, (*stack, path.resolve()))
                    break


def mjcf_refs(path: str | Path, _stack: tuple[Path, ...] = ()) -> list[MjcfRef]:
    """Every file reference of the MJCF model ``path``, its includes' and its sub-models'
    (``<model file=...>``, which resolve their own references), with where MuJoCo looks."""
    path = Path(path)
    base = path.parent
    elements: list[tuple[Path, ET.Element]] = []
    _expand(path, base, elements)
    dirs: dict[str, str] = {}
    for _, el in elements:
        if el.tag == "compiler":
            dirs.update({k: v for k, v in el.attrib.items() if k in ("meshdir", "texturedir",
                                                                         "assetdir")})
    refs = []
    for source, el in elements:
        for attr, value in el.attrib.items():
            if not attr.startswith("file") or not value:
                continue
            if el.tag == "include":
                subs = [""]
            elif el.tag in _DIRS:
                subs = [dirs.get(_DIRS[el.tag]) or dirs.get("assetdir", "")]
            else:  # a sub-model (the main directory) or an element unknown here: any
                subs = ["", *dirs.values()]
            paths = tuple(dict.fromkeys([*(base / d / value for d in subs),
                                         source.parent / value]))
            refs.append(MjcfRef(source, el.tag, attr, value, paths))
            model = next((p for p in paths if p.is_file()), None)
            if el.tag == "model" and model is not None and model.resolve() not in _stack:
                refs += mjcf_refs(model, (*_stack, path.resolve()))
    return refs


def outside_allowed(allow: bool | None = None) -> bool:
    """``allow``, or when None the environment's ``MEMNAV_ALLOW_OUTSIDE_SCENE`` (1 or 0)."""
    if allow is not None:
        return allow
    value = os.environ.get(ALLOW_ENV, "").strip().lower()
    if value in ("", "0", "false", "no"):
        return False
    if value in ("1", "true", "yes"):
        return True
    raise ValueError(f"{ALLOW_ENV}={value!r}: expected 1 (allow MJCF references outside the "
                     "scene's folder) or 0")


def check_inside(path: str | Path, allow: bool | None = None) -> None:
    """Refuses (``ValueError``, one line) an MJCF reference that MuJoCo may read from
    outside the folder of the MJCF ``path`` (symlinks resolved): a place it would look that
    exists there, or, where none exists, any place there. ``allow``: see ``outside_allowed``."""
    if outside_allowed(allow):
        return
    path = Path(path)
    folder = path.absolute().parent.resolve()
    for ref in mjcf_refs(path):
        real = [p.resolve() for p in ref.paths]
        out = [p for p in real if not p.is_relative_to(folder)]
        found = [p for p in out if p.exists()]
        if found or (out and not any(p.exists() for p in real)):
            where = "" if ref.source == path else f"{ref.source}: "
            raise ValueError(
                f"{path}: {where}<{ref.tag} {ref.attr}={ref.value!r}> resolves to "
                f"{(found or out)[0]}, outside the scene's folder {folder}; set {ALLOW_ENV}=1 "
                "to allow it")
