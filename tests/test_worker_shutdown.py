"""Evaluation workers end with their driver: within a second of a SIGKILL, and quietly.

A worker is busy for seconds at a time inside one evaluation, so it notices its driver's
end only if it watches for it: these tests start real drivers with long evaluations, end
them in the ways cron, systemd and the OOM killer do, and watch the worker processes.
"""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import TERMINATED, tiny_variant


@pytest.fixture(scope="module")
def config(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny profile with 120 s evaluations: each keeps a worker busy for seconds."""
    return tiny_variant(tmp_path_factory.mktemp("cfg"), duration=120.0)


def start(config: Path, db: Path, session: bool = False) -> subprocess.Popen[str]:
    command = [
        sys.executable, "-m", "revolt", "evolve", "--config", str(config), "--profile", "tiny",
        "--experiment", "baseline", "--db", str(db), "--quiet", "--workers", "2",
    ]  # fmt: skip
    return subprocess.Popen(
        command,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=session,
    )


def workers_of(pid: int) -> list[int]:
    """The evaluation workers (spawned children) of process ``pid``."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes()
        except OSError:
            continue
        parent = int(stat.rsplit(")", 1)[1].split()[1])
        if parent == pid and b"spawn_main" in cmdline:
            found.append(int(entry.name))
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def busy_workers(process: subprocess.Popen[str]) -> list[int]:
    """Wait until the driver's two workers exist and are inside their first evaluations."""
    deadline = time.monotonic() + 60
    while len(workers := workers_of(process.pid)) < 2:
        assert process.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    time.sleep(3.0)  # start-up done; each is now seconds into a 120 s evaluation
    assert process.poll() is None
    return workers


def seconds_until_gone(pids: list[int], limit: float = 30.0) -> float:
    started = time.monotonic()
    while any(alive(pid) for pid in pids):
        if time.monotonic() - started > limit:
            break
        time.sleep(0.02)
    return time.monotonic() - started


def test_workers_stop_within_a_second_when_the_driver_is_killed(
    config: Path, tmp_path: Path
) -> None:
    process = start(config, tmp_path / "r.db")
    workers = busy_workers(process)
    process.kill()
    assert seconds_until_gone(workers) < 1.5
    # The workers share the driver's stderr: no traceback from them either.
    _, stderr = process.communicate(timeout=60)
    assert "Traceback" not in stderr, stderr


def test_sigterm_to_the_driver_alone_stops_it_and_its_workers_quietly(
    config: Path, tmp_path: Path
) -> None:
    db = tmp_path / "r.db"
    process = start(config, db)
    workers = busy_workers(process)
    os.kill(process.pid, signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 143
    assert stderr == TERMINATED
    assert seconds_until_gone(workers) < 1.5


def test_sigterm_to_the_whole_group_leaves_the_driver_in_charge(
    config: Path, tmp_path: Path
) -> None:
    # systemd and `kill -TERM -PGID` signal every process; the workers must leave the
    # stopping to the driver instead of dying mid-batch as crashed evaluations.
    db = tmp_path / "r.db"
    process = start(config, db, session=True)
    workers = busy_workers(process)
    os.killpg(process.pid, signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 143
    assert stderr == TERMINATED
    assert seconds_until_gone(workers) < 1.5
    with sqlite3.connect(db) as connection:
        crashed = connection.execute(
            "SELECT count(*) FROM evaluation WHERE failure LIKE 'worker crashed%'"
        ).fetchone()[0]
        statuses = [row[0] for row in connection.execute("SELECT status FROM run")]
    assert crashed == 0 and statuses == ["interrupted"]
