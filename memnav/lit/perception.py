"""The goal-perception stage (not in the paper): trains
``memnav.models.goal_perception.GoalPerceptionNet`` — the goal's bearing, distance and "within
the success radius" from one network — on one expert collection, which the imitation stage
then reuses. It replaces the goal-bearing stage and the near-goal detector (their two
networks, their two collections).

``python -m memnav.lit fit --config configs/perception/cpu.yaml
--model.perception.stage1_checkpoint STAGE1.ckpt``. Data and the bearing score are the
goal-bearing stage's (``memnav.lit.bearing``: round 0 of the imitation stage's dataset, every
frame at a random quarter-turn roll, the val-house collection); the near head learns from
the same frames, labelled by the goal's distance (within ``radius``), with ``near_share`` of
each batch drawn from frames within it (the expert spends few frames there), and, with
``near_train_goals``, poses rendered at any heading around goals of the same houses.
Validation
also scores the near head on the near-goal detector's own val poses (8 val houses x 8 goals,
poses at any heading around each: ``val_near_auc``), so the two are compared on equal terms.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import lightning as L
import numpy as np
import torch
from torch.nn import functional as F

from memnav.lit.bearing import BearingConfig, BearingModule
from memnav.lit.bearing_data import BearingScore, batch
from memnav.lit.near_goal import NearGoalConfig, goal_rows, make_batch
from memnav.lit.near_goal_data import NearGoalData, roc_auc
from memnav.lit.options import TaskConfig, WorkerConfig, coerce
from memnav.models.goal_perception import GoalPerceptionNet


@dataclass(frozen=True)
class PerceptionConfig(BearingConfig):
    """The goal-perception network and its training (``BearingConfig``'s fields, and:)."""

    hidden: int = 512
    """The MLP's first width."""
    radius: float = 1.0
    """"Near": the goal within this many metres (the env's success distance)."""
    near_weight: float = 1.0
    """Weight of the near head's BCE beside the bearing and distance MSE."""
    near_share: float = 0.25
    """Share of each batch drawn from frames within ``radius``."""
    near_train_goals: int = 0
    """Also train the near head on poses rendered around this many goals of each training
    house, at any heading (the near-goal detector's data, ``memnav.lit.near_goal_data``, in
    the expert's houses; 0: expert frames only). The expert reaches each goal facing one way;
    these show it from every side."""
    near_goals_per_batch: int = 2
    """Goals whose poses join each step's batch (with ``near_train_goals``)."""
    cosine_steps: int = 0
    """Anneal the learning rate along a cosine to 5 % of ``lr`` over this many steps, then
    hold it (0: constant); set it to the steps the budget allows."""
    near_val_scenes: int = 8
    """Val houses of the near-goal detector's val poses (0: not scored)."""
    near_val_goals: int = 8
    """Goals per such house."""
    near_data_root: str = "runs/near_goal_data"
    """Where those poses are rendered to (the near-goal stage's ``data_root``: shared)."""
    render_workers: int = 2
    """Processes rendering them."""

    def __post_init__(self):
        super().__post_init__()
        if not 0 <= self.near_share < 1:
            raise ValueError(f"perception.near_share: must be in [0, 1), got {self.near_share}")
        if not self.radius > 0:
            raise ValueError(f"perception.radius: must be > 0, got {self.radius}")
        if self.cosine_steps < 0:
            raise ValueError(f"perception.cosine_steps: must be >= 0, got {self.cosine_steps}")


class PerceptionModule(BearingModule):
    """Args (dataclasses, or mappings of their fields as YAML gives them):
        perception: the network and its training (``PerceptionConfig``).
        task: the training episodes (the imitation stage's ``TaskConfig``).
        workers: the env workers' options (``WorkerConfig``).
    """

    def __init__(self, perception: PerceptionConfig | None = None, task: TaskConfig | None = None,
                 workers: WorkerConfig | None = None):
        L.LightningModule.__init__(self)
        self.cfg = c = coerce(PerceptionConfig, perception)
        self.task = coerce(TaskConfig, task)
        self.workers = coerce(WorkerConfig, workers)
        self.save_hyperparameters({"perception": asdict(c), "task": asdict(self.task),
                                   "workers": asdict(self.workers)})
        self.perception = GoalPerceptionNet.from_stage1(
            c.stage1_checkpoint, "--model.perception.stage1_checkpoint", c.backbone, c.norm,
            views=c.views, frozen=c.frozen, input_size=c.input_size, hidden=c.hidden)
        self.train_data = self.val_data = self.near_val = self.near_train = None
        self.score: BearingScore | None = None
        self._near: list = []

    def forward(self, rgb: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return self.perception(rgb, goal)

    # ------------------------------------------------------------------ data

    def setup(self, stage: str) -> None:
        if self.train_data is not None:
            return
        super().setup(stage)
        c = self.cfg
        ng = NearGoalConfig(views=c.views, size=c.size, radius=c.radius,
                            val_scenes=c.near_val_scenes or 1, val_goals_per_scene=c.near_val_goals,
                            data_root=c.near_data_root, seed=c.seed)
        if c.near_val_scenes:
            self.near_val = self._poses(ng.data("val"))
        if c.near_train_goals:
            scenes = tuple(self.task.env_config(self.camera()).scenes)
            self.near_train = self._poses(NearGoalData(scenes, ng.camera(), c.near_train_goals,
                                                       ng.bands, c.seed, c.near_data_root))

    def _poses(self, ds: NearGoalData) -> tuple[dict, list]:
        ds.build(self.cfg.render_workers)
        arrays = ds.load()
        print(f"near-goal poses {ds.path}: {len(arrays['goal'])} goals, {len(arrays['rgb'])} poses")
        return arrays, goal_rows(arrays["goal_index"])

    def near_frames(self) -> np.ndarray:
        """Training frames within ``radius`` of their goal."""
        return np.flatnonzero(self.train_data[1]["target"][:, 2] * 3.0 < self.cfg.radius)

    def train_batches(self):
        ds, f = self.train_data
        epoch = self.trainer.fit_loop.epoch_progress.current.processed
        rng = np.random.default_rng([self.cfg.seed, self.global_rank, epoch])
        b, near = self.cfg.batch_size, self.near_frames()
        k = int(round(b * self.cfg.near_share)) if len(near) else 0
        for _ in range(self.cfg.steps_per_epoch):
            idx = np.concatenate([rng.choice(near, k), rng.integers(len(f["pos"]), size=b - k)])
            frames = batch(ds, f, idx, rng.integers(4, size=b), rng.integers(4, size=b))
            if self.near_train is None:
                yield frames
                continue
            data, rows_of = self.near_train
            goals = rng.choice(len(rows_of), self.cfg.near_goals_per_batch, replace=False)
            yield (*frames, *make_batch(data, rows_of, goals, rng, self.cfg.radius)[:4])

    # ------------------------------------------------------------------ training

    def losses(self, pred: torch.Tensor, t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(bearing and distance MSE, near-goal BCE) of predictions against bearing labels."""
        near = (t[:, 2] * 3.0 < self.cfg.radius).float()
        return F.mse_loss(pred[:, :3], t), F.binary_cross_entropy_with_logits(pred[:, 3], near)

    def training_step(self, batch_, batch_idx):
        x, xg, t = batch_[:3]
        bearing, near = self.losses(self.perception(x, xg), t)
        if len(batch_) > 3:  # poses around goals: the near head alone
            rgb, goal, where, label = batch_[3:]
            net = self.perception
            logits = net.head(net.encode(rgb), net.encode(goal)[where])[:, 3]
            near = (near + F.binary_cross_entropy_with_logits(logits, label)) / 2
        loss = bearing + self.cfg.near_weight * near
        if not torch.isfinite(loss):
            raise FloatingPointError(f"goal-perception loss is {loss.item()}")
        self.log_dict({"train_loss": loss, "train_bearing_loss": bearing,
                       "train_near_loss": near}, on_step=True, on_epoch=True,
                      prog_bar=False, batch_size=len(t))
        return loss

    def on_validation_epoch_start(self) -> None:
        self.score, self._near = BearingScore(), []

    def validation_step(self, batch_, batch_idx):
        x, xg, t, step = batch_
        pred = self.perception(x, xg)
        self.score.add(pred[:, :3], t, step.numpy())
        self._near.append((pred[:, 3].float().cpu(), (t[:, 2] * 3.0 < self.cfg.radius).cpu()))
        self.log("val_loss", sum(self.losses(pred, t)), on_epoch=True, batch_size=len(t))

    def on_validation_epoch_end(self) -> None:
        super().on_validation_epoch_end()  # the bearing scores (val_bearing_deg, ...)
        score, near = (torch.cat(x).numpy() for x in zip(*self._near))
        self.log("val_near_auc_expert", roc_auc(score, near))
        if self.near_val is not None:
            auc, auc_hard = self.near_val_auc()
            self.log("val_near_auc", auc, prog_bar=True)
            self.log("val_near_auc_hard", auc_hard)

    @torch.no_grad()
    def near_val_auc(self) -> tuple[float, float]:
        """The near head's ROC AUC on the near-goal detector's val poses (all, and those
        within ``hard_max`` = 3 m: the hard negatives), as ``NearGoalModule`` scores it."""
        data, rows_of = self.near_val
        scores, labels, dists = [], [], []
        for i in range(0, len(rows_of), 16):
            rgb, goal, where, label, dist = make_batch(
                data, rows_of, np.arange(i, min(i + 16, len(rows_of))), None, self.cfg.radius)
            net = self.perception
            out = net.head(net.encode(rgb.to(self.device)), net.encode(goal.to(self.device))[where])
            scores.append(out[:, 3].float().cpu())
            labels.append(label)
            dists.append(dist)
        s, y, d = (torch.cat(x).numpy() for x in (scores, labels, dists))
        pos = y > 0.5
        hard = pos | (d < 3.0)
        return roc_auc(s, pos), roc_auc(s[hard], pos[hard])

    def configure_optimizers(self):
        opt = torch.optim.Adam([p for p in self.perception.parameters() if p.requires_grad],
                               lr=self.cfg.lr)
        if not self.cfg.cosine_steps:
            return opt
        n = self.cfg.cosine_steps

        def factor(step: int) -> float:
            return 0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * min(step, n) / n))

        sched = torch.optim.lr_scheduler.LambdaLR(opt, factor)
        return {"optimizer": opt, "lr_scheduler": {"scheduler": sched, "interval": "step"}}

    def on_save_checkpoint(self, checkpoint: dict) -> None:
        checkpoint["args"] = dict(self.perception.args)  # what ``load_perception_net`` needs
        checkpoint["trained"] = {"views": self.cfg.views, "size": self.cfg.size,
                                 "radius": self.cfg.radius}
