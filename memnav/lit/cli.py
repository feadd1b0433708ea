"""``python -m memnav.lit {fit,validate,test}``: LightningCLI over memnav's modules.

Configs pick the module by ``class_path`` (``memnav.lit.reachability.ReachabilityModule``
with ``ReachabilityData`` for stage 1, ``memnav.lit.imitation.ImitationModule`` and
``memnav.lit.ppo.PPOModule`` for stage 2, and ``memnav.lit.bearing.BearingModule`` for the
goal-bearing network, which build their own environments). ``fit`` with no arguments runs
the main job, recipe ``main`` (``configs/recipes/main.yaml``, ``memnav.recipes.main_job``):
stage 1 (``memnav/lit/default.yaml``), goal perception, imitation, PPO fine-tuning and the
held-out check; ``fit`` with overrides but no ``--config`` runs stage 1's default with them.
Configs compose: ``--config configs/reachability.yaml --config configs/trainer/ddp.yaml``.

A bad input — an unknown or mistyped option, a missing or wrong checkpoint, a value a
module refuses — ends in one ``error:`` line naming the flag (``memnav.cli_errors``,
``memnav.lit.config_checks``); ``MEMNAV_DEBUG=1`` or ``--debug`` shows the traceback.
"""

from __future__ import annotations

import re
import signal
import sys
from argparse import ArgumentError
from pathlib import Path

import lightning as L
import yaml
from lightning.pytorch.callbacks import ModelCheckpoint, TQDMProgressBar
from lightning.pytorch.cli import LightningCLI
from lightning.pytorch.utilities.exceptions import SIGTERMException

from memnav import interrupt
from memnav.cli_errors import one_line, one_line_errors
from memnav.lit.callbacks import (EnvStepProgressBar, LearningCurve, ReachabilityPictures,
                                  RunSummary, StopOnSignal, run_dir)
from memnav.lit.checkpoint_io import AtomicCheckpointIO
from memnav.lit.config_checks import check_config
from memnav.lit.run_lock import RunLock
from memnav.models.checkpoints import read_checkpoint

DEFAULT_CONFIG = Path(__file__).with_name("default.yaml")
DEFAULT_BEARING_CONFIG = Path(__file__).with_name("default_bearing.yaml")
DEFAULT_IL_CONFIG = Path(__file__).with_name("default_il.yaml")
DEFAULT_PPO_CONFIG = Path(__file__).with_name("default_ppo.yaml")
SUBCOMMANDS = ("fit", "validate", "test", "predict")
PARSER_KWARGS = {"exit_on_error": False, **{c: {"exit_on_error": False} for c in SUBCOMMANDS}}
"""jsonargparse raises its errors (``main`` words them as one line) instead of printing its
usage and a nested dump."""
UNION_DUMP = "Does not validate against any of the Union subtypes"
_SKIP = re.compile(r"^(- )?(Does not validate against any of the Union subtypes|Subtypes: |"
                   r"Errors:$|Expected a <class 'NoneType'>|Given value type: |Given value: |"
                   r"Problem with given class_path )")
_KEY = re.compile(r'^(- )?Parser key "([^"]+)":')


def model_flags(args: list[str]) -> dict:
    """The ``--model.<group>.<option> value`` flags of a command line (``--model.init_args.``
    too, ``=value`` too) as nested init args (values: ``flag_value``):
    ``["--model.imitation.beta", "0.5"]`` -> ``{"imitation": {"beta": 0.5}}``."""
    out: dict = {}
    i = 0
    while i < len(args):
        flag, value = args[i], None
        i += 1
        if not flag.startswith("--model."):
            continue
        if "=" in flag:
            flag, value = flag.split("=", 1)
        elif i < len(args):
            value, i = args[i], i + 1
        if value is None:
            continue
        keys = flag.removeprefix("--model.").removeprefix("init_args.").split(".")
        if keys[0] in ("class_path", "dict_kwargs"):
            continue
        node = out
        for k in keys[:-1]:
            node = node.setdefault(k, {})
        node[keys[-1]] = flag_value(value)
    return out


_EXP = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")


def flag_value(text: str) -> object:
    """A flag's value read as YAML, ``1e-3`` as a number too (as jsonargparse reads it;
    YAML 1.1 wants ``1.0e-3``)."""
    value = yaml.safe_load(text)
    return float(value) if isinstance(value, str) and _EXP.fullmatch(value) else value


def deep_update(base: dict, new: dict) -> dict:
    """``base`` with ``new``'s leaves put in (nested dicts merged, not replaced)."""
    out = dict(base)
    for k, v in new.items():
        out[k] = deep_update(out[k], v) if isinstance(v, dict) and isinstance(out.get(k),
                                                                              dict) else v
    return out


