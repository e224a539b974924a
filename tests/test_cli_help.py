"""Every command explains itself: help text with a runnable example."""

from __future__ import annotations

import os
import shlex
import subprocess
import sys

import click
import pytest
from click.testing import CliRunner

from revolt.cli import cli

COMMANDS = cli.list_commands(click.Context(cli))

#: What a command's help must mention besides its examples.
MENTIONS = {
    "regress": ("Example: revolt regress --config tests/golden/regress.toml",),
    "replay": ("--best", "--trajectory", "--video", "--gui", "--duration"),
    "sample": ("Example: revolt sample --seed 3 --evaluate",),
}


def help_text(*args: str) -> str:
    # Wide enough that no example is wrapped onto a second line.
    result = CliRunner().invoke(cli, [*args, "--help"], terminal_width=200, max_content_width=200)
    assert result.exit_code == 0, result.output
    return result.output


def test_all_commands_are_registered() -> None:
    expected = {"analyze", "calibrate", "evolve", "export", "regress", "replay", "runs", "sample"}
    assert expected <= set(COMMANDS)


@pytest.mark.parametrize("name", COMMANDS)
def test_help_has_an_example(name: str) -> None:
    text = help_text(name)
    examples = [
        line.split("Example:", 1)[1].strip() for line in text.splitlines() if "Example:" in line
    ]
    assert examples, f"revolt {name} --help shows no example"
    command = cli.get_command(click.Context(cli), name)
    assert command is not None
    for example in examples:
        words = shlex.split(example)
        assert words[:2] == ["revolt", name], example
        # The example's options and arguments are the command's own (it would run).
        command.make_context(name, words[2:])
    for mention in MENTIONS.get(name, ()):
        assert mention in text, (name, mention)


def test_top_level_help_lists_every_command() -> None:
    lines = help_text().splitlines()
    listed = lines[lines.index("Commands:") + 1 :]
    assert [line.split()[0] for line in listed if line.strip()] == COMMANDS


#: Prints the modules `revolt --help` (or --version) leaves imported, one per line.
_IMPORTED_BY = """
import sys
from revolt.cli import cli
try:
    cli([sys.argv[1]])
except SystemExit:
    pass
print("\\n".join(sorted(sys.modules)))
"""


@pytest.mark.parametrize("flag", ["--help", "--version"])
def test_help_and_version_load_no_heavy_library(flag: str) -> None:
    done = subprocess.run(
        [sys.executable, "-c", _IMPORTED_BY, flag], capture_output=True, text=True, check=True
    )
    loaded = {name.split(".")[0] for name in done.stdout.splitlines()}
    heavy = {"pandas", "scipy", "matplotlib", "sqlalchemy", "numpy", "pybullet", "rich"}
    assert not heavy & loaded, sorted(heavy & loaded)
    assert "revolt.cli.analyze" not in done.stdout.splitlines()


_LOADED_HELP = """
import click
from revolt.cli import cli
for name in cli.list_commands(click.Context(cli)):
    cli.get_command(click.Context(cli), name)
cli(["--help"])
"""


def test_the_command_list_is_the_same_before_and_after_the_commands_load() -> None:
    """The registry's one-line help of each command is the command's own."""
    env = {**os.environ, "COLUMNS": "80"}
    fresh, loaded = (
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env).stdout
        for code in ("from revolt.cli import cli; cli(['--help'])", _LOADED_HELP)
    )
    assert "Commands:" in fresh and fresh.split("Commands:")[1] == loaded.split("Commands:")[1]
    for name in COMMANDS:
        command = cli.get_command(click.Context(cli), name)
        assert command is not None and cli.lazy[name][2] == command.get_short_help_str(1000)
