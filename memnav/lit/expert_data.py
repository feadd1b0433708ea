"""Expert and DAgger episodes on disk, memory-mapped: the imitation stage's dataset.

One directory per collection setting (``ExpertDataset.open(root, settings)`` names it by a
hash of the settings, so a later run with the same scenes and settings reuses it):

- ``meta.json``: format version, the settings, capacities and shapes;
- ``frames.u8`` ``(max_frames, V, H, W, 3)``: every visited panorama, uint8; or, with
  ``codec="png"``, ``frames.png`` and ``frames.idx``: each panorama as lossless PNG, an
  episode's packed into whole rows of a quarter panorama's bytes (``memnav.lit.png_frames``;
  a frame takes ~1.8 rows on average, an episode at least one per frame);
- ``labels.i1`` / ``taken.i1`` ``(max_frames,)``: the oracle's action at that state, and the
  action actually taken there (the next step's previous action: the agent's input);
- ``poses.f8`` ``(max_frames, 3)``: the agent's pose (x, y, yaw) at each frame, exact;
- ``goals.u8`` ``(max_episodes, V, H, W, 3)``: each episode's goal panorama, once;
- ``index.jsonl``: one line per committed episode (its frames' offset and length, goal
  slot, scene, round, the worker stream and its position in it, outcome), and a drop line
  before each append that overwrites live episodes (see Writes);
- ``.writer.lock``: flocked by the one writer, holding its pid.

What the memories need is recomputed from these: the frames of an episode in order, and the
episodes of one worker stream in order (the long-term memory persists over a scene's
consecutive episodes), both given by the index.

**Writes.** An episode's frames and goal are written and flushed first, then its index line
is appended and fsynced: the line is the commit. An episode that will write over live
episodes' rows or goal slot (DAgger episodes as the ring turns; round-0 ones where round 0
alone fills it) first appends and fsyncs a
drop line, ``{"drop": [n, ...]}``, so a run killed between the overwrite and the commit
leaves them dropped, not live over partly new bytes (memnav before 2026-12-24 reads a
drop line as a corrupt index line). A killed run loses at most the episodes
in flight (and those it was about to overwrite); on reopening, frames past the last
committed episode are free space again, and a torn last line is ignored (a writer cuts it
off, so its next line does not join it).

**One writer.** ``mode="r+"`` (the default) reads and appends and takes an exclusive
``flock`` on ``.writer.lock``: a writer in another process is refused at once, naming the
holder's pid (``wait`` seconds: it waits that long first). Writers in one process share the
lock and each catches up on the others' commits before appending. The kernel drops the lock
when the holder closes (``close``, garbage collection) or dies; a forked child does not keep
it. ``mode="r"`` maps the files read-only, takes no lock (a read-only copy or directory
opens) and refuses ``append``; ``refresh`` reads the commits a writer made since (a reader's
view is of its last read: the ring may since have reused its oldest DAgger episodes' frames).

**Checks.** Opening checks what is cheap to check: once the index has a committed episode,
every data file must exist at exactly its size, and every index line's ``n`` (increasing),
``start``, ``length`` and ``goal_slot`` must lie in range. A damaged dataset is refused
(a one-line ``ValueError`` naming the file and what is wrong); ``repair=True`` (a writer)
drops the damaged episodes instead: out-of-range lines, and those whose frames or goal lay
past a truncated or missing file's end (content is not checked). It rewrites the index
atomically with the live episodes, re-extends the files, warns how many it dropped and
keeps that count in ``repaired``. A fresh dataset (no index line) creates its files sparse.

**Bound.** At most ``max_frames`` rows (a row is a frame, ``V * H * W * 3`` bytes, e.g.
48 KiB at 4 x 64^2; with PNG frames a quarter of that) and ``max_episodes`` goals: the files
never exceed ``disk_bound`` bytes. The frames are a ring over whole episodes
in which **round 0 is kept**: the expert's own episodes are the same for every run with these
settings, while a DAgger round belongs to the one run whose learner collected it, so later
runs' rounds must not eat the demonstrations they all share. An episode is written at the
cursor, or, where it does not fit before the end, in the first gap between round-0 episodes
(from the cursor, then from frame 0) that holds it; the DAgger episodes it overwrites, or
whose goal slot it takes (the lowest free slot, else the oldest DAgger episode's), are
dropped — first written, first dropped. Only where round 0 alone fills the ring do round-0
episodes go too, oldest first, as in a plain ring.
"""

from __future__ import annotations

import bisect
import dataclasses
import hashlib
import json
import os
import threading
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from memnav.atomic import write_json_atomic
from memnav.file_lock import LockHeld, lock_file
from memnav.envs.assets.fingerprint import scene_fingerprint
from memnav.lit import png_frames

