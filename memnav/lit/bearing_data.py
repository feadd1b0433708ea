"""Frames, labels and scores of the goal-bearing network (not in the paper): what it is
trained and judged on, read from an expert dataset (``memnav.lit.expert_data``).

Labels come from the exact poses the dataset stores (``goal_vectors``: cos and sin of the
goal's straight-line bearing relative to the heading, distance / 3 m). Expert frames mostly
face the goal, so "ahead" is a strong constant. Rolling the current views by ``r`` quarter
turns turns the heading by ``-r * 90`` degrees (view ``i`` looks at ``yaw - i * 90``) and
the bearing by ``+r * 90``: every frame is trained and scored at its four rolls, which
removes that prior (the constant's median error becomes 90 degrees). The goal's views are
rolled at random in training: the goal's own heading says nothing of where it lies.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import torch

from memnav.lit.expert_data import ExpertDataset, read_meta
from memnav.lit.imitation import goal_vectors


def open_dataset(path: str | Path) -> ExpertDataset:
    """An expert dataset directory as written (its own meta.json gives the shapes), opened
    read-only: no writer lock, so it opens beside a collection and on a read-only copy."""
    meta = read_meta(path)
    if meta is None:
        raise ValueError(f"{path}: not an expert dataset (no meta.json)")
    return ExpertDataset(path, tuple(meta["pano"]), meta["max_frames"], meta["max_episodes"],
                         meta["settings"], mode="r", codec=meta.get("codec", "raw"))


def frames_of(ds: ExpertDataset, rounds: dict[int, str] | None = None,
              counts: dict[int, int] | None = None, workers: int = 1) -> dict[str, np.ndarray]:
    """The frames of ``rounds`` ({round: learner}; default round 0), of their first
    ``counts`` episodes where given (``ExpertDataset.episodes``): their positions, goal
    slots, labels (cos, sin, dist / 3) and step in their episode."""
    # by worker stream and position: the same order however the collection's workers
    # finished (they commit as they answer) and whether it was resumed
    eps = sorted(ds.episodes(rounds or {0: ""}, counts, workers),
                 key=lambda r: (r.round, r.stream, r.seq))
    if not eps:
        raise ValueError(f"{ds.path}: no committed episodes of rounds {rounds or {0: ''}}")
    pos = np.concatenate([np.arange(r.start, r.stop) for r in eps])
    slot = np.concatenate([np.full(r.length, r.goal_slot) for r in eps])
    step = np.concatenate([np.arange(r.length) for r in eps])
    goals = np.concatenate([np.repeat([r.goal], r.length, 0) for r in eps])
    return {"pos": pos, "slot": slot, "step": step,
            "target": goal_vectors(ds.poses[pos], goals)}


def subset(f: dict, n: int, rng: np.random.Generator) -> dict:
    """Every episode start and random other frames, ``n`` in all (scoring cost)."""
    starts = np.flatnonzero(f["step"] == 0)
    rest = np.setdiff1d(np.arange(len(f["pos"])), starts)
    extra = max(0, min(len(rest), n - len(starts)))
    keep = np.sort(np.concatenate([starts, rng.choice(rest, extra, replace=False)]))
    return {k: v[keep] for k, v in f.items()}


def rolled(target: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Labels after rolling the current views by ``r`` quarter turns (bearing + r * 90)."""
    a = np.arctan2(target[:, 1], target[:, 0]) + r * (math.pi / 2)
    on = (target[:, 0] == 0) & (target[:, 1] == 0)
    return np.stack([np.where(on, 0, np.cos(a)), np.where(on, 0, np.sin(a)), target[:, 2]],
                    -1).astype(np.float32)


def batch(ds: ExpertDataset, f: dict, idx: np.ndarray, r: np.ndarray, rg: np.ndarray):
    """uint8 panoramas of frames ``idx`` rolled by ``r``, their goals' rolled by ``rg``, and
    the labels."""
    rgb = np.stack([np.roll(ds.frames[p], -k, 0) for p, k in zip(f["pos"][idx], r)])
    goal = np.stack([np.roll(ds.goals[s], -k, 0) for s, k in zip(f["slot"][idx], rg)])
    return (torch.from_numpy(rgb), torch.from_numpy(goal),
            torch.from_numpy(rolled(f["target"][idx], r)))


def scoring_order(n: int, batch_size: int = 128):
    """``(idx, r)``: chunks of ``n`` frames, every frame at each of its four rolls (how val
    frames are scored)."""
    for k in range(4):
        for i in range(0, n, batch_size):
            idx = np.arange(i, min(i + batch_size, n))
            yield idx, np.full(len(idx), k)


def angle_error(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Absolute bearing error in degrees."""
    d = torch.atan2(pred[:, 1], pred[:, 0]) - torch.atan2(target[:, 1], target[:, 0])
    return (torch.remainder(d + math.pi, 2 * math.pi) - math.pi).abs() * 180 / math.pi


class BearingScore:
    """Accumulates predictions ``(B, 3)`` against labels, then ``summary()``: the median
    bearing error where the goal is over 0.5 m away, over all frames and at episode starts;
    the share within 45 degrees; at starts with the goal clearly to one side (20-160
    degrees off), the share where the side (left or right) is right; the distance error;
    the constant "ahead"'s median error (90 degrees when every roll is scored)."""

    FAR = 0.5 / 3
    """Goals nearer than 0.5 m (in label units) have no meaningful bearing."""

    def __init__(self):
        self.errs, self.starts, self.sides, self.derr, self.ahead = [], [], [], [], []

    def add(self, pred: torch.Tensor, target: torch.Tensor, step: np.ndarray) -> None:
        pred, target = pred.detach().float().cpu(), target.float().cpu()
        keep = target[:, 2] > self.FAR
        e = angle_error(pred, target)
        self.errs.append(e[keep])
        start = keep & torch.from_numpy(np.asarray(step) == 0)
        self.starts.append(e[start])
        side = start & (target[:, 1].abs() > math.sin(math.radians(20)))
        self.sides.append((pred[side, 1].sign() == target[side, 1].sign()).float())
        ahead = torch.tensor([[1.0, 0.0, 0.0]]).expand_as(target)
        self.ahead.append(angle_error(ahead, target)[keep])
        self.derr.append((pred[:, 2] - target[:, 2]).abs() * 3)

    def summary(self) -> dict[str, float]:
        e, s, sides = torch.cat(self.errs), torch.cat(self.starts), torch.cat(self.sides)
        nan = float("nan")

        def median(x):
            return float(x.median()) if len(x) else nan

        return {"scored": int(len(e)), "bearing_median_deg": median(e),
                "within_45_deg": float((e < 45).float().mean()) if len(e) else nan,
                "start_bearing_median_deg": median(s),
                "start_within_45_deg": float((s < 45).float().mean()) if len(s) else nan,
                "start_left_right_correct": float(sides.mean()) if len(sides) else nan,
                "distance_mae_m": float(torch.cat(self.derr).mean()),
                "ahead_constant_median_deg": median(torch.cat(self.ahead))}
