"""Reachability pairs from random walks, and their LightningDataModule.

From a trajectory of T + 1 observations we draw ``pairs`` positives with ``1 <= |i - j| <= k``
and as many negatives with ``|i - j| > negative_gap``, each in random order. The default gap
is 5k, as in episodic curiosity (Savinov et al. 2019): with 1 m / 30 degree random steps,
observations 50 steps apart are rarely within a metre of each other, so negatives carry
little label noise, while the band between k and 5k, which is ambiguous, is left out. The
fraction of negatives that are nevertheless within 1 m is measured and reported
(``negative_label_noise``).
"""

from __future__ import annotations

import os
from pathlib import Path

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset
from tqdm import tqdm

from memnav.envs.assets.sources import resolve_scenes
from memnav.envs.random_walk import WalkConfig, collect, load
from memnav.envs.render import CameraConfig
from memnav.envs.scene_ids import SceneSplits
from memnav.models.encoder import check_view_size


def sample_pairs(length: int, pairs: int, k: int, negative_gap: int,
                 rng: np.random.Generator) -> np.ndarray:
    """``(2 * pairs, 3)`` int rows ``(i, j, label)``: positives then negatives, random order
    within each pair."""
    if length <= negative_gap + 1:
        raise ValueError(f"trajectory of {length} observations is too short for "
                         f"negative_gap={negative_gap}")
    pos_i = rng.integers(0, length - 1, pairs)
    pos_j = np.minimum(pos_i + rng.integers(1, k + 1, pairs), length - 1)
    a = rng.integers(0, length - negative_gap - 1, pairs)
    b = rng.integers(a + negative_gap + 1, length)
    rows = np.concatenate([np.stack([pos_i, pos_j, np.ones(pairs, int)], 1),
                           np.stack([a, b, np.zeros(pairs, int)], 1)])
    swap = rng.random(len(rows)) < 0.5
    rows[swap, 0], rows[swap, 1] = rows[swap, 1], rows[swap, 0].copy()
    return rows


class PairDataset(Dataset):
    """Pairs ``(x_i, x_j, label)`` over several trajectories (uint8 panoramas)."""

    def __init__(self, trajectories, pairs: int, k: int, negative_gap: int, seed: int):
        self.trajs = trajectories
        rng = np.random.default_rng(seed)
        rows = []
        for t, traj in enumerate(trajectories):
            r = sample_pairs(len(traj.observations), pairs, k, negative_gap, rng)
            rows.append(np.c_[np.full(len(r), t), r])
        self.rows = np.concatenate(rows)
        self.rows = self.rows[rng.permutation(len(self.rows))]  # mixed, even unshuffled

    def __len__(self) -> int:
        return len(self.rows)

    def __getitem__(self, n: int):
        t, i, j, y = self.rows[n]
        obs = self.trajs[t].observations
        return (torch.from_numpy(np.array(obs[i])),  # copies out of the read-only memmap
                torch.from_numpy(np.array(obs[j])), torch.tensor(float(y)))

    def label_noise(self, radius: float = 1.0) -> float:
        """Fraction of negatives whose poses are within ``radius`` metres (straight line)."""
        neg = self.rows[self.rows[:, 3] == 0]
        if not len(neg):
            return 0.0
        d = [np.hypot(*(self.trajs[t].poses[i, :2] - self.trajs[t].poses[j, :2]))
             for t, i, j, _ in neg]
        return float(np.mean(np.array(d) < radius))


class ReachabilityData(L.LightningDataModule):
    """Random-walk reachability pairs: train houses for training, unseen val houses for val.

    Args:
        train_scenes: number of train-split houses (paper: 72).
        val_scenes: number of val-split houses (unseen during training; model selection).
        test_scenes: number of test-split houses (for ``test``; walked only when tested).
        steps: random-walk length per house (paper: 5000).
        k: positives have ``1 <= |i - j| <= k`` (paper: 10).
        negative_gap: negatives have ``|i - j| > negative_gap`` (default 5k; see module doc).
        pairs: positives (and as many negatives) per trajectory (paper: 1000).
        views: views per panorama.
        size: pixels per view side.
        forward_step: random-walk forward step in metres (paper: 1).
        turn_angle: random-walk turn in degrees (paper: 30).
        batch_size: pairs per batch (paper: 256).
        num_workers: DataLoader workers.
        seed: seeds walks and pair sampling.
        cache_dir: where walks are cached (default ``$MEMNAV_CACHE/reachability``).
        scenes: train on these scenes instead of the split (any scene source:
            ids, files, a directory, 'procedural:A-B'; ``memnav.envs.assets.sources``).
        val_source: validate (and draw the heat maps) on these scenes instead of the val
            split's houses. test_source: test on these instead of the test split's.
    """

    def __init__(self, train_scenes: int = 72, val_scenes: int = 14, test_scenes: int = 14,
                 steps: int = 5000,
                 k: int = 10, negative_gap: int = 50, pairs: int = 1000, views: int = 4,
                 size: int = 128, forward_step: float = 1.0, turn_angle: float = 30.0,
                 batch_size: int = 256, num_workers: int = 0, seed: int = 0,
                 cache_dir: str | None = None, scenes: list[str] | str | None = None,
                 val_source: list[str] | str | None = None,
                 test_source: list[str] | str | None = None):
        super().__init__()
        check_view_size(size, "data.size")
        self.save_hyperparameters()
        self.camera = CameraConfig(views=views, height=size, width=size)
        self.walk = WalkConfig(steps, forward_step, turn_angle, seed)
        splits = SceneSplits(train=train_scenes, val=val_scenes, test=test_scenes)
        self.train_ids, self.val_ids, self.test_ids = (
            list(resolve_scenes(source)) if source else splits.scene_ids(split)
            for split, source in (("train", scenes), ("val", val_source), ("test", test_source)))
        root = cache_dir or Path(os.environ.get("MEMNAV_CACHE", Path.home() / ".cache" / "memnav"))
        self.cache = Path(root) / "reachability"
        self.train_set: PairDataset | None = None
        self.val_set: PairDataset | None = None
        self.test_set: PairDataset | None = None

    def _collect(self, ids: list[str]) -> list[Path]:
        paths = []
        for sid in tqdm(ids, desc="random walks", leave=False):
            paths.append(collect(sid, self.walk, self.camera, self.cache))
        return paths

    def prepare_data(self) -> None:
        self._collect(self.train_ids + self.val_ids)

    def setup(self, stage: str | None = None) -> None:
        h = self.hparams
        if stage == "test":
            if self.test_set is None:
                test = [load(p) for p in self._collect(self.test_ids)]
                self.test_set = PairDataset(test, h.pairs, h.k, h.negative_gap, h.seed + 2)
            return
        if self.train_set is None:
            train = [load(p) for p in self._collect(self.train_ids)]
            val = [load(p) for p in self._collect(self.val_ids)]
            self.train_set = PairDataset(train, h.pairs, h.k, h.negative_gap, h.seed)
            self.val_set = PairDataset(val, h.pairs, h.k, h.negative_gap, h.seed + 1)

    def _loader(self, ds: PairDataset, shuffle: bool) -> DataLoader:
        h = self.hparams
        return DataLoader(ds, batch_size=h.batch_size, shuffle=shuffle,
                          num_workers=h.num_workers, persistent_workers=h.num_workers > 0)

    def train_dataloader(self) -> DataLoader:
        return self._loader(self.train_set, True)

    def val_dataloader(self) -> DataLoader:
        return self._loader(self.val_set, False)

    def test_dataloader(self) -> DataLoader:
        return self._loader(self.test_set, False)
