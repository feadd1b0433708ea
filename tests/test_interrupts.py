"""Stopping a fit: SIGINT and SIGTERM write the last finished update's checkpoint and exit
within seconds with one line; ``--ckpt_path last`` resumes it; a second fit into a live run
directory is refused; a checkpoint that cannot be written is one line, with no hang."""

import csv
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).parents[1]
TINY = ["--config", "configs/ppo/cpu.yaml", "--model.ppo.num_envs", "2",
        "--model.ppo.rollout_steps", "8", "--model.model.size", "32", "--model.model.hidden",
        "32", "--model.model.head_hidden", "32", "--model.task.train_scenes", "2",
        "--trainer.enable_progress_bar", "false", "--trainer.enable_model_summary", "false",
        "--trainer.log_every_n_steps", "1",
        "--trainer.logger.init_args.flush_logs_every_n_steps", "1"]
"""A PPO fit small enough to start in seconds, with real env worker processes; one update
is ppo_epochs (2) x num_minibatches (2) = 4 optimiser steps."""


def _fit(out: Path, *extra: str, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "memnav.lit", "fit", *TINY,
                             "--trainer.logger.init_args.save_dir", str(out), *extra],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, **kw)


def _updates_logged(run: Path) -> int:
    f = run / "metrics.csv"
    if not f.exists():
        return 0
    return sum(1 for row in csv.DictReader(open(f)) if row.get("env_steps"))


def _wait_for_updates(p: subprocess.Popen, run: Path, n: int, timeout: float = 240) -> None:
    t0 = time.time()
    while _updates_logged(run) < n:
        assert p.poll() is None, p.communicate()[1][-3000:]
        assert time.time() - t0 < timeout, "the fit made no progress"
        time.sleep(0.2)


def _stop(p: subprocess.Popen, sig: int, group: bool) -> tuple[float, str]:
    """Sends ``sig`` (to the whole process group, as Ctrl-C does, or to the fit alone, as
    ``kill`` does); (seconds until it exited, its stderr)."""
    t0 = time.time()
    (os.killpg if group else os.kill)(p.pid, sig)
    try:
        _, err = p.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        pytest.fail(f"still running 60 s after {signal.Signals(sig).name}: {p.communicate()[1][-3000:]}")
    return time.time() - t0, err


@pytest.mark.parametrize("sig,group", [(signal.SIGINT, True), (signal.SIGTERM, False)],
                         ids=["ctrl-c", "kill"])
def test_a_signal_checkpoints_the_last_update_and_last_resumes_it(sig, group, tmp_path):
    run = tmp_path / "ppo_cpu" / "version_0"
    p = _fit(tmp_path)
    _wait_for_updates(p, run, 1)
    seconds, err = _stop(p, sig, group)
    assert p.returncode == 128 + sig, err[-3000:]
    assert seconds < 30, seconds
    assert "Traceback" not in err, err[-3000:]
    ckpt = run / "checkpoints" / "last.ckpt"
    last = err.strip().splitlines()[-1]
    assert last.startswith(f"{signal.Signals(sig).name}: stopped;") and str(ckpt) in last, last
    assert "--ckpt_path" in last
    state = torch.load(ckpt, weights_only=True)
    done = state["global_step"] // 4
    assert done >= 1 and state["memnav"]["updates"] == done
    # the env steps of the last finished update, not of the rollout cut short
    assert state["memnav"]["env_steps"] == done * 8 * 2

    # resume: `last` is the newest last.ckpt of this run's name, not the new version's
    resumed = _fit(tmp_path, "--ckpt_path", "last", "--trainer.max_steps",
                   str(state["global_step"] + 4))
    out, err2 = resumed.communicate(timeout=300)
    assert resumed.returncode == 0, err2[-3000:]
    assert f"--ckpt_path last: resuming from {ckpt}" in err2
    again = torch.load(tmp_path / "ppo_cpu" / "version_1" / "checkpoints" / "last.ckpt",
                       weights_only=True)
    assert again["global_step"] == state["global_step"] + 4
    assert again["memnav"]["env_steps"] == state["memnav"]["env_steps"] + 16