FORMAT_VERSION = 1
LOCK_NAME = ".writer.lock"
CODECS = ("raw", "png")


@dataclass(frozen=True)
class Drop:
    """A drop line of ``index.jsonl``: these committed episodes are gone (written before
    an append overwrites their rows or goal slot)."""

    ns: tuple[int, ...]


@dataclass
class EpisodeRecord:
    """One committed episode (a line of ``index.jsonl``)."""

    n: int
    """Commit number (0, 1, ...; also picks the goal slot)."""
    start: int
    """Offset of its first frame."""
    length: int
    """Frames (states visited, one label each)."""
    goal_slot: int
    scene_id: str
    episode_id: str
    difficulty: str
    goal: list[float]
    """The goal pose (x, y, yaw)."""
    round: int
    """DAgger round (0: the expert acted throughout)."""
    learner: str
    """Which learner acted with the expert (a hash of its weights; '' in round 0)."""
    stream: int
    """The worker whose episode stream it came from."""
    seq: int
    """Its position in that worker's stream for this round."""
    success: bool
    expert_share: float
    """Fraction of its steps where the expert's action was taken."""
    span: int = 0
    """Rows it occupies where that is more than ``length`` (PNG frames whose bytes need more
    rows than one per frame; 0: ``length``)."""

    @property
    def stop(self) -> int:
        """One past its last frame's row."""
        return self.start + self.length

    @property
    def end(self) -> int:
        """One past the last row it occupies (the ring's unit)."""
        return self.start + max(self.length, self.span)


def settings_key(settings: dict[str, Any]) -> str:
    """A short stable hash of JSON-able ``settings``."""
    blob = json.dumps(settings, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


OLD_GOALS_PER_START = 10
"""Episodes per start of the datasets collected before ``goals_per_start`` existed."""
OLD_EXPERT_STOP_FRACTION = 0.8
"""Where the expert stopped before ``expert_stop_fraction`` existed (left out of the key)."""


def _motion_key(motion) -> dict[str, Any]:
    """The motion settings of a collection; sliding on (the default) is left out, so the
    datasets collected before ``allow_sliding`` existed keep their key."""
    out = asdict(motion)
    if out.get("allow_sliding", True):
        out.pop("allow_sliding", None)
    return out


def collection_settings(cfg, workers: int, seed: int, rank: int = 0,
                        world_size: int = 1) -> dict[str, Any]:
    """What decides a collection's episodes (``settings_key`` names its directory): the env
    config ``cfg`` (an ``ImageNavConfig``: scenes, bins, step limit, camera, motion, grid),
    the collection's ``workers`` and ``seed``, the DDP ``rank`` and ``world_size`` (each rank
    collects its own share), and scene files' content (an edited or re-read scan is
    collected again). The imitation stage and the goal-bearing stage call it with the same
    values, so one collection serves both."""
    out = {"scenes": list(cfg.scenes), "episodes_per_scene": cfg.episodes_per_scene,
           "difficulties": list(cfg.difficulties), "max_steps": cfg.max_steps,
           "camera": asdict(cfg.camera), "success_distance": cfg.success_distance,
           "workers": workers, "seed": seed,
           "motion": _motion_key(cfg.motion), "grid": asdict(cfg.grid),
           "rank": rank, "world_size": world_size}
    if cfg.expert_stop_fraction != OLD_EXPERT_STOP_FRACTION:  # the labels' STOP moves
        out["expert_stop_fraction"] = cfg.expert_stop_fraction  # (older datasets keep their key)
    if cfg.goals_per_start != OLD_GOALS_PER_START:  # datasets from before the option
        out["goals_per_start"] = cfg.goals_per_start  # used 10 and keep their key
    files = {s: f for s in cfg.scenes if (f := scene_fingerprint(s))}
    if files:  # procedural houses: their ids say everything (and keep their old key)
        out["scene_fingerprints"] = files
    return out


def read_meta(path: str | Path) -> dict[str, Any] | None:
    """A dataset directory's ``meta.json`` (None where there is none); garbage in it is a
    one-line ``ValueError`` naming the file."""
    f = Path(path) / "meta.json"
    try:
        data = f.read_bytes()
    except FileNotFoundError:
        return None
    try:
        meta = json.loads(data)
    except ValueError as e:  # JSONDecodeError, or bytes that are not UTF-8
        raise ValueError(f"{f}: not valid JSON ({e}); the dataset's metadata is damaged") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{f}: a JSON {type(meta).__name__}, not an object; the dataset's "
                         "metadata is damaged")
    return meta


