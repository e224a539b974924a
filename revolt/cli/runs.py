"""`revolt runs`: the experiments and runs in a database, with status and progress."""

from __future__ import annotations

from collections.abc import Sequence

import click
from rich.console import Console
from rich.table import Table
from rich.text import Text

from revolt.cli.options import db_option, open_db
from revolt.store import RunOverview

__all__ = ["render_table", "runs", "runs_lines"]

_HEADERS = (
    "experiment",
    "formulation",
    "rep",
    "seed",
    "status",
    "generation",
    "best speed",
    "hypervolume",
    "reused",
    "started",
    "finished",
)


@click.command()
@db_option
def runs(db: str, db_timeout: int) -> None:
    """List the experiments and runs in a database, with status and progress.

    "generation" is the last committed generation out of the configured number (the
    initial population is generation 0); best speed (cm/s) and hypervolume are those of
    that generation. The output is a table in a terminal and tab-separated text otherwise.

    Example: revolt runs --db results.db
    """
    with open_db(db, db_timeout) as store:
        overview = store.runs_overview()
        label = store.label
    console = Console()
    if not overview:
        click.echo(f"no experiments in {label}")
    elif console.is_terminal:
        render_table(overview, console)
    else:
        for line in runs_lines(overview):
            click.echo(line)


def render_table(overview: Sequence[RunOverview], console: Console) -> None:
    """Print the overview as a Rich table."""
    table = Table(*_HEADERS, title="revolt runs")
    for entry in overview:
        # Text cells: names are the user's text and may hold brackets Rich reads as markup.
        table.add_row(*(Text(cell) for cell in _cells(entry)))
    console.print(table)


def runs_lines(overview: Sequence[RunOverview]) -> list[str]:
    """The overview as tab-separated lines (a header first), for logs and pipes."""
    return ["\t".join(_HEADERS)] + ["\t".join(_cells(entry)) for entry in overview]


def _cells(entry: RunOverview) -> list[str]:
    return [
        entry.experiment,
        entry.formulation,
        _text(entry.repetition),
        _text(entry.seed),
        entry.status,
        _progress(entry),
        _number(entry.best_speed),
        _number(entry.hypervolume),
        "-" if entry.reused is None else f"{100 * entry.reused:.0f}%",
        _time(entry.started),
        _time(entry.finished),
    ]


def _progress(entry: RunOverview) -> str:
    done = "-" if entry.generation is None else str(entry.generation)
    return done if entry.generations is None else f"{done}/{entry.generations}"


def _number(value: float | None) -> str:
    return "-" if value is None else f"{value:.3f}"


def _text(value: object) -> str:
    return "-" if value is None else str(value)


def _time(value: object) -> str:
    # Stored in UTC; shown to the second, which is what a progress check needs.
    return "-" if value is None else str(value)[:19]
