"""`revolt export`: the robots, the populations and the generations, as CSV or Parquet."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import click

from revolt.cli.options import db_option, force_option, open_db, outputs_for
from revolt.errors import UsageError
from revolt.store import Store

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["DEFAULT_OUT", "EXPORT_TABLES", "export", "export_table"]

DEFAULT_OUT = "revolt-export"
_SUFFIXES = {".csv": "csv", ".parquet": "parquet", ".pq": "parquet"}
#: What each --table holds; the population is membership only (join robots on robot_id).
EXPORT_TABLES = {
    "robots": "robots",
    "population": "population members",
    "generations": "generations",
}
_MEMBERSHIP = ("experiment", "formulation", "repetition", "generation", "position", "robot_id")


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
@click.option(
    "--table",
    type=click.Choice(list(EXPORT_TABLES)),
    default="robots",
    show_default=True,
    help="robots: one row per evaluated robot; population: who was in each generation; "
    "generations: one row per generation.",
)
@click.option(
    "--genotype",
    "with_genotype",
    is_flag=True,
    help="--table robots: add each robot's genotype (its JSON text) as a column.",
)
@force_option
def export(
    db: str,
    db_timeout: int,
    fmt: str | None,
    out: str | None,
    experiments: tuple[str, ...],
    table: str,
    with_genotype: bool,
    force: bool,
) -> None:
    """Export the robots, the populations or the generations, as CSV or Parquet.

    robots (the default): one row per evaluated robot: experiment, formulation,
    repetition, generation born, robot id, parents, speed, remaining charge, energy,
    balance, lifetime, depleted, valid, failure and the body descriptors, one column each
    (--genotype adds the genotype). population: one row per member of each stored
    generation (experiment, formulation, repetition, generation, position, robot id): join
    it with the robots on robot_id to get every per-generation statistic the figures
    plot. generations: hypervolume, medians, wall time and evaluations per generation.

    Rows are ordered by experiment, repetition, generation and birth order (position for
    the population), so equal results give identical files. The file is written to --out
    (default revolt-export.csv, or revolt-export-TABLE.csv for the other tables) and its
    path printed. It is never the database itself, and an existing file that is not a CSV
    (or Parquet) file is replaced only with --force.

    \b
    Example: revolt export --db results.db --format parquet --out robots.parquet
    Example: revolt export --db results.db --table population --out population.csv
    """
    if with_genotype and table != "robots":
        raise UsageError(f"--genotype adds a column to --table robots, not to {table}")
    fmt = _format_of(fmt, out)
    stem = DEFAULT_OUT if table == "robots" else f"{DEFAULT_OUT}-{table}"
    target = out or f"{stem}.{fmt}"
    if target == "-" and fmt != "csv":
        raise UsageError("--out -: only csv can be written to stdout")
    if fmt == "parquet":
        _require_pyarrow()
    outputs = outputs_for(db, force)
    if target != "-":
        outputs.check(target, fmt)  # before the database is read, not after
    with open_db(db, db_timeout) as store:
        frame = export_table(store, table, list(experiments) or None, with_genotype)
    what = EXPORT_TABLES[table]
    if target == "-":
        frame.to_csv(sys.stdout, index=False)
        click.echo(f"wrote {len(frame)} {what} to stdout", err=True)
        return
    if fmt == "parquet":
        outputs.write_with(target, fmt, lambda path: frame.to_parquet(path, index=False))
    else:
        outputs.write_with(target, fmt, lambda path: frame.to_csv(path, index=False))
    click.echo(f"wrote {len(frame)} {what} ({len(frame.columns)} columns) to {target}")


def export_table(
    store: Store, table: str, experiments: list[str] | None, with_genotype: bool = False
) -> pd.DataFrame:
    """The frame ``revolt export --table`` writes."""
    if table == "population":
        return store.population_frame(experiments)[list(_MEMBERSHIP)]
    if table == "generations":
        return store.generation_frame(experiments)
    frame = store.export_frame(experiments)
    if with_genotype:
        genotypes = store.genotype_frame(experiments)
        frame = frame.merge(genotypes, on="robot_id", how="left", validate="one_to_one")
    return frame


def _require_pyarrow() -> None:
    """Parquet is an optional extra: say how to get it before anything is read."""
    if importlib.util.find_spec("pyarrow") is None:
        raise UsageError(
            "--format parquet needs pyarrow, which is not installed: "
            "pip install -e '.[parquet]' (or write csv)"
        )


def _format_of(fmt: str | None, out: str | None) -> str:
    """--format, else what the --out suffix says, else csv; a contradiction is refused."""
    named = None if out in (None, "-") else _SUFFIXES.get(Path(str(out)).suffix.lower())
    if fmt is not None and named is not None and fmt != named:
        raise UsageError(
            f"--out {out} names a {named} file but --format is {fmt}: "
            "change the suffix or leave --format out"
        )
    return fmt or named or "csv"
