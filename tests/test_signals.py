"""SIGTERM (what cron, systemd, Kubernetes and CI send) stops a command like Ctrl-C does:
workers stopped, the run marked interrupted, one line, exit code 143."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from helpers import TERMINATED, tiny_variant

from revolt.store import open_store

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def config(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny profile with more generations, so that the signal lands mid-run."""
    return tiny_variant(tmp_path_factory.mktemp("cfg"), generations=6)


def command(config: Path, db: Path, *extra: str) -> list[str]:
    return [
        sys.executable, "-m", "revolt", "evolve", "--config", str(config),
        "--profile", "tiny", "--db", str(db), "--quiet", "--workers", "2", *extra,
    ]  # fmt: skip


def committed(db: Path) -> int:
    try:
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True) as connection:
            return int(connection.execute("SELECT count(*) FROM generation").fetchone()[0])
    except sqlite3.Error:
        return 0


def frames(db: Path) -> list[pd.DataFrame]:
    with open_store(db, create=False) as store:
        return [store.export_frame(), store.population_frame()]


@pytest.fixture(scope="module")
def uninterrupted(config: Path, tmp_path_factory: pytest.TempPathFactory) -> list[pd.DataFrame]:
    db = tmp_path_factory.mktemp("ref") / "ref.db"
    subprocess.run(command(config, db), check=True, capture_output=True)
    return frames(db)


def test_sigterm_stops_evolve_like_ctrl_c_and_resumes(
    config: Path, uninterrupted: list[pd.DataFrame], tmp_path: Path
) -> None:
    db = tmp_path / "terminated.db"
    process = subprocess.Popen(
        command(config, db), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    deadline = time.monotonic() + 120
    while committed(db) < 3 and process.poll() is None:
        assert time.monotonic() < deadline
        time.sleep(0.01)
    os.kill(process.pid, signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    if process.returncode == 0:
        pytest.fail("the run finished before SIGTERM reached it")
    assert process.returncode == 143
    assert stderr == TERMINATED
    with sqlite3.connect(db) as connection:
        statuses = [row[0] for row in connection.execute("SELECT status FROM run")]
        leases = connection.execute("SELECT count(*) FROM lease").fetchone()[0]
    assert "interrupted" in statuses and "running" not in statuses
    assert leases == 0  # given back: a resume from anywhere may start at once
    done = subprocess.run(command(config, db, "--resume"), capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    for got, want in zip(frames(db), uninterrupted, strict=True):
        pd.testing.assert_frame_equal(got, want)


def test_sigterm_stops_any_command_with_one_line(tmp_path: Path) -> None:
    calibrate = [
        *(sys.executable, "-m", "revolt", "calibrate", "--config", str(REPO / "experiments.toml")),
        *("--profile", "tiny", "--samples", "400", "--workers", "1"),
    ]
    process = subprocess.Popen(
        calibrate, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path
    )
    time.sleep(4)
    assert process.poll() is None, process.communicate()
    os.kill(process.pid, signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 143
    assert stderr == "Terminated\n"
