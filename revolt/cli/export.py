"""`revolt export`: one tidy row per evaluated robot, as CSV or Parquet."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from revolt.cli.options import db_option, force_option, open_db, outputs_for
from revolt.errors import UsageError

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
@force_option
def export(
    db: str,
    db_timeout: int,
    fmt: str | None,
    out: str | None,
    experiments: tuple[str, ...],
    force: bool,
) -> None:
    """Export one tidy row per evaluated robot, as CSV or Parquet.

    Columns: experiment, formulation, repetition, generation born, robot id, parents,
    speed, remaining charge, energy, balance, lifetime, depleted, valid, failure and the
    body descriptors, one column each.

    Rows are ordered by experiment, repetition, generation and birth order, so equal
    results give identical files. The file is written to --out (default
    revolt-export.csv in the current directory) and its path printed. It is never the
    database itself, and an existing file that is not a CSV (or Parquet) file is replaced
    only with --force.

    Example: revolt export --db results.db --format parquet --out robots.parquet
    """
    fmt = _format_of(fmt, out)
    target = out or f"{DEFAULT_OUT}.{fmt}"
    if target == "-" and fmt != "csv":
        raise UsageError("--out -: only csv can be written to stdout")
    outputs = outputs_for(db, force)
    if target != "-":
        outputs.check(target, fmt)  # before the database is read, not after
    with open_db(db, db_timeout) as store:
        frame = store.export_frame(list(experiments) or None)
    if target == "-":
        frame.to_csv(sys.stdout, index=False)
        click.echo(f"wrote {len(frame)} robots to stdout", err=True)
        return
    if fmt == "parquet":
        outputs.write_with(target, fmt, lambda path: frame.to_parquet(path, index=False))
    else:
        outputs.write_with(target, fmt, lambda path: frame.to_csv(path, index=False))
    click.echo(f"wrote {len(frame)} robots ({len(frame.columns)} columns) to {target}")


def _format_of(fmt: str | None, out: str | None) -> str:
    """--format, else what the --out suffix says, else csv; a contradiction is refused."""
    named = None if out in (None, "-") else _SUFFIXES.get(Path(str(out)).suffix.lower())
    if fmt is not None and named is not None and fmt != named:
        raise UsageError(
            f"--out {out} names a {named} file but --format is {fmt}: "
            "change the suffix or leave --format out"
        )
    return fmt or named or "csv"
