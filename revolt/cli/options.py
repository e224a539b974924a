"""Options shared by several commands, defined once."""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import click

from revolt.errors import WaitTimeout
from revolt.outputs import Outputs
from revolt.store import DEFAULT_CONNECT_TIMEOUT, Store, open_store, sqlite_file

if TYPE_CHECKING:
    from revolt.executors.settings import ExecutorSettings

F = TypeVar("F", bound=Callable[..., Any])

DEFAULT_DB = "results.db"


def db_option(func: F) -> F:
    """``--db`` (a SQLAlchemy URL or a SQLite file path) and ``--db-timeout`` (seconds)."""
    func = click.option(
        "--db-timeout",
        "db_timeout",
        type=click.IntRange(min=2),
        default=round(DEFAULT_CONNECT_TIMEOUT),
        show_default=True,
        envvar="REVOLT_DB_TIMEOUT",
        help="Seconds (2 or more) to wait for a database server to answer a connection.",
    )(func)
    return click.option(
        "--db",
        "db",
        default=DEFAULT_DB,
        show_default=True,
        envvar="REVOLT_DB",
        help="SQLAlchemy URL or SQLite file path.",
    )(func)


def open_db(db: str, db_timeout: float, create: bool = False) -> Store:
    """:func:`revolt.store.open_store` with the errors phrased in the CLI's flags."""
    try:
        return open_store(db, create=create, timeout=db_timeout)
    except WaitTimeout as exc:
        raise exc.under("--db-timeout") from None


def force_option(func: F) -> F:
    """``--force``: replace an existing file even if it is not of the kind written."""
    return click.option(
        "--force",
        is_flag=True,
        help="Replace existing files of another kind (never the database in use).",
    )(func)


def outputs_for(db: str | None, force: bool) -> Outputs:
    """The output policy of a command reading ``db``: never write over it or its companions."""
    return Outputs.for_database(sqlite_file(db) if db is not None else None, force)


def config_options(func: F) -> F:
    """``--config FILE`` and ``--profile NAME``: which experiments file, at which scale."""
    func = click.option(
        "--profile", default="paper", show_default=True, help="Profile of the config."
    )(func)
    return click.option(
        "--config",
        "config_path",
        type=click.Path(path_type=Path),
        default="experiments.toml",
        show_default=True,
        help="Experiments file (TOML).",
    )(func)


def workers_option(func: F) -> F:
    """``--workers N``: evaluation processes, overriding the config's executor."""
    return click.option(
        "--workers", type=int, default=None, help="Worker processes (default: config)."
    )(func)


def json_option(func: F) -> F:
    """``--json``: the command's data as one JSON document on stdout, instead of a table.

    Every command that prints data takes it (``analyze --format json`` is the same for
    tables); messages and errors still go to stderr, so stdout stays parseable.
    """
    return click.option(
        "--json", "as_json", is_flag=True, help="Print the data as JSON instead of a table."
    )(func)


def wide_option(func: F) -> F:
    """``--wide``: every column of a table, whatever the terminal's width."""
    return click.option(
        "--wide", is_flag=True, help="Show every column, even past the terminal's width."
    )(func)


def print_json(data: Any) -> None:
    """Print ``data`` as one JSON document (keys sorted, so outputs diff cleanly)."""
    click.echo(json.dumps(data, sort_keys=True))


def dpi_option(func: F) -> F:
    """``--dpi N``: the resolution of the pictures a command draws (vector files scale)."""
    return click.option(
        "--dpi",
        type=click.IntRange(min=10, max=1200),
        default=150,
        show_default=True,
        help="Resolution of drawn pictures, dots per inch (svg and pdf are vector).",
    )(func)


def warn_if_oversubscribed(settings: ExecutorSettings) -> None:
    """Say once when more pool workers are asked for than the machine has CPUs."""
    cpus = os.cpu_count() or 1
    if settings.kind == "pool" and settings.workers > cpus:
        click.echo(
            f"warning: {settings.workers} workers on {cpus} CPUs: the evaluations share the "
            "CPUs, so more workers than CPUs only adds memory and start-up time",
            err=True,
        )