def test_last_with_no_checkpoint_fails_in_one_line_listing_the_runs(tmp_path):
    (tmp_path / "ppo_cpu" / "version_0").mkdir(parents=True)
    r = subprocess.run([sys.executable, "-m", "memnav.lit", "fit", *TINY, "--ckpt_path", "last",
                        "--trainer.logger.init_args.save_dir", str(tmp_path)], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    line = r.stderr.strip().splitlines()[-1]
    assert line.startswith("error: --ckpt_path last: no last.ckpt under")
    assert str(tmp_path / "ppo_cpu") in line and "version_0" in line


def test_a_second_fit_into_a_live_run_directory_is_refused(tmp_path):
    run = tmp_path / "ppo_cpu" / "version_0"
    holder = subprocess.Popen(  # a live fit's lock, held by another process
        [sys.executable, "-c", "import sys, time; from memnav.lit.run_lock import RunLock; "
         f"RunLock({str(run)!r}); print('held', flush=True); time.sleep(120)"],
        cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        r = subprocess.run([sys.executable, "-m", "memnav.lit", "fit", *TINY,
                            "--trainer.logger.init_args.save_dir", str(tmp_path),
                            "--trainer.logger.init_args.version", "0"], cwd=ROOT,
                           capture_output=True, text=True, timeout=120)
    finally:
        holder.kill()
        holder.wait()
    assert r.returncode == 2, r.stderr[-2000:]
    line = r.stderr.strip().splitlines()[-1]
    assert line == (f"error: {run}: another fit (pid {holder.pid}) is writing to this run "
                    "directory; wait for it, or give this one another "
                    "--trainer.logger.init_args.version (or name)")
    assert not (run / "metrics.csv").exists()  # refused before it wrote anything


def test_the_lock_goes_with_its_process(tmp_path):
    from memnav.lit.run_lock import RunLock

    run = tmp_path / "run"
    subprocess.run([sys.executable, "-c", "import os; from memnav.lit.run_lock import RunLock; "
                    f"RunLock({str(run)!r}); os._exit(9)"], cwd=ROOT, check=False, timeout=60)
    lock = RunLock(run)  # the dead owner's lock is gone
    with pytest.raises(ValueError, match=f"pid {os.getpid()}"):
        RunLock(run)
    lock.release()
    RunLock(run).release()


def _small_files(limit: int):
    def apply():  # a file may not grow past `limit`: writes fail as on a full disk
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return apply


def test_a_checkpoint_that_cannot_be_written_is_one_line_and_keeps_the_previous(tmp_path):
    run = tmp_path / "ppo_cpu" / "version_0"
    first = _fit(tmp_path, "--trainer.max_steps", "4", "--trainer.logger.init_args.version", "0",
                 "--model.workers.vector_context", "sync")
    first.communicate(timeout=300)
    assert first.returncode == 0
    ckpt = run / "checkpoints" / "last.ckpt"
    before = ckpt.read_bytes()
    # the run resumed: its next checkpoint (~5 MB) cannot be written under a 1 MB file limit
    p = _fit(tmp_path, "--trainer.max_steps", "8", "--trainer.logger.init_args.version", "0",
             "--model.workers.vector_context", "sync", "--ckpt_path", "last",
             preexec_fn=_small_files(2**20))
    try:
        _, err = p.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        pytest.fail("hung after the failed checkpoint write")
    assert p.returncode == 2, err[-3000:]
    line = err.strip().splitlines()[-1]
    assert line.startswith(f"error: {ckpt}: the checkpoint could not be written (File too large")
    assert line.endswith(f"the previous {ckpt.name} is intact"), line
    assert "Traceback" not in err, err[-3000:]
    assert ckpt.read_bytes() == before
    assert [f.name for f in ckpt.parent.iterdir()] == ["last.ckpt"]  # no temporary left


def test_a_signal_before_training_begins_stops_at_once_in_one_line(tmp_path):
    # stage 1 with a fresh cache spends its first seconds making random walks, before any
    # loop checks for a stop: the signal must stop it there, with nothing to checkpoint
    p = subprocess.Popen(
        [sys.executable, "-m", "memnav.lit", "fit", "--config", "configs/reachability_cpu.yaml",
         "--data.init_args.train_scenes", "2", "--data.init_args.val_scenes", "1",
         "--trainer.logger.init_args.save_dir", str(tmp_path / "runs"),
         "--trainer.enable_progress_bar", "false"], cwd=ROOT, stderr=subprocess.PIPE, text=True,
        stdout=subprocess.DEVNULL, start_new_session=True,
        env={**os.environ, "MEMNAV_CACHE": str(tmp_path / "cache")})
    said = []
    for line in p.stderr:  # the trainer is being made; the walks start a moment later
        said.append(line)
        if line.startswith("TPU available"):
            break
    time.sleep(2)
    seconds, err = _stop(p, signal.SIGINT, group=True)
    assert p.returncode == 130, "".join(said) + err[-3000:]
    assert seconds < 10, seconds
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err[-3000:]
    assert err.strip().splitlines()[-1] == ("SIGINT: stopped before the first update; nothing "
                                            "to checkpoint or resume")
    assert not list((tmp_path / "runs").rglob("*.ckpt"))
