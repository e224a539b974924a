"""A shared PostgreSQL database: two drivers at once, same results as SQLite, every command.

These tests need a PostgreSQL server; ``REVOLT_TEST_PG_URL`` names a database on it whose
role may create databases (``.ci/run`` starts one and sets it). Each test module gets a
fresh database of its own, dropped afterwards.
"""

from __future__ import annotations

import os
import subprocess
import sys
import uuid
from collections.abc import Iterator
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner
from sqlalchemy import create_engine, text
from sqlalchemy.engine import URL, make_url

from revolt.cli import cli
from revolt.store import open_store

pytestmark = pytest.mark.postgres

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "experiments.toml"
PG_URL = os.environ.get("REVOLT_TEST_PG_URL")


def _fresh_database(admin: URL) -> Iterator[str]:
    """Create an empty database beside ``admin``'s, yield its URL, drop it afterwards."""
    name = f"revolt_test_{uuid.uuid4().hex[:12]}"
    engine = create_engine(admin, isolation_level="AUTOCOMMIT")
    try:
        with engine.connect() as connection:
            connection.execute(text(f'CREATE DATABASE "{name}"'))
        yield admin.set(database=name).render_as_string(hide_password=False)
        with engine.connect() as connection:
            connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
    finally:
        engine.dispose()


@pytest.fixture(scope="module")
def pg_url() -> Iterator[str]:
    if not PG_URL:
        pytest.skip("REVOLT_TEST_PG_URL is not set: no PostgreSQL server to test against")
    yield from _fresh_database(make_url(PG_URL))


def evolve_command(db: str, experiment: str) -> list[str]:
    return [
        *(sys.executable, "-m", "revolt", "evolve", "--config", str(CONFIG)),
        *("--profile", "tiny", "--experiment", experiment, "--db", db, "--quiet"),
    ]


@pytest.fixture(scope="module")
def evolved(pg_url: str, tmp_path_factory: pytest.TempPathFactory) -> tuple[str, Path]:
    """The tiny profile written by two drivers at once into PostgreSQL, and into SQLite."""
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
    sqlite = tmp_path_factory.mktemp("sqlite") / "tiny.db"
    result = CliRunner().invoke(
        cli,
        ["evolve", "--config", str(CONFIG), "--profile", "tiny", "--db", str(sqlite), "--quiet"],
    )
    assert result.exit_code == 0, result.output
    return pg_url, sqlite


def tables(db: str | Path) -> list[pd.DataFrame]:
    """Everything a run stores, minus the timing columns."""
    with open_store(db, create=False) as store:
        generations = store.generation_frame().drop(columns=["wall_time"])
        return [store.export_frame(), store.population_frame(), generations]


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


def test_read_commands_and_replay_work_on_postgresql(
    evolved: tuple[str, Path], tmp_path: Path
) -> None:
    pg, _ = evolved
    runner = CliRunner()
    runs = runner.invoke(cli, ["runs", "--db", pg])
    assert runs.exit_code == 0, runs.output
    assert "baseline" in runs.output and "battery" in runs.output
    out = tmp_path / "robots.csv"
    export = runner.invoke(cli, ["export", "--db", pg, "--format", "csv", "--out", str(out)])
    assert export.exit_code == 0, export.output
    assert len(pd.read_csv(out)) == 24
    table = runner.invoke(cli, ["analyze", "--db", pg, "--table", "summary", "--format", "csv"])
    assert table.exit_code == 0, table.output
    assert "battery" in table.output
    replay = runner.invoke(cli, ["replay", "--db", pg, "--best", "--experiment", "battery"])
    assert replay.exit_code == 0, replay.output
    assert "battery" in replay.output


def test_resume_on_postgresql_skips_finished_runs(evolved: tuple[str, Path]) -> None:
    pg, _ = evolved
    before = tables(pg)
    result = CliRunner().invoke(
        cli,
        ["evolve", "--config", str(CONFIG), "--profile", "tiny", "--db", pg, "--resume"],
    )
    assert result.exit_code == 0, result.output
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
