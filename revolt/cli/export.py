"""`revolt export`: one tidy row per evaluated robot, as CSV or Parquet."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from revolt.cli.options import db_option
from revolt.errors import UsageError
from revolt.store import open_store

__all__ = ["DEFAULT_OUT", "export"]

DEFAULT_OUT = "revolt-export"
_SUFFIXES = {".csv": "csv", ".parquet": "parquet", ".pq": "parquet"}


@click.command()
@db_option
@click.option(
    "--format",
    "fmt",
    type=click.Choice(["csv", "parquet"]),
    default=None,
    help="Output format (default: from the --out suffix, else csv).",
)
@click.option(
    "--out",
    type=click.Path(dir_okay=False, allow_dash=True),
    default=None,
    help=f"Output file; '-' writes CSV to stdout (default: {DEFAULT_OUT}.csv or .parquet).",
)
@click.option(
    "--experiment",
    "experiments",
    multiple=True,
    help="Export only this experiment (repeatable; default: all).",
)
def export(db: str, fmt: str | None, out: str | None, experiments: tuple[str, ...]) -> None:
    """Export one tidy row per evaluated robot, as CSV or Parquet.

    Columns: experiment, formulation, repetition, generation born, robot id, parents,
    speed, remaining charge, energy, balance, lifetime, depleted, valid, failure and the
    body descriptors, one column each.

    Rows are ordered by experiment, repetition, generation and birth order, so equal
    results give identical files. The file is written to --out (default
    revolt-export.csv in the current directory) and its path printed.

    Example: revolt export --db results.db --format parquet --out robots.parquet
    """
    fmt = fmt or _format_of(out)
    target = out or f"{DEFAULT_OUT}.{fmt}"
    if target == "-" and fmt != "csv":
        raise UsageError("--out -: only csv can be written to stdout")
    with open_store(db, create=False) as store:
        frame = store.export_frame(list(experiments) or None)
    if target == "-":
        frame.to_csv(sys.stdout, index=False)
        click.echo(f"wrote {len(frame)} robots to stdout", err=True)
        return
    try:
        if fmt == "parquet":
            frame.to_parquet(target, index=False)
        else:
            frame.to_csv(target, index=False)
    except OSError as exc:
        raise UsageError(f"cannot write {target}: {exc.strerror or exc}") from None
    click.echo(f"wrote {len(frame)} robots ({len(frame.columns)} columns) to {target}")


def _format_of(out: str | None) -> str:
    """The format an --out path asks for by its suffix; csv when it says nothing."""
    return "csv" if out is None else _SUFFIXES.get(Path(out).suffix.lower(), "csv")
