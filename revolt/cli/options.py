"""Options shared by several commands, defined once."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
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
