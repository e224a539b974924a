"""A run killed with SIGKILL (or stopped by Ctrl-C) resumes to exactly the uninterrupted one."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from contextlib import closing
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from helpers import tiny_variant

from revolt.cli import cli
from revolt.store import open_store


@pytest.fixture(scope="module")
def config(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny profile with more generations, so that a kill lands mid-run."""
    return tiny_variant(tmp_path_factory.mktemp("cfg"), generations=6)


def evolve_args(config: Path, db: Path, *extra: str) -> list[str]:
    return ["evolve", "--config", str(config), "--profile", "tiny", "--db", str(db), *extra]


def command(config: Path, db: Path, *extra: str) -> list[str]:
    """The driver as its own process, evaluating on a pool of two workers."""
    args = evolve_args(config, db, "--quiet", "--workers", "2", *extra)
    return [sys.executable, "-m", "revolt", *args]


def committed_generations(db: Path) -> int:
    if not db.exists():
        return 0
    try:
        with closing(sqlite3.connect(f"file:{db}?mode=ro", uri=True)) as connection:
            return int(connection.execute("SELECT count(*) FROM generation").fetchone()[0])
    except sqlite3.Error:
        return 0


def snapshot(db: Path) -> tuple[pd.DataFrame, pd.DataFrame, list[tuple[object, ...]]]:
    with open_store(db, create=False) as store:
        export, population = store.export_frame(), store.population_frame()
    with closing(sqlite3.connect(db)) as connection:
        robots = connection.execute(
            "SELECT id, genotype, parents, born FROM robot ORDER BY id"
        ).fetchall()
    return export, population, robots


@pytest.fixture(scope="module")
def uninterrupted(config: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The reference: the same command never interrupted (in this process, no pool)."""
    db = tmp_path_factory.mktemp("ref") / "ref.db"
    result = CliRunner().invoke(cli, evolve_args(config, db, "--quiet", "--workers", "0"))
    assert result.exit_code == 0, result.output
    return db


def assert_same_run(db: Path, reference: Path) -> None:
    got, want = snapshot(db), snapshot(reference)
    pd.testing.assert_frame_equal(got[0], want[0])
    pd.testing.assert_frame_equal(got[1], want[1])
    assert got[2] == want[2]
    assert got[0]["robot_id"].is_unique


def assert_start_of_run(db: Path, reference: Path) -> None:
    """What a killed run left behind is exactly the start of the uninterrupted run."""
    if committed_generations(db) == 0:
        return
    got, want = snapshot(db), snapshot(reference)
    robots = want[0]["robot_id"].isin(got[0]["robot_id"])
    pd.testing.assert_frame_equal(
        got[0].reset_index(drop=True), want[0][robots].reset_index(drop=True)
    )
    keys = ["experiment", "repetition", "generation"]
    stored = want[1].set_index(keys).index.isin(got[1].set_index(keys).index)
    pd.testing.assert_frame_equal(
        got[1].reset_index(drop=True), want[1][stored].reset_index(drop=True)
    )
    assert set(got[2]) <= set(want[2])


def wait_for(db: Path, generations: int, process: subprocess.Popen[bytes]) -> None:
    deadline = time.monotonic() + 120
    while committed_generations(db) < generations and process.poll() is None:
        assert time.monotonic() < deadline, "the run made no progress"
        time.sleep(0.01)


# 14 generations in all (7 per experiment); kill points before, between and after commits,
# the last ones drawn from a seeded Generator so the "random moment" is reproducible.
KILL_AFTER = sorted({0, 1, 7, *np.random.default_rng(5).integers(2, 14, size=2).tolist()})


@pytest.mark.slow
def test_sigkill_then_resume_equals_uninterrupted(
    config: Path, uninterrupted: Path, tmp_path: Path
) -> None:
    """One run, killed at every kill point in turn and resumed each time.

    Each resume starts from what the previous kill left behind, so one run covers every
    kill point: before anything is stored, after the first commit, between the
    experiments and at the drawn moments.
    """
    db = tmp_path / "killed.db"
    for number, after in enumerate(KILL_AFTER):
        resume = ["--resume"] if number else []
        process = subprocess.Popen(
            command(config, db, *resume), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
        )
        wait_for(db, after, process)
        # land the kill at a varying moment inside the next generation's evaluations
        time.sleep(float(np.random.default_rng(after).uniform(0.0, 0.3)))
        if process.poll() is None:
            process.kill()
        _, stderr = process.communicate()
        assert process.returncode in (0, -signal.SIGKILL), (after, stderr)
        assert_start_of_run(db, uninterrupted)
    done = subprocess.run(command(config, db, "--resume"), capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert_same_run(db, uninterrupted)


@pytest.mark.slow
def test_ctrl_c_stops_cleanly_and_resumes(
    config: Path, uninterrupted: Path, tmp_path: Path
) -> None:
    db = tmp_path / "interrupted.db"
    # Python turns SIGINT into KeyboardInterrupt unless it starts with SIGINT ignored, as
    # every process of a background job does; the driver must start as a terminal's would.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        process = subprocess.Popen(
            command(config, db), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
    finally:
        signal.signal(signal.SIGINT, previous)
    wait_for(db, 3, process)
    os.kill(process.pid, signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    if process.returncode == 0:
        pytest.fail("the run finished before the interrupt reached it")
    assert process.returncode == 130, stderr
    assert "--resume" in stderr and "Traceback" not in stderr
    with open_store(db, create=False) as store:
        statuses = {run.status for run in store.runs_overview() if run.status}
    assert "interrupted" in statuses
    done = subprocess.run(command(config, db, "--resume"), capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert_same_run(db, uninterrupted)
