"""Running one planned stage: the commands of its kind, its outputs and its manifest.

- ``fit``: ``python -m memnav.lit fit --config DIR/config.yaml`` (the resolved config with
  the inputs' paths filled in and the logger pointed into the stage directory). Outputs:
  ``best`` (the best checkpoint, else the last) and ``last``. A stage cut short (killed, a
  crash) resumes from its newest ``last.ckpt`` into a new attempt directory
  (``attempt0``, ``attempt1``, ...: Lightning deletes a reused directory's ``metrics.csv``).
- ``test``: ``python -m memnav.eval run --agent policy:CKPT`` of a fit stage's last
  checkpoint on a protocol (``configs/eval/``), ``shards`` processes over whole houses
  (``options``: more flags of ``run``, e.g. ``device: cuda``; ``inputs``: flags given an
  earlier stage's output, e.g. ``{veto_detector: near_goal.best}``); output ``episodes``,
  pooled.
- ``baselines``: ``python -m memnav.eval run`` for each method on a protocol; one output per
  method.
- ``blind``: ``python -m memnav.eval blind``: the best blind walkers of the protocol's
  episodes (``blind``).
- ``check``: ``python -m memnav.eval heldout``: a fit stage's last checkpoint against the
  best blind walker on the protocol's episodes (``check``: the main job's held-out check).

A stage reads only outputs named by ``done`` manifests of the stages it needs (never a
directory by its name), and holds ``DIR/.stage.lock`` while it runs: a second runner that
needs it waits, then finds it done.
"""

from __future__ import annotations

import copy
import fcntl
import json
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import yaml

from memnav import interrupt
from memnav.cli_errors import MemnavError
from memnav.eval.protocol import Protocol
from memnav.recipes import manifest as mf
from memnav.recipes.compose import get_dotted, set_dotted
from memnav.recipes.plan import Plan, PlannedStage
from memnav.recipes.recipe import fill


class StageFailed(MemnavError):
    """A stage's command failed; the message names the stage, the status and its log."""


def output_path(plan: Plan, name: str, output: str, reader: str) -> Path:
    """Stage ``name``'s ``output`` file, from its done manifest (``reader`` names who needs
    it in the error when the stage has not finished)."""
    producer = plan.stage(name)
    m = mf.read_manifest(producer.dir)
    if m is None or m.get("key") != producer.key or m.get("status") != "done":
        raise StageFailed(f"{reader}: needs stage {name} ({producer.dir}), which has not finished")
    return Path(m["outputs"][output]["path"])


def input_paths(plan: Plan, stage: PlannedStage) -> dict[str, Path]:
    """Each input option's file, from the producing stage's done manifest."""
    return {option: output_path(plan, name, output, f"stage {stage.name}")
            for option, (name, output) in stage.inputs.items()}


def _flags(options: dict) -> list[str]:
    """``{"a.b": 1, "size": 64}`` as ``--a.b 1 --size 64`` (lists as YAML flow)."""
    out = []
    for k, v in options.items():
        out += [f"--{k}", yaml.safe_dump(v, default_flow_style=True).strip().removesuffix("...")
                .strip() if not isinstance(v, str) else v]
    return out


def _run(cmds: list[list[str]], log: Path, echo: bool, env: dict | None = None) -> None:
    """The commands at once (shards), their output appended to ``log`` (and echoed);
    a failure is a ``StageFailed`` naming the command's status and the log. Ctrl-C reaches
    the commands through the terminal's process group (each fit checkpoints and stops on
    its own); a SIGTERM sent to this process alone is passed on to them. Either way this
    waits for them, then raises ``Interrupted``."""
    received: list[int] = []
    procs: list[subprocess.Popen] = []

    def on_signal(signum, frame):
        received.append(signum)
        if signum == signal.SIGTERM:
            for p in procs:
                if p.poll() is None:
                    p.send_signal(signum)

    main_thread = threading.current_thread() is threading.main_thread()
    previous = {s: signal.signal(s, on_signal) for s in interrupt.SIGNALS} if main_thread else {}
    try:
        with open(log, "a") as f:
            for c in cmds:
                f.write(f"$ {' '.join(c)}\n")
            f.flush()
            procs += [subprocess.Popen(c, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                       text=True, env=env, bufsize=1) for c in cmds]
            lock = threading.Lock()

            def drain(p: subprocess.Popen) -> None:
                # one reader per process: a pipe left unread would stall its shard when full
                for line in p.stdout:
                    with lock:
                        f.write(line)
                        if echo:
                            sys.stdout.write(line)

            readers = [threading.Thread(target=drain, args=(p,), daemon=True) for p in procs]
            for t in readers:
                t.start()
            for p, t in zip(procs, readers):
                p.wait()
                t.join()
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
    if received:
        raise interrupt.Interrupted(received[0])
    failed = [(c, p.returncode) for c, p in zip(cmds, procs) if p.returncode != 0]
    if failed:
        c, rc = failed[0]
        tail = log.read_text(errors="replace").strip().splitlines()[-1:]
        raise StageFailed(f"`{' '.join(c[2:5])} ...` exited with status {rc}; log: {log}"
                          + (f"; its last line: {tail[0]}" if tail else ""))


