"""The goal-bearing stage (not in the paper): trains ``memnav.models.bearing.BearingNet`` on
the shortest-path expert's frames, for a policy to read (``model.bearing_checkpoint``).

``python -m memnav.lit fit --config configs/bearing/cpu.yaml
--model.bearing.stage1_checkpoint STAGE1.ckpt``. At fit start it collects (or reuses) round 0
of the imitation stage's dataset: with the same task, camera, workers and seed the two
stages share one collection (``memnav.lit.expert_data.collection_settings``), so the
imitation stage that follows reads the same episodes from disk. Val-split houses get an
expert collection of their own, scored after each epoch. Training regresses the bearing
(cos, sin) and distance / 3 m with MSE, every frame at a random quarter-turn roll of its
views and its goal's (``memnav.lit.bearing_data``). The checkpoint (``bearing.*`` weights,
``args``) is what ``model.bearing_checkpoint`` reads; the best one by val median bearing
error is kept.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, IterableDataset

from memnav.envs.render import CameraConfig
from memnav.eval.harness import eval_config
from memnav.lit.bearing_data import BearingScore, batch, frames_of, scoring_order, subset
from memnav.lit.dagger import collect_round
from memnav.lit.expert_data import CODECS, ExpertDataset, collection_settings
from memnav.lit.options import Sources, TaskConfig, WorkerConfig, coerce
from memnav.models.bearing import BearingNet


@dataclass(frozen=True)
class BearingConfig:
    """The goal-bearing network and its training (not in the paper)."""

    stage1_checkpoint: str | None = None
    """A stage-1 checkpoint whose per-view CNN starts the network's (and sets its backbone
    and norm); None: ``backbone``/``norm`` from scratch."""
    backbone: str = "small"
    """Per-view CNN without a stage-1 checkpoint (``PanoramaEncoder``)."""
    norm: str = "batch"
    """Its normalisation without a stage-1 checkpoint."""
    frozen: bool = False
    """Keep the per-view CNN fixed (only the head trains; measured far worse: 43 degrees
    median error against 27.5 trained, docs/log/2026-12-16-closed-loop-protocol.md)."""
    views: int = 4
    """Views per panorama."""
    size: int = 64
    """View height and width (the policy's ``model.size``)."""
    head: str = "flat"
    """``BearingNet``'s head: ``"flat"`` or ``"rolled"`` (equivariant to quarter turns)."""
    input_size: int | None = None
    """Downsample views to this many pixels a side inside the network (None: ``size``);
    cheaper steps, for budgets that cannot pay for many at full size."""
    lr: float = 3e-4
    """Adam learning rate."""
    batch_size: int = 32
    """Frames per optimiser step."""
    steps_per_epoch: int = 500
    """Optimiser steps between val scores (and checkpoints)."""
    episodes: int = 480
    """Round-0 expert episodes (the imitation stage's ``imitation.episodes``: one
    collection serves both when the task, camera, workers and seed match)."""
    collect_workers: int = 4
    """Env worker processes of the collections (the imitation stage's)."""
    data_root: str = "runs/expert_data"
    """Where datasets live (the imitation stage's ``imitation.data_root``)."""
    max_frames: int = 100_000
    """Bound of the training dataset in rows (the imitation stage's ``max_frames``)."""
    frame_storage: str = "raw"
    """How the training dataset stores frames (the imitation stage's ``frame_storage``)."""
    seed: int = 0
    """Collection streams (the imitation stage's ``imitation.seed``), frame draws, rolls."""
    val_scenes: int = 4
    """Val-split houses of the val collection."""
    val_episodes_per_scene: int = 10
    """Expert episodes per val house."""
    val_frames: int = 1000
    """Val frames scored (every episode start, then random others), each at its four
    rolls."""
    val_source: Sources = None
    """Score on these scenes instead of the val split (any scene source)."""

    def __post_init__(self):
        for name in ("views", "size", "batch_size", "steps_per_epoch", "episodes",
                     "collect_workers", "max_frames", "val_scenes",
                     "val_episodes_per_scene", "val_frames"):
            if getattr(self, name) < 1:
                raise ValueError(f"bearing.{name}: must be >= 1, got {getattr(self, name)}")
        if not self.lr > 0:
            raise ValueError(f"bearing.lr: must be > 0, got {self.lr}")
        if self.frame_storage not in CODECS:
            raise ValueError(f"bearing.frame_storage: one of {CODECS}, got "
                             f"{self.frame_storage!r}")


class _Batches(IterableDataset):
    """A fresh pass of ``batches()`` each epoch, built in this process (from the memory-mapped
    dataset, batch by batch)."""

    def __init__(self, batches):
        self.batches = batches

    def __iter__(self):
        return self.batches()


class BearingModule(L.LightningModule):
    """Args (dataclasses, or mappings of their fields as YAML gives them):
        bearing: the network and its training (``BearingConfig``).
        task: the training episodes (``memnav.lit.options.TaskConfig``, the imitation
            stage's; its difficulties also pick the val episodes' bins).
        workers: the env workers' options (``WorkerConfig``: context, step timeout).
    """

    def __init__(self, bearing: BearingConfig | None = None, task: TaskConfig | None = None,
                 workers: WorkerConfig | None = None):
        super().__init__()
        self.cfg = coerce(BearingConfig, bearing)
        self.task = coerce(TaskConfig, task)
        self.workers = coerce(WorkerConfig, workers)
        self.save_hyperparameters({"bearing": asdict(self.cfg), "task": asdict(self.task),
                                   "workers": asdict(self.workers)})
        c = self.cfg
        self.bearing = BearingNet.from_stage1(
            c.stage1_checkpoint, "--model.bearing.stage1_checkpoint", c.backbone, c.norm,
            views=c.views, frozen=c.frozen, input_size=c.input_size, head=c.head)
        self.train_data: tuple[ExpertDataset, dict] | None = None
        self.val_data: tuple[ExpertDataset, dict] | None = None
        self.score: BearingScore | None = None

    def forward(self, rgb: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return self.bearing(rgb, goal)

    # ------------------------------------------------------------------ data

    def camera(self) -> CameraConfig:
        return CameraConfig(views=self.cfg.views, height=self.cfg.size, width=self.cfg.size)

    def _world(self) -> int:
        return max(1, self.trainer.world_size) if self._trainer is not None else 1

    def _collect(self, cfg, episodes: int, max_frames: int, codec: str = "raw") -> ExpertDataset:
        c = self.cfg
        settings = collection_settings(cfg, c.collect_workers, c.seed, self.global_rank,
                                       self._world())
        pano = (c.views, c.size, c.size, 3)
        ds = ExpertDataset.open(c.data_root, settings, pano, max_frames, codec=codec)
        self.workers.apply_render_threads()
        stats = collect_round(ds, cfg, episodes, 0, 1.0, num_workers=c.collect_workers,
                              seed=c.seed, rank=self.global_rank, world_size=self._world(),
                              **self.workers.vector_options())
        print(f"goal-bearing data {ds.path}: {stats['episodes']} expert episodes, "
              f"{stats['frames']} frames" + (f" ({stats['resumed']} from disk)"
                                             if stats["resumed"] else ""))
        return ds

    def setup(self, stage: str) -> None:
        if self.train_data is not None:
            return
        c = self.cfg
        train = self._collect(self.task.env_config(self.camera()), c.episodes, c.max_frames,
                              c.frame_storage)
        val_cfg = eval_config("val", c.val_scenes, c.val_episodes_per_scene,
                              tuple(self.task.difficulties), self.camera(),
                              max_steps=self.task.max_steps, source=c.val_source)
        n_val = c.val_scenes * c.val_episodes_per_scene
        val = self._collect(val_cfg, n_val, max(1000, n_val * self.task.max_steps))
        rng = np.random.default_rng([c.seed, self.global_rank])
        self.train_data = (train, frames_of(train, counts={0: c.episodes},
                                            workers=c.collect_workers))
        self.val_data = (val, subset(frames_of(val), c.val_frames, rng))

    def train_batches(self):
        ds, f = self.train_data
        epoch = self.trainer.fit_loop.epoch_progress.current.processed
        rng = np.random.default_rng([self.cfg.seed, self.global_rank, epoch])
        b = self.cfg.batch_size
        for _ in range(self.cfg.steps_per_epoch):
            idx = rng.integers(len(f["pos"]), size=b)
            yield batch(ds, f, idx, rng.integers(4, size=b), rng.integers(4, size=b))

    def val_batches(self):
        """Every val frame at its four rolls, goals unrolled; the step in episode rides
        along (``BearingScore`` needs the starts)."""
        ds, f = self.val_data
        for idx, r in scoring_order(len(f["pos"])):
            x, xg, t = batch(ds, f, idx, r, np.zeros(len(idx), int))
            yield x, xg, t, torch.from_numpy(f["step"][idx])

    def train_dataloader(self):
        return DataLoader(_Batches(self.train_batches), batch_size=None, num_workers=0)

    def val_dataloader(self):
        return DataLoader(_Batches(self.val_batches), batch_size=None, num_workers=0)

    # ------------------------------------------------------------------ training

    def training_step(self, batch_, batch_idx):
        x, xg, t = batch_
        loss = torch.nn.functional.mse_loss(self.bearing(x, xg), t)
        if not torch.isfinite(loss):
            raise FloatingPointError(f"goal-bearing loss is {loss.item()}")
        self.log("train_loss", loss, on_step=True, on_epoch=True, prog_bar=True,
                 batch_size=len(t))
        return loss

    def on_validation_epoch_start(self) -> None:
        self.score = BearingScore()

    def validation_step(self, batch_, batch_idx):
        x, xg, t, step = batch_
        pred = self.bearing(x, xg)
        self.score.add(pred, t, step.numpy())
        self.log("val_loss", torch.nn.functional.mse_loss(pred, t), on_epoch=True,
                 batch_size=len(t))

    def on_validation_epoch_end(self) -> None:
        s = self.score.summary()
        # each rank scores its own val collection: the logged values are their means
        for key, name in (("bearing_median_deg", "val_bearing_deg"),
                          ("start_left_right_correct", "val_side_acc"),
                          ("within_45_deg", "val_within_45"),
                          ("distance_mae_m", "val_distance_mae_m")):
            self.log(name, float(s[key]), prog_bar=name == "val_bearing_deg",
                     sync_dist=self._world() > 1)

    def configure_optimizers(self):
        return torch.optim.Adam([p for p in self.bearing.parameters() if p.requires_grad],
                                lr=self.cfg.lr)

    def on_save_checkpoint(self, checkpoint: dict) -> None:
        # what ``load_bearing_net`` needs besides the ``bearing.*`` weights
        checkpoint["args"] = dict(self.bearing.args)