class DatasetLocked(RuntimeError):
    """Another process holds the dataset's writer lock."""


class _WriterLock:
    """The ``flock`` on a dataset's ``.writer.lock``: one per directory per process, shared
    by that process's writers (counted) and released with the last of them."""

    held: dict[str, "_WriterLock"] = {}
    guard = threading.Lock()

    def __init__(self, key: str, fd: int):
        self.key, self.fd, self.users = key, fd, 0
        self.mutex = threading.RLock()
        """Serialises this process's appends (each catches up on the index first)."""

    @classmethod
    def acquire(cls, path: Path, wait: float) -> "_WriterLock":
        key = os.path.realpath(path)
        with cls.guard:
            lock = cls.held.get(key)
            if lock is None:
                lock = cls.held[key] = cls(key, _flock(path, wait))
            lock.users += 1
            return lock

    def release(self) -> None:
        with _WriterLock.guard:
            self.users -= 1
            if self.users > 0 or self.fd < 0:
                return
            if _WriterLock.held.get(self.key) is self:
                del _WriterLock.held[self.key]
            fd, self.fd = self.fd, -1
            os.close(fd)  # drops the flock


def _flock(path: Path, wait: float) -> int:
    """An fd of ``path``'s lock file holding its exclusive flock, after up to ``wait`` s."""
    f = path / LOCK_NAME
    try:
        return lock_file(f, wait)
    except LockHeld as e:
        waited = f" (waited {wait:g} s)" if wait > 0 else ""
        raise DatasetLocked(f"{path}: another process (pid {e.holder}, {LOCK_NAME}) "
                            f"writes this dataset{waited}; open it with mode='r' to "
                            "read, or pass wait=SECONDS to wait for it") from None
    except OSError as e:
        raise ValueError(f"{f}: cannot open the writer lock ({e.strerror}); open the dataset "
                         "with mode='r' to read it") from None


def _forget_locks_in_child() -> None:
    # a forked child (env workers) shares the parent's flock through the fd it inherited:
    # closing it here lets the lock go with the parent (LOCK_UN would release the parent's)
    _WriterLock.guard = threading.Lock()
    for lock in _WriterLock.held.values():
        os.close(lock.fd)
        lock.fd = -1
    _WriterLock.held.clear()


os.register_at_fork(after_in_child=_forget_locks_in_child)


