"""Procedural material bank: tileable textures made with numpy/OpenCV, cached as PNG.

A material is named ``<family>_<variant>`` (e.g. ``wood_planks_03``). The family fixes the
pattern generator and surface properties; the variant seeds its colours and proportions, so
the bank holds ``len(FAMILIES) * VARIANTS`` distinct materials without storing any data.
Textures are generated on first use and cached under ``$MEMNAV_CACHE`` (default
``~/.cache/memnav``) so a new house only pays for PNG decoding.
"""

from __future__ import annotations

import colorsys
import os
import zlib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Callable, Iterable

import cv2
import numpy as np

TEX_SIZE = 256
VARIANTS = 12
CACHE_VERSION = "v2"

Generator = Callable[[np.random.Generator], np.ndarray]


@dataclass(frozen=True)
class Family:
    """A texture family: a generator plus how the surface is shown in MuJoCo."""

    generate: Generator
    """Returns a float32 (TEX_SIZE, TEX_SIZE, 3) image in [0, 1] from a seeded rng."""
    uses: frozenset[str]
    """Where houses may use it: any of 'floor', 'wall', 'exterior', 'ceiling', 'furniture'."""
    metres: float
    """Physical size covered by one texture tile, in metres (sets texrepeat per metre)."""
    specular: float = 0.2
    shininess: float = 0.2
    reflectance: float = 0.0


# ----------------------------------------------------------------------------- helpers


def _noise(rng: np.random.Generator, cells: int, size: int = TEX_SIZE) -> np.ndarray:
    """Tileable value noise in [0, 1]: a random periodic grid upsampled bicubically."""
    grid = rng.random((cells, cells), dtype=np.float32)
    pad = 2
    padded = np.pad(grid, pad, mode="wrap")
    step = size // cells
    up = cv2.resize(padded, (step * (cells + 2 * pad),) * 2, interpolation=cv2.INTER_CUBIC)
    return up[pad * step : pad * step + size, pad * step : pad * step + size]


def _fbm(rng: np.random.Generator, octaves: tuple[int, ...] = (4, 8, 16, 32, 64)) -> np.ndarray:
    """Fractal noise: octaves of tileable value noise, normalised to [0, 1]."""
    out = np.zeros((TEX_SIZE, TEX_SIZE), np.float32)
    amp, total = 1.0, 0.0
    for cells in octaves:
        out += amp * _noise(rng, cells)
        total += amp
        amp *= 0.55
    out /= total
    lo, hi = out.min(), out.max()
    return (out - lo) / max(hi - lo, 1e-6)


def _hsv(rng: np.random.Generator, h: tuple[float, float], s: tuple[float, float],
         v: tuple[float, float]) -> np.ndarray:
    """A random RGB colour drawn from HSV ranges (hue in turns, wraps around)."""
    hue = rng.uniform(*h) % 1.0
    return np.array(colorsys.hsv_to_rgb(hue, rng.uniform(*s), rng.uniform(*v)), np.float32)


def _any_hue(rng: np.random.Generator, s=(0.15, 0.55), v=(0.5, 0.9)) -> np.ndarray:
    return _hsv(rng, (0.0, 1.0), s, v)


def _wood_colour(rng: np.random.Generator) -> np.ndarray:
    return _hsv(rng, (0.05, 0.11), (0.35, 0.75), (0.25, 0.85))


def _neutral(rng: np.random.Generator) -> np.ndarray:
    return _hsv(rng, (0.0, 1.0), (0.0, 0.12), (0.55, 0.95))