def changes(base: dict, new: dict, prefix: str = "") -> list[tuple[str, object, object]]:
    """(dotted key, old, new) for each leaf of ``new`` that differs from ``base``."""
    out = []
    for k, v in new.items():
        old = base.get(k) if isinstance(base, dict) else None
        if isinstance(v, dict) and isinstance(old, dict):
            out += changes(old, v, f"{prefix}{k}.")
        elif old != v:
            out.append((f"{prefix}{k}", old, v))
    return out


def parse_error_line(message: str) -> str:
    """jsonargparse's nested error (a Union's every alternative, the value given, ...) as
    the messages that matter, each after the flag it concerns: ``--model.model: Option
    'sizee' is not accepted``."""
    stack: list[tuple[int, str]] = []
    leaves: list[str] = []
    for raw in message.splitlines():
        text = raw.strip()
        if not text:
            continue
        indent = len(raw) - len(raw.lstrip())
        while stack and stack[-1][0] >= indent:
            stack.pop()
        key = _KEY.match(text)
        if key:
            stack.append((indent, key.group(2)))
            rest = text[key.end():].strip()
            if rest and not _SKIP.match(rest):
                leaves.append(f"--{'.'.join(k for _, k in stack)}: {rest}")
            continue
        flag = ".".join(k for _, k in stack)
        given = text.removeprefix("Given value: ") if text.startswith("Given value: ") else ""
        if given and leaves and len(given) <= 60 and not given.endswith(")"):
            leaves[-1] += f", got {given!r}"  # a plain value, not a Namespace(...) dump
            continue
        if _SKIP.match(text):
            continue
        text = text.removeprefix("- ")
        leaves.append(f"--{flag}: {text}" if flag else text)
    return "; ".join(dict.fromkeys(leaves)) or one_line(message)


def last_checkpoint(cfg) -> tuple[Path | None, str]:
    """(the newest ``last*.ckpt`` of the run that the parsed config ``cfg`` (a subcommand's)
    logs to, or None; where it looked and what is there, for the error)."""
    dirpath = (cfg.get("checkpoint") or {}).get("dirpath")
    trainer = cfg.get("trainer") or {}
    logger = trainer.get("logger")
    root = Path(trainer.get("default_root_dir") or "runs")
    if dirpath:
        base, pattern = Path(dirpath), "."
    elif logger is False:
        base, pattern = root, "checkpoints"
    else:  # a logger (CSV, TensorBoard: save_dir/name/version_*); Lightning's default name
        init = (logger.get("init_args") or {}) if hasattr(logger, "get") else {}
        base = Path(init.get("save_dir") or root) / str(init.get("name") or "lightning_logs")
        pattern = "*/checkpoints"
    files = [f for f in base.glob(f"{pattern}/last*.ckpt") if f.is_file()]
    if files:
        return max(files, key=lambda f: f.stat().st_mtime), ""
    versions = sorted(p.name for p in base.glob("*") if p.is_dir()) if base.is_dir() else []
    return None, (f"{base} (runs there: {', '.join(versions)}; none has one)" if versions else
                  f"{base} (no runs there)")


def with_tensorboard(loggers: list) -> list:
    """``loggers`` with a TensorBoard logger beside each run's CSV logger, writing into the
    same run directory (``<save_dir>/<name>/version_N/tensorboard``): ``tensorboard --logdir
    runs`` shows every stage, and checkpoints stay where the CSV logger puts them (the first
    logger names the directory)."""
    from lightning.pytorch.loggers import CSVLogger, TensorBoardLogger

    if any(isinstance(lg, TensorBoardLogger) for lg in loggers):
        return loggers
    extra = [TensorBoardLogger(lg.save_dir, name=lg.name, version=lg.version,
                               sub_dir="tensorboard", default_hp_metric=False)
             for lg in loggers if isinstance(lg, CSVLogger)]
    return list(loggers) + extra


