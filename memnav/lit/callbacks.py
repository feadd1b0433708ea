"""Callbacks every run uses: pictures at the end of fit, and a stable ``summary.json``."""

from __future__ import annotations

import math
import time
from pathlib import Path

import lightning as L
import torch

from memnav.atomic import write_json_atomic


def run_dir(trainer: L.Trainer) -> Path:
    """The run's directory: the logger's version folder, else ``default_root_dir``."""
    d = trainer.log_dir or trainer.default_root_dir
    return Path(d)


def _clean(v):
    if isinstance(v, torch.Tensor):
        v = v.item() if v.numel() == 1 else v.tolist()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


class RunSummary(L.Callback):
    """Writes ``<run dir>/summary.json`` with the final metrics of fit, validate or test.

    Other callbacks may add entries to ``extra`` (e.g. picture statistics and paths).
    """

    def __init__(self):
        self.extra: dict = {}
        self._t0 = time.time()

    def _write(self, trainer: L.Trainer, stage: str) -> None:
        if not trainer.is_global_zero:
            return
        metrics = {k: _clean(v) for k, v in trainer.callback_metrics.items()}
        ckpt = trainer.checkpoint_callback
        summary = {"stage": stage, "metrics": metrics, **metrics, **self.extra,
                   "epoch": trainer.current_epoch, "global_step": trainer.global_step,
                   "seconds": time.time() - self._t0, "run_dir": str(run_dir(trainer))}
        if ckpt is not None and getattr(ckpt, "best_model_path", ""):
            summary["best_checkpoint"] = ckpt.best_model_path
            summary["last_checkpoint"] = getattr(ckpt, "last_model_path", "") or None
            if ckpt.monitor and ckpt.best_model_score is not None:
                summary[f"best_{ckpt.monitor}"] = _clean(ckpt.best_model_score)
        write_json_atomic(run_dir(trainer) / "summary.json", summary)

    def on_fit_start(self, trainer, pl_module):
        self._t0 = time.time()

    def on_fit_end(self, trainer, pl_module):
        self._write(trainer, "fit")

    def on_validation_end(self, trainer, pl_module):
        if not trainer.training and trainer.state.fn == "validate":
            self._write(trainer, "validate")

    def on_test_end(self, trainer, pl_module):
        self._write(trainer, "test")


class ReachabilityPictures(L.Callback):
    """At the end of fit: heat map and PR curve on the first val house (rank zero), drawn
    with the best checkpoint's weights (loaded into the module)."""

    def __init__(self, n_points: int = 2000, references: int = 10, enabled: bool = True):
        self.n_points, self.references, self.enabled = n_points, references, enabled

    def on_fit_end(self, trainer, pl_module):
        from memnav.lit.reachability import ReachabilityModule

        if not (self.enabled and trainer.is_global_zero
                and isinstance(pl_module, ReachabilityModule)):
            return
        from memnav.lit.reach_pictures import reachability_pictures

        dm = trainer.datamodule
        best = getattr(trainer.checkpoint_callback, "best_model_path", "")
        if best:
            state = torch.load(best, map_location=pl_module.device, weights_only=False)
            pl_module.load_state_dict(state["state_dict"])
        stats = reachability_pictures(pl_module.net, dm.val_ids[0], dm.camera,
                                      run_dir(trainer) / "pictures", self.n_points,
                                      self.references, pl_module.hparams.threshold)
        for cb in trainer.callbacks:
            if isinstance(cb, RunSummary):
                cb.extra.update(stats)
                cb.extra["negative_label_noise"] = dm.val_set.label_noise()
