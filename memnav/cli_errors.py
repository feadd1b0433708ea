"""One line per bad input at the command line: ``error: <message>`` on stderr, exit code 2.

The project's validation errors already name the file, field or flag and what to do; the
20–95 lines of traceback above them only bury that line. Every entry point's ``main`` is
therefore wrapped in ``one_line_errors``. ``MEMNAV_DEBUG=1`` in the environment, or
``--debug`` anywhere on the command line (removed before ``main`` parses it), re-raises
instead, so the traceback shows.

What counts as the user's error (``USER_ERRORS``): ``ValueError`` (bad values, files and
flags), ``OSError`` (missing or unreadable files, a full disk), ``MemnavError`` (the
project's own classes, e.g. no working OpenGL backend) and ``SystemExit`` with a message
string (``raise SystemExit("...")``, as ``memnav.eval`` always did). Anything else is a bug
and keeps its traceback.
"""

from __future__ import annotations

import functools
import os
import sys
from typing import Callable, TypeVar

EXIT_CODE = 2
"""The exit status of a refused input (argparse's for a bad command line)."""
DEBUG_ENV = "MEMNAV_DEBUG"
DEBUG_FLAG = "--debug"

F = TypeVar("F", bound=Callable)


class MemnavError(Exception):
    """Base of the project's errors caused by input or set-up, not by a bug."""


USER_ERRORS: tuple[type[BaseException], ...] = (ValueError, OSError, MemnavError)


class ErrorExit(SystemExit):
    """The exit after ``error: <message>`` was printed: status ``EXIT_CODE``, and ``str()`` the
    message, so in-process callers (tests) can match it as they would ``SystemExit(msg)``."""

    def __init__(self, message: str):
        super().__init__(EXIT_CODE)
        self.message = message

    def __str__(self) -> str:
        return self.message


def debug_enabled() -> bool:
    """Whether tracebacks are wanted (``MEMNAV_DEBUG`` set to anything but '', '0', 'false')."""
    return os.environ.get(DEBUG_ENV, "").strip().lower() not in ("", "0", "false", "no")


def one_line(message: str) -> str:
    """``message`` on one line: its non-empty lines, stripped, joined by '; '."""
    lines = [line.strip() for line in str(message).splitlines() if line.strip()]
    return "; ".join(lines) or "(no message)"


def exit_with(message: str) -> ErrorExit:
    """Prints ``error: <message>`` (one line) to stderr; returns the ``ErrorExit`` to raise."""
    text = one_line(message)
    if text.startswith("error: "):
        text = text[len("error: "):]
    print(f"error: {text}", file=sys.stderr, flush=True)
    return ErrorExit(text)


def _strip_debug(argv: list[str]) -> tuple[list[str], bool]:
    """``argv`` without ``--debug`` (before a ``--`` terminator), and whether it was there."""
    end = argv.index("--") if "--" in argv else len(argv)
    kept = [a for a in argv[:end] if a != DEBUG_FLAG] + argv[end:]
    return kept, len(kept) != len(argv)


def one_line_errors(main: F) -> F:
    """Wraps an entry point ``main(argv: list[str] | None = None)``: the user's errors
    (``USER_ERRORS``, ``SystemExit("message")``) become one ``error:`` line on stderr and
    ``SystemExit(2)``; ``--debug`` or ``MEMNAV_DEBUG=1`` lets them through with their
    traceback. ``argv=None`` reads ``sys.argv[1:]``; exits with a status (``--help``,
    argparse's own usage errors, a nested wrapped ``main``) pass unchanged."""

    @functools.wraps(main)
    def wrapper(argv: list[str] | None = None, *args, **kwargs):
        argv, flag = _strip_debug(list(sys.argv[1:] if argv is None else argv))
        debug = flag or debug_enabled()
        try:
            return main(argv, *args, **kwargs)
        except ErrorExit:
            raise  # already reported (a wrapped main calling another)
        except SystemExit as e:
            if debug or not isinstance(e.code, str):
                raise
            raise exit_with(e.code) from None
        except USER_ERRORS as e:
            if debug:
                raise
            raise exit_with(str(e) or type(e).__name__) from None

    return wrapper  # type: ignore[return-value]
