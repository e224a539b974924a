"""The cache reuses a stored outcome only while it matches its checksum: an edited or
damaged measure is simulated again and reported once, never spread into a new experiment.
Outcomes stored before checksums existed are trusted as they were."""

from __future__ import annotations

import shutil
import sqlite3
from contextlib import closing
from pathlib import Path

import pytest
from click.testing import CliRunner

from revolt.cli import cli
from revolt.config import load_config
from revolt.executors.cache import PhenotypeCache, outcome_checksum, reusable
from revolt.seeding import seeded_cache
from revolt.store import open_store

REPO = Path(__file__).resolve().parents[1]
EDITED = "baseline-r0-g1-i2"
EVOLVE = ["evolve", "--config", str(REPO / "experiments.toml"), "--profile", "tiny"]
LEGACY = sorted((REPO / "tests" / "data").glob("legacy-*.db"))


def _edit_speed(db: Path, robot: str, speed: float) -> None:
    with closing(sqlite3.connect(db)) as connection, connection:
        changed = connection.execute(
            "UPDATE evaluation SET speed = ? WHERE robot_id = ?", (speed, robot)
        ).rowcount
    assert changed == 1


@pytest.fixture(scope="module")
def baseline_db(tmp_path_factory: pytest.TempPathFactory) -> Path:
    db = tmp_path_factory.mktemp("checksum") / "baseline.db"
    args = [*EVOLVE, "--experiment", "baseline", "--db", str(db), "--workers", "0", "--quiet"]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    return db


def test_every_outcome_is_stored_with_a_checksum_that_matches(baseline_db: Path) -> None:
    with open_store(baseline_db) as store:
        known = store.known_outcomes()
    assert known and all(checksum is not None for _, _, checksum, _ in known)
    assert all(outcome_checksum(key, m) == checksum for key, m, checksum, _ in known)
    assert PhenotypeCache().seed(known) == []


def test_an_edited_speed_is_not_reused_and_is_reported_once(
    baseline_db: Path, tmp_path: Path
) -> None:
    db = tmp_path / "edited.db"
    shutil.copyfile(baseline_db, db)
    with open_store(db) as store:
        key = next(k for k, _, _, robot in store.known_outcomes() if robot == EDITED)
    _edit_speed(db, EDITED, 99.0)
    configs = load_config(REPO / "experiments.toml", "tiny", ["battery"])
    notices: list[str] = []
    with open_store(db) as store:
        cache = seeded_cache(store, configs, notices.append)
    assert cache is not None
    reused = cache.get(key)  # another robot with the same job may still hold the true one
    assert reused is None or reused.speed != 99.0
    assert len(notices) == 1
    assert f"1 stored outcome(s) no longer match their checksum ({EDITED})" in notices[0]

    # The command says it once, in one line, and the new experiment holds no 99.
    args = [*EVOLVE, "--experiment", "battery", "--db", str(db), "--workers", "0", "--quiet"]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    warnings = [line for line in result.output.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1 and EDITED in warnings[0], result.output
    with closing(sqlite3.connect(db)) as connection:
        best = connection.execute(
            "SELECT max(speed) FROM evaluation WHERE robot_id LIKE 'battery-%'"
        ).fetchone()[0]
        kept = connection.execute(
            "SELECT speed FROM evaluation WHERE robot_id = ?", (EDITED,)
        ).fetchone()[0]
    assert best < 99.0
    assert kept == 99.0  # the stored row is reported, not repaired


@pytest.mark.parametrize("legacy", LEGACY, ids=lambda p: p.name)
def test_outcomes_stored_without_a_checksum_are_trusted(legacy: Path, tmp_path: Path) -> None:
    db = tmp_path / legacy.name
    shutil.copyfile(legacy, db)
    with open_store(db) as store:
        known = store.known_outcomes()
    assert all(checksum is None for _, _, checksum, _ in known)
    cache = PhenotypeCache()
    assert cache.seed(known) == []
    assert len(cache) == len({key for key, measures, _, _ in known if reusable(measures)})
