"""The expert dataset's PNG frame storage (issue 46): lossless, an episode's PNGs packed into
whole rows (more rows than frames only where its bytes need them), the ring and its disk
bound hold whatever the content, and a damaged row is refused naming the file. A killed PNG
collection resuming to the raw one's pixels: tests/test_imitation.py."""

import os
from pathlib import Path

import numpy as np
import pytest

from memnav.lit import png_frames
from memnav.lit.bearing_data import open_dataset
from memnav.lit.expert_data import ExpertDataset

PANO = (4, 16, 16, 3)


def _frames(k: int, length: int, noisy: bool) -> np.ndarray:
    """Episode ``k``'s panoramas: noise (PNG larger than raw) or smooth gradients (small)."""
    rng = np.random.default_rng(k)
    if noisy:
        return rng.integers(0, 256, (length, *PANO), dtype=np.uint8)
    ramp = np.arange(16, dtype=np.uint8)[None, None, :, None, None] * 8
    return np.broadcast_to(ramp + np.uint8(k % 50) + np.arange(length, dtype=np.uint8)
                           [:, None, None, None, None], (length, *PANO)).copy()


def _append(ds: ExpertDataset, k: int, length: int, noisy: bool, round_: int = 0):
    frames = _frames(k, length, noisy)
    return ds.append(frames, np.full(length, k % 4), np.full(length, (k + 1) % 4),
                     np.full((length, 3), k + 0.5), frames[0],
                     scene_id="s", episode_id=f"e{k}", difficulty="hard", goal=[0, 0, 0],
                     round=round_, learner="" if round_ == 0 else "x", stream=0, seq=k,
                     success=True, expert_share=1.0)


def _disk_bytes(path: Path) -> int:
    return sum(f.stat().st_blocks * 512 for f in path.iterdir()
               if f.suffix in (".png", ".idx", ".i1", ".f8", ".u8"))


def test_png_frames_read_back_exactly_and_take_rows_as_their_bytes_need(tmp_path):
    ds = ExpertDataset(tmp_path / "d", PANO, max_frames=400, codec="png")
    smooth, noisy = _append(ds, 1, 6, False), _append(ds, 2, 5, True)
    assert smooth.span == 0 and smooth.end == smooth.stop  # fits one row per frame
    blobs = png_frames.encode(_frames(2, 5, True))
    assert noisy.end - noisy.start == png_frames.rows_for(blobs, blobs[0], ds.block) > 5
    assert noisy.start == smooth.end  # rows follow rows: no overlap, no gap
    for rec, k, nz in ((smooth, 1, False), (noisy, 2, True)):
        want = _frames(k, rec.length, nz)
        np.testing.assert_array_equal(ds.frames[rec.start:rec.stop], want)
        np.testing.assert_array_equal(ds.frames[rec.start + 3], want[3])
        np.testing.assert_array_equal(ds.frames[np.array([rec.start + 4, rec.start])],
                                      want[[4, 0]])
        np.testing.assert_array_equal(ds.goal(rec), want[0])  # its goal (the first frame)
    again = open_dataset(tmp_path / "d")  # read-only, codec from meta.json
    assert again.codec == "png" and len(again) == 2
    np.testing.assert_array_equal(again.frames[noisy.start:noisy.stop], _frames(2, 5, True))
    with pytest.raises(ValueError, match="other settings"):  # the codec is part of the data
        ExpertDataset(tmp_path / "d", PANO, max_frames=400)


def test_png_ring_keeps_its_disk_bound_and_every_live_episode_intact(tmp_path):
    """Round 0 then DAgger rounds of mixed noisy and smooth episodes wrap the ring many
    times: the files' allocated bytes never exceed ``disk_bound``, the live episodes' rows
    never overlap, round 0 is kept, and every live episode decodes to what was written."""
    ds = ExpertDataset(tmp_path / "d", PANO, max_frames=300, max_episodes=60, codec="png")
    raw = ExpertDataset(tmp_path / "raw", PANO, max_frames=300, max_episodes=60)
    assert ds.disk_bound < raw.disk_bound * 0.4  # a quarter of the frames' bytes, + labels
    rng = np.random.default_rng(0)
    slack = 4096 * 6  # each of the six files may round its last block up
    for k in range(120):
        _append(ds, k, int(rng.integers(1, 12)), bool(rng.random() < 0.4),
                round_=0 if k < 4 else 1 + k // 40)
        assert _disk_bytes(ds.path) <= ds.disk_bound + slack
    live = sorted(ds.episodes(), key=lambda r: r.start)
    assert all(a.end <= b.start for a, b in zip(live, live[1:]))
    assert sum(r.round == 0 for r in live) == 4 and len(live) < 120
    rng = np.random.default_rng(0)
    for k in range(120):  # replay the draws to know each episode's content
        length, noisy = int(rng.integers(1, 12)), bool(rng.random() < 0.4)
        rec = next((r for r in live if r.episode_id == f"e{k}"), None)
        if rec is not None:
            assert rec.length == length
            np.testing.assert_array_equal(ds.frames[rec.start:rec.stop],
                                          _frames(k, length, noisy))
            assert (ds.labels[rec.start:rec.stop] == k % 4).all()
            np.testing.assert_array_equal(ds.goal(rec), _frames(k, 1, noisy)[0])


def test_a_damaged_png_row_is_refused_naming_the_file_and_row(tmp_path):
    ds = ExpertDataset(tmp_path / "d", PANO, max_frames=100, codec="png")
    rec = _append(ds, 3, 4, False)
    offset, n = (int(x) for x in ds.frames.table[rec.start + 1])
    with open(tmp_path / "d" / "frames.png", "r+b") as fh:  # a bad sector in the 2nd frame
        fh.seek(offset)
        fh.write(b"\0" * n)
    ds = ExpertDataset(tmp_path / "d", PANO, max_frames=100, codec="png")
    np.testing.assert_array_equal(ds.frames[rec.start], _frames(3, 4, False)[0])
    with pytest.raises(ValueError, match=rf"frames\.png: row {rec.start + 1} "):
        ds.frames[rec.start:rec.stop]


def test_a_truncated_png_file_is_refused_naming_it(tmp_path):
    ds = ExpertDataset(tmp_path / "d", PANO, max_frames=100, codec="png")
    _append(ds, 3, 4, False)
    os.truncate(tmp_path / "d" / "frames.idx", 100)
    with pytest.raises(ValueError, match=r"frames\.idx: 100 bytes, expected 1600 bytes"):
        ExpertDataset(tmp_path / "d", PANO, max_frames=100, codec="png")