class MemnavCLI(LightningCLI):
    def instantiate_trainer(self, **kwargs) -> L.Trainer:
        trainer = super().instantiate_trainer(**kwargs)
        # set here rather than as trainer defaults: they stay out of the saved config.yaml
        trainer.strategy.checkpoint_io = AtomicCheckpointIO()
        trainer.loggers = with_tensorboard(trainer.loggers)
        for k, cb in enumerate(trainer.callbacks):  # PPO's bar counts env steps
            if type(cb) is TQDMProgressBar:
                trainer.callbacks[k] = EnvStepProgressBar(cb.refresh_rate, cb.process_position)
        if not any(isinstance(cb, StopOnSignal) for cb in trainer.callbacks):
            trainer.callbacks.append(StopOnSignal())
        if self.subcommand == "fit" and trainer.is_global_zero:
            self.run_lock = RunLock(run_dir(trainer))  # a second fit into it is refused
        if self.subcommand == "fit" and trainer.world_size == 1 and not interrupt.installed():
            # from here, not from StopOnSignal.setup: random walks and expert data come first
            self.signal_handlers = interrupt.install(immediate=True)
        return trainer

    def parse_arguments(self, parser, args) -> None:
        # kept for ``_merge_ckpt_hparams``: flags given on the command line win over the
        # checkpoint's hyperparameters
        self._cli_args = list(sys.argv[1:] if args is None else
                              args if isinstance(args, (list, tuple)) else [])
        super().parse_arguments(parser, args)

    def _parse_ckpt_path(self) -> None:
        """Lightning's step after parsing: here, ``_merge_ckpt_hparams``, then the stage-2
        inputs (checkpoints, view size, option groups) checked under their flags, before
        anything runs (the seed's log line included) and before jsonargparse builds the
        modules and buries their errors in a Union dump."""
        self._resolve_last()
        self._merge_ckpt_hparams()
        sub = self.config.get("subcommand")
        check_config(self.config[sub] if sub else self.config)

    def _resolve_last(self) -> None:
        """``--ckpt_path last``: the newest ``last*.ckpt`` of this run's name (every version
        of ``save_dir/name``, or ``--checkpoint.dirpath``), not Lightning's reading, which
        looks in the new version's empty folder, warns and trains from scratch."""
        sub = self.config.get("subcommand")
        cfg = self.config[sub] if sub else self.config
        if cfg.get("ckpt_path") != "last":
            return
        found, where = last_checkpoint(cfg)
        if found is None:
            raise ValueError(f"--ckpt_path last: no last.ckpt under {where}; give the "
                             "checkpoint's path instead")
        print(f"--ckpt_path last: resuming from {found}", file=sys.stderr)
        cfg["ckpt_path"] = str(found)

    def _merge_ckpt_hparams(self) -> None:
        """As Lightning's ``_parse_ckpt_path`` (a checkpoint's hyperparameters override the
        config files), for modules whose hyperparameters are their grouped options
        (``PPOModule``) as well as for those Lightning recorded itself, except that:

        - the evaluation options (PPO's ``evaluation`` group) keep the values of the config
          and command line: they say how to test, not what was trained;
        - ``--model.*`` flags given on the command line win (resume with more DAgger rounds:
          ``--ckpt_path last.ckpt --model.imitation.dagger_rounds 3``); Lightning's own step
          would silently put the checkpoint's value back."""
        sub = self.config.get("subcommand")
        ckpt_path = self.config[sub].get("ckpt_path") if sub else None
        if not (ckpt_path and Path(ckpt_path).is_file()):
            return
        hparams = read_checkpoint(ckpt_path, "a checkpoint of a memnav run (last.ckpt)",
                                  "--ckpt_path").get("hyper_parameters") or {}
        model = self.config[sub].get("model")
        class_path = hparams.get("_class_path") or (model or {}).get("class_path")
        init = {k: v for k, v in hparams.items() if k not in ("_class_path", "_instantiator")}
        if not init or class_path is None:
            return
        if class_path.endswith("PPOModule") and "model" not in init:
            raise SystemExit(f"{ckpt_path}: a stage-2 checkpoint written before PPOModule's "
                             "options were grouped (model/ppo/task/workers/evaluation, issue "
                             "14); it cannot be resumed or tested by this version")
        keep = (model.get("init_args") or {}).get("evaluation") if model is not None else None
        if keep is not None:
            init["evaluation"] = keep
        flags = model_flags(getattr(self, "_cli_args", []))
        changed = [f"{k} {v0!r} -> {v1!r}" for k, v0, v1 in changes(init, flags)]
        if changed:
            print(f"--ckpt_path {ckpt_path}: the command line overrides the checkpoint's "
                  f"{', '.join(changed)}", file=sys.stderr)
        init = deep_update(init, flags)
        try:
            self.config = self.parser.parse_object(
                {sub: {"model": {"class_path": class_path, "init_args": init}}}, self.config)
        except ArgumentError as e:
            raise ValueError(f"--ckpt_path {ckpt_path}: its hyperparameters do not parse as "
                             f"this version's options: {parse_error_line(str(e))}") from e

    def add_arguments_to_parser(self, parser):
        # added as CLI callbacks, so a user's --trainer.callbacks cannot drop them; pictures
        # come first: their statistics go into the summary written after them
        parser.add_lightning_class_args(ReachabilityPictures, "pictures")
        parser.add_lightning_class_args(LearningCurve, "learning_curve")
        parser.add_lightning_class_args(RunSummary, "summary")
        parser.add_lightning_class_args(ModelCheckpoint, "checkpoint")
        parser.set_defaults({"checkpoint.save_last": True})


