"""The ``revolt`` command line: a thin layer over the library.

Each command lives in its own module, registered here and imported only when it runs, so
the program starts fast, a stop signal during start-up finds nothing half done, and a
spawned worker that imports this package imports no command's libraries. Commands parse
options and call the library; :class:`RevoltGroup` turns
:class:`revolt.errors.RevoltError` into a one-line message with its exit code (2 for usage
and config errors, 1 for runtime failures), so neither a user nor a cron log ever sees a
traceback for bad input. SIGTERM (what cron, systemd, Kubernetes and CI send) and SIGHUP
(a closed terminal) are handled like Ctrl-C: the command stops cleanly with one line and
exit code 143 or 129 (130 for Ctrl-C).
"""

from __future__ import annotations

import os
import sys

from revolt import interrupts

# Before anything heavy is imported: a stop signal during start-up is one line, no
# traceback. Only when this is the program, not a library imported by a test runner.
if os.path.basename(sys.argv[0]) in ("revolt", "__main__.py"):
    interrupts.exit_quietly_on_stop()

import importlib
import select
from typing import Any, NoReturn

import click

from revolt import __version__
from revolt.errors import RevoltError


class _RuntimeFailure(click.ClickException):
    exit_code = 1


class _UsageFailure(click.ClickException):
    exit_code = 2


#: Every command: its module under ``revolt.cli``, the command object's name there, and
#: the line ``revolt --help`` shows before the module is loaded (tests/test_cli_help.py
#: checks that it is the command's own first docstring line).
_LAZY_COMMANDS = {
    "analyze": (
        "analyze",
        "analyze",
        "Make the paper's figures and tables from a results database.",
    ),
    "calibrate": (
        "calibrate",
        "calibrate_command",
        "Measure the energy maximum-size robots use in a full run without a battery limit.",
    ),
    "evolve": ("evolve", "evolve", "Evolve robots for every selected experiment and repetition."),
    "export": (
        "export",
        "export",
        "Export the robots, the populations or the generations, as CSV or Parquet.",
    ),
    "regress": (
        "regress",
        "regress",
        "Run a small fixed-seed evolution and compare it with a golden file.",
    ),
    "replay": (
        "replay",
        "replay",
        "Re-simulate a stored robot and check that it reproduces its stored measures.",
    ),
    "runs": (
        "runs",
        "runs",
        "List the experiments and runs in a database, with status and progress.",
    ),
    "sample": ("sample", "sample", "Develop a random robot and print its descriptors."),
}


class RevoltGroup(click.Group):
    """A Click group that maps library errors onto Click's one-line error output, and
    loads each command's module only when that command is used."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        # Each command's module is imported only when the command runs or shows its help:
        # `revolt --help` and `--version` start without pandas, SciPy, matplotlib or
        # SQLAlchemy. name -> (module, attribute, short help) of commands not loaded yet.
        self.lazy = {
            name: (f"revolt.cli.{module}", attribute, short_help)
            for name, (module, attribute, short_help) in _LAZY_COMMANDS.items()
        }

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted({*self.commands, *self.lazy})

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in self.commands and cmd_name in self.lazy:
            module, attribute, _ = self.lazy[cmd_name]
            try:
                command = getattr(importlib.import_module(module), attribute)
            except KeyboardInterrupt as exc:  # `revolt --help` loads them outside invoke
                stopped(exc)
            self.add_command(command, cmd_name)
        return self.commands.get(cmd_name)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """The command list, from the registry's lines for commands not loaded yet."""
        names = self.list_commands(ctx)
        if not names:
            return
        limit = formatter.width - 6 - max(len(name) for name in names)
        rows = []
        for name in names:
            if name in self.commands:
                rows.append((name, self.commands[name].get_short_help_str(limit)))
            else:
                rows.append((name, _shortened(self.lazy[name][2], limit)))
        with formatter.section("Commands"):
            formatter.write_dl(rows)

    def invoke(self, ctx: click.Context) -> Any:
        try:
            with interrupts.stops_raise():
                return super().invoke(ctx)
        except RevoltError as exc:
            failure = _UsageFailure if exc.exit_code == 2 else _RuntimeFailure
            raise failure(str(exc)) from None
        except KeyboardInterrupt as exc:
            # Commands with more to say (evolve) catch it themselves first.
            stopped(exc)
        except BrokenPipeError:
            if not _stdout_closed():
                raise
            # `revolt export --out - | head`: the reader has all it wanted; not an error.
            _silence_stdout()
            sys.exit(0)


def stopped(exc: KeyboardInterrupt, hint: str = "") -> NoReturn:
    """Say in one line that a stop signal ended the command, and exit with its code."""
    word, code = interrupts.stop_line(exc)
    click.echo(f"{word}{hint}", err=True)
    sys.exit(code)


def _stdout_closed() -> bool:
    """Whether standard output is a pipe whose reader has gone (poll says POLLERR)."""
    try:
        poller = select.poll()
        poller.register(sys.stdout.fileno(), select.POLLOUT)
        return any(events & select.POLLERR for _, events in poller.poll(0))
    except (OSError, ValueError):
        return False


def _silence_stdout() -> None:
    """Point standard output at /dev/null, so the flush at exit finds no broken pipe."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


def _shortened(text: str, limit: int) -> str:
    """``text`` cut to ``limit`` characters, exactly as Click shortens a command's help."""
    return click.Command("placeholder", help=text).get_short_help_str(limit)


@click.group(cls=RevoltGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="revolt")
def cli() -> None:
    """revolt: evolve energy-aware modular robots in PyBullet or MuJoCo.

    Example: revolt evolve --config experiments.toml --profile quick
    """


def main() -> None:
    """Console entry point."""
    try:
        cli()
    finally:
        # Past the command (its clean-up done), a late signal only ends the process.
        interrupts.exit_quietly_on_stop()