class ExpertDataset:
    """Memory-mapped episodes (see the module docstring). One writing process at a time;
    readers see what was committed when they opened or last ``refresh``-ed.

    Args:
        path: the dataset's directory (created if missing, by a writer).
        pano: one panorama's shape ``(V, H, W, 3)``.
        max_frames: frame capacity.
        max_episodes: goal capacity (None: ``max_frames // 8``).
        settings: what the data were collected with (written to ``meta.json``; reopening
            with other settings is an error naming the directory).
        mode: ``"r+"`` reads and appends (takes the writer lock); ``"r"`` only reads.
        repair: drop the damaged episodes instead of refusing the dataset (a writer only).
        wait: seconds to wait for another process's writer lock (0: refuse at once).
        codec: ``"raw"`` (uint8 frames, one row each) or ``"png"`` (lossless PNG frames
            packed in rows of a quarter panorama, ``memnav.lit.png_frames``: ``max_frames``
            is then a number of rows, and a frame takes ~1.8 of them on average).
    """

    def __init__(self, path: str | Path, pano: tuple[int, ...], max_frames: int,
                 max_episodes: int | None = None, settings: dict[str, Any] | None = None,
                 *, mode: Literal["r", "r+"] = "r+", repair: bool = False,
                 wait: float = 0.0, codec: Literal["raw", "png"] = "raw"):
        if max_frames < 1:
            raise ValueError(f"max_frames: must be >= 1, got {max_frames}")
        if mode not in ("r", "r+"):
            raise ValueError(f"mode: 'r' (read) or 'r+' (read and append), got {mode!r}")
        if codec not in CODECS:
            raise ValueError(f"codec: one of {CODECS}, got {codec!r}")
        if repair and mode == "r":
            raise ValueError(f"{path}: repair=True rewrites the dataset and needs mode='r+'")
        self.path = Path(path)
        self.pano = tuple(int(x) for x in pano)
        self.max_frames = int(max_frames)
        self.max_episodes = int(max_episodes or max(1, max_frames // 8))
        self.settings = settings or {}
        self.mode = mode
        self.codec = codec
        self.block = png_frames.block_bytes(self.pano) if codec == "png" else 0
        """Bytes of a frame row of ``frames.png`` (0: raw frames)."""
        self.repaired = 0
        """Damaged episodes this opening dropped (``repair=True``)."""
        self._index = self.path / "index.jsonl"
        self._lock: _WriterLock | None = None
        if mode == "r+":
            self.path.mkdir(parents=True, exist_ok=True)
            self._lock = _WriterLock.acquire(self.path, wait)
        try:
            self._open(repair)
        except BaseException:
            self.close()
            raise

    @classmethod
    def open(cls, root: str | Path, settings: dict[str, Any], pano: tuple[int, ...],
             max_frames: int, max_episodes: int | None = None, *,
             mode: Literal["r", "r+"] = "r+", repair: bool = False,
             wait: float = 0.0, codec: Literal["raw", "png"] = "raw") -> "ExpertDataset":
        """The dataset of ``settings`` under ``root`` (``root/<hash of settings>``)."""
        return cls(Path(root) / settings_key(settings), pano, max_frames, max_episodes,
                   settings, mode=mode, repair=repair, wait=wait, codec=codec)

    def close(self) -> None:
        """Releases the writer lock (the maps stay readable); appending is refused after."""
        lock, self._lock = getattr(self, "_lock", None), None
        if lock is not None:
            lock.release()

    def __enter__(self) -> "ExpertDataset":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # interpreter shutdown
            pass

    # ------------------------------------------------------------------ storage

    def _layout(self) -> dict[str, tuple[Any, tuple[int, ...], str]]:
        """Each data file's dtype, shape and the capacity that sizes it."""
        if self.codec == "png":
            pixels = {"frames.png": (np.uint8, (self.max_frames, self.block), "max_frames"),
                      "frames.idx": (np.int64, (self.max_frames, 2), "max_frames"),
                      "goals.idx": (np.int64, (self.max_episodes, 2), "max_episodes")}
        else:
            pixels = {"frames.u8": (np.uint8, (self.max_frames, *self.pano), "max_frames"),
                      "goals.u8": (np.uint8, (self.max_episodes, *self.pano), "max_episodes")}
        return {**pixels,
                "labels.i1": (np.int8, (self.max_frames,), "max_frames"),
                "taken.i1": (np.int8, (self.max_frames,), "max_frames"),
                "poses.f8": (np.float64, (self.max_frames, 3), "max_frames")}

    @property
    def disk_bound(self) -> int:
        """Bytes its data files can ever take (their full sizes; a fresh dataset's files are
        sparse and grow towards it)."""
        return sum(int(np.prod(shape)) * np.dtype(dtype).itemsize
                   for dtype, shape, _ in self._layout().values())

    def _open(self, repair: bool) -> None:
        meta = {"version": FORMAT_VERSION, "pano": list(self.pano),
                "max_frames": self.max_frames, "max_episodes": self.max_episodes,
                "settings": json.loads(json.dumps(self.settings, default=str))}
        if self.codec != "raw":  # raw datasets' meta.json from before codecs stays valid
            meta["codec"] = self.codec
        old = read_meta(self.path)
        if old is None:
            if self.mode == "r":
                raise ValueError(f"{self.path}: not an expert dataset (no meta.json)")
            write_json_atomic(self.path / "meta.json", meta)
        elif old != meta:
            diff = sorted(k for k in set(old) | set(meta) if old.get(k) != meta.get(k))
            raise ValueError(f"{self.path}: an expert dataset written with other settings "
                             f"(differs in {diff}); use another directory or delete it")
        self._reset_view()
        recs = self._read_index(cut_torn=self.mode == "r+")
        rows, missized = self._file_rows(self._nrec, repair)
        problems = {line: p for line, rec in recs
                    if isinstance(rec, EpisodeRecord) and (p := self._problem(rec, rows))}
        if problems and not repair:
            line, problem = next(iter(problems.items()))
            raise ValueError(f"{self._index}: line {line}: {problem}; "
                             f"{self._damaged(self._nrec)}")
        for line, rec in recs:
            self._admit(self._stand_in(line, rec) if line in problems else rec)
        dropped = [n for n in self.live if n < 0]  # the damaged still live
        for n in dropped:
            self._drop(n)
        if problems or missized:
            self._repair(len(dropped), len(problems), missized)
        if self.codec == "png":
            data, name = self._map("frames.png"), str(self.path / "frames.png")
            self.frames = png_frames.PngFrames(data, self._map("frames.idx"), self.pano, name)
            self.goals = png_frames.PngFrames(data, self._map("goals.idx"), self.pano, name)
        else:
            self.frames, self.goals = self._map("frames.u8"), self._map("goals.u8")
        self.labels = self._map("labels.i1")
        self.taken = self._map("taken.i1")
        self.poses = self._map("poses.f8")

    def _file_rows(self, committed: int, repair: bool) -> tuple[dict[str, int], list[str]]:
        """Whole rows each data file holds, and the files of a wrong size (``repair``
        re-sizes them); such a file with committed episodes is refused unless ``repair``.
        A writer (re)creates them where no episode is committed."""
        rows, missized = {}, []
        for name, (dtype, shape, cap) in self._layout().items():
            f = self.path / name
            size = int(np.prod(shape)) * np.dtype(dtype).itemsize
            have = f.stat().st_size if f.exists() else None
            if have == size:
                rows[name] = shape[0]
                continue
            if not committed and self.mode == "r+":  # fresh (or killed while creating)
                with open(f, "ab") as fh:  # sparse: disk is used as frames are written
                    fh.truncate(size)
                rows[name] = shape[0]
                continue
            pano = f", pano={self.pano}" if name.endswith(".u8") else ""
            what = (f"{f}: {'missing' if have is None else f'{have} bytes'}, expected {size} "
                    f"bytes for {cap}={shape[0]}{pano}")
            if not committed:
                raise ValueError(f"{what}; the dataset has no committed episodes yet (a "
                                 "writer creates its files)")
            if not repair:
                raise ValueError(f"{what}; {self._damaged(committed)}")
            rows[name] = min(shape[0], (have or 0) // (size // shape[0]))
            missized.append(name)
        return rows, missized

    @staticmethod
    def _damaged(committed: int) -> str:
        return (f"the dataset is damaged ({committed} committed episodes); reopen with "
                "repair=True to drop the damaged episodes, or delete the directory")

    def _problem(self, rec: EpisodeRecord, rows: dict[str, int] | None = None) -> str | None:
        """What is wrong with an index line (None: nothing): its numbers out of range, or,
        given the files' ``rows``, its frames or goal past a truncated file's end. Needs
        ``self._last_n`` (the previous lines' highest ``n``), which it advances."""
        last, self._last_n = self._last_n, max(self._last_n, _int_or(rec.n, self._last_n))
        for k in ("n", "start", "length", "goal_slot", "span"):
            if type(getattr(rec, k)) is not int:
                return f"{k}={getattr(rec, k)!r} is not an integer"
        if rec.n <= last:  # two writers committed the same number
            return f"n={rec.n} does not follow the previous lines' n={last}"
        if not 0 <= rec.start < self.max_frames:
            return f"start={rec.start} outside [0, {self.max_frames})"
        if rec.length < 1:
            return f"length={rec.length} < 1"
        if rec.end > self.max_frames:
            return f"start+length={rec.end} > max_frames={self.max_frames}"
        if not 0 <= rec.goal_slot < self.max_episodes:
            return f"goal_slot={rec.goal_slot} outside [0, {self.max_episodes})"
        for name, (_, _, cap) in self._layout().items() if rows else ():
            if cap == "max_frames" and rec.end > rows[name]:
                return f"frames {rec.start}..{rec.end} past the end of {name} ({rows[name]})"
            if cap == "max_episodes" and rec.goal_slot >= rows[name]:
                return f"goal_slot={rec.goal_slot} past the end of {name} ({rows[name]})"
        return None

    def _stand_in(self, line: int, rec: EpisodeRecord) -> EpisodeRecord:
        """A damaged line as the replay admits it: it wrote its frames and goal when it
        was committed, so it still displaces the episodes it overlaps (dropped after)."""
        start = min(max(_int_or(rec.start, 0), 0), self.max_frames)
        rows = max(_int_or(rec.length, 0), _int_or(rec.span, 0))
        stop = min(max(_int_or(rec.start, 0) + rows, start), self.max_frames)
        slot = _int_or(rec.goal_slot, -1)
        return dataclasses.replace(rec, n=-line, start=start, length=stop - start, span=0,
                                   goal_slot=slot if 0 <= slot < self.max_episodes else -1)

    def _repair(self, dropped: int, damaged: int, missized: list[str]) -> None:
        """Rewrites the index with the live episodes (before re-extending the files: a crash
        between leaves a dataset that is still refused), then sizes the files."""
        kept = list(self.live.values())
        if damaged:
            data = "".join(json.dumps(r.__dict__) + "\n" for r in kept).encode()
            tmp = self._index.with_name(f".{self._index.name}.{os.getpid()}.tmp")
            with open(tmp, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, self._index)
            dir_fd = os.open(self.path, os.O_RDONLY)
            try:
                os.fsync(dir_fd)
            finally:
                os.close(dir_fd)
        for name in missized:
            dtype, shape, _ = self._layout()[name]
            with open(self.path / name, "ab") as fh:  # lost bytes come back as zeros
                fh.truncate(int(np.prod(shape)) * np.dtype(dtype).itemsize)
        self._reset_view()  # as a reopening reads the new index
        self._read_new()
        self.repaired = dropped
        warnings.warn(f"{self.path}: repaired: dropped {dropped} damaged episodes "
                      f"({damaged} damaged index lines), kept {len(kept)}; re-sized "
                      f"{missized or 'no files'}", stacklevel=4)

    def _map(self, name: str) -> np.memmap:
        dtype, shape, _ = self._layout()[name]
        try:
            return np.memmap(self.path / name, dtype=dtype, mode=self.mode, shape=shape)
        except PermissionError as e:
            raise ValueError(f"{self.path / name}: cannot open for writing ({e.strerror}); "
                             "open the dataset with mode='r' to read it") from None

    # ------------------------------------------------------------------ the index

    def _reset_view(self) -> None:
        self.live: dict[int, EpisodeRecord] = {}
        """Live episodes by commit number (commit order)."""
        self._starts: list[tuple[int, int]] = []  # (start, n) of the live, sorted: no overlaps
        self._slots: dict[int, int] = {}  # goal slot -> n
        self._next_n = 0
        self._cursor = 0
        self._pos = 0  # index bytes read
        self._line = 1  # the line number at _pos
        self._ino: int | None = None  # the index file read (a rewrite is a new one)
        self._last_n = -1  # the highest n read
        self._nrec = 0  # index records read

    def _read_index(self, cut_torn: bool = False) -> list[tuple[int, EpisodeRecord | Drop]]:
        """The index's records and drop lines past ``self._pos`` with their line numbers
        (``_pos`` and ``_line`` advance past them). A torn last line is left unread, or, with
        ``cut_torn`` (the writer), cut off."""
        try:
            fh = open(self._index, "rb")
        except FileNotFoundError:
            return []
        with fh:
            self._ino = os.fstat(fh.fileno()).st_ino
            fh.seek(self._pos)
            data = fh.read()
        out: list[tuple[int, EpisodeRecord]] = []
        segments = data.split(b"\n")
        used = 0
        for k, seg in enumerate(segments):
            last = k == len(segments) - 1
            if seg.strip():
                try:
                    out.append((self._line + k, _parse_line(json.loads(seg))))
                except (ValueError, TypeError) as e:
                    if not last:
                        raise ValueError(f"{self._index}: line {self._line + k} is corrupt "
                                         f"({e})") from None
                    if cut_torn:  # killed mid-append; the next commit must not join it
                        with open(self._index, "r+b") as w:
                            w.truncate(self._pos + used)
                    break
            used += len(seg) + (not last)
        self._line += data[:used].count(b"\n")
        self._pos += used
        if cut_torn and used == len(data) and data and not data.endswith(b"\n"):
            with open(self._index, "ab") as w:  # a whole last line, unended
                w.write(b"\n")
            self._line, self._pos = self._line + 1, self._pos + 1
        self._nrec += sum(isinstance(r, EpisodeRecord) for _, r in out)
        return out

    def _read_new(self) -> list[EpisodeRecord]:
        """Reads and admits the records (and drop lines) past ``_pos``, refusing a damaged
        record; returns the records."""
        recs = self._read_index()
        for line, rec in recs:
            if isinstance(rec, EpisodeRecord) and (problem := self._problem(rec)) is not None:
                raise ValueError(f"{self._index}: line {line}: {problem}; "
                                 f"{self._damaged(self._nrec)}")
            self._admit(rec)
        return [r for _, r in recs if isinstance(r, EpisodeRecord)]

    def refresh(self) -> int:
        """Reads the episodes committed since this object last read the index (by a writer
        in another process, or another writer object in this one); returns how many (drop
        lines read with them may leave fewer live).
        A rewritten index (a repair) is read again whole."""
        try:
            st = os.stat(self._index)
        except FileNotFoundError:
            return 0
        if self._ino is not None and (st.st_ino != self._ino or st.st_size < self._pos):
            self._reset_view()
        elif st.st_size == self._pos:
            return 0
        return len(self._read_new())

    def _displaced(self, start: int, end: int, goal_slot: int) -> set[int]:
        """The live episodes whose rows overlap ``start..end`` or that hold ``goal_slot``."""
        drop = set()
        if end > start:
            k = bisect.bisect_left(self._starts, (start, -2 ** 62))
            if k and self.live[self._starts[k - 1][1]].end > start:
                k -= 1  # the one before starts earlier but reaches into the range
            while k < len(self._starts) and self._starts[k][0] < end:
                drop.add(self._starts[k][1])
                k += 1
        if goal_slot in self._slots:
            drop.add(self._slots[goal_slot])
        return drop

    def _admit(self, rec: EpisodeRecord | Drop) -> None:
        """Makes ``rec`` live, dropping the episodes whose frames or goal slot it reuses
        (a stand-in, ``n < 0``, may have no frames or no slot and moves no cursor); a drop
        line drops its episodes (those still live)."""
        if isinstance(rec, Drop):
            for n in rec.ns:
                if n in self.live:
                    self._drop(n)
            return
        for n in self._displaced(rec.start, rec.end, rec.goal_slot):
            self._drop(n)
        self.live[rec.n] = rec
        if rec.length > 0:
            bisect.insort(self._starts, (rec.start, rec.n))
        if rec.goal_slot >= 0:
            self._slots[rec.goal_slot] = rec.n
        if rec.n >= 0:
            self._next_n = rec.n + 1
            self._cursor = rec.end

    def _drop(self, n: int) -> None:
        old = self.live.pop(n)
        if self._slots.get(old.goal_slot) == n:
            del self._slots[old.goal_slot]
        if (old.start, n) in self._starts:
            self._starts.remove((old.start, n))

    def _place(self, n_frames: int) -> int:
        """Where the next episode of ``n_frames`` rows goes (see the module's "Bound"): the
        first pass returns the cursor itself wherever that fits beside round 0."""
        kept = [(r.start, r.end) for _, n in self._starts
                if (r := self.live[n]).round == 0]
        for pos in (self._cursor, 0):
            for start, stop in kept:
                if stop <= pos:
                    continue
                if start - pos >= n_frames:
                    return pos
                pos = max(pos, stop)
            if pos + n_frames <= self.max_frames:
                return pos
        return self._cursor if self._cursor + n_frames <= self.max_frames else 0

    def _goal_slot(self) -> int:
        """The lowest free goal slot, else the oldest DAgger episode's, else the oldest's."""
        if len(self._slots) < self.max_episodes:
            return next(s for s in range(self.max_episodes) if s not in self._slots)
        oldest = next((r for r in self.live.values() if r.round != 0),
                      next(iter(self.live.values())))
        return oldest.goal_slot

    def append(self, frames: np.ndarray, labels: np.ndarray, taken: np.ndarray,
               poses: np.ndarray, goal_pano: np.ndarray, **meta: Any) -> EpisodeRecord:
        """Commits one episode: ``frames`` ``(L, V, H, W, 3)`` uint8, ``labels`` and
        ``taken`` ``(L,)`` actions, ``poses`` ``(L, 3)``, ``goal_pano`` ``(V, H, W, 3)``; ``meta``
        the remaining ``EpisodeRecord`` fields (scene_id, episode_id, difficulty, goal
        pose, round, learner, stream, seq, success, expert_share)."""
        if self._lock is None or self._lock.fd < 0:  # read-only, closed, or a forked child
            state = ("opened read-only (mode='r')" if self.mode == "r" else
                     "closed" if self._lock is None else "a forked child's copy")
            raise ValueError(f"{self.path}: {state}; open it with mode='r+' to append")
        n_frames = len(frames)
        if frames.shape[1:] != self.pano or goal_pano.shape != self.pano:
            raise ValueError(f"{self.path}: panoramas of shape {frames.shape[1:]} / "
                             f"{goal_pano.shape}, this dataset stores {self.pano}")
        if not len(labels) == len(taken) == len(poses) == n_frames or np.shape(poses)[1:] != (3,):
            raise ValueError(f"{self.path}: an episode of {n_frames} frames with labels "
                             f"{len(labels)}, taken {len(taken)}, poses {np.shape(poses)}; expected "
                             f"{n_frames}, {n_frames}, ({n_frames}, 3)")
        blobs = png_frames.encode(frames) if self.codec == "png" else None
        goal_blob = png_frames.encode(goal_pano[None])[0] if blobs else b""
        rows = png_frames.rows_for(blobs, goal_blob, self.block) if blobs else n_frames
        if not 0 < rows <= self.max_frames:
            raise ValueError(f"{self.path}: an episode of {n_frames} frames ({rows} rows) does "
                             f"not fit max_frames={self.max_frames}")
        with self._lock.mutex:
            self.refresh()  # another writer object of this process may have committed
            start = self._place(rows)
            rec = EpisodeRecord(n=self._next_n, start=start, length=n_frames,
                                span=rows if rows > n_frames else 0,
                                goal_slot=self._goal_slot(),
                                **{k: meta[k] for k in ("scene_id", "episode_id",
                                                        "difficulty", "round", "learner",
                                                        "stream", "seq")},
                                goal=[float(x) for x in meta["goal"]],
                                success=bool(meta["success"]),
                                expert_share=float(meta["expert_share"]))
            displaced = sorted(self._displaced(start, start + rows, rec.goal_slot))
            if displaced:  # logged gone before their bytes are: a crash cannot revive them
                self._write_line({"drop": displaced})
                self._admit(Drop(tuple(displaced)))
            sl = slice(start, start + n_frames)
            if blobs is None:
                self.frames[sl] = frames
                self.goals[rec.goal_slot] = goal_pano
            else:  # the goal's PNG goes in the episode's rows, and with them
                png_frames.write_episode(self.frames, self.goals, start, rec.goal_slot,
                                         blobs, goal_blob)
            self.labels[sl] = labels
            self.taken[sl] = taken
            self.poses[sl] = poses
            for m in (self.frames, self.goals, self.labels, self.taken, self.poses):
                m.flush()
            self._write_line(rec.__dict__)  # the commit
            self._nrec += 1
            self._last_n = rec.n
            self._admit(rec)
        return rec

    def _write_line(self, obj: dict) -> None:
        """Appends one index line and fsyncs it."""
        with open(self._index, "ab") as fh:
            fh.write((json.dumps(obj) + "\n").encode())
            fh.flush()
            os.fsync(fh.fileno())
            self._ino, self._pos = os.fstat(fh.fileno()).st_ino, fh.tell()
        self._line += 1

    # ------------------------------------------------------------------ reading

    def __len__(self) -> int:
        return len(self.live)

    @property
    def num_frames(self) -> int:
        return sum(r.length for r in self.live.values())

    def episodes(self, rounds: dict[int, str] | None = None,
                 counts: dict[int, int] | None = None,
                 workers: int = 1) -> list[EpisodeRecord]:
        """Live episodes in commit order; with ``rounds`` ({round: learner}), only those of
        these rounds collected by these learners (another run's DAgger rounds are not
        this run's data); with ``counts`` ({round: episodes}), only the episodes a collection
        of that many over ``workers`` streams commits (each stream's first; a directory may
        hold more, collected by a run that asked for more)."""
        out = list(self.live.values())
        if rounds is not None:
            out = [r for r in out if rounds.get(r.round) == r.learner]
        if counts is not None:
            bad = next((r for r in out if r.round in counts and not 0 <= r.stream < workers),
                       None)
            if bad is not None:
                raise ValueError(f"{self.path}: episode {bad.n} of worker stream {bad.stream}, "
                                 f"but counts are dealt over workers={workers}")
            share = {r: quotas(n, workers) for r, n in counts.items()}
            out = [r for r in out if r.round not in share or r.seq < share[r.round][r.stream]]
        return out

    def committed(self, round_: int, learner: str) -> dict[int, int]:
        """{stream: episodes committed} of one round by one learner (where a resumed
        collection goes on)."""
        out: dict[int, int] = {}
        for r in self.live.values():
            if r.round == round_ and r.learner == learner:
                out[r.stream] = max(out.get(r.stream, 0), r.seq + 1)
        return out

    def lost(self, round_: int, learner: str) -> int:
        """Episodes of one round by one learner that were committed and are gone (the
        bound dropped them; ``committed`` counts past them, so a resumed round does not
        collect them again)."""
        live = [r for r in self.live.values() if r.round == round_ and r.learner == learner]
        return sum(self.committed(round_, learner).values()) - len(live)

    def goal(self, rec: EpisodeRecord) -> np.ndarray:
        return self.goals[rec.goal_slot]


def quotas(episodes: int, workers: int) -> list[int]:
    """Episodes per worker stream: ``episodes`` dealt out as evenly as possible (the first
    ``episodes % workers`` streams take one more)."""
    return [episodes // workers + (w < episodes % workers) for w in range(workers)]


def _parse_line(obj: Any) -> EpisodeRecord | Drop:
    """An index line's JSON: an episode record, or a drop line (``TypeError`` if neither)."""
    if isinstance(obj, dict) and set(obj) == {"drop"}:
        ns = obj["drop"]
        if not isinstance(ns, list) or not all(type(n) is int for n in ns):
            raise TypeError(f"drop: expected a list of integers, got {ns!r}")
        return Drop(tuple(ns))
    if not isinstance(obj, dict):
        raise TypeError(f"expected a JSON object, got {type(obj).__name__}")
    return EpisodeRecord(**obj)


def _int_or(value: Any, default: int) -> int:
    return value if type(value) is int else default
