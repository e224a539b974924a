"""Progress output for long commands: a Rich live table on a terminal, plain lines otherwise.

Cron and CI logs get one timestamped line per committed generation; a terminal gets one
line per run that updates in place.
"""

from __future__ import annotations

import time
from types import TracebackType

from rich.console import Console
from rich.live import Live
from rich.table import Table

from revolt.experiment import Progress


def _number(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _duration(seconds: float | None) -> str:
    if seconds is None:
        return "-"
    minutes, secs = divmod(round(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}h{minutes:02d}m" if hours else f"{minutes}m{secs:02d}s"


def plain_line(p: Progress) -> str:
    """One log line for a progress report."""
    return (
        f"{p.experiment} rep {p.repetition}: {p.status} generation {p.generation}/"
        f"{p.generations}, {_number(p.evals_per_s, 1)} evals/s, best speed "
        f"{_number(p.best_speed)} cm/s, hypervolume {_number(p.hypervolume)}, "
        f"eta {_duration(p.eta_s)}"
    )


class ProgressDisplay:
    """Receives :class:`Progress` reports and shows them; a context manager."""

    def __init__(self, console: Console, live: bool) -> None:
        self.console = console
        self.live = live and console.is_terminal
        self.rows: dict[tuple[str, int], Progress] = {}
        self._live: Live | None = None

    def __enter__(self) -> ProgressDisplay:
        if self.live:
            self._live = Live(self._table(), console=self.console, refresh_per_second=4)
            self._live.__enter__()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._live is not None:
            self._live.update(self._table())
            self._live.__exit__(exc_type, exc, tb)

    def __call__(self, progress: Progress) -> None:
        self.rows[(progress.experiment, progress.repetition)] = progress
        if self._live is not None:
            self._live.update(self._table())
        else:
            stamp = time.strftime("%Y-%m-%d %H:%M:%S")
            self.console.print(f"{stamp} {plain_line(progress)}", highlight=False, soft_wrap=True)

    def _table(self) -> Table:
        table = Table(title="revolt evolve", expand=False)
        for name in ("experiment", "rep", "status", "generation", "evals/s", "best speed"):
            table.add_column(name, justify="right" if name != "experiment" else "left")
        table.add_column("hypervolume", justify="right")
        table.add_column("eta", justify="right")
        for p in self.rows.values():
            table.add_row(
                p.experiment,
                str(p.repetition),
                p.status,
                f"{p.generation}/{p.generations}",
                _number(p.evals_per_s, 1),
                _number(p.best_speed),
                _number(p.hypervolume),
                _duration(p.eta_s),
            )
        return table
