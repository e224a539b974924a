"""Every command explains itself: help text with a runnable example."""

from __future__ import annotations

import shlex

import pytest
from click.testing import CliRunner

from revolt.cli import cli

COMMANDS = sorted(cli.commands)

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
    command = cli.commands[name]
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
