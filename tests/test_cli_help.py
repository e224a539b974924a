"""Every command explains itself: help text with a runnable example."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from revolt.cli import cli

COMMANDS = sorted(cli.commands)


def test_all_commands_are_registered() -> None:
    expected = {"analyze", "calibrate", "evolve", "export", "regress", "replay", "runs", "sample"}
    assert expected <= set(COMMANDS)


@pytest.mark.parametrize("name", COMMANDS)
def test_help_has_an_example(name: str) -> None:
    result = CliRunner().invoke(cli, [name, "--help"])
    assert result.exit_code == 0, result.output
    examples = [line.strip() for line in result.output.splitlines() if "Example:" in line]
    assert examples, f"revolt {name} --help shows no example"
    assert all(
        example.split("Example:", 1)[1].strip().startswith(f"revolt {name}") for example in examples
    )


def test_top_level_help_lists_every_command() -> None:
    result = CliRunner().invoke(cli, ["--help"])
    assert result.exit_code == 0
    for name in COMMANDS:
        assert name in result.output
