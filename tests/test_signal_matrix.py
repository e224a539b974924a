"""SIGINT, SIGTERM and SIGHUP at any moment of `revolt evolve`: one line, the signal's exit
code, no traceback, no run left "running", no lease, no process left behind.

Each case is a real driver with a real worker, started in its own session (so a signal to
its process group reaches nobody else), stopped at one of four moments found from the
database and /proc, not from sleeps: while it starts (its handlers in place, imports
running), while the initial population is evaluated, while a generation is being saved
(the test holds SQLite's write lock, so the driver is stopped inside its commit) and right
after a generation was committed.

Every signal meets every moment; the delivery (to the process or to its group), the
terminal (a pseudo-terminal or pipes) and the display (live or --quiet) vary across the
cases so that each of their values meets each signal and each moment.
REVOLT_FULL_SIGNAL_MATRIX=1 runs all 96 combinations instead of these 12.
"""

from __future__ import annotations

import itertools
import os
import pty
import re
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import closing, contextmanager
from dataclasses import dataclass
from pathlib import Path

import pytest
from helpers import tiny_variant

SIGNALS = {
    "SIGINT": (signal.SIGINT, 130),
    "SIGTERM": (signal.SIGTERM, 143),
    "SIGHUP": (signal.SIGHUP, 129),
}
WORDS = {"SIGINT": "Interrupted", "SIGTERM": "Terminated", "SIGHUP": "Hung up"}
MOMENTS = ["start-up", "evaluating", "saving", "between generations"]
DEADLINE = 180.0  # s for any one moment to come, on a loaded machine


@dataclass(frozen=True)
class Case:
    signal: str
    moment: str
    group: bool  # to the process group (a terminal's Ctrl-C) or to the process alone
    terminal: bool  # a pseudo-terminal or pipes
    quiet: bool

    def __str__(self) -> str:
        to = "group" if self.group else "process"
        tty = "pty" if self.terminal else "pipes"
        return f"{self.signal}-{self.moment}-{to}-{tty}-{'quiet' if self.quiet else 'live'}"