def _newest_last(stage: PlannedStage) -> tuple[int, Path] | None:
    """(attempt number, path) of the newest attempt's ``last.ckpt``; None: none has one."""
    found = sorted((int(p.parts[-3].removeprefix("attempt")), p)
                   for p in stage.dir.glob("attempt*/checkpoints/last.ckpt"))
    return found[-1] if found else None


def _fit(plan: Plan, stage: PlannedStage, inputs: dict[str, Path], log: Path, echo: bool
         ) -> tuple[dict[str, Path], dict]:
    config = fill(copy.deepcopy(stage.spec["config"]), {"out": plan.out}, stage.name)
    for option, path in inputs.items():
        set_dotted(config, option, str(path))
    newest = _newest_last(stage)
    # the attempt after the newest with a checkpoint (every rank of a launch agrees on it)
    attempt, resume = (0, None) if newest is None else (newest[0] + 1, newest[1])
    if get_dotted(config, "trainer.logger") in (None, True):
        set_dotted(config, "trainer.logger", {"class_path": "lightning.pytorch.loggers.CSVLogger"})
    logger = get_dotted(config, "trainer.logger")
    logger["init_args"] = {**logger.get("init_args", {}), "save_dir": str(stage.dir), "name": "",
                           "version": f"attempt{attempt}"}
    path = stage.dir / "config.yaml"
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    cmd = [sys.executable, "-m", "memnav.lit", "fit", "--config", str(path)]
    if resume is not None:
        cmd += ["--ckpt_path", str(resume)]
    _run([cmd], log, echo)
    run = stage.dir / f"attempt{attempt}"
    summary = json.loads((run / "summary.json").read_text()) if (run / "summary.json").exists() \
        else {}
    last = run / "checkpoints" / "last.ckpt"
    if not last.exists():
        raise StageFailed(f"stage {stage.name}: the fit ended without {last}")
    best = Path(summary.get("best_checkpoint") or last)
    return {"best": best, "last": last}, {"resumed_from": str(resume) if resume else None,
                                          "run": str(run)}


def _protocol(stage: PlannedStage) -> Protocol:
    return Protocol(**{**stage.spec["protocol"],
                       "difficulties": tuple(stage.spec["protocol"]["difficulties"])})


def _protocol_file(stage: PlannedStage) -> Path:
    """The stage's protocol as a file in its directory: the very one of its key."""
    return _protocol(stage).write(stage.dir)


def _pool(files: list[Path], out: Path, log: Path) -> None:
    _run([[sys.executable, "-m", "memnav.eval", "pool", "--episodes", *map(str, files),
           "--out", str(out)]], log, echo=False)


def _eval_run(stage: PlannedStage, agent: str, out: Path, options: dict, log: Path,
              echo: bool) -> Path:
    """``python -m memnav.eval run``: ``agent`` on the stage's protocol in ``shards`` processes;
    its pooled episodes (trajectories dropped) become ``out``."""
    from memnav.eval.run import run_flags  # here: `show` stays free of the renderer's imports

    run = out.with_suffix("")  # e.g. DIR/sptm.json's run in DIR/sptm/
    _run([[sys.executable, "-m", "memnav.eval", "run", "--agent", agent,
           "--protocol", str(_protocol_file(stage)), "--workers", str(stage.spec["shards"]),
           "--out", str(run), *run_flags(options)]], log, echo)
    _pool([run / "episodes.json"], out, log)
    return out


def _test(plan: Plan, stage: PlannedStage, inputs: dict[str, Path], log: Path, echo: bool
          ) -> tuple[dict[str, Path], dict]:
    flags = {k: str(v) for k, v in inputs.items() if k != "ckpt_path"}  # e.g. veto_detector
    return {"episodes": _eval_run(stage, f"policy:{inputs['ckpt_path']}",
                                  stage.dir / "episodes.json",
                                  {**stage.spec["options"], **flags}, log, echo)}, {}


def _baselines(plan: Plan, stage: PlannedStage, inputs: dict[str, Path], log: Path, echo: bool
               ) -> tuple[dict[str, Path], dict]:
    options = {**stage.spec["options"], **{k: str(v) for k, v in inputs.items()},
               "workdir": str(stage.dir)}
    return {m: _eval_run(stage, m, stage.dir / f"{m}.json", options, log, echo)
            for m in stage.spec["methods"]}, {}


