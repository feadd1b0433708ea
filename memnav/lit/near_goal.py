"""The near-goal stage (not in the paper): trains ``memnav.models.near_goal.NearGoalNet`` to
say "the goal is within the success radius", for a STOP rule (``memnav.eval.stop_rule``).

``python -m memnav.lit fit --config configs/near_goal/cpu.yaml
--model.near_goal.stage1_checkpoint STAGE1.ckpt``. At fit start it renders (or reuses) poses
around goals of ``train_scenes`` and of the first ``val_scenes`` val-split houses
(``memnav.lit.near_goal_data``). A batch is ``goals_per_batch`` goals with all their poses
(each goal encoded once), the current views and the goal's each rolled by a random quarter
turn; the loss is binary cross-entropy on "geodesic distance < radius". After each epoch it
scores the val poses: ROC AUC over all of them, over the positives against the hard band
only, and the accuracy at p = 0.5; the best checkpoint by val AUC is kept (``net.*`` weights
and ``args``: what ``memnav.models.near_goal.load_near_goal_net`` reads).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, IterableDataset

from memnav.envs.assets.sources import resolve_scenes
from memnav.envs.render import CameraConfig
from memnav.envs.scene_ids import SceneSplits
from memnav.lit.near_goal_data import NearGoalData, PoseBands, roc_auc
from memnav.lit.options import Sources, coerce
from memnav.models.near_goal import NearGoalNet


@dataclass(frozen=True)
class NearGoalConfig:
    """The near-goal detector, its data and its training (not in the paper)."""

    stage1_checkpoint: str | None = None
    """A stage-1 checkpoint whose per-view CNN starts the detector's (and sets its backbone
    and norm); None: ``backbone``/``norm`` from scratch."""
    backbone: str = "small"
    """Per-view CNN without a stage-1 checkpoint (``PanoramaEncoder``)."""
    norm: str = "batch"
    """Its normalisation without a stage-1 checkpoint."""
    views: int = 4
    """Views per panorama (the policy's ``model.views``)."""
    size: int = 64
    """View height and width (the policy's ``model.size``)."""
    input_size: int | None = None
    """Downsample views to this many pixels a side inside the network (None: ``size``)."""
    lr: float = 3e-4
    """Adam learning rate."""
    goals_per_batch: int = 8
    """Goals per optimiser step, each with all its poses."""
    steps_per_epoch: int = 300
    """Optimiser steps between val scores (and checkpoints)."""
    train_scenes: Sources = "procedural:1000-1399"
    """Houses the poses are rendered in (any scene source; procedural seeds below 100,000 are
    train-side, disjoint from the val and test splits)."""
    goals_per_scene: int = 8
    """Goals (episodes of the env's stream) per house."""
    positives: int = 4
    """Poses per goal within the radius."""
    hard: int = 3
    """Poses per goal from the radius to ``hard_max`` m."""
    far: int = 1
    """Poses per goal beyond ``hard_max`` m."""
    hard_max: float = 3.0
    """Outer edge of the hard band (m)."""
    radius: float = 1.0
    """The success radius (m; the task's ``success_distance``)."""
    val_scenes: int = 8
    """The first val-split houses scored."""
    val_goals_per_scene: int = 8
    """Goals per val house."""
    data_root: str = "runs/near_goal_data"
    """Where rendered poses live (one directory per settings)."""
    houses_per_chunk: int = 8
    """Houses per file on disk (what a killed render loses at most)."""
    render_workers: int = 2
    """Processes that render the chunks."""
    seed: int = 0
    """Draws of poses and batches."""

    def __post_init__(self):
        for name in ("views", "size", "goals_per_batch", "steps_per_epoch", "goals_per_scene",
                     "val_scenes", "val_goals_per_scene", "houses_per_chunk",
                     "render_workers"):
            if getattr(self, name) < 1:
                raise ValueError(f"near_goal.{name}: must be >= 1, got {getattr(self, name)}")
        if not self.lr > 0:
            raise ValueError(f"near_goal.lr: must be > 0, got {self.lr}")
        self.bands  # checks the bands
        held_out = {s for split in ("val", "test") for s in SceneSplits().scene_ids(split)}
        seen = sorted(held_out.intersection(resolve_scenes(self.train_scenes)))
        if seen:
            raise ValueError(f"near_goal.train_scenes: holds val/test-split houses {seen[:3]}"
                             f"{' ...' if len(seen) > 3 else ''}; train on train-side houses")

    @property
    def bands(self) -> PoseBands:
        return PoseBands(self.positives, self.hard, self.far, self.hard_max, self.radius)

    def camera(self) -> CameraConfig:
        return CameraConfig(views=self.views, height=self.size, width=self.size)

    def data(self, split: str) -> NearGoalData:
        """The train or val poses' dataset."""
        if split == "train":
            scenes = tuple(resolve_scenes(self.train_scenes))
            goals, seed = self.goals_per_scene, self.seed
        else:
            scenes = tuple(SceneSplits().scene_ids("val")[:self.val_scenes])
            goals, seed = self.val_goals_per_scene, 1_000_003 + self.seed
        return NearGoalData(scenes, self.camera(), goals, self.bands, seed, self.data_root,
                            self.houses_per_chunk)


def trained_on(cfg: NearGoalConfig) -> dict:
    """What a detector must be used with: the camera and the radius it was trained for."""
    return {"views": cfg.views, "size": cfg.size, "radius": cfg.radius}


def goal_rows(goal_index: np.ndarray) -> list[np.ndarray]:
    """Row indices per goal (goal g's poses: ``goal_rows(...)[g]``)."""
    order = np.argsort(goal_index, kind="stable")
    bounds = np.searchsorted(goal_index[order], np.arange(goal_index.max() + 2))
    return [order[bounds[g]:bounds[g + 1]] for g in range(len(bounds) - 1)]


def make_batch(data: dict, rows_of: list[np.ndarray], goals: np.ndarray,
               rng: np.random.Generator | None, radius: float):
    """``goals``' poses: uint8 panoramas, the goals' panoramas, each pose's row into those
    goals, labels (1: within ``radius``). ``rng``: random quarter-turn rolls (None: none)."""
    rows = np.concatenate([rows_of[g] for g in goals])
    where = np.concatenate([np.full(len(rows_of[g]), k) for k, g in enumerate(goals)])
    rgb, goal = data["rgb"][rows], data["goal"][goals]
    if rng is not None:
        v = rgb.shape[1]
        rgb = np.stack([np.roll(x, -k, 0) for x, k in zip(rgb, rng.integers(v, size=len(rgb)))])
        goal = np.stack([np.roll(x, -k, 0) for x, k in zip(goal, rng.integers(v, size=len(goal)))])
    label = (data["distance"][rows] < radius).astype(np.float32)
    return (torch.from_numpy(rgb), torch.from_numpy(goal), torch.from_numpy(where),
            torch.from_numpy(label), torch.from_numpy(data["distance"][rows]))


class _Batches(IterableDataset):
    def __init__(self, batches):
        self.batches = batches

    def __iter__(self):
        return self.batches()


class NearGoalModule(L.LightningModule):
    """Args:
        near_goal: the detector, its data and training (``NearGoalConfig`` or a mapping of its
            fields, as YAML gives them).
    """

    def __init__(self, near_goal: NearGoalConfig | dict | None = None):
        super().__init__()
        self.cfg = c = coerce(NearGoalConfig, near_goal)
        self.save_hyperparameters({"near_goal": asdict(c)})
        self.net = NearGoalNet.from_stage1(
            c.stage1_checkpoint, "--model.near_goal.stage1_checkpoint", c.backbone, c.norm,
            views=c.views, input_size=c.input_size)
        self.train_data: dict | None = None
        self.val_data: dict | None = None
        self._val: list = []

    def forward(self, rgb: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return self.net(rgb, goal)

    # ------------------------------------------------------------------ data

    def setup(self, stage: str) -> None:
        if self.train_data is not None:
            return
        c = self.cfg
        loaded = {}
        for split in ("train", "val"):
            ds = c.data(split)
            ds.build(c.render_workers, progress=lambda i, n, s=split: print(
                f"near-goal {s} data: chunk {i}/{n}", flush=True))
            arrays = ds.load()
            loaded[split] = (arrays, goal_rows(arrays["goal_index"]))
            near = float((arrays["distance"] < c.radius).mean())
            print(f"near-goal {split} data {ds.path}: {len(arrays['goal'])} goals, "
                  f"{len(arrays['rgb'])} poses ({100 * near:.0f} % within {c.radius:g} m)")
        self.train_data, self.val_data = loaded["train"], loaded["val"]

    def train_batches(self):
        data, rows_of = self.train_data
        epoch = self.trainer.fit_loop.epoch_progress.current.processed
        rng = np.random.default_rng([self.cfg.seed, epoch])
        for _ in range(self.cfg.steps_per_epoch):
            goals = rng.choice(len(rows_of), self.cfg.goals_per_batch, replace=False)
            yield make_batch(data, rows_of, goals, rng, self.cfg.radius)

    def val_batches(self):
        data, rows_of = self.val_data
        for i in range(0, len(rows_of), 16):
            yield make_batch(data, rows_of, np.arange(i, min(i + 16, len(rows_of))), None,
                             self.cfg.radius)

    def train_dataloader(self):
        return DataLoader(_Batches(self.train_batches), batch_size=None, num_workers=0)

    def val_dataloader(self):
        return DataLoader(_Batches(self.val_batches), batch_size=None, num_workers=0)

    # ------------------------------------------------------------------ training

    def logits(self, rgb, goal, where) -> torch.Tensor:
        return self.net.head(self.net.encode(rgb), self.net.encode(goal)[where])

    def training_step(self, batch, batch_idx):
        rgb, goal, where, label, _ = batch
        loss = torch.nn.functional.binary_cross_entropy_with_logits(
            self.logits(rgb, goal, where), label)
        if not torch.isfinite(loss):
            raise FloatingPointError(f"near-goal loss is {loss.item()}")
        self.log("train_loss", loss, on_step=True, on_epoch=True, prog_bar=True,
                 batch_size=len(label))
        return loss

    def on_validation_epoch_start(self) -> None:
        self._val = []

    def validation_step(self, batch, batch_idx):
        rgb, goal, where, label, dist = batch
        self._val.append((self.logits(rgb, goal, where).float().cpu(), label.cpu(), dist.cpu()))

    def on_validation_epoch_end(self) -> None:
        if not self._val:
            return
        score, label, dist = (torch.cat(x).numpy() for x in zip(*self._val))
        pos = label > 0.5
        hard = pos | (dist < self.cfg.hard_max)
        self.log("val_auc", roc_auc(score, pos), prog_bar=True)
        self.log("val_auc_hard", roc_auc(score[hard], pos[hard]))
        self.log("val_acc", float(((score > 0) == pos).mean()))
        self.log("val_recall", float((score[pos] > 0).mean()))
        self.log("val_false_far", float((score[dist >= self.cfg.hard_max] > 0).mean())
                 if (dist >= self.cfg.hard_max).any() else float("nan"))

    def configure_optimizers(self):
        return torch.optim.Adam(self.net.parameters(), lr=self.cfg.lr)

    def on_save_checkpoint(self, checkpoint: dict) -> None:
        checkpoint["args"] = dict(self.net.args)  # what ``load_near_goal_net`` needs
        checkpoint["trained"] = trained_on(self.cfg)