def _mix(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Per-pixel blend of two colours by a (H, W) weight map."""
    return a[None, None] * (1.0 - t[..., None]) + b[None, None] * t[..., None]


def _shade(colour: np.ndarray, t: np.ndarray, amount: float) -> np.ndarray:
    """Modulate a colour's brightness by a (H, W) map in [0, 1]."""
    return colour[None, None] * (1.0 - amount + 2.0 * amount * t[..., None])


def _coords() -> tuple[np.ndarray, np.ndarray]:
    ax = np.arange(TEX_SIZE, dtype=np.float32) / TEX_SIZE
    return np.meshgrid(ax, ax)  # u along x (columns), v along y (rows)


def _lines(coord: np.ndarray, count: int, width: float) -> np.ndarray:
    """1 on thin periodic lines (grout, seams), 0 elsewhere; width in tile units."""
    f = (coord * count) % 1.0
    return ((f < width) | (f > 1.0 - width)).astype(np.float32)


def _cells(distances: Iterable[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Voronoi cells from per-site distance maps: (nearest site index, distance to the
    cell border as second-nearest minus nearest)."""
    d1 = d2 = idx = None
    for k, d in enumerate(distances):
        if d1 is None:
            d1, d2, idx = d, np.full(d.shape, np.inf), np.zeros(d.shape, int)
            continue
        closer = d < d1
        d2 = np.where(closer, d1, np.minimum(d2, d))
        idx = np.where(closer, k, idx)
        d1 = np.minimum(d1, d)
    return idx, d2 - d1


def _grain(rng: np.random.Generator, along_x: bool = True) -> np.ndarray:
    """Wood grain: noise stretched along the fibre direction plus fine streaks."""
    n = _noise(rng, 4)
    u, v = _coords()
    across = v if along_x else u
    rings = 0.5 + 0.5 * np.sin((across * 40.0 + 6.0 * n) * np.pi)
    streak = cv2.resize(rng.random((1, 64) if not along_x else (64, 1), dtype=np.float32),
                        (TEX_SIZE, TEX_SIZE), interpolation=cv2.INTER_LINEAR)
    return np.clip(0.55 * rings + 0.45 * streak, 0, 1)


# ----------------------------------------------------------------------------- floors


def wood_planks(rng):
    rows = int(rng.choice([4, 6, 8]))
    base = _wood_colour(rng)
    u, v = _coords()
    row = np.floor(v * rows).astype(int)
    offset = rng.random(rows)[row]
    plank = np.floor((u + offset) * 2).astype(int)
    tone = rng.uniform(0.8, 1.15, (rows, 3))[row, plank % 3]
    img = _shade(base, _grain(rng), 0.25) * tone[..., None]
    seams = np.maximum(_lines(v, rows, 0.012), _lines(u + offset, 2, 0.006))
    return img * (1 - 0.55 * seams[..., None])


def parquet_basketweave(rng):
    base, alt = _wood_colour(rng), _wood_colour(rng)
    n = int(rng.choice([4, 8]))
    u, v = _coords()
    cu, cv_ = np.floor(u * n).astype(int), np.floor(v * n).astype(int)
    checker = (cu + cv_) % 2
    g1, g2 = _grain(rng, True), _grain(rng, False)
    grain = np.where(checker == 0, g1, g2)
    strips = np.where(checker == 0, _lines(v, n * 3, 0.02), _lines(u, n * 3, 0.02))
    img = np.where(checker[..., None] == 0, _shade(base, grain, 0.25), _shade(alt, grain, 0.25))
    return img * (1 - 0.4 * np.maximum(strips, _lines(u, n, 0.01) + _lines(v, n, 0.01))[..., None])


def parquet_herringbone(rng):
    base = _wood_colour(rng)
    n = int(rng.choice([8, 16]))
    u, v = _coords()
    a, b = (u + v) * n, (u - v) * n
    zig = (np.floor(a) + np.floor(b)) % 2
    tone = 0.85 + 0.3 * _noise(rng, n)
    grain = np.where(zig == 0, _grain(rng, True), _grain(rng, False))
    seams = np.maximum(_lines(u + v, n, 0.01), _lines(u - v, n, 0.01))
    return _shade(base, grain, 0.2) * tone[..., None] * (1 - 0.5 * seams[..., None])


def _tile_grid(rng, n_u: int, n_v: int, stagger: float = 0.0, grout_w: float = 0.03):
    """Per-tile index maps and a grout mask for a (staggered) rectangular tiling."""
    u, v = _coords()
    row = np.floor(v * n_v).astype(int)
    uu = u + stagger * (row % 2) / n_u
    col = np.floor(uu * n_u).astype(int) % n_u
    grout = np.maximum(_lines(v, n_v, grout_w), _lines(uu, n_u, grout_w * n_v / n_u))
    return row, col, grout


def tiles_square(rng):
    n = int(rng.choice([2, 4, 8]))
    colour, grout_c = _any_hue(rng, (0.0, 0.35), (0.6, 0.95)), _neutral(rng) * 0.8
    row, col, grout = _tile_grid(rng, n, n, grout_w=0.02)
    tone = rng.uniform(0.92, 1.05, (n, n))[row, col]
    img = _shade(colour, _fbm(rng), 0.06) * tone[..., None]
    return _mix(np.zeros(3, np.float32), grout_c, grout) + img * (1 - grout[..., None])


def tiles_checker(rng):
    n = int(rng.choice([4, 8]))
    a, b = _hsv(rng, (0, 1), (0, 0.3), (0.75, 0.95)), _hsv(rng, (0, 1), (0, 0.5), (0.1, 0.45))
    u, v = _coords()
    chk = ((np.floor(u * n) + np.floor(v * n)) % 2).astype(np.float32)
    img = _mix(a, b, chk) * (0.95 + 0.1 * _fbm(rng))[..., None]
    grout = np.maximum(_lines(u, n, 0.01), _lines(v, n, 0.01))
    return img * (1 - 0.3 * grout[..., None])


def tiles_hex(rng):
    colour, grout_c = _any_hue(rng, (0.0, 0.5), (0.5, 0.95)), _neutral(rng) * 0.7
    cols, rows = 7, 8  # rows even: the offset lattice repeats; 7/8 ~ sqrt(3)/2, near regular
    u, v = _coords()
    x, y = u * cols, v * rows
    sites = [(i, j) for i in range(-1, cols + 2) for j in range(-1, rows + 2)]
    centres = [(i + 0.5 * (j % 2), j) for i, j in sites]
    idx, edge = _cells(np.hypot(x - cx, (y - cy) * cols / rows) for cx, cy in centres)
    grout = (edge < 0.08).astype(np.float32)
    wrapped = np.array([(i % cols) * rows + (j % rows) for i, j in sites])  # seamless tones
    tone = rng.uniform(0.85, 1.1, cols * rows)[wrapped[idx]]
    img = colour[None, None] * tone[..., None]
    return img * (1 - grout[..., None]) + grout_c * grout[..., None]


def tiles_subway(rng):
    colour = _hsv(rng, (0, 1), (0.0, 0.3), (0.75, 0.97))
    row, col, grout = _tile_grid(rng, 4, 8, stagger=0.5, grout_w=0.04)
    tone = rng.uniform(0.94, 1.04, (8, 4))[row, col]
    img = colour[None, None] * tone[..., None] * (0.97 + 0.06 * _fbm(rng))[..., None]
    return img * (1 - 0.45 * grout[..., None])


def tiles_mosaic(rng):
    n = 16
    palette = np.stack([_any_hue(rng, (0.2, 0.7), (0.4, 0.95)) for _ in range(4)])
    row, col, grout = _tile_grid(rng, n, n, grout_w=0.06)
    pick = rng.integers(0, len(palette), (n, n))[row, col]
    return palette[pick] * (1 - 0.5 * grout[..., None])


def carpet(rng):
    colour = _any_hue(rng, (0.1, 0.6), (0.3, 0.8))
    fibres = rng.random((TEX_SIZE, TEX_SIZE), dtype=np.float32)
    fibres = cv2.GaussianBlur(fibres, (0, 0), 0.8)
    return _shade(colour, 0.6 * fibres + 0.4 * _fbm(rng, (8, 16, 32)), 0.18)


def carpet_pattern(rng):
    a, b = _any_hue(rng, (0.2, 0.7), (0.3, 0.7)), _any_hue(rng, (0.2, 0.7), (0.5, 0.9))
    u, v = _coords()
    n = int(rng.choice([4, 8]))
    fu, fv = (u * n) % 1, (v * n) % 1
    motif = ((np.abs(fu - 0.5) + np.abs(fv - 0.5)) < rng.uniform(0.2, 0.4)).astype(np.float32)
    fibres = cv2.GaussianBlur(rng.random((TEX_SIZE, TEX_SIZE), dtype=np.float32), (0, 0), 0.8)
    return _mix(a, b, motif) * (0.85 + 0.3 * fibres)[..., None]


def terrazzo(rng):
    base = _neutral(rng)
    img = np.tile(base, (TEX_SIZE, TEX_SIZE, 1)) * (0.95 + 0.1 * _fbm(rng))[..., None]
    for _ in range(int(rng.integers(150, 300))):
        c = tuple(int(x) for x in rng.integers(0, TEX_SIZE, 2))
        axes = tuple(int(x) for x in rng.integers(1, 5, 2))
        col = _any_hue(rng, (0.0, 0.6), (0.2, 0.9))
        for dx in (-TEX_SIZE, 0, TEX_SIZE):  # wrap chips across the seam
            for dy in (-TEX_SIZE, 0, TEX_SIZE):
                cv2.ellipse(img, (c[0] + dx, c[1] + dy), axes, float(rng.uniform(0, 180)),
                            0, 360, col.tolist(), -1)
    return img


def marble(rng):
    base, vein = _hsv(rng, (0, 1), (0.0, 0.15), (0.8, 0.97)), _hsv(rng, (0, 1), (0.0, 0.3), (0.2, 0.6))
    u, v = _coords()
    turb = _fbm(rng, (2, 4, 8, 16))
    k = int(rng.integers(1, 4))
    veins = np.abs(np.sin((u * k + v * k + 3.0 * turb) * np.pi)) ** 0.25
    return _mix(vein, base, veins)


def concrete(rng):
    colour = _hsv(rng, (0, 1), (0.0, 0.08), (0.45, 0.75))
    img = _shade(colour, _fbm(rng, (8, 16, 32, 64)), 0.15)
    pores = (rng.random((TEX_SIZE, TEX_SIZE)) > 0.996).astype(np.float32)
    return img * (1 - 0.4 * cv2.GaussianBlur(pores, (0, 0), 0.7)[..., None] * 4)


def stone_slabs(rng):
    colour = _hsv(rng, (0.05, 0.15), (0.05, 0.3), (0.45, 0.8))
    row, col, grout = _tile_grid(rng, 3, 4, stagger=rng.uniform(0.3, 0.7), grout_w=0.03)
    tone = rng.uniform(0.8, 1.15, (4, 3))[row, col]
    return _shade(colour, _fbm(rng), 0.15) * tone[..., None] * (1 - 0.55 * grout[..., None])


def linoleum(rng):
    colour = _any_hue(rng, (0.1, 0.5), (0.5, 0.85))
    speck = (rng.random((TEX_SIZE, TEX_SIZE)) > 0.97).astype(np.float32)
    return _shade(colour, _fbm(rng, (16, 32)), 0.05) * (1 - 0.25 * speck[..., None])


def cork(rng):
    colour = _hsv(rng, (0.06, 0.1), (0.4, 0.6), (0.45, 0.7))
    grains = cv2.GaussianBlur(rng.random((TEX_SIZE, TEX_SIZE), dtype=np.float32), (0, 0), 1.2)
    return _shade(colour, np.clip((grains - 0.5) * 4 + 0.5, 0, 1), 0.25)


# ----------------------------------------------------------------------------- walls


def plaster(rng):
    return _shade(_neutral(rng) if rng.random() < 0.5 else _any_hue(rng, (0.05, 0.3), (0.7, 0.95)),
                  _fbm(rng, (8, 16, 32, 64)), 0.05)


def stucco(rng):
    colour = _hsv(rng, (0.05, 0.15), (0.05, 0.35), (0.6, 0.9))
    rough = cv2.GaussianBlur(rng.random((TEX_SIZE, TEX_SIZE), dtype=np.float32), (0, 0), 1.5)
    return _shade(colour, 0.5 * _fbm(rng) + 0.5 * np.clip((rough - 0.5) * 3 + 0.5, 0, 1), 0.15)


def brick(rng):
    colour = _hsv(rng, (0.97, 1.06), (0.45, 0.75), (0.35, 0.7))
    mortar = _neutral(rng) * 0.85
    row, col, grout = _tile_grid(rng, 4, 8, stagger=0.5, grout_w=0.06)
    tone = rng.uniform(0.75, 1.15, (8, 4))[row, col]
    img = _shade(colour, _fbm(rng), 0.15) * tone[..., None]
    return img * (1 - grout[..., None]) + mortar * grout[..., None]


def _two_tone(rng):
    a = _any_hue(rng, (0.05, 0.4), (0.7, 0.95))
    b = a * rng.uniform(0.55, 0.8) if rng.random() < 0.5 else _any_hue(rng, (0.1, 0.5), (0.4, 0.85))
    return a, b


def wallpaper_stripes(rng):
    a, b = _two_tone(rng)
    u, _ = _coords()
    n = int(rng.choice([4, 6, 8, 12]))
    frac = rng.uniform(0.2, 0.6)
    return _mix(a, b, ((u * n) % 1 < frac).astype(np.float32)) * (0.97 + 0.05 * _fbm(rng))[..., None]


def wallpaper_dots(rng):
    a, b = _two_tone(rng)
    u, v = _coords()
    n = int(rng.choice([6, 8, 12]))
    fu, fv = (u * n) % 1 - 0.5, (v * n * 2) % 2
    fu2 = ((u * n + 0.5 * (fv > 1)) % 1) - 0.5
    dots = (np.hypot(fu2, (fv % 1) - 0.5) < rng.uniform(0.12, 0.28)).astype(np.float32)
    del fu
    return _mix(a, b, cv2.GaussianBlur(dots, (0, 0), 0.6))


def wallpaper_diamonds(rng):
    a, b = _two_tone(rng)
    u, v = _coords()
    n = int(rng.choice([4, 6, 8]))
    d = np.abs((u * n) % 1 - 0.5) + np.abs((v * n) % 1 - 0.5)
    lines = np.abs(d - 0.5) < 0.03
    return _mix(a, b, (d < 0.35).astype(np.float32) * 0.6 + lines * 0.4)


def wallpaper_chevron(rng):
    a, b = _two_tone(rng)
    u, v = _coords()
    n = int(rng.choice([4, 8]))
    zig = (v * n + np.abs((u * n) % 1 - 0.5)) % 1
    return _mix(a, b, (zig < 0.5).astype(np.float32))


def wallpaper_plaid(rng):
    a, b = _two_tone(rng)
    c = _any_hue(rng, (0.4, 0.8), (0.3, 0.7))
    u, v = _coords()
    n = int(rng.choice([4, 6]))
    bands = (((u * n) % 1 < 0.25).astype(np.float32) + ((v * n) % 1 < 0.25)) * 0.5
    thin = np.maximum((np.abs((u * n) % 1 - 0.6) < 0.02), (np.abs((v * n) % 1 - 0.6) < 0.02))
    img = _mix(a, b, bands)
    return _mix(np.zeros(3, np.float32), c, thin.astype(np.float32)) + img * (1 - thin[..., None])


def wallpaper_damask(rng):
    a, b = _two_tone(rng)
    n = int(rng.choice([2, 4]))
    cell = TEX_SIZE // n
    quarter = cv2.GaussianBlur(rng.random((cell // 2, cell // 2), dtype=np.float32), (0, 0), cell / 24)
    quarter = (quarter > np.quantile(quarter, 0.6)).astype(np.float32)
    half = np.concatenate([quarter, quarter[:, ::-1]], axis=1)  # mirror symmetric ornament
    motif = np.concatenate([half, half[::-1]], axis=0)
    pattern = np.tile(motif, (n, n))
    return _mix(a, b, cv2.GaussianBlur(pattern, (0, 0), 0.8))


def wallpaper_floral(rng):
    a, b = _two_tone(rng)
    centre = _any_hue(rng, (0.6, 0.9), (0.5, 0.9))
    img = np.tile(a, (TEX_SIZE, TEX_SIZE, 1)).astype(np.float32)
    n = int(rng.choice([3, 4, 6]))
    step = TEX_SIZE // n
    r = int(step * rng.uniform(0.12, 0.2))
    petals = int(rng.integers(5, 8))
    for i in range(n):
        for j in range(n):
            cx, cy = i * step + step // 2 + (step // 2) * (j % 2), j * step + step // 2
            for k in range(petals):
                ang = 2 * np.pi * k / petals
                for dx in (-TEX_SIZE, 0, TEX_SIZE):
                    px, py = int(cx + dx + 1.2 * r * np.cos(ang)), int(cy + 1.2 * r * np.sin(ang))
                    cv2.circle(img, (px, py), r, b.tolist(), -1, cv2.LINE_AA)
            for dx in (-TEX_SIZE, 0, TEX_SIZE):
                cv2.circle(img, (cx + dx, cy), max(r // 2, 1), centre.tolist(), -1, cv2.LINE_AA)
    return img


def wallpaper_grid(rng):
    a, b = _two_tone(rng)
    u, v = _coords()
    n = int(rng.choice([4, 8, 16]))
    return _mix(a, b, np.maximum(_lines(u, n, 0.03), _lines(v, n, 0.03)))


def wallpaper_waves(rng):
    a, b = _two_tone(rng)
    u, v = _coords()
    n, k = int(rng.choice([6, 10])), int(rng.choice([1, 2, 3]))
    wave = np.sin((v * n + 0.15 * np.sin(u * 2 * np.pi * k)) * 2 * np.pi)
    return _mix(a, b, (wave > 0.3).astype(np.float32))


def wood_panel(rng):
    base = _wood_colour(rng)
    u, _ = _coords()
    n = int(rng.choice([4, 6, 8]))
    tone = rng.uniform(0.85, 1.1, n)[np.floor(u * n).astype(int) % n]
    return _shade(base, _grain(rng, along_x=False), 0.2) * tone[..., None] * (
        1 - 0.5 * _lines(u, n, 0.01)[..., None])


def stone_wall(rng):
    colour = _hsv(rng, (0.05, 0.15), (0.05, 0.25), (0.4, 0.75))
    pts = rng.random((40, 2)) * TEX_SIZE
    u, v = np.meshgrid(np.arange(TEX_SIZE), np.arange(TEX_SIZE))

    def wrapped(px: float, py: float) -> np.ndarray:  # distance on the torus: tiles seamlessly
        dx = np.minimum(np.abs(u - px), TEX_SIZE - np.abs(u - px))
        return np.hypot(dx, np.minimum(np.abs(v - py), TEX_SIZE - np.abs(v - py)))

    idx, edge = _cells(wrapped(px, py) for px, py in pts)
    mortar = (edge < 3).astype(np.float32)
    tone = rng.uniform(0.7, 1.2, len(pts))[idx]
    img = _shade(colour, _fbm(rng), 0.15) * tone[..., None]
    return img * (1 - 0.6 * mortar[..., None])


# ----------------------------------------------------------------------------- furniture


def fabric_weave(rng):
    colour = _any_hue(rng, (0.2, 0.8), (0.3, 0.85))
    u, v = _coords()
    n = 64
    warp = 0.5 + 0.5 * np.sin(u * n * 2 * np.pi)
    weft = 0.5 + 0.5 * np.sin(v * n * 2 * np.pi)
    checker = ((np.floor(u * n) + np.floor(v * n)) % 2).astype(np.float32)
    return _shade(colour, checker * warp + (1 - checker) * weft, 0.12)


def leather(rng):
    colour = _hsv(rng, (0.0, 0.12), (0.3, 0.8), (0.15, 0.6))
    cells = cv2.GaussianBlur(rng.random((TEX_SIZE, TEX_SIZE), dtype=np.float32), (0, 0), 2.0)
    return _shade(colour, np.clip((cells - 0.5) * 5 + 0.5, 0, 1), 0.08)


def brushed_metal(rng):
    colour = _hsv(rng, (0.0, 1.0), (0.0, 0.1), (0.5, 0.85))
    streaks = cv2.resize(rng.random((TEX_SIZE, 4), dtype=np.float32), (TEX_SIZE, TEX_SIZE),
                         interpolation=cv2.INTER_LINEAR)
    return _shade(colour, streaks, 0.08)


def wood_grain(rng):
    return _shade(_wood_colour(rng), _grain(rng), 0.25)


def painted(rng):
    return _shade(_any_hue(rng, (0.0, 0.8), (0.2, 0.95)), _fbm(rng, (16, 32)), 0.03)


_F, _W, _X, _C, _U = "floor", "wall", "exterior", "ceiling", "furniture"


def _fam(gen, uses, metres, **kw) -> Family:
    return Family(gen, frozenset(uses), metres, **kw)


FAMILIES: dict[str, Family] = {
    "wood_planks": _fam(wood_planks, {_F}, 1.5, specular=0.3, shininess=0.4),
    "parquet_basketweave": _fam(parquet_basketweave, {_F}, 1.2, specular=0.3, shininess=0.4),
    "parquet_herringbone": _fam(parquet_herringbone, {_F}, 1.2, specular=0.3, shininess=0.4),
    "tiles_square": _fam(tiles_square, {_F, _W}, 1.2, specular=0.5, shininess=0.7),
    "tiles_checker": _fam(tiles_checker, {_F}, 1.6, specular=0.5, shininess=0.7),
    "tiles_hex": _fam(tiles_hex, {_F, _W}, 0.8, specular=0.5, shininess=0.6),
    "tiles_subway": _fam(tiles_subway, {_W}, 0.6, specular=0.6, shininess=0.8),
    "tiles_mosaic": _fam(tiles_mosaic, {_F, _W}, 0.5, specular=0.5, shininess=0.7),
    "carpet": _fam(carpet, {_F}, 1.0, specular=0.0, shininess=0.0),
    "carpet_pattern": _fam(carpet_pattern, {_F}, 1.5, specular=0.0, shininess=0.0),
    "terrazzo": _fam(terrazzo, {_F}, 1.0, specular=0.4, shininess=0.5),
    "marble": _fam(marble, {_F, _W, _U}, 1.5, specular=0.6, shininess=0.8, reflectance=0.05),
    "concrete": _fam(concrete, {_F, _W, _X}, 2.0, specular=0.1),
    "stone_slabs": _fam(stone_slabs, {_F, _X}, 2.0, specular=0.2),
    "linoleum": _fam(linoleum, {_F}, 1.0, specular=0.3, shininess=0.5),
    "cork": _fam(cork, {_F, _W}, 0.8, specular=0.05),
    "plaster": _fam(plaster, {_W, _C}, 2.0, specular=0.05),
    "stucco": _fam(stucco, {_W, _X, _C}, 1.0, specular=0.05),
    "brick": _fam(brick, {_W, _X}, 1.0, specular=0.05),
    "wallpaper_stripes": _fam(wallpaper_stripes, {_W}, 1.0, specular=0.1),
    "wallpaper_dots": _fam(wallpaper_dots, {_W}, 0.8, specular=0.1),
    "wallpaper_diamonds": _fam(wallpaper_diamonds, {_W}, 0.8, specular=0.1),
    "wallpaper_chevron": _fam(wallpaper_chevron, {_W}, 1.0, specular=0.1),
    "wallpaper_plaid": _fam(wallpaper_plaid, {_W, _U}, 1.0, specular=0.1),
    "wallpaper_damask": _fam(wallpaper_damask, {_W}, 1.0, specular=0.1),
    "wallpaper_floral": _fam(wallpaper_floral, {_W}, 0.8, specular=0.1),
    "wallpaper_grid": _fam(wallpaper_grid, {_W}, 1.0, specular=0.1),
    "wallpaper_waves": _fam(wallpaper_waves, {_W}, 1.0, specular=0.1),
    "wood_panel": _fam(wood_panel, {_W, _X}, 1.2, specular=0.2, shininess=0.3),
    "stone_wall": _fam(stone_wall, {_W, _X}, 1.5, specular=0.05),
    "fabric_weave": _fam(fabric_weave, {_U}, 0.3, specular=0.0),
    "leather": _fam(leather, {_U}, 0.5, specular=0.3, shininess=0.4),
    "brushed_metal": _fam(brushed_metal, {_U}, 0.5, specular=0.7, shininess=0.8),
    "wood_grain": _fam(wood_grain, {_U}, 0.8, specular=0.3, shininess=0.4),
    "painted": _fam(painted, {_U, _W, _C}, 1.0, specular=0.2, shininess=0.3),
}


def material_name(family: str, variant: int) -> str:
    return f"{family}_{variant:02d}"


def parse_material(name: str) -> tuple[str, int]:
    """Splits ``family_NN`` into (family, variant); ValueError names the bad part."""
    family, _, variant = name.rpartition("_")
    if family not in FAMILIES:
        raise ValueError(f"unknown material {name!r}: family {family!r} is not one of "
                         f"{sorted(FAMILIES)}")
    if not variant.isdigit() or not 0 <= int(variant) < VARIANTS:
        raise ValueError(f"unknown material {name!r}: variant must be 00..{VARIANTS - 1:02d}")
    return family, int(variant)


def names_for(use: str) -> list[str]:
    """All material names whose family may be used for ``use`` (e.g. 'floor')."""
    return [material_name(f, k) for f, fam in FAMILIES.items() if use in fam.uses
            for k in range(VARIANTS)]


def cache_dir() -> Path:
    root = Path(os.environ.get("MEMNAV_CACHE", Path.home() / ".cache" / "memnav"))
    return root / "materials" / CACHE_VERSION


def generate(name: str) -> np.ndarray:
    """Renders a material's texture from scratch: uint8 (TEX_SIZE, TEX_SIZE, 3) RGB."""
    family, variant = parse_material(name)
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    img = FAMILIES[family].generate(rng)
    return (np.clip(img, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


@lru_cache(maxsize=512)
def texture(name: str) -> np.ndarray:
    """A material's texture, from the PNG cache when present (written atomically)."""
    path = cache_dir() / f"{name}.png"
    if path.exists():
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is not None and bgr.shape == (TEX_SIZE, TEX_SIZE, 3):
            img = bgr[..., ::-1].copy()
            img.setflags(write=False)
            return img
    img = generate(name)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp.png")
    cv2.imwrite(str(tmp), img[..., ::-1])
    os.replace(tmp, path)
    img.setflags(write=False)
    return img


def contact_sheet(names: list[str], cell: int = 96, cols: int = 12) -> np.ndarray:
    """A grid of material swatches (RGB), for looking at the bank."""
    rows = (len(names) + cols - 1) // cols
    sheet = np.full((rows * cell, cols * cell, 3), 255, np.uint8)
    for i, name in enumerate(names):
        r, c = divmod(i, cols)
        sheet[r * cell:(r + 1) * cell, c * cell:(c + 1) * cell] = cv2.resize(
            texture(name), (cell, cell), interpolation=cv2.INTER_AREA)
    return sheet
