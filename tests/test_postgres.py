"""A shared PostgreSQL database: two drivers at once, same results as SQLite, every command.

These tests need a PostgreSQL server; ``REVOLT_TEST_PG_URL`` names a database on it whose
role may create databases (``.ci/run`` starts one and sets it). Each test module gets a
fresh database of its own, dropped afterwards.
"""

from __future__ import annotations

import io
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner
from helpers import fresh_pg_database
from sqlalchemy.engine import make_url

from revolt.cli import cli
from revolt.store import open_store

pytestmark = pytest.mark.postgres

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "experiments.toml"
PG_URL = os.environ.get("REVOLT_TEST_PG_URL")


@pytest.fixture(scope="module")
def pg_url() -> Iterator[str]:
    if not PG_URL:
        pytest.skip("REVOLT_TEST_PG_URL is not set: no PostgreSQL server to test against")
    yield from fresh_pg_database(make_url(PG_URL))


def evolve_command(db: str, experiment: str) -> list[str]:
    # Evaluations run in each driver's own process: what is shared is the database.
    return [
        *(sys.executable, "-m", "revolt", "evolve", "--config", str(CONFIG)),
        *("--profile", "tiny", "--experiment", experiment, "--db", db, "--quiet"),
        *("--workers", "0"),
    ]


@pytest.fixture(scope="module")
def evolved(pg_url: str, tiny_evolved_db: Path) -> tuple[str, Path]:
    """The tiny profile written by two drivers at once into PostgreSQL, and its SQLite twin.

    The twin is the shared tiny evolution of the test run (the same command on SQLite).
    """
    # Both drivers start on an empty database: the store must serialise creating its tables.
    drivers = [
        subprocess.Popen(
            evolve_command(pg_url, name),
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        for name in ("baseline", "battery")
    ]
    for driver in drivers:
        output, _ = driver.communicate(timeout=300)
        assert driver.returncode == 0, output
    return pg_url, tiny_evolved_db


def tables(db: str | Path) -> list[pd.DataFrame]:
    """Everything a run stores, minus the timing columns."""
    with open_store(db, create=False) as store:
        generations = store.generation_frame().drop(columns=["wall_time"])
        return [store.export_frame(), store.population_frame(), generations]


@pytest.mark.slow
def test_two_drivers_at_once_give_the_sqlite_results(evolved: tuple[str, Path]) -> None:
    pg, sqlite = evolved
    on_pg, on_sqlite = tables(pg), tables(sqlite)
    assert set(on_pg[0]["experiment"]) == {"baseline", "battery"}
    assert len(on_pg[0]) == 2 * (4 + 2 * 4)
    for expected, got in zip(on_sqlite, on_pg, strict=True):
        pd.testing.assert_frame_equal(got, expected)
    with open_store(pg, create=False) as store:
        statuses = {(run.experiment, run.status) for run in store.runs_overview()}
    assert statuses == {("baseline", "finished"), ("battery", "finished")}


def untimed(runs_output: str) -> list[list[str]]:
    """The cells of `revolt runs` without the start and finish times and the share reused.

    What the cache reused depends on what the database held when each driver started
    (two drivers at once here, one after the other for the SQLite twin), not on results.
    """
    header, *rows = (line.split("\t") for line in runs_output.strip().splitlines())
    history = ("started", "finished", "reused")
    keep = [i for i, name in enumerate(header) if name not in history]
    assert len(keep) == len(header) - len(history), header
    return [[cells[i] for i in keep] for cells in (header, *rows)]


@pytest.mark.slow
def test_read_commands_and_replay_work_on_postgresql(
    evolved: tuple[str, Path], tmp_path: Path
) -> None:
    # Every read command prints on PostgreSQL exactly what it prints on the SQLite twin.
    pg, sqlite = evolved
    runner = CliRunner()

    def both(*args: str) -> tuple[str, str]:
        outputs = []
        for db in (pg, str(sqlite)):
            result = runner.invoke(cli, [args[0], "--db", db, *args[1:]])
            assert result.exit_code == 0, result.output
            outputs.append(result.output)
        return outputs[0], outputs[1]

    on_pg, on_sqlite = both("runs")
    assert untimed(on_pg) == untimed(on_sqlite)
    assert [row[0] for row in untimed(on_pg)[1:]] == ["baseline", "battery"]
    csv = {}
    for name, db in (("pg", pg), ("sqlite", str(sqlite))):
        csv[name] = tmp_path / f"{name}.csv"
        args = ["export", "--db", db, "--format", "csv", "--out", str(csv[name])]
        export = runner.invoke(cli, args)
        assert export.exit_code == 0, export.output
    assert csv["pg"].read_bytes() == csv["sqlite"].read_bytes()
    assert len(pd.read_csv(csv["pg"])) == 24
    on_pg, on_sqlite = both("analyze", "--table", "summary", "--format", "csv")
    assert on_pg == on_sqlite
    assert set(pd.read_csv(io.StringIO(on_pg))["experiment"]) == {"baseline", "battery"}
    on_pg, on_sqlite = both("replay", "--best", "--experiment", "battery")
    assert on_pg == on_sqlite
    assert "Replay matches the stored measures exactly." in on_pg


@pytest.mark.slow
def test_resume_on_postgresql_skips_finished_runs(evolved: tuple[str, Path]) -> None:
    pg, _ = evolved
    before = tables(pg)
    args = ["evolve", "--config", str(CONFIG), "--profile", "tiny", "--db", pg, "--resume"]
    result = CliRunner().invoke(cli, [*args, "--workers", "0"])
    assert result.exit_code == 0, result.output
    assert "baseline rep 0: already finished (2 generations)" in result.output
    assert "battery rep 0: already finished (2 generations)" in result.output
    for expected, got in zip(before, tables(pg), strict=True):
        pd.testing.assert_frame_equal(got, expected)


def test_unreachable_server_is_one_line_without_password() -> None:
    if not PG_URL:
        pytest.skip("REVOLT_TEST_PG_URL is not set: no PostgreSQL server to test against")
    wrong = make_url(PG_URL).set(password="not-the-password-42")
    url = wrong.render_as_string(hide_password=False)
    result = CliRunner().invoke(cli, ["runs", "--db", url])
    assert result.exit_code == 2
    assert result.output.count("\n") == 1 and result.output.startswith("Error: ")
    assert "not-the-password-42" not in result.output
