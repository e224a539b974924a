"""Bounds and small promises: seeds, population and worker limits, a config error that
writes nothing, and whose --stale-after rules a takeover."""

from __future__ import annotations

import os
import sqlite3
from contextlib import closing
from datetime import UTC, datetime, timedelta
from pathlib import Path

import pytest
from helpers import assert_one_line, cli

from revolt.config import load_config
from revolt.errors import ConfigError, RunBusy
from revolt.store import open_store

REPO = Path(__file__).resolve().parents[1]
EXPERIMENTS = REPO / "experiments.toml"
TINY = ["--config", str(EXPERIMENTS), "--profile", "tiny"]


def test_a_negative_calibration_seed_is_a_usage_error() -> None:
    assert_one_line(
        cli("calibrate", *TINY, "--seed", "-5", "--samples", "1"), 2, "--seed", "got -5"
    )


@pytest.mark.parametrize("key", ["mu", "lam"])
def test_populations_are_bounded(key: str) -> None:
    with pytest.raises(ConfigError, match=rf"evolution\.{key}: must be at most 100000"):
        load_config(EXPERIMENTS, "tiny", ["battery"], {"evolution": {key: 10**8}})


def test_workers_are_bounded_and_nothing_is_written(tmp_path: Path) -> None:
    db = tmp_path / "never.db"
    assert_one_line(cli("calibrate", *TINY, "--samples", "1", "--workers", "100000"), 2, "workers")
    assert_one_line(cli("evolve", *TINY, "--workers", "100000", "--db", db), 2, "workers", "100000")
    assert not db.exists()


def test_more_workers_than_cpus_warn_in_assert_one_line() -> None:
    workers = (os.cpu_count() or 1) + 1
    result = cli("calibrate", *TINY, "--samples", "1", "--workers", str(workers), "--json")
    assert result.exit_code == 0, result.output
    warnings = [line for line in result.output.splitlines() if line.startswith("warning:")]
    assert warnings == [
        f"warning: {workers} workers on {os.cpu_count()} CPUs: the evaluations share the "
        "CPUs, so more workers than CPUs only adds memory and start-up time"
    ]


@pytest.mark.parametrize("source", ["nosuch", "battery"], ids=["missing", "itself"])
def test_a_seed_from_error_creates_no_database(tmp_path: Path, source: str) -> None:
    config = tmp_path / "seeded.toml"
    text = EXPERIMENTS.read_text()
    config.write_text(
        text.replace("[experiments.battery]\n", f'[experiments.battery]\nseed_from = "{source}"\n')
    )
    db = tmp_path / "never.db"
    result = cli("evolve", "--config", config, "--profile", "tiny", "--db", db)
    assert_one_line(
        result, 2, "experiments.battery.evolution.seed_from", f"no experiment '{source}'"
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["seeded.toml"]


def test_the_running_drivers_stale_after_rules_a_takeover(
    filled_db: Path,
) -> None:
    with open_store(filled_db) as store:
        run_id = store.runs(store.experiments()[0].id)[0].id
        store.take_lease(run_id, stale_after=60)
    # Its last heartbeat 10 s ago: stale for a caller's 2 s, not for the holder's 60 s.
    beat = (datetime.now(UTC) - timedelta(seconds=10)).replace(tzinfo=None)
    with closing(sqlite3.connect(filled_db)) as connection, connection:
        connection.execute("UPDATE lease SET heartbeat = ?, pid = ?", (beat.isoformat(" "), 1))
    with open_store(filled_db) as store, pytest.raises(RunBusy, match="60 s after its last"):
        store.take_lease(run_id, stale_after=2)
