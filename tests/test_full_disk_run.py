"""A disk that fills up during a run: the commit fails in one line (exit 1), and the run
is still marked failed with its lease given back, thanks to the room kept beside the
database; once there is room again, --resume continues it."""

from __future__ import annotations

import sqlite3
import subprocess
import sys
import time
from collections.abc import Callable
from contextlib import closing
from pathlib import Path

from helpers import fill_disk, tiny_variant


def _rows(db: Path, sql: str) -> list[tuple[object, ...]]:
    try:
        with closing(sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=0.1)) as connection:
            return list(connection.execute(sql))
    except sqlite3.Error:
        return []


def test_a_disk_full_at_the_first_commit_leaves_the_run_failed_and_free(
    tmpfs: Callable[..., Path], tmp_path: Path
) -> None:
    # Longer episodes, so that the disk is full before the first generation is saved.
    config = tiny_variant(tmp_path, duration=8.0)
    disk = tmpfs(size="8m")
    db = disk / "run.db"
    command = [
        sys.executable, "-m", "revolt", "evolve", "--config", str(config),
        "--profile", "tiny", "--db", str(db), "--workers", "1", "--quiet",
    ]  # fmt: skip
    driver = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 180
    # Running under its lease: the next write is the first generation's commit.
    while _rows(db, "SELECT r.status, count(l.run_id) FROM run r LEFT JOIN lease l") != [
        ("running", 1)
    ]:
        assert driver.poll() is None, driver.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.02)
    assert (disk / ".run.db.reserve").stat().st_size > 0  # the room kept while it runs
    fill_disk(disk / "filler")
    _, stderr = driver.communicate(timeout=300)

    assert driver.returncode == 1, stderr
    assert (
        stderr.strip().splitlines()[-1] == f"Error: {db}: cannot write (database or disk is full)"
    )
    assert _rows(db, "SELECT count(*) FROM generation") == [(0,)]  # it was the first commit
    assert _rows(db, "SELECT status FROM run") == [("failed",)], stderr
    assert _rows(db, "SELECT count(*) FROM lease") == [(0,)]
    assert sorted(p.name for p in disk.iterdir() if not p.name.startswith("run.db")) == ["filler"]

    (disk / "filler").unlink()
    resumed = subprocess.run([*command, "--resume"], capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    assert {row[0] for row in _rows(db, "SELECT status FROM run")} == {"finished"}
