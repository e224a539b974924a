"""The ``revolt`` command line: a thin layer over the library.

Each command lives in its own module and is registered here. Commands parse options and
call the library; :class:`RevoltGroup` turns :class:`revolt.errors.RevoltError` into a
one-line message with its exit code (2 for usage and config errors, 1 for runtime
failures), so neither a user nor a cron log ever sees a traceback for bad input. SIGTERM
(what cron, systemd, Kubernetes and CI send) is handled like Ctrl-C: the command stops
cleanly with one line and exit code 143 (130 for Ctrl-C).
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any

import click

from revolt import __version__
from revolt.errors import RevoltError, Terminated


class _RuntimeFailure(click.ClickException):
    exit_code = 1


class _UsageFailure(click.ClickException):
    exit_code = 2


class RevoltGroup(click.Group):
    """A Click group that maps library errors onto Click's one-line error output."""

    def invoke(self, ctx: click.Context) -> Any:
        try:
            with sigterm_as_interrupt():
                return super().invoke(ctx)
        except RevoltError as exc:
            failure = _UsageFailure if exc.exit_code == 2 else _RuntimeFailure
            raise failure(str(exc)) from None
        except KeyboardInterrupt as exc:
            # Commands with more to say (evolve) catch it themselves first.
            terminated = isinstance(exc, Terminated)
            click.echo("Terminated" if terminated else "Interrupted", err=True)
            sys.exit(Terminated.exit_code if terminated else 130)


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Raise :class:`~revolt.errors.Terminated` on SIGTERM while the block runs.

    Only the main thread can handle signals; elsewhere SIGTERM keeps its default action.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _terminate(_signum: int, _frame: FrameType | None) -> None:
    # A second SIGTERM must not cut short the clean-up the first one started.
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise Terminated


@click.group(cls=RevoltGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="revolt")
def cli() -> None:
    """revolt: evolve energy-aware modular robots in PyBullet.

    Example: revolt evolve --config experiments.toml --profile quick
    """


def _register() -> None:
    # Each command owns its module; importing them here keeps the group the only registry.
    from revolt.cli import calibrate, evolve, sample

    cli.add_command(sample.sample)
    cli.add_command(evolve.evolve)
    cli.add_command(calibrate.calibrate_command, name="calibrate")

    from revolt.cli import runs

    cli.add_command(runs.runs)

    from revolt.cli import export

    cli.add_command(export.export)

    from revolt.cli import analyze

    cli.add_command(analyze.analyze)

    from revolt.cli import replay

    cli.add_command(replay.replay)

    from revolt.cli import regress

    cli.add_command(regress.regress)


_register()


def main() -> None:
    """Console entry point."""
    cli()