def config_files(argv: list[str]) -> list[str]:
    """The ``--config`` files of a command line, in order."""
    out = []
    for i, a in enumerate(argv):
        if a == "--config" and i + 1 < len(argv):
            out.append(argv[i + 1])
        elif a.startswith("--config="):
            out.append(a.split("=", 1)[1])
    return out


def check_config_file(path: str) -> None:
    """A ``--config`` file that jsonargparse would word without its name (an empty file:
    "Unexpected config"; a syntax error: ``"<unicode string>"``) is a ``ValueError`` naming
    it and the line; a missing file is left to jsonargparse, which names it."""
    p = Path(path)
    if not p.is_file():
        return
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ValueError(f"--config {path}: not valid YAML{at}: {e.problem or e.context}") from None
    except (yaml.YAMLError, UnicodeDecodeError) as e:
        raise ValueError(f"--config {path}: not valid YAML: {one_line(str(e))}") from None
    if data is None:
        raise ValueError(f"--config {path}: empty (no options in it)")
    if not isinstance(data, dict):
        raise ValueError(f"--config {path}: expected a mapping of options (trainer:, model:, "
                         f"...) at the top, got a {type(data).__name__}")


@one_line_errors
def main(args: list[str] | None = None) -> MemnavCLI:
    """The CLI on ``args`` (default ``sys.argv[1:]``); a bad input exits with one ``error:``
    line (``memnav.cli_errors``)."""
    argv = list(sys.argv[1:] if args is None else args)
    if argv == ["fit"]:  # no arguments at all: the main job, recipe `main`
        from memnav.recipes.main_job import main_job

        return main_job()
    if argv[:1] == ["fit"] and not any(a == "--config" or a.startswith("--config=") for a in argv):
        argv = ["fit", "--config", str(DEFAULT_CONFIG)] + argv[1:]  # stage 1's default + overrides
    for path in config_files(argv):
        check_config_file(path)
    sys.argv = sys.argv[:1]  # the arguments travel in ``args`` (possibly with the default)
    # no datamodule class: `data` is an optional subclass (PPO builds its own environments)
    handlers = {s: signal.getsignal(s) for s in interrupt.SIGNALS}  # the fit installs its own
    try:
        cli = MemnavCLI(L.LightningModule, None, subclass_mode_model=True, args=argv,
                        trainer_defaults={"default_root_dir": "runs"},
                        save_config_kwargs={"overwrite": True}, seed_everything_default=0,
                        parser_kwargs=PARSER_KWARGS)
    except ArgumentError as e:
        raise ValueError(parse_error_line(str(e))) from e
    except ValueError as e:
        if UNION_DUMP not in str(e):
            raise
        raise ValueError(parse_error_line(str(e))) from e
    except (interrupt.Interrupted, SIGTERMException) as e:  # StopOnSignal's checkpoint
        stopped = getattr(e, "memnav_interrupted", None) or interrupt.Interrupted(
            getattr(e, "signum", signal.SIGTERM))
        print(stopped.describe(), file=sys.stderr, flush=True)
        raise SystemExit(stopped.exit_code) from None
    except KeyboardInterrupt:  # Ctrl-C before the fit's handlers are in place
        print(interrupt.Interrupted(signal.SIGINT).describe(), file=sys.stderr, flush=True)
        raise SystemExit(128 + signal.SIGINT) from None
    finally:
        RunLock.release_all()
        interrupt.restore(handlers)
    trainer: L.Trainer = cli.trainer
    if trainer.is_global_zero and cli.subcommand:
        d = run_dir(trainer)
        print(f"\nrun directory: {d}")
        ckpt = trainer.checkpoint_callback
        if cli.subcommand == "fit" and ckpt is not None:
            if ckpt.best_model_path:
                print(f"  best checkpoint: {ckpt.best_model_path}")
            print(f"  last checkpoint: {ckpt.last_model_path}")
        print(f"  logs:            {d / 'metrics.csv'}")
        if (d / "pictures").exists():
            print(f"  pictures:        {d / 'pictures'}")
        print(f"  summary:         {d / 'summary.json'}")
    return cli
