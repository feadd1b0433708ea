"""Expert and DAgger episodes on disk, memory-mapped: the imitation stage's dataset.

One directory per collection setting (``ExpertDataset.open(root, settings)`` names it by a
hash of the settings, so a later run with the same scenes and settings reuses it):

- ``meta.json``: format version, the settings, capacities and shapes;
- ``frames.u8`` ``(max_frames, V, H, W, 3)``: every visited panorama, uint8;
- ``labels.i1`` / ``taken.i1`` ``(max_frames,)``: the oracle's action at that state, and the
  action actually taken there (the next step's previous action: the agent's input);
- ``poses.f8`` ``(max_frames, 3)``: the agent's pose (x, y, yaw) at each frame, exact;
- ``goals.u8`` ``(max_episodes, V, H, W, 3)``: each episode's goal panorama, once;
- ``index.jsonl``: one line per committed episode (its frames' offset and length, goal
  slot, scene, round, the worker stream and its position in it, outcome).

What the memories need is recomputed from these: the frames of an episode in order, and the
episodes of one worker stream in order (the long-term memory persists over a scene's
consecutive episodes), both given by the index.

**Writes.** An episode's frames and goal are written and flushed first, then its index line
is appended and fsynced: the line is the commit. A killed run loses at most the episodes in
flight; on reopening, frames past the last committed episode are free space again, and a
torn last line is ignored.

**Bound.** At most ``max_frames`` frames (``max_frames * V * H * W * 3`` bytes, e.g. 49 KiB
per frame at 4 x 64^2) and ``max_episodes`` goals. The frames are a ring over whole episodes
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
import hashlib
import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from memnav.atomic import write_json_atomic
from memnav.envs.assets.fingerprint import scene_fingerprint

FORMAT_VERSION = 1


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

    @property
    def stop(self) -> int:
        return self.start + self.length


def settings_key(settings: dict[str, Any]) -> str:
    """A short stable hash of JSON-able ``settings``."""
    blob = json.dumps(settings, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


OLD_GOALS_PER_START = 10
"""Episodes per start of the datasets collected before ``goals_per_start`` existed."""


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
           "motion": asdict(cfg.motion), "grid": asdict(cfg.grid),
           "rank": rank, "world_size": world_size}
    if cfg.goals_per_start != OLD_GOALS_PER_START:  # datasets from before the option
        out["goals_per_start"] = cfg.goals_per_start  # used 10 and keep their key
    files = {s: f for s in cfg.scenes if (f := scene_fingerprint(s))}
    if files:  # procedural houses: their ids say everything (and keep their old key)
        out["scene_fingerprints"] = files
    return out


class ExpertDataset:
    """Memory-mapped episodes (see the module docstring). Single writer; readers in the
    same process see every committed episode.

    Args:
        path: the dataset's directory (created if missing).
        pano: one panorama's shape ``(V, H, W, 3)``.
        max_frames: frame capacity.
        max_episodes: goal capacity (None: ``max_frames // 8``).
        settings: what the data were collected with (written to ``meta.json``; reopening
            with other settings is an error naming the directory).
    """

    def __init__(self, path: str | Path, pano: tuple[int, ...], max_frames: int,
                 max_episodes: int | None = None, settings: dict[str, Any] | None = None):
        if max_frames < 1:
            raise ValueError(f"max_frames: must be >= 1, got {max_frames}")
        self.path = Path(path)
        self.pano = tuple(int(x) for x in pano)
        self.max_frames = int(max_frames)
        self.max_episodes = int(max_episodes or max(1, max_frames // 8))
        self.settings = settings or {}
        self.path.mkdir(parents=True, exist_ok=True)
        meta = {"version": FORMAT_VERSION, "pano": list(self.pano),
                "max_frames": self.max_frames, "max_episodes": self.max_episodes,
                "settings": json.loads(json.dumps(self.settings, default=str))}
        meta_path = self.path / "meta.json"
        if meta_path.exists():
            old = json.loads(meta_path.read_text())
            if old != meta:
                diff = sorted(k for k in set(old) | set(meta) if old.get(k) != meta.get(k))
                raise ValueError(f"{self.path}: an expert dataset written with other settings "
                                 f"(differs in {diff}); use another directory or delete it")
        else:
            write_json_atomic(meta_path, meta)
        self.frames = self._map("frames.u8", np.uint8, (self.max_frames, *self.pano))
        self.labels = self._map("labels.i1", np.int8, (self.max_frames,))
        self.taken = self._map("taken.i1", np.int8, (self.max_frames,))
        self.poses = self._map("poses.f8", np.float64, (self.max_frames, 3))
        self.goals = self._map("goals.u8", np.uint8, (self.max_episodes, *self.pano))
        self.live: dict[int, EpisodeRecord] = {}
        """Live episodes by commit number (commit order)."""
        self._starts: list[tuple[int, int]] = []  # (start, n) of the live, sorted: no overlaps
        self._slots: dict[int, int] = {}  # goal slot -> n
        self._next_n = 0
        self._cursor = 0
        self._index = self.path / "index.jsonl"
        for rec in self._read_index():
            self._admit(rec)

    @classmethod
    def open(cls, root: str | Path, settings: dict[str, Any], pano: tuple[int, ...],
             max_frames: int, max_episodes: int | None = None) -> "ExpertDataset":
        """The dataset of ``settings`` under ``root`` (``root/<hash of settings>``)."""
        return cls(Path(root) / settings_key(settings), pano, max_frames, max_episodes,
                   settings)

    # ------------------------------------------------------------------ storage

    def _map(self, name: str, dtype, shape: tuple[int, ...]) -> np.memmap:
        f = self.path / name
        size = int(np.prod(shape)) * np.dtype(dtype).itemsize
        if not f.exists() or f.stat().st_size != size:
            with open(f, "ab") as fh:  # sparse: disk is used as frames are written
                fh.truncate(size)
        return np.memmap(f, dtype=dtype, mode="r+", shape=shape)

    def _read_index(self) -> Iterable[EpisodeRecord]:
        if not self._index.exists():
            return
        with open(self._index, "rb") as fh:
            data = fh.read()
        lines = data.split(b"\n")
        for k, line in enumerate(lines):
            if not line.strip():
                continue
            try:
                yield EpisodeRecord(**json.loads(line))
            except (json.JSONDecodeError, TypeError) as e:
                if k == len(lines) - 1:  # a torn last line: the run was killed mid-append
                    return
                raise ValueError(f"{self._index}: line {k + 1} is corrupt ({e})") from None

    def _admit(self, rec: EpisodeRecord) -> None:
        """Makes ``rec`` live, dropping the episodes whose frames or goal slot it reuses."""
        k = bisect.bisect_left(self._starts, (rec.start, -1))
        if k and self.live[self._starts[k - 1][1]].stop > rec.start:
            k -= 1  # the one before starts earlier but reaches into rec
        drop = []
        while k < len(self._starts) and self._starts[k][0] < rec.stop:
            drop.append(self._starts.pop(k)[1])
        if rec.goal_slot in self._slots:
            drop.append(self._slots[rec.goal_slot])
        for n in set(drop):
            old = self.live.pop(n)
            self._slots.pop(old.goal_slot, None)
            if (old.start, n) in self._starts:  # dropped for its goal slot only
                self._starts.remove((old.start, n))
        self.live[rec.n] = rec
        bisect.insort(self._starts, (rec.start, rec.n))
        self._slots[rec.goal_slot] = rec.n
        self._next_n = rec.n + 1
        self._cursor = rec.stop

    def _place(self, n_frames: int) -> int:
        """Where the next episode of ``n_frames`` goes (see the module's "Bound"): the
        first pass returns the cursor itself wherever that fits beside round 0."""
        kept = [(r.start, r.stop) for _, n in self._starts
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
        n_frames = len(frames)
        if not 0 < n_frames <= self.max_frames:
            raise ValueError(f"{self.path}: an episode of {n_frames} frames does not fit "
                             f"max_frames={self.max_frames}")
        if frames.shape[1:] != self.pano or goal_pano.shape != self.pano:
            raise ValueError(f"{self.path}: panoramas of shape {frames.shape[1:]} / "
                             f"{goal_pano.shape}, this dataset stores {self.pano}")
        start = self._place(n_frames)
        n = self._next_n
        rec = EpisodeRecord(n=n, start=start, length=n_frames, goal_slot=self._goal_slot(),
                            **{k: meta[k] for k in ("scene_id", "episode_id", "difficulty",
                                                    "round", "learner", "stream", "seq")},
                            goal=[float(x) for x in meta["goal"]],
                            success=bool(meta["success"]),
                            expert_share=float(meta["expert_share"]))
        sl = slice(start, start + n_frames)
        self.frames[sl] = frames
        self.labels[sl] = labels
        self.taken[sl] = taken
        self.poses[sl] = poses
        self.goals[rec.goal_slot] = goal_pano
        for m in (self.frames, self.labels, self.taken, self.poses, self.goals):
            m.flush()
        line = json.dumps(rec.__dict__) + "\n"
        with open(self._index, "a") as fh:  # the commit
            fh.write(line)
            fh.flush()
            os.fsync(fh.fileno())
        self._admit(rec)
        return rec

    # ------------------------------------------------------------------ reading

    def __len__(self) -> int:
        return len(self.live)

    @property
    def num_frames(self) -> int:
        return sum(r.length for r in self.live.values())

    def episodes(self, rounds: dict[int, str] | None = None) -> list[EpisodeRecord]:
        """Live episodes in commit order; with ``rounds`` ({round: learner}), only those of
        these rounds collected by these learners (another run's DAgger rounds are not
        this run's data)."""
        if rounds is None:
            return list(self.live.values())
        return [r for r in self.live.values() if rounds.get(r.round) == r.learner]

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
