"""Panoramas stored as lossless PNG: the compact frame storage of an expert dataset.

Raw uint8 panoramas (4 x 64^2 x 3: 48 KiB) of 10,000 expert episodes over all four
difficulties come to ~20 GB. Each panorama is instead one PNG (its views side by side, so the
codec's row filters see one image; lossless: decoding gives back the exact pixels), measured
at 0.445 of the raw size on average (0.70 for the worst episode) on the CPU houses.

An episode's PNGs (its goal's, then its frames') are packed one after another into whole
**rows** of ``block`` bytes (``block_bytes``: a quarter of a raw panorama), starting at its
first row: an episode of ``L`` frames whose PNGs take ``B`` bytes occupies
``max(L, ceil(B / block))`` rows (each frame keeps its own row in the per-frame arrays:
labels, poses, this table). So a dataset of ``R`` rows never takes more than ``R * block``
bytes of panoramas, whatever the content; the ring of ``memnav.lit.expert_data`` reuses rows
as it reused frames, and an episode's goal goes with its rows.

``frames.png`` ``(R, block)`` uint8 holds the bytes, ``frames.idx`` ``(R, 2)`` int64 each
frame row's (byte offset, byte length) in it, ``goals.idx`` ``(G, 2)`` each goal slot's.
"""

from __future__ import annotations

import cv2
import numpy as np

PNG_LEVEL = 3
"""zlib level: 1.25 ms a 4 x 64^2 panorama and 0.445 of raw (level 9: 15 ms, 0.42)."""


def block_bytes(pano: tuple[int, ...]) -> int:
    """Bytes of one row: a quarter of a raw panorama (at least 1)."""
    return max(1, int(np.prod(pano)) // 4)


def encode(frames: np.ndarray) -> list[bytes]:
    """``(L, V, H, W, 3)`` uint8 panoramas -> one PNG each (views side by side)."""
    out = []
    for f in frames:
        ok, buf = cv2.imencode(".png", np.concatenate(list(f), axis=1),
                               [cv2.IMWRITE_PNG_COMPRESSION, PNG_LEVEL])
        if not ok:
            raise ValueError(f"a panorama of shape {f.shape} could not be encoded as PNG")
        out.append(buf.tobytes())
    return out


def rows_for(blobs: list[bytes], goal: bytes, block: int) -> int:
    """Rows an episode of these frame PNGs and this goal PNG occupies: one per frame, more
    where its bytes need them."""
    return max(len(blobs), -(-(sum(map(len, blobs)) + len(goal)) // block))


class PngFrames:
    """Reads PNG panoramas by table row, as the raw memmap is indexed: an int, a slice or an
    array of rows gives ``(V, H, W, 3)`` or ``(n, V, H, W, 3)`` uint8.

    Args:
        data: the ``(R, block)`` uint8 map of ``frames.png``.
        table: the ``(N, 2)`` int64 map of (byte offset, byte length) per row
            (``frames.idx`` by frame row, ``goals.idx`` by goal slot).
        pano: one panorama's shape ``(V, H, W, 3)``.
        name: the file named in errors.
    """

    def __init__(self, data: np.memmap, table: np.memmap, pano: tuple[int, ...], name: str):
        self.data, self.table, self.pano, self.name = data, table, tuple(pano), name
        self.flat = data.reshape(-1)
        self.shape = (len(table), *self.pano)

    def __len__(self) -> int:
        return len(self.table)

    def flush(self) -> None:
        self.data.flush()
        self.table.flush()

    def _decode(self, row: int) -> np.ndarray:
        offset, n = (int(x) for x in self.table[row])
        img = None
        if n > 0 and 0 <= offset and offset + n <= len(self.flat):
            img = cv2.imdecode(self.flat[offset:offset + n], cv2.IMREAD_UNCHANGED)
        v, h, w, c = self.pano
        if img is None or img.shape != (h, v * w, c):
            raise ValueError(f"{self.name}: row {row} (bytes {offset}..{offset + n}) "
                             "does not decode to a panorama; the dataset is damaged")
        return img.reshape(h, v, w, c).transpose(1, 0, 2, 3)

    def __getitem__(self, key) -> np.ndarray:
        if isinstance(key, (int, np.integer)):
            row = int(key) + (len(self) if key < 0 else 0)
            if not 0 <= row < len(self):
                raise IndexError(f"{self.name}: row {int(key)} outside [0, {len(self)})")
            return self._decode(row)
        rows = range(*key.indices(len(self))) if isinstance(key, slice) else np.asarray(key)
        out = np.empty((len(rows), *self.pano), np.uint8)
        for i, r in enumerate(rows):
            out[i] = self._decode(int(r))
        return out


def write_episode(frames: PngFrames, goals: PngFrames, start: int, slot: int,
                  blobs: list[bytes], goal: bytes) -> None:
    """Packs one episode's goal PNG and frame PNGs from row ``start`` (rows that must be
    free, ``rows_for`` of them), and points goal slot ``slot`` and the frame rows at them."""
    offset = start * frames.data.shape[1]
    for b, table, row in [(goal, goals.table, slot)] + [(b, frames.table, start + i)
                                                       for i, b in enumerate(blobs)]:
        frames.flat[offset:offset + len(b)] = np.frombuffer(b, np.uint8)
        table[row] = (offset, len(b))
        offset += len(b)
