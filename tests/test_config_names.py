"""Experiment names: printable, 1-200 characters, no control characters; one line naming
the key, before anything is written."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from revolt.cli import cli
from revolt.config import load_config
from revolt.errors import ConfigError

TEMPLATE = """\
[protocol]
seed = 3
repetitions = {repetitions}
[protocol.evolution]
mu = 4
lam = 4
generations = 2
[protocol.simulation]
duration = 1.0
[experiments.{name}]
formulation = "speed"
"""


def write(tmp_path: Path, name: str, repetitions: int = 1) -> Path:
    path = tmp_path / "experiments.toml"
    # json.dumps gives a TOML basic string (escapes included) for the table name.
    path.write_text(TEMPLATE.format(name=json.dumps(name), repetitions=repetitions))
    return path


@pytest.mark.parametrize(
    ("name", "key"),
    [
        ("", "experiments.''"),
        ("   ", "experiments.'   '"),
        ("two\nlines", "experiments.'two\\nlines'"),
        ("tab\tseparated", "experiments.'tab\\tseparated'"),
        ("bell\x07", "experiments.'bell\\x07'"),
        (" padded", "experiments.' padded'"),
        ("x" * 201, "experiments.'xxxxxxxx"),
    ],
    ids=["empty", "spaces", "newline", "tab", "control", "leading-space", "too-long"],
)
def test_bad_names_are_one_line_naming_the_key(tmp_path: Path, name: str, key: str) -> None:
    config = write(tmp_path, name)
    with pytest.raises(ConfigError) as caught:
        load_config(config)
    assert str(caught.value).startswith(f"{key}"), str(caught.value)
    assert "1-200 printable characters" in str(caught.value)
    assert "\n" not in str(caught.value)
    db = tmp_path / "r.db"
    result = CliRunner().invoke(cli, ["evolve", "--config", str(config), "--db", str(db)])
    assert result.exit_code == 2, result.output
    assert result.output.count("\n") == 1 and result.output.startswith(f"Error: {key}")
    assert not db.exists()


@pytest.mark.parametrize("name", ["battery", "Batterie à 26,8 J", "a" * 200, "x", "with space"])
def test_good_names_pass(tmp_path: Path, name: str) -> None:
    (config,) = load_config(write(tmp_path, name))
    assert config.name == name


def test_a_name_that_leaves_no_room_for_robot_ids_is_refused_before_writing(
    tmp_path: Path,
) -> None:
    # 191 characters pass as a name, but "-r10-g2-i3" makes its robot ids 201 long.
    config = write(tmp_path, "n" * 191, repetitions=11)
    db = tmp_path / "r.db"
    result = CliRunner().invoke(cli, ["evolve", "--config", str(config), "--db", str(db)])
    assert result.exit_code == 2, result.output
    assert result.output.startswith("Error: experiments.'nnnn")
    assert "too long for its robot ids (201 characters" in result.output
    assert result.output.count("\n") == 1
    assert not db.exists()
