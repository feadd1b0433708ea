"""Stopping a run on SIGINT (Ctrl-C) or SIGTERM (``kill``, a scheduler) at a safe point.

The handler only records the signal; the long loops (a PPO rollout, a DAgger collection
round, Lightning's batches) call ``check()`` at each step, which raises ``Interrupted``
there, and ``memnav.lit.callbacks.StopOnSignal`` then writes the checkpoint of the last
finished update, closes the env workers and lets the command exit with one line and status
``128 + signal`` (130 for SIGINT, 143 for SIGTERM). A second Ctrl-C raises
``KeyboardInterrupt`` at once, without a checkpoint. Env workers ignore SIGINT
(``ignore_sigint``): Ctrl-C reaches the whole process group, and a worker killed mid-step
would only print a traceback and leave its step unfinished. Installed with
``immediate=True`` (``python -m memnav.lit fit`` does so before the trainer sets up: random
walks, expert data, env workers), a signal raises ``Interrupted`` at once, with nothing to
checkpoint, until ``safe_points()`` says the loops have begun calling ``check``.
"""

from __future__ import annotations

import os
import signal
import sys
import threading

SIGNALS = (signal.SIGINT, signal.SIGTERM)
_requested: int | None = None
_active = False  # Lightning may put ``_handler`` back after ``restore``: it then acts as default
_immediate = False  # before training begins no loop calls ``check``: stop at once


class Interrupted(Exception):
    """A run stopped at a safe point by ``signum``; ``checkpoint`` is the file written for
    it (None: none could be), ``resume`` the command line that goes on from it."""

    def __init__(self, signum: int, checkpoint: str | None = None, resume: str | None = None):
        super().__init__(f"stopped by {signal.Signals(signum).name}")
        self.signum, self.checkpoint, self.resume = signum, checkpoint, resume

    @property
    def exit_code(self) -> int:
        return 128 + int(self.signum)

    def describe(self) -> str:
        """The one line the command prints as it exits."""
        name = signal.Signals(self.signum).name
        if self.checkpoint is None:
            return f"{name}: stopped before the first update; nothing to checkpoint or resume"
        tail = f"; resume: {self.resume}" if self.resume else ""
        return f"{name}: stopped; checkpoint of the last finished update: {self.checkpoint}{tail}"


def requested() -> int | None:
    """The signal received since ``install`` (None: none)."""
    return _requested


def check() -> None:
    """Raises ``Interrupted`` if a stop was requested: call it where stopping is safe."""
    if _requested is not None:
        raise Interrupted(_requested)


def request(signum: int) -> None:
    """Records a stop (what the handler does; tests and callers may call it directly)."""
    global _requested
    if _requested == signal.SIGINT and signum == signal.SIGINT:
        raise KeyboardInterrupt  # Ctrl-C twice: stop now
    if _requested is None:
        _requested = signum
        more = " (Ctrl-C again: at once, no checkpoint)" if signum == signal.SIGINT else ""
        when = "now" if _immediate else f"at the end of the running step{more}"
        print(f"\n{signal.Signals(signum).name}: stopping {when}", file=sys.stderr, flush=True)


def _handler(signum, frame) -> None:
    if _active and _immediate and _requested is None:
        request(signum)
        raise Interrupted(signum)
    if _active:
        request(signum)
    elif signum == signal.SIGINT:
        raise KeyboardInterrupt
    else:  # the default action: die by this signal
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)


def clear() -> None:
    global _requested
    _requested = None


def install(immediate: bool = False) -> dict | None:
    """Records SIGINT and SIGTERM (``request``) from now on (``immediate``: and raises
    ``Interrupted`` until ``safe_points``); returns the previous handlers for ``restore``.
    Outside the main thread, where Python allows no handler: None."""
    if threading.current_thread() is not threading.main_thread():
        return None
    global _active, _immediate
    clear()
    _active, _immediate = True, immediate
    return {s: signal.signal(s, _handler) for s in SIGNALS}


def installed() -> bool:
    """Whether ``install``'s handlers are in place."""
    return _active


def safe_points() -> None:
    """The loops call ``check`` from now on: a signal only records a stop."""
    global _immediate
    _immediate = False


def restore(previous: dict | None) -> None:
    """The handlers ``install`` replaced, back (None: nothing to do)."""
    global _active, _immediate
    if previous is not None:
        _active = _immediate = False
        clear()  # a later loop in this process must not stop for this run's signal
    for s, h in (previous or {}).items():
        signal.signal(s, h)


def ignore_sigint() -> None:
    """In an env worker: Ctrl-C is the parent's to handle (it stops the workers itself)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
