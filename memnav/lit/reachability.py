"""Stage 1: the reachability network as a LightningModule.

BCE on random-walk pairs with SGD (paper: lr 0.01, momentum 0.9, weight decay 1e-7, batch
256, 30 epochs). Augmentation (per view, per sample) on training pairs only. Logged on train
and val: loss, accuracy, ROC-AUC, and precision/recall at the memory threshold ``threshold``
(the τ the episodic memory uses to decide novelty).
"""

from __future__ import annotations

import lightning as L
import torch
import torch.nn.functional as F
from torchmetrics.classification import (BinaryAccuracy, BinaryAUROC, BinaryPrecision,
                                         BinaryRecall)

from memnav.models.augment import PanoramaAugment
from memnav.models.encoder import PanoramaEncoder
from memnav.models.reachability import ReachabilityNet


class ReachabilityModule(L.LightningModule):
    """Args:
        backbone: ``"resnet18"`` (paper) or ``"small"`` (CPU).
        norm: ``"batch"`` or ``"group"``.
        views: views per panorama.
        hidden: width of the comparator MLP.
        lr: SGD learning rate.
        momentum: SGD momentum.
        weight_decay: SGD weight decay.
        augment: random crop + colour jitter on training pairs.
        threshold: memory threshold τ for precision/recall.
        optimizer: ``"sgd"`` (paper) or ``"adam"`` (converges in fewer steps: CPU budgets).
        pair_features: comparator input, ``"cat"`` (paper) or ``"symmetric"`` (see
            ``ReachabilityNet``).
    """

    def __init__(self, backbone: str = "resnet18", norm: str = "batch", views: int = 4,
                 hidden: int = 512, lr: float = 0.01, momentum: float = 0.9,
                 weight_decay: float = 1e-7, augment: bool = True, threshold: float = 0.5,
                 optimizer: str = "sgd", pair_features: str = "cat"):
        super().__init__()
        if optimizer not in ("sgd", "adam"):
            raise ValueError(f"optimizer: expected 'sgd' or 'adam', got {optimizer!r}")
        self.save_hyperparameters()
        self.net = ReachabilityNet(backbone, norm, views, hidden, pair_features)
        self.augment = PanoramaAugment(enabled=augment)
        self.metrics = torch.nn.ModuleDict({
            split: torch.nn.ModuleDict({
                "acc": BinaryAccuracy(), "auc": BinaryAUROC(),
                "precision": BinaryPrecision(threshold=threshold),
                "recall": BinaryRecall(threshold=threshold)})
            for split in ("train_", "val_", "test_")})  # "train" would shadow Module.train

    def forward(self, x1: torch.Tensor, x2: torch.Tensor) -> torch.Tensor:
        return self.net(x1, x2)

    def _step(self, batch, split: str) -> torch.Tensor:
        x1, x2, y = batch
        if split == "train":
            # independent parameters for every view of every sample of both sides
            x1 = self.augment(PanoramaEncoder.to_float(x1))
            x2 = self.augment(PanoramaEncoder.to_float(x2))
        logits = self.net(x1, x2)
        loss = F.binary_cross_entropy_with_logits(logits, y)
        if not torch.isfinite(loss):
            raise FloatingPointError(f"{split} loss is {loss.item()} (logits range "
                                     f"{logits.min().item():.3g}..{logits.max().item():.3g})")
        prob = torch.sigmoid(logits.detach())
        target = y.long()
        for name, metric in self.metrics[split + "_"].items():
            metric.update(prob, target)
            self.log(f"{split}_{name}", metric, on_step=False, on_epoch=True,
                     prog_bar=name == "acc")
        self.log(f"{split}_loss", loss, on_step=split == "train", on_epoch=True,
                 prog_bar=split != "train", batch_size=len(y))
        return loss

    def training_step(self, batch, batch_idx):
        return self._step(batch, "train")

    def validation_step(self, batch, batch_idx):
        self._step(batch, "val")

    def test_step(self, batch, batch_idx):
        self._step(batch, "test")

    def configure_optimizers(self):
        h = self.hparams
        if h.optimizer == "adam":
            return torch.optim.Adam(self.parameters(), lr=h.lr, weight_decay=h.weight_decay)
        return torch.optim.SGD(self.parameters(), lr=h.lr, momentum=h.momentum,
                               weight_decay=h.weight_decay)
