"""`revolt runs`: the experiments and runs in a database, with status and progress."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import click
from rich.console import Console
from rich.text import Text

from revolt.cli.options import db_option, json_option, open_db, print_json, wide_option
from revolt.cli.tables import Column, print_table
from revolt.store import RunOverview

__all__ = ["render_table", "runs", "runs_lines", "runs_records"]

# Rank 0 columns are always shown; the others are left out at narrow widths, highest first.
_COLUMNS = (
    Column("experiment"),
    Column("formulation", "form.", rank=3),
    Column("rep", justify="right"),
    Column("seed", rank=4, justify="right"),
    Column("status"),
    Column("generation", "gen", justify="right"),
    Column("best speed", "speed", rank=1, justify="right"),
    Column("hypervolume", "hv", rank=1, justify="right"),
    Column("reused", rank=2, justify="right"),
    Column("started", rank=5),
    Column("finished", rank=6),
)
_HEADERS = tuple(column.header for column in _COLUMNS)


@click.command()
@db_option
@wide_option
@json_option
def runs(db: str, db_timeout: int, wide: bool, as_json: bool) -> None:
    """List the experiments and runs in a database, with status and progress.

    "generation" is the last committed generation out of the configured number (the
    initial population is generation 0); best speed (cm/s) and hypervolume are those of
    that generation. The output is a table in a terminal (the columns that fit its width;
    --wide for all of them), tab-separated text otherwise, and a JSON list with --json.

    Example: revolt runs --db results.db --json
    """
    with open_db(db, db_timeout) as store:
        overview = store.runs_overview()
        label = store.label
    console = Console()
    if as_json:
        print_json(runs_records(overview))
    elif not overview:
        click.echo(f"no experiments in {label}")
    elif console.is_terminal:
        render_table(overview, console, wide)
    else:
        for line in runs_lines(overview):
            click.echo(line)


def render_table(overview: Sequence[RunOverview], console: Console, wide: bool = False) -> None:
    """Print the overview as a Rich table of the columns that fit the console (all if
    ``wide``, printed past the console's edge if need be)."""
    # Text cells: names are the user's text and may hold brackets Rich reads as markup.
    rows = [[Text(cell) for cell in _cells(entry)] for entry in overview]
    print_table(console, "revolt runs", _COLUMNS, rows, wide)


def runs_records(overview: Sequence[RunOverview]) -> list[dict[str, Any]]:
    """The overview as plain records (times in ISO 8601, UTC), for ``--json``."""
    records = []
    for entry in overview:
        record = dataclasses.asdict(entry)
        for key in ("started", "finished"):
            record[key] = None if record[key] is None else record[key].isoformat()
        records.append(record)
    return records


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
