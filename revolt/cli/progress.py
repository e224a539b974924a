"""Progress output for long commands: a Rich live table on a terminal, plain lines otherwise.

Cron and CI logs get one timestamped line per committed generation; a terminal gets one
line per run that updates in place.

The live table redraws itself by moving the cursor up over its last drawing, so anything
else written to the terminal meanwhile would leave stale copies behind. Evaluation
workers are separate processes whose C libraries (PyBullet's start-up banner, its
warnings) write straight to file descriptors 1 and 2, past Python and Rich. While the
table is live, :class:`_OutputRelay` points those descriptors at a pipe and prints what
comes through it above the table, so nothing is lost and the display stays whole.
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading
import time
from types import TracebackType
from typing import IO

from rich.console import Console
from rich.live import Live
from rich.table import Table
from rich.text import Text

from revolt.cli.tables import Column, fitted_table
from revolt.meter import Progress

# The live table's columns; rank 0 always shows, higher ranks are left out first when the
# terminal is narrow.
_COLUMNS = (
    Column("experiment"),
    Column("rep", justify="right"),
    Column("status"),
    Column("generation", "gen", justify="right"),
    Column("batch", rank=1),
    Column("evals/s", rank=3, justify="right"),
    Column("reused", rank=4, justify="right"),
    Column("best speed", "speed", rank=2, justify="right"),
    Column("hypervolume", "hv", rank=3, justify="right"),
    Column("eta", justify="right"),
)


def _number(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _duration(seconds: float | None) -> str:
    if seconds is None:
        return "-"
    minutes, secs = divmod(round(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}h{minutes:02d}m" if hours else f"{minutes}m{secs:02d}s"


def _bar(done: int, total: int, width: int = 12) -> str:
    filled = round(width * done / total) if total else 0
    return "█" * filled + "░" * (width - filled)


def _batch(p: Progress) -> str:
    """The batch in progress: a bar, robots answered of the batch, how many reused."""
    if p.batch_size == 0 or p.batch_done >= p.batch_size:
        return ""
    reused = f", {p.batch_reused} reused" if p.batch_reused else ""
    return f"{_bar(p.batch_done, p.batch_size)} {p.batch_done}/{p.batch_size}{reused}"


def _reused(p: Progress) -> str:
    return f"{100 * p.reused / p.evaluations:.0f}%" if p.evaluations else "-"


def plain_line(p: Progress) -> str | None:
    """One log line for a progress report (None for a batch's progress: logs get a line
    per committed generation, not per robot)."""
    if p.batch_size:
        return None
    if p.status == "waiting":
        return f"{p.experiment} rep {p.repetition}: waiting ({p.generations} generations)"
    if p.status == "skipped":
        return f"{p.experiment} rep {p.repetition}: already finished ({p.generations} generations)"
    if p.status == "starting":
        return f"{p.experiment} rep {p.repetition}: evaluating the initial population"
    if p.status == "resumed":
        return (
            f"{p.experiment} rep {p.repetition}: resuming after generation "
            f"{p.generation}/{p.generations}"
        )
    return (
        f"{p.experiment} rep {p.repetition}: {p.status} generation {p.generation}/"
        f"{p.generations}, {_number(p.evals_per_s, 1)} evals/s, {_reused(p)} reused, best "
        f"speed {_number(p.best_speed)} cm/s, hypervolume {_number(p.hypervolume)}, "
        f"eta {_duration(p.eta_s)}"
    )


class ProgressDisplay:
    """Receives :class:`Progress` reports and shows them; a context manager."""

    def __init__(self, console: Console, live: bool, wide: bool = False) -> None:
        self.console = console
        self.live = live and console.is_terminal
        self.wide = wide
        self.rows: dict[tuple[str, int], Progress] = {}
        self._live: Live | None = None
        self._relay: _OutputRelay | None = None

    def __enter__(self) -> ProgressDisplay:
        """Start the live table; processes started from here on print above it."""
        if self.live:
            self._relay = _OutputRelay(self.console)
            self._relay.start()
            self._live = Live(self._table(), console=self.console, refresh_per_second=4)
            self._live.__enter__()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        try:
            if self._live is not None:
                self._live.update(self._table())
                self._live.__exit__(exc_type, exc, tb)
        finally:
            if self._relay is not None:
                self._relay.stop()

    def __call__(self, progress: Progress) -> None:
        self.rows[(progress.experiment, progress.repetition)] = progress
        if self._live is not None:
            self._live.update(self._table())
            return
        text = plain_line(progress)
        if text is not None:
            stamp = time.strftime("%Y-%m-%d %H:%M:%S")
            # markup=False: experiment names are the user's text, brackets included.
            line = f"{stamp} {text}"
            self.console.print(line, markup=False, highlight=False, soft_wrap=True)

    def _table(self) -> Table:
        rows: list[list[str | Text]] = []
        for p in self.rows.values():
            waiting = p.status == "waiting"
            rows.append(
                [
                    Text(p.experiment),
                    str(p.repetition),
                    p.status,
                    "-" if waiting else f"{p.generation}/{p.generations}",
                    _batch(p),
                    _number(p.evals_per_s, 1),
                    _reused(p),
                    _number(p.best_speed),
                    _number(p.hypervolume),
                    "-" if waiting else _duration(p.eta_s),
                ]
            )
        # Measured at every redraw, so a resized terminal gets a table of its new width.
        width = None if self.wide else self.console.width
        return fitted_table("revolt evolve", _COLUMNS, rows, width)


class _OutputRelay:
    """Route what is written to file descriptors 1 and 2 through ``console``.

    Child processes inherit the descriptors when they start, so the relay must be started
    before the evaluation workers. If the console itself writes to descriptor 1 or 2, it
    is moved to a copy of that descriptor first, so the display still reaches the
    terminal. :meth:`stop` puts every descriptor back.
    """

    def __init__(self, console: Console) -> None:
        self.console = console
        self._saved: list[tuple[int, int]] = []
        self._console_file: IO[str] | None = None
        self._original_file: IO[str] | None = None
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        """Take over descriptors 1 and 2 and start forwarding what arrives on them."""
        self._move_console()
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(OSError, ValueError):
                stream.flush()
        read_end, write_end = os.pipe()
        for fd in (1, 2):
            self._saved.append((fd, os.dup(fd)))
            os.dup2(write_end, fd)
        os.close(write_end)
        reader = os.fdopen(read_end, encoding="utf-8", errors="replace")
        self._thread = threading.Thread(
            target=self._forward, args=(reader,), name="revolt-output-relay", daemon=True
        )
        self._thread.start()

    def stop(self) -> None:
        """Give descriptors 1 and 2 back and let the forwarding thread finish."""
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(OSError, ValueError):
                stream.flush()
        for fd, saved in self._saved:
            os.dup2(saved, fd)
            os.close(saved)
        self._saved = []
        if self._thread is not None:
            # The pipe ends when the last child holding it has exited; a child that
            # outlives the display is left to finish on its own (the thread is a daemon).
            self._thread.join(timeout=2.0)
            self._thread = None
        if self._console_file is not None:
            self.console.file = self._original_file or sys.stdout
            self._console_file.close()
            self._console_file = None

    def _move_console(self) -> None:
        file = self.console.file
        try:
            fileno = file.fileno()
        except (AttributeError, OSError, ValueError):
            return  # not a real descriptor (a StringIO in tests): nothing to move
        if fileno not in (1, 2):
            return
        file.flush()
        encoding = getattr(file, "encoding", None) or "utf-8"
        self._original_file = file
        self._console_file = os.fdopen(os.dup(fileno), "w", encoding=encoding, errors="replace")
        self.console.file = self._console_file

    def _forward(self, reader: IO[str]) -> None:
        with reader:
            for line in reader:
                self.console.print(line.rstrip("\n"), markup=False, highlight=False)
