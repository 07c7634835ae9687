"""SIGINT, SIGTERM and SIGHUP: a run stops between two steps, what it has is written, and
the process ends with 128 + the signal number (130, 143, 129) and one line, never a
traceback.

A signal must never raise an exception inside an FMU: PythonFMU's C++ call would see a
Python exception in the middle of a step and crash the process. So there are two ways a
signal is taken:

* in a *deferred* section (:func:`deferred`: around everything that calls into FMUs, and
  around the writing of results) the signal is only recorded; the code in the section
  looks at :data:`RECEIVED` between steps and stops on its own (the master, the batch
  loops), and the caller then writes what was done;
* anywhere else in the command line (after :func:`install`) the signal raises
  :class:`Interrupted`, which the front end turns into its one line and exit code;
  before the command line's own code has been imported (the imports take about a
  second) it ends the process at once, as nothing needs cleaning up yet.

After the first :class:`Interrupted`, later signals are only recorded (the code that
handles it is not interrupted again); a third signal ends the process at once (for a
write that takes too long); what is on disk then is still consistent (see
:mod:`auv_cosim.report.output`).

Used as a library (without :func:`install`), :func:`deferred` puts recording handlers in
place for its duration in the main thread and restores the previous ones afterwards.
"""
from __future__ import annotations

import os
import signal
import sys
import threading
from contextlib import contextmanager
from typing import Iterator

#: The signals taken: interrupt (Ctrl-C), terminate (kill, docker stop, batch systems), hang-up.
SIGNALS = tuple(s for s in (getattr(signal, n, None) for n in ("SIGINT", "SIGTERM", "SIGHUP")) if s is not None)
#: Signal numbers received so far, in order (empty: none). Checked between steps.
RECEIVED: list[int] = []
#: Signals in one deferred section after which the process ends at once.
_FORCE_AFTER = 3

_state = {"mode": "library", "depth": 0, "raised": False}
_PREVIOUS: list[dict[int, object]] = []


class Interrupted(BaseException):
    """A signal asked the process to stop (raised outside deferred sections)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum

    def __str__(self) -> str:
        return f"interrupted by {describe(self.signum)}"


def name(signum: int) -> str:
    """``SIGTERM`` for 15."""
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def number(signal_name: str) -> int:
    """15 for ``SIGTERM``."""
    return int(signal.Signals[signal_name])


def describe(signum: int) -> str:
    """How a message names the signal: ``the user (Ctrl-C)`` for SIGINT, else its name."""
    return "the user (Ctrl-C)" if signum == signal.SIGINT else name(signum)


def exit_code(signum: int) -> int:
    """The shell's exit code for a process ended by ``signum``: 128 + signum."""
    return 128 + int(signum)


def interrupted() -> int | None:
    """The first signal received, or None."""
    return RECEIVED[0] if RECEIVED else None


def _say_and_exit(signum: int, how: str) -> None:
    try:
        os.write(2, f"auv-cosim: {how} by {describe(signum)}\n".encode())
    finally:
        os._exit(exit_code(signum))


def _handler(signum: int, frame: object) -> None:
    RECEIVED.append(signum)
    if _state["mode"] == "startup":
        _say_and_exit(signum, "interrupted")
    if len(RECEIVED) >= _FORCE_AFTER:
        _say_and_exit(signum, "stopped at once")
    if _state["depth"] == 0 and not _state["raised"]:
        _state["raised"] = True  # once: the code handling it is not interrupted again
        raise Interrupted(signum)


def install(mode: str = "startup") -> None:
    """Take the signals for the whole process (the command line's front end).

    ``startup``: a signal ends the process at once with one line (during the imports);
    ``running``: a signal raises :class:`Interrupted` outside deferred sections.
    """
    if mode not in ("startup", "running"):
        raise ValueError(f"unknown signal mode {mode!r}")
    _state["mode"] = mode
    for s in SIGNALS:
        signal.signal(s, _handler)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextmanager
def deferred() -> Iterator[list[int]]:
    """A section in which signals are only recorded in :data:`RECEIVED` (yielded).

    Without :func:`install` (library use), recording handlers are installed for the
    section in the main thread and the previous handlers restored after it; the signals
    received in the section are then forgotten at its end (the caller has seen them).
    Outside the main thread nothing can be installed and the section changes nothing.
    """
    library = _state["mode"] == "library"
    if library and not _main_thread():
        yield RECEIVED
        return
    if library and _state["depth"] == 0:
        _PREVIOUS.append({s: signal.signal(s, _handler) for s in SIGNALS})
    _state["depth"] += 1
    try:
        yield RECEIVED
    finally:
        _state["depth"] -= 1
        if library and _state["depth"] == 0:
            for s, previous in _PREVIOUS.pop().items():
                signal.signal(s, previous)
            RECEIVED.clear()


def pending_or_raise() -> None:
    """Raise :class:`Interrupted` if a signal was received (for loops outside deferred
    sections that should not start another piece of work)."""
    if RECEIVED and _state["mode"] != "library":
        raise Interrupted(RECEIVED[0])


def flush_streams() -> None:
    """Flush stdout and stderr, ignoring a closed pipe."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass


__all__ = ["SIGNALS", "RECEIVED", "Interrupted", "name", "number", "describe", "exit_code", "interrupted", "install",
           "deferred", "pending_or_raise", "flush_streams"]
