"""Callbacks every run uses: pictures at the end of fit, and a stable ``summary.json``."""

from __future__ import annotations

import math
import signal
import sys
import time
from pathlib import Path

import lightning as L
import torch
from lightning.pytorch.callbacks import TQDMProgressBar

from memnav import interrupt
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
        from memnav.models.checkpoints import safe_load

        if not (self.enabled and trainer.is_global_zero
                and isinstance(pl_module, ReachabilityModule)):
            return
        from memnav.lit.reach_pictures import reachability_pictures

        dm = trainer.datamodule
        best = getattr(trainer.checkpoint_callback, "best_model_path", "")
        if best:
            state = safe_load(best, pl_module.device)
            pl_module.load_state_dict(state["state_dict"])
        stats = reachability_pictures(pl_module.net, dm.val_ids[0], dm.camera,
                                      run_dir(trainer) / "pictures", self.n_points,
                                      self.references, pl_module.hparams.threshold)
        for cb in trainer.callbacks:
            if isinstance(cb, RunSummary):
                cb.extra.update(stats)
                cb.extra["negative_label_noise"] = dm.val_set.label_noise()


class LearningCurve(L.Callback):
    """PPO runs: rolling train success/SPL against env steps, plotted at the end of fit
    (``pictures/learning_curve.png``) and summarised (``train_success``, ``train_spl``,
    ``env_steps_per_s``) in ``summary.json``."""

    def __init__(self):
        self.points: list[tuple[float, float, float, float]] = []

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx):
        rolling = getattr(pl_module, "rolling", None)
        if rolling is None:
            return
        m = trainer.callback_metrics
        rate = float(m["env_steps_per_s"]) if "env_steps_per_s" in m else math.nan
        world = max(1, trainer.world_size)
        self.points.append((pl_module.env_steps * world, rolling["success"], rolling["spl"], rate))

    def on_fit_end(self, trainer, pl_module):
        if not (self.points and trainer.is_global_zero):
            return
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        steps, success, spl, rate = (list(v) for v in zip(*self.points))
        out = run_dir(trainer) / "pictures" / "learning_curve.png"
        out.parent.mkdir(parents=True, exist_ok=True)
        fig, ax = plt.subplots(figsize=(5, 3.5))
        ax.plot(steps, success, label="success (last 100 episodes)")
        ax.plot(steps, spl, label="SPL (last 100 episodes)")
        ax.set(xlabel="env steps", ylabel="rate", ylim=(0, 1), title="training houses")
        ax.legend(loc="upper left")
        fig.tight_layout()
        fig.savefig(out, dpi=110)
        plt.close(fig)
        finite = [r for r in rate if math.isfinite(r)]
        extra = {"train_success": success[-1], "train_spl": spl[-1],
                 "env_steps_per_s": sum(finite) / len(finite) if finite else None,
                 "learning_curve_png": str(out), "env_steps_total": steps[-1]}
        for cb in trainer.callbacks:
            if isinstance(cb, RunSummary):
                cb.extra.update({k: _clean(v) for k, v in extra.items()})


class StopOnSignal(L.Callback):
    """SIGINT (Ctrl-C) or SIGTERM during fit: the run stops at the next safe point
    (``memnav.interrupt.check``: each env step of a PPO rollout or a DAgger round, each
    batch's end), this writes ``last.ckpt`` of the last finished update, closes the module's
    env workers (its ``teardown``, which Lightning skips after an exception) and leaves on the
    exception an ``Interrupted`` (``memnav_interrupted``) with the checkpoint's path and the
    command that resumes, which ``python -m memnav.lit`` prints as one line before exiting
    with status 128 + signal. Lightning's own SIGTERM stop (``SIGTERMException``) is handled
    the same way. Single process only: under DDP a save is collective and a signal may reach
    one rank alone, so there Lightning's handling stands (the periodic checkpoints)."""

    def __init__(self):
        self._previous = None  # the handlers this callback replaced (not the CLI's)
        self._started = False

    def setup(self, trainer, pl_module, stage):
        if stage == "fit" and trainer.world_size == 1 and not interrupt.installed():
            self._previous = interrupt.install()

    def on_train_start(self, trainer, pl_module):
        self._started = True
        interrupt.safe_points()

    def teardown(self, trainer, pl_module, stage):
        if stage == "fit":
            interrupt.restore(self._previous)
            self._previous = None

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx):
        interrupt.check()

    def on_exception(self, trainer, pl_module, exception):
        from lightning.pytorch.utilities.exceptions import SIGTERMException

        signum = (exception.signum if isinstance(exception, interrupt.Interrupted) else
                  signal.SIGTERM if isinstance(exception, SIGTERMException) else None)
        if signum is not None and trainer.world_size == 1:
            saved = self._save(trainer, pl_module) if self._started else (None, None)
            stopped = interrupt.Interrupted(signum, *saved)
            exception.memnav_interrupted = stopped
        try:  # the env workers: a failure (a full disk, say) must not leave them running
            pl_module.teardown("fit")
        finally:
            interrupt.restore(self._previous)
            self._previous = None

    @staticmethod
    def _save(trainer, pl_module) -> tuple[str | None, str | None]:
        ckpt = trainer.checkpoint_callback
        if not (ckpt and ckpt.dirpath):
            return None, None
        if hasattr(pl_module, "on_interrupt"):  # e.g. PPO: statistics of the cut rollout out
            pl_module.on_interrupt()
        path = Path(ckpt.dirpath) / f"{ckpt.CHECKPOINT_NAME_LAST}{ckpt.FILE_EXTENSION}"
        try:
            trainer.save_checkpoint(path, weights_only=False)  # the full state: it resumes
        except Exception as e:  # noqa: BLE001 - reported; the previous checkpoint stands
            print(f"could not write {path}: {e}", file=sys.stderr)
            return None, None
        config = run_dir(trainer) / "config.yaml"
        resume = (f"python -m memnav.lit fit --config {config} --ckpt_path {path}"
                  if config.exists() else f"--ckpt_path {path}")
        return str(path), resume


class EnvStepProgressBar(TQDMProgressBar):
    """Lightning's bar, but a module that counts env steps (PPO's ``env_steps``) shows those,
    summed over ranks, against ``ppo.max_env_steps`` where set: an optimiser step or an
    update means nothing to a reader of RL curves. Other modules' bars are unchanged."""

    @staticmethod
    def _env_steps(trainer, pl_module) -> tuple[int, int | None] | None:
        if not isinstance(getattr(pl_module, "env_steps", None), int):
            return None
        ppo = getattr(pl_module, "ppo", None)
        return (pl_module.env_steps * max(1, trainer.world_size),
                getattr(ppo, "max_env_steps", None) or None)

    def on_train_epoch_start(self, trainer, pl_module) -> None:
        super().on_train_epoch_start(trainer, pl_module)
        counted = self._env_steps(trainer, pl_module)
        if counted is not None and self.train_progress_bar is not None:
            bar = self.train_progress_bar
            bar.total, bar.unit = counted[1], " env steps"
            bar.n = bar.initial = counted[0]
            bar.set_description("env steps")
            bar.refresh()

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        counted = self._env_steps(trainer, pl_module)
        if counted is None:
            return super().on_train_batch_end(trainer, pl_module, outputs, batch, batch_idx)
        if self.train_progress_bar is not None and not self.train_progress_bar.disable:
            self.train_progress_bar.n = counted[0]
            self.train_progress_bar.set_postfix(self.get_metrics(trainer, pl_module))
            self.train_progress_bar.refresh()
