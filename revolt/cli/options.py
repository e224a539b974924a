"""Options shared by several commands, defined once."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import click

F = TypeVar("F", bound=Callable[..., Any])

DEFAULT_DB = "results.db"


def db_option(func: F) -> F:
    """``--db``: a SQLAlchemy URL or a path to a SQLite file (default ``results.db``)."""
    return click.option(
        "--db",
        "db",
        default=DEFAULT_DB,
        show_default=True,
        envvar="REVOLT_DB",
        help="SQLAlchemy URL or SQLite file path.",
    )(func)