def _cases() -> list[Case]:
    if os.environ.get("REVOLT_FULL_SIGNAL_MATRIX") == "1":
        flags = list(itertools.product([False, True], repeat=3))
        return [
            Case(name, moment, *combo) for name in SIGNALS for moment in MOMENTS for combo in flags
        ]
    cases = []
    for s, name in enumerate(SIGNALS):
        for m, moment in enumerate(MOMENTS):
            # Each flag takes both values for every signal and every moment, and every
            # two flags meet in all four combinations.
            group, terminal, quiet = (m + s) % 2, (m // 2 + s) % 2, ((m + 1) // 2 + s) % 2
            cases.append(Case(name, moment, group == 1, terminal == 1, quiet == 1))
    return cases


@pytest.fixture(scope="module")
def config(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tiny_variant(tmp_path_factory.mktemp("matrix-config"), generations=3)


def _rows(db: Path, sql: str) -> list[tuple[object, ...]]:
    try:
        with closing(sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=0.1)) as connection:
            return list(connection.execute(sql))
    except sqlite3.Error:
        return []  # not created yet, or no tables yet


def _children(pid: int) -> set[int]:
    found: set[int] = set()
    try:
        for task in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{task}/children") as handle:
                found |= {int(child) for child in handle.read().split()}
    except OSError:
        pass
    return found


def _cpu(pid: int) -> int:
    """CPU ticks a process has used (-1 once it is gone)."""
    try:
        with open(f"/proc/{pid}/stat") as handle:
            fields = handle.read().rsplit(")", 1)[1].split()
        return int(fields[11]) + int(fields[12])
    except (OSError, IndexError):
        return -1


class Driver:
    """`revolt evolve` in its own session, its output read as it comes."""

    def __init__(self, config: Path, db: Path, case: Case) -> None:
        command = [
            sys.executable, "-m", "revolt", "evolve", "--config", str(config),
            "--profile", "tiny", "--db", str(db), "--workers", "1",
        ]  # fmt: skip
        if case.quiet:
            command.append("--quiet")
        self.output = b""
        self.children: set[int] = set()
        if case.terminal:
            master, slave = pty.openpty()
            self.process = subprocess.Popen(
                command, stdin=slave, stdout=slave, stderr=slave, start_new_session=True
            )
            os.close(slave)
            self._reader = threading.Thread(target=self._read_pty, args=(master,), daemon=True)
        else:
            self.process = subprocess.Popen(
                command,
                stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
            self._reader = threading.Thread(target=self._read_pipe, daemon=True)
        self._reader.start()

    def _read_pty(self, master: int) -> None:
        with closing(os.fdopen(master, "rb", buffering=0)) as stream:
            while True:
                try:
                    chunk = stream.read(4096)
                except OSError:  # EIO: the last holder of the terminal has gone
                    return
                if not chunk:
                    return
                self.output += chunk

    def _read_pipe(self) -> None:
        assert self.process.stdout is not None
        for chunk in iter(lambda: self.process.stdout.read1(4096), b""):  # type: ignore[union-attr]
            self.output += chunk

    def wait_for(self, ready: Callable[[], bool], what: str) -> None:
        deadline = time.monotonic() + DEADLINE
        while not ready():
            self.children |= _children(self.process.pid)
            if self.process.poll() is not None:
                pytest.fail(f"evolve ended before {what}: {self.output.decode(errors='replace')}")
            assert time.monotonic() < deadline, f"no {what} within {DEADLINE:g} s"
            time.sleep(0.02)
        self.children |= _children(self.process.pid)

    def send(self, number: int, group: bool) -> None:
        if group:
            os.killpg(self.process.pid, number)  # its own session: it leads the group
        else:
            os.kill(self.process.pid, number)

    def finish(self) -> tuple[int, str]:
        code = self.process.wait(timeout=120)
        self._reader.join(timeout=10)
        return code, self.output.decode(errors="replace")


@contextmanager
def write_lock(db: Path) -> Iterator[None]:
    """Hold SQLite's write lock: the driver's next commit waits for it."""
    connection = sqlite3.connect(db, timeout=30, isolation_level=None)
    try:
        connection.execute("BEGIN IMMEDIATE")
        yield
        connection.execute("ROLLBACK")
    finally:
        connection.close()


def _simulating(driver: Driver) -> bool:
    """True once a worker uses CPU: the driver has read all it needs and evaluates."""
    workers = _children(driver.process.pid)
    before = {pid: _cpu(pid) for pid in workers}
    time.sleep(0.2)
    return any(_cpu(pid) > ticks >= 0 for pid, ticks in before.items())


def _waiting_for_the_lock(driver: Driver) -> bool:
    """True once the driver's main thread sleeps in SQLite's busy handler (its commit
    waits for the lock the test holds); while the workers simulate it waits in poll."""
    samples = []
    for _ in range(3):
        try:
            with open(f"/proc/{driver.process.pid}/wchan") as handle:
                samples.append(handle.read())
        except OSError:
            return False
        time.sleep(0.05)
    return all("nanosleep" in sample for sample in samples)


def _catches_stop_signals(pid: int) -> bool:
    """Whether the process handles SIGINT, SIGTERM and SIGHUP (``SigCgt`` in its status):
    true from the moment revolt's code runs, before Python has only its SIGINT handler."""
    try:
        with open(f"/proc/{pid}/status") as handle:
            fields = dict(line.split(":", 1) for line in handle if ":" in line)
    except OSError:
        return False
    caught = int(fields["SigCgt"].strip(), 16)
    return all(caught >> (number - 1) & 1 for number, _ in SIGNALS.values())


def _generations(db: Path) -> int:
    rows = _rows(db, "SELECT count(*) FROM generation")
    return int(rows[0][0]) if rows else 0  # type: ignore[call-overload]


def _evaluating(db: Path) -> bool:
    return _rows(db, "SELECT status FROM run") == [("running",)] and _generations(db) == 0


@pytest.mark.slow
@pytest.mark.parametrize("case", _cases(), ids=str)
def test_a_stop_signal_at_any_moment_stops_evolve_cleanly(
    config: Path, tmp_path: Path, case: Case
) -> None:
    db = tmp_path / "matrix.db"
    number, code = SIGNALS[case.signal]
    driver = Driver(config, db, case)
    if case.moment == "start-up":
        # revolt's handlers are in place and it is importing: no database yet.
        driver.wait_for(lambda: _catches_stop_signals(driver.process.pid), "revolt's handlers")
        assert not db.exists()
        driver.send(number, case.group)
    elif case.moment == "evaluating":
        driver.wait_for(lambda: _evaluating(db), "evaluation of generation 0")
        driver.send(number, case.group)
    elif case.moment == "saving":
        driver.wait_for(lambda: _evaluating(db), "evaluation of generation 0")
        # Once it simulates, the driver's next database access is the commit.
        driver.wait_for(lambda: _simulating(driver), "a worker simulating")
        with write_lock(db):
            driver.wait_for(lambda: _waiting_for_the_lock(driver), "the commit of generation 0")
            driver.send(number, case.group)
            time.sleep(0.3)  # the signal arrives while the commit waits for the lock
    else:
        driver.wait_for(lambda: _generations(db) >= 1, "the commit of generation 0")
        driver.send(number, case.group)
    returned, output = driver.finish()

    assert returned == code, output
    assert "Traceback" not in output and "Error" not in output, output
    plain = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", output)  # the live display's escapes
    last = plain.replace("\r", "\n").strip().splitlines()[-1]
    assert last.startswith(WORDS[case.signal]), output
    statuses = [row[0] for row in _rows(db, "SELECT status FROM run")]
    assert "running" not in statuses, (statuses, output)
    if case.moment != "start-up":
        assert statuses[0] == "interrupted", statuses
        assert _rows(db, "SELECT count(*) FROM lease") == [(0,)]
    if case.moment == "saving":
        assert _generations(db) == 1  # the commit under way when the signal came is kept
    deadline = time.monotonic() + 10
    while any(os.path.exists(f"/proc/{pid}") for pid in driver.children):
        assert time.monotonic() < deadline, f"processes left: {driver.children}"
        time.sleep(0.05)


def test_a_worker_imports_no_command_plotting_or_analysis_library() -> None:
    # What a spawned worker imports: this package (the parent's __main__ under the console
    # script) and the pool's worker loop; the less it loads, the sooner it ignores signals.
    code = (
        "import sys, revolt.cli, revolt.executors.pool, revolt.executors.task\n"
        "print(sorted(m for m in ('matplotlib', 'scipy', 'pandas', 'sqlalchemy', 'rich')"
        " if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"
