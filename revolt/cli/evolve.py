"""`revolt evolve`: run the experiments of a config file into the database."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import click
from rich.console import Console

from revolt.cli import stopped
from revolt.cli.options import (
    config_options,
    db_option,
    open_db,
    warn_if_oversubscribed,
    workers_option,
)
from revolt.cli.progress import ProgressDisplay
from revolt.config import ExperimentConfig, load_config
from revolt.errors import RevoltError, UsageError
from revolt.experiment import (
    ExperimentExists,
    check_configs,
    refuse_stored,
    run_experiments,
)
from revolt.plan import Plan, make_plan, stored_rates
from revolt.seeding import check_seed_sources
from revolt.store import DEFAULT_STALE_AFTER, Store, sqlite_file

#: What a stopped evolution adds to its one line.
RESUME_HINT = (
    ": every committed generation is kept; run the same command with --resume to continue."
)


@click.command()
@config_options
@click.option(
    "--experiment",
    "experiments",
    multiple=True,
    help="Run only this experiment (repeatable). Default: all but the optional ones.",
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
@click.option(
    "--no-cache",
    "no_cache",
    is_flag=True,
    help="Simulate every robot, even one whose outcome the database already knows.",
)
@click.option(
    "--stale-after",
    type=click.FloatRange(min=0, min_open=True),
    default=DEFAULT_STALE_AFTER,
    show_default=True,
    help=(
        "Seconds without a heartbeat after which another driver may take this run over "
        "(a takeover waits for the running driver's own value, not the caller's)."
    ),
)
@click.option(
    "--yes",
    "-y",
    "assume_yes",
    is_flag=True,
    help="Start without asking, even a run estimated at more than an hour.",
)
@click.option("--wide", is_flag=True, help="Every column of the live table, whatever the width.")
def evolve(
    config_path: Path,
    profile: str,
    experiments: tuple[str, ...],
    db: str,
    db_timeout: int,
    workers: int | None,
    seed: int | None,
    executor_kind: str | None,
    address: str | None,
    resume: bool,
    quiet: bool,
    no_cache: bool,
    stale_after: float,
    assume_yes: bool,
    wide: bool,
) -> None:
    """Evolve robots for every selected experiment and repetition.

    Each generation is committed in one transaction; after a crash, Ctrl-C or SIGTERM, run
    the same command with --resume to continue from the last committed generation.
    A resume may also raise the config's repetitions: the added ones are those a run
    with the larger number from the start would have made.

    One driver works on a run at a time: a second one is refused, naming the first. A run
    whose driver was killed can be resumed at once on the same machine, and from anywhere
    once its last heartbeat is older than --stale-after seconds.

    Before anything starts, the plan is printed: experiments, repetitions, generations,
    evaluations still to do, engine, and the estimated CPU and wall time on the chosen
    workers (from the database's stored CPU time when resuming, else from the bench's cost
    of evolved robots). In a terminal, a run estimated at more than an hour asks first
    (--yes skips the question); without a terminal (cron, CI) it starts.

    Example: revolt evolve --config experiments.toml --profile quick --workers 2
    """
    overrides: dict[str, Any] = {}
    if seed is not None:
        overrides["seed"] = seed
    executor_overrides = {"workers": workers, "kind": executor_kind, "address": address}
    if no_cache:
        executor_overrides["cache"] = False
    executor_overrides = {k: v for k, v in executor_overrides.items() if v is not None}
    if executor_overrides:
        overrides["executor"] = executor_overrides
    configs = load_config(config_path, profile, list(experiments) or None, overrides)
    check_configs(configs)
    warn_if_oversubscribed(configs[0].executor)
    new_file = sqlite_file(db)
    if new_file is not None and not new_file.exists():
        # A database about to be created holds no experiment: refuse a config that needs
        # one before the file exists (a config error writes nothing).
        check_seed_sources(configs, lambda _name: False, db)

    console = Console(highlight=False)
    fresh = _fresh(db)
    if fresh:
        # Nothing stored yet: ask before the database file is created.
        _confirm(make_plan(configs, {}, {}), profile, assume_yes)
    with open_db(db, db_timeout, create=True) as store:
        if not fresh:
            _confirm(_stored_plan(store, configs, resume), profile, assume_yes)
        try:
            # The display starts first so that the workers the executors start write
            # through it, and stops last, once they have exited.
            with ProgressDisplay(console, live=not quiet, wide=wide) as display, _resume_hint():
                run_experiments(
                    configs,
                    store,
                    resume=resume,
                    on_progress=display,
                    stale_after=stale_after,
                    on_notice=lambda text: click.echo(f"warning: {text}", err=True),
                )
        except KeyboardInterrupt as exc:
            stopped(exc, RESUME_HINT)
        label = store.label
    click.echo(f"Done: {', '.join(c.name for c in configs)} stored in {label}")


@contextmanager
def _resume_hint() -> Iterator[None]:
    """Name the flag that continues an experiment the database already holds."""
    try:
        yield
    except ExperimentExists as exc:
        raise UsageError(f"{exc}: add --resume to continue it, or give another --db") from None


def _fresh(db: str) -> bool:
    """Whether ``db`` is a SQLite file that holds nothing yet (missing or empty) and can
    be made; anything else is opened first, so its errors come before the plan."""
    path = sqlite_file(db)
    if path is None or str(path) in ("", ":memory:"):
        return False
    if not (path.parent.is_dir() and os.access(path.parent, os.W_OK)):
        return False
    return not path.exists() or (path.is_file() and path.stat().st_size == 0)


def _stored_plan(store: Store, configs: Sequence[ExperimentConfig], resume: bool) -> Plan:
    """The plan given what the store holds: only missing generations, priced from the
    stored CPU time of each experiment's evaluations when it has some."""
    if not resume:
        with _resume_hint():
            refuse_stored(store, configs)
        return make_plan(configs, {}, {})
    names = {config.name for config in configs}
    done = {
        (entry.experiment, entry.repetition): entry.generation
        for entry in store.runs_overview()
        if entry.experiment in names and entry.repetition is not None
    }
    costs = store.cost_frame()
    return make_plan(configs, done, stored_rates(costs[costs["experiment"].isin(names)]))


def _confirm(plan: Plan, profile: str, assume_yes: bool) -> None:
    """Print the plan; in a terminal, ask before a long run unless ``assume_yes``."""
    click.echo("Plan:")
    for line in plan.lines():
        click.echo(f"  {line}")
    if not plan.needs_confirmation or assume_yes or not sys.stdin.isatty():
        return
    if profile == "paper":
        click.echo("  (the paper's whole protocol; --profile quick runs in a few minutes)")
    if not click.confirm("Start it?", default=False):
        raise _NotStarted("not started: answer y, or add --yes to start without asking")


class _NotStarted(RevoltError):
    """The user declined the plan (exit 1: nothing ran, nothing was stored)."""
