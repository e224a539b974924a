"""`revolt evolve`: run the experiments of a config file into the database."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import click
from rich.console import Console

from revolt.cli.options import config_options, db_option, workers_option
from revolt.cli.progress import ProgressDisplay
from revolt.config import load_config
from revolt.errors import UsageError
from revolt.experiment import ExperimentExists, run_experiments
from revolt.store import open_store


@click.command()
@config_options
@click.option(
    "--experiment",
    "experiments",
    multiple=True,
    help="Run only this experiment (repeatable). Default: all of them.",
)
@db_option
@workers_option
@click.option("--seed", type=int, default=None, help="Experiment seed (default: config).")
@click.option(
    "--executor",
    "executor_kind",
    type=click.Choice(["pool", "ray"]),
    default=None,
    help="Where evaluations run (default: config).",
)
@click.option("--address", default=None, help="Ray cluster address (with --executor ray).")
@click.option("--resume", is_flag=True, help="Continue experiments already in the database.")
@click.option("--quiet", is_flag=True, help="Plain log lines instead of the live display.")
def evolve(
    config_path: Path,
    profile: str,
    experiments: tuple[str, ...],
    db: str,
    workers: int | None,
    seed: int | None,
    executor_kind: str | None,
    address: str | None,
    resume: bool,
    quiet: bool,
) -> None:
    """Evolve robots for every selected experiment and repetition.

    Each generation is committed in one transaction; after a crash or Ctrl-C, run the same
    command with --resume to continue from the last committed generation.

    Example: revolt evolve --config experiments.toml --profile quick --workers 2
    """
    overrides: dict[str, Any] = {}
    if seed is not None:
        overrides["seed"] = seed
    executor_overrides = {"workers": workers, "kind": executor_kind, "address": address}
    executor_overrides = {k: v for k, v in executor_overrides.items() if v is not None}
    if executor_overrides:
        overrides["executor"] = executor_overrides
    configs = load_config(config_path, profile, list(experiments) or None, overrides)

    console = Console(highlight=False)
    with open_store(db) as store:
        try:
            # The display starts first so that the workers the executors start write
            # through it, and stops last, once they have exited.
            with ProgressDisplay(console, live=not quiet) as display, _resume_hint():
                run_experiments(configs, store, resume=resume, on_progress=display)
        except KeyboardInterrupt:
            click.echo(
                "Interrupted: every committed generation is kept; "
                "run the same command with --resume to continue.",
                err=True,
            )
            sys.exit(130)
        label = store.label
    click.echo(f"Done: {', '.join(c.name for c in configs)} stored in {label}")


@contextmanager
def _resume_hint() -> Iterator[None]:
    """Name the flag that continues an experiment the database already holds."""
    try:
        yield
    except ExperimentExists as exc:
        raise UsageError(f"{exc}: add --resume to continue it, or give another --db") from None
