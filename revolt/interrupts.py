"""Stop signals (SIGINT, SIGTERM, SIGHUP) as exceptions, and the moments they wait for.

A command stops the same way whichever of the three arrives: as a ``KeyboardInterrupt``
(:class:`~revolt.errors.Terminated` for SIGTERM, :class:`~revolt.errors.HungUp` for
SIGHUP), so that every clean-up written for Ctrl-C runs. Some steps must not be cut in
two: a store transaction and the status change around it. :func:`deferred` holds a stop
signal back until such a step is done, then raises it; without that, an exception raised
between a database commit and the code that records it can leave a run marked
``running`` that nothing runs.

Worker processes must not see the signals a terminal sends to the whole process group:
:func:`blocked` keeps them pending while a child is started, so that it inherits them
blocked, and the child ignores them (:func:`ignore_in_child`) before letting them
through. Only the main thread can handle signals; elsewhere these helpers do nothing.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any, NoReturn

from revolt.errors import HungUp, Terminated

__all__ = [
    "STOP_SIGNALS",
    "blocked",
    "deferred",
    "exit_quietly_on_stop",
    "ignore_in_child",
    "raise_on_stop",
    "restore",
    "stop_line",
    "stops_raise",
]

#: The signals that stop a command, and the exit code of each (128 + its number).
STOP_SIGNALS: dict[int, int] = {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGHUP: 129}
_WORDS: dict[int, str] = {
    signal.SIGINT: "Interrupted",
    signal.SIGTERM: "Terminated",
    signal.SIGHUP: "Hung up",
}

Handler = Callable[[int, FrameType | None], Any] | int | None


def stop_line(exc: KeyboardInterrupt) -> tuple[str, int]:
    """The word a stopped command prints and its exit code: ``("Terminated", 143)``."""
    if isinstance(exc, HungUp):
        return _WORDS[signal.SIGHUP], STOP_SIGNALS[signal.SIGHUP]
    if isinstance(exc, Terminated):
        return _WORDS[signal.SIGTERM], STOP_SIGNALS[signal.SIGTERM]
    return _WORDS[signal.SIGINT], STOP_SIGNALS[signal.SIGINT]


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _raise_terminated(_signum: int, _frame: FrameType | None) -> NoReturn:
    # A second SIGTERM must not cut short the clean-up the first one started.
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise Terminated


def _raise_hung_up(_signum: int, _frame: FrameType | None) -> NoReturn:
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    raise HungUp


_RAISING: dict[int, Handler] = {
    signal.SIGINT: signal.default_int_handler,
    signal.SIGTERM: _raise_terminated,
    signal.SIGHUP: _raise_hung_up,
}


def raise_on_stop() -> dict[int, Handler]:
    """Make each stop signal raise its exception; return the handlers it replaced."""
    if not _main_thread():
        return {}
    return {number: signal.signal(number, handler) for number, handler in _RAISING.items()}


def restore(previous: dict[int, Handler]) -> None:
    """Put back handlers that :func:`raise_on_stop` (or another helper) replaced."""
    for number, handler in previous.items():
        signal.signal(number, handler if handler is not None else signal.SIG_DFL)


@contextmanager
def stops_raise() -> Iterator[None]:
    """:func:`raise_on_stop` for the block only (a command run inside a test process)."""
    previous = raise_on_stop()
    try:
        yield
    finally:
        restore(previous)


def _exit_now(signum: int, _frame: FrameType | None) -> NoReturn:
    sys.stderr.write(f"{_WORDS[signum]}\n")
    sys.stderr.flush()
    os._exit(STOP_SIGNALS[signum])


def exit_quietly_on_stop() -> None:
    """Until a command runs (imports) or once it is done, a stop signal just ends the
    process: one line, its exit code, no traceback. Nothing has been written then."""
    if _main_thread():
        for number in STOP_SIGNALS:
            signal.signal(number, _exit_now)


@contextmanager
def deferred() -> Iterator[None]:
    """Hold stop signals back while the block runs; the first one is raised after it.

    Nested blocks pass a held signal outwards; a signal whose handler was the default
    action (or ignored) gets that action once the outermost block ends.
    """
    if not _main_thread():
        yield
        return
    pending: list[int] = []

    def hold(signum: int, _frame: FrameType | None) -> None:
        pending.append(signum)

    previous = {number: signal.signal(number, hold) for number in STOP_SIGNALS}
    try:
        yield
    finally:
        restore(previous)
        if pending:
            _deliver(pending[0], previous[pending[0]])


def _deliver(signum: int, handler: Handler) -> None:
    if callable(handler):
        handler(signum, None)
    elif handler in (signal.SIG_DFL, None):
        os.kill(os.getpid(), signum)


@contextmanager
def blocked() -> Iterator[None]:
    """Keep stop signals pending while the block runs (a child started in it inherits
    them blocked); they arrive, in this process, once it ends."""
    if not _main_thread():
        yield
        return
    before = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, before)


def ignore_in_child() -> None:
    """In a worker started under :func:`blocked`: ignore the stop signals, then let them
    through (the ones that arrived while it started are dropped)."""
    for number in STOP_SIGNALS:
        signal.signal(number, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