def _blind(plan: Plan, stage: PlannedStage, inputs: dict[str, Path], log: Path, echo: bool
           ) -> tuple[dict[str, Path], dict]:
    out = stage.dir / "blind.json"
    _run([[sys.executable, "-m", "memnav.eval", "blind", *_protocol(stage).eval_flags(),
           "--out", str(out)]], log, echo)
    return {"blind": out}, {}


def _protocol_name(stage: PlannedStage) -> dict:
    """The protocol's name for a stamp, as ``memnav.eval run`` names it in the file (whose
    ``protocol_fields`` hold the fields)."""
    spec = stage.spec.get("protocol")
    return {"protocol": spec["name"]} if isinstance(spec, dict) and spec.get("name") else {}


def _stamp(path: Path, provenance: dict) -> None:
    """An episodes file (a JSON mapping with ``episodes``) gets its ``provenance``."""
    if path.suffix != ".json":
        return
    from memnav.eval.episodes_file import write_episodes

    data = json.loads(path.read_text())
    if isinstance(data, dict) and "episodes" in data:
        # what the file says of itself (agent, checkpoint, protocol) and the recipe's part
        write_episodes(path, {**data, "provenance": {**(data.get("provenance") or {}),
                                                     **provenance}}, data["episodes"])


def _check(plan: Plan, stage: PlannedStage, inputs: dict[str, Path], log: Path, echo: bool
           ) -> tuple[dict[str, Path], dict]:
    protocol = _protocol_file(stage)
    out = stage.dir / "check.json"
    _run([[sys.executable, "-m", "memnav.eval", "heldout", "--ckpt", str(inputs["ckpt_path"]),
           "--protocol", str(protocol), "--out", str(out), "--pictures",
           str(stage.dir / "pictures"),
           *(["--sample"] if stage.spec["sample"] else [])]], log, echo)
    return {"check": out}, {}


KINDS = {"fit": _fit, "test": _test, "baselines": _baselines, "blind": _blind, "check": _check}


def _rank() -> int:
    """This process's rank under a launcher (SLURM's srun, torchrun); 0 alone."""
    for var in ("SLURM_PROCID", "RANK", "LOCAL_RANK"):
        if os.environ.get(var, "").isdigit():
            return int(os.environ[var])
    return 0


def execute(plan: Plan, stage: PlannedStage, echo: bool = True) -> str:
    """Runs ``stage`` unless a finished copy exists; returns ``cached``, ``ran`` or
    ``resumed``. Its manifest records the run; a failure is recorded, then raised."""
    stage.dir.mkdir(parents=True, exist_ok=True)
    lead = _rank() == 0  # under srun every task runs this: one DDP fit, one manifest
    with open(stage.dir / ".stage.lock", "a+") as lock:
        try:
            if lead:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            print(f"stage {stage.name}: another runner is running it ({stage.dir}); waiting",
                  file=sys.stderr, flush=True)
            fcntl.flock(lock, fcntl.LOCK_EX)
        if stage.status() == "done":
            return "cached"
        inputs = input_paths(plan, stage)
        base = {"stage": stage.name, "kind": stage.kind, "key": stage.key,
                "recipe": plan.recipe.name, "recipe_file": str(plan.recipe.path),
                "seed": plan.seed, "spec": stage.spec,
                "inputs": {k: {"stage": stage.inputs[k][0], "output": stage.inputs[k][1],
                               "key": plan.stage(stage.inputs[k][0]).key, "path": str(p),
                               "sha256": mf.file_digest(p)} for k, p in inputs.items()}}
        record = mf.started(base)
        if lead:
            mf.write_manifest(stage.dir, record)
        log = stage.dir / "log.txt"
        print(f"stage {stage.name} ({stage.kind}, {stage.key}): running; log {log}",
              file=sys.stderr, flush=True)
        try:
            outputs, extra = KINDS[stage.kind](plan, stage, inputs, log, echo)
        except BaseException as e:
            if lead:
                status = "stopped" if isinstance(e, interrupt.Interrupted) else "failed"
                mf.write_manifest(stage.dir, mf.ended(record, status, error=str(e)))
            raise
        if lead:
            for path in outputs.values():
                _stamp(path, {"recipe": plan.recipe.name, "seed": plan.seed, "stage": stage.name,
                              "key": stage.key, **_protocol_name(stage),
                              "inputs": {k: v["key"] for k, v in base["inputs"].items()},
                              "git": record["git"]})
            mf.write_manifest(stage.dir, mf.ended({**record, **extra}, "done", outputs))
        return "resumed" if extra.get("resumed_from") else "ran"
