"""A stored JSON cell edited by hand or damaged is one line naming its table, row and
column (exit 2) for every command that reads it, and nothing is written after it."""

from __future__ import annotations

import sqlite3
from contextlib import closing
from pathlib import Path

import pytest
from helpers import assert_one_line, cli

from revolt.errors import StoreError
from revolt.store.cells import CorruptCell, decode

REPO = Path(__file__).resolve().parents[1]
ROBOT = "battery-r0-g2-i0"
EVOLVE = ["evolve", "--config", str(REPO / "experiments.toml"), "--profile", "tiny"]


def edit(db: Path, sql: str, *values: object) -> None:
    with closing(sqlite3.connect(db)) as connection, connection:
        assert connection.execute(sql, values).rowcount >= 1


def dump(db: Path) -> list[str]:
    with closing(sqlite3.connect(db)) as connection:
        return list(connection.iterdump())


# (table, column, key column, row, bad text, what the message says) -> the commands hit.
CASES = [
    ("evaluation", "final_pose", "robot_id", ROBOT, "notjson", "not valid JSON", ["replay"]),
    ("evaluation", "extra", "robot_id", ROBOT, "[1,2]", "expected an object", ["replay"]),
    ("robot", "descriptors", "id", ROBOT, "{", "not valid JSON", ["export", "replay", "analyze"]),
    ("robot", "descriptors", "id", ROBOT, '{"joints": "x"}', "not a number", ["export"]),
    ("robot", "parents", "id", ROBOT, '"x"', "expected a list, found a string", ["export"]),
    ("robot", "genotype", "id", ROBOT, "x", "not valid JSON", ["replay"]),
]  # fmt: skip
COMMANDS = {
    "replay": ["replay", ROBOT, "--duration", "0.1"],
    "export": ["export", "--out", "-"],
    "analyze": ["analyze", "--table", "summary", "--format", "csv"],
}


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c[0]}.{c[1]}={c[4]}")
def test_a_damaged_cell_is_named_by_every_command_that_reads_it(
    tiny_evolved_copy: Path, case: tuple[str, str, str, str, str, str, list[str]]
) -> None:
    table, column, key, row, text, problem, commands = case
    edit(tiny_evolved_copy, f"UPDATE {table} SET {column} = ? WHERE {key} = ?", text, row)
    before = dump(tiny_evolved_copy)
    where = f"damaged cell in table {table}, row {row}, column {column}: {problem}"
    for command in commands:
        assert_one_line(cli(*COMMANDS[command], "--db", tiny_evolved_copy), 2, where)
    assert dump(tiny_evolved_copy) == before


def test_damaged_generation_statistics_are_named_by_runs(tiny_evolved_copy: Path) -> None:
    edit(tiny_evolved_copy, "UPDATE generation SET stats = 'x' WHERE \"index\" = 1")
    result = cli("runs", "--db", tiny_evolved_copy)
    assert_one_line(
        result, 2, "damaged cell in table generation, row run ", " generation 1, column stats"
    )


@pytest.fixture(scope="module")
def baseline_db(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A database holding the tiny baseline alone (evolved for real)."""
    db = tmp_path_factory.mktemp("baseline") / "baseline.db"
    result = cli(*EVOLVE, "--experiment", "baseline", "--db", db, "--workers", "0", "--quiet")
    assert result.exit_code == 0, result.output
    return db


def test_evolve_on_a_damaged_baseline_leaves_nothing_behind(
    baseline_db: Path, tmp_path: Path
) -> None:
    db = tmp_path / "damaged.db"
    db.write_bytes(baseline_db.read_bytes())
    edit(db, "UPDATE evaluation SET final_pose = 'notjson' WHERE robot_id = 'baseline-r0-g1-i2'")
    before = dump(db)
    result = cli(*EVOLVE, "--experiment", "battery", "--db", db, "--workers", "0", "--quiet")
    assert result.exit_code == 2, result.output
    errors = [line for line in result.output.splitlines() if line.startswith("Error: ")]
    assert len(errors) == 1 and result.output.strip().endswith(errors[0]), result.output
    assert "table evaluation, row baseline-r0-g1-i2, column final_pose" in errors[0]
    assert dump(db) == before  # no battery experiment, no run, no lease


def test_the_decoder_checks_json_shape_and_items() -> None:
    assert decode('{"a": 1.5}', "t", 1, "c", dict, float) == {"a": 1.5}
    assert decode("[NaN, 2]", "t", 1, "c", list, (int, float))[1] == 2
    for text, shape, items, problem in [
        (None, dict, None, "not valid JSON (no text)"),
        ("[true]", list, (int, float), "not a number: True"),
        ("3", dict, None, "expected an object, found a number"),
    ]:
        with pytest.raises(CorruptCell, match=r"table t, row 1, column c: ") as caught:
            decode(text, "t", 1, "c", shape, items)
        assert problem in str(caught.value)
        assert isinstance(caught.value, StoreError) and caught.value.exit_code == 2
