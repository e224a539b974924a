"""Databases that cannot be used say why in one line, with the right exit code, and stay as
they were: read-only file systems, full disks, empty or in-memory paths, malformed URLs,
servers that never answer, and damaged files whose runs claim to be finished."""

from __future__ import annotations

import shutil
import socket
import sqlite3
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from click.testing import CliRunner, Result

from revolt.cli import cli
from revolt.errors import RevoltError, StoreError
from revolt.store import open_store

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "experiments.toml"
LEGACY_DB = REPO / "tests" / "data" / "legacy-0.1.0.db"


def run(*args: str | Path) -> Result:
    return CliRunner().invoke(cli, [str(arg) for arg in args])


def evolve(db: str | Path, *extra: str) -> Result:
    args = ["evolve", "--config", CONFIG, "--profile", "tiny", "--db", db, "--quiet"]
    return run(*args, "--workers", "0", *extra)


def last_line(result: Result, code: int, *fragments: str) -> str:
    """The error line of a failed command (progress lines may come before it)."""
    assert result.exit_code == code, result.output
    assert "Traceback" not in result.output
    line = result.output.strip().splitlines()[-1]
    assert line.startswith("Error: "), result.output
    for fragment in fragments:
        assert fragment in line, line
    return line


@pytest.fixture(scope="module")
def evolved(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Both experiments of the tiny profile, finished."""
    db = tmp_path_factory.mktemp("evolved") / "tiny.db"
    result = evolve(db)
    assert result.exit_code == 0, result.output
    return db


@pytest.fixture
def copy(evolved: Path, tmp_path: Path) -> Path:
    target = tmp_path / "copy.db"
    shutil.copyfile(evolved, target)
    return target


@pytest.mark.parametrize(
    ("db", "said"),
    [
        ("", "no database given (an empty path)"),
        (":memory:", ":memory:: an in-memory database is lost when the command ends"),
        ("sqlite://", "sqlite://: an in-memory database is lost when the command ends"),
    ],
)
def test_empty_and_in_memory_databases_are_refused(
    db: str, said: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    for result in (run("runs", "--db", db), evolve(db)):
        assert result.output == f"Error: {said}; give a SQLite file or a URL\n"
        assert result.exit_code == 2
    assert list(tmp_path.iterdir()) == []


def test_a_malformed_port_is_one_line(tmp_path: Path) -> None:
    url = "postgresql+psycopg://user:secret@db.example:5x32/revolt"
    for result in (run("runs", "--db", url), evolve(url)):
        assert result.exit_code == 2
        assert result.output.count("\n") == 1, result.output
        assert result.output.startswith("Error: not a database URL or path")


def test_a_database_on_a_read_only_file_system_is_read_and_not_called_corrupt(
    evolved: Path, tmpfs: Callable[..., Path]
) -> None:
    mount = tmpfs(read_only=True, files={"tiny.db": evolved})
    frozen = mount / "tiny.db"
    for command in (["runs"], ["export", "--out", "-"]):
        on_copy = run(*command, "--db", frozen)
        assert on_copy.exit_code == 0, on_copy.output
        assert on_copy.stdout == run(*command, "--db", evolved).stdout
    line = last_line(evolve(frozen, "--resume"), 1, "read-only file system", "file is intact")
    assert "corrupt" not in line
    assert frozen.read_bytes() == evolved.read_bytes()
    new = last_line(evolve(mount / "new.db"), 1, "cannot create", "read-only")
    assert "new.db" in new


def test_a_read_only_database_with_an_unmerged_wal_says_so(
    evolved: Path, tmp_path: Path, tmpfs: Callable[..., Path]
) -> None:
    work = tmp_path / "live.db"
    shutil.copyfile(evolved, work)
    connection = sqlite3.connect(work)
    connection.execute("PRAGMA wal_autocheckpoint = 0")
    connection.execute("INSERT INTO meta VALUES ('note', 'not yet merged')")
    connection.commit()
    mount = tmpfs(read_only=True, files={"live.db": work, "live.db-wal": Path(f"{work}-wal")})
    connection.close()
    result = run("runs", "--db", mount / "live.db")
    line = last_line(result, 1, "read-only file system", "unmerged live.db-wal")
    assert "intact" in line


def test_a_full_disk_is_a_runtime_failure(tmpfs: Callable[..., Path]) -> None:
    full = tmpfs(size="128k")
    line = last_line(evolve(full / "r.db"), 1, "database or disk is full")
    assert str(full / "r.db") in line


def test_a_finished_run_with_a_lost_generation_is_not_done(copy: Path) -> None:
    with sqlite3.connect(copy) as connection:
        connection.execute(
            'DELETE FROM generation WHERE "index" = 1 AND run_id = '
            "(SELECT run.id FROM run JOIN experiment ON experiment.id = run.experiment_id "
            "WHERE experiment.name = 'battery')"
        )
    before = copy.read_bytes()
    result = evolve(copy, "--resume")
    line = last_line(result, 2, "battery rep 0", "marked finished but holds generations 0, 2")
    assert "of 0..2" in line and "damaged" in line
    assert "Done" not in result.output
    assert copy.read_bytes() == before


def test_a_finished_run_with_a_damaged_page_is_not_done(copy: Path) -> None:
    with sqlite3.connect(copy) as connection:
        page_size = connection.execute("PRAGMA page_size").fetchone()[0]
        (root,) = connection.execute(
            "SELECT rootpage FROM sqlite_master WHERE name = 'population'"
        ).fetchone()
    with copy.open("r+b") as handle:
        handle.seek((root - 1) * page_size)
        handle.write(b"\xa5" * page_size)
    result = evolve(copy, "--resume")
    last_line(result, 2, "malformed")
    assert "Done" not in result.output


def test_a_0_1_0_database_gains_the_new_tables_only_when_written(tmp_path: Path) -> None:
    legacy = tmp_path / "legacy.db"
    shutil.copyfile(LEGACY_DB, legacy)

    def schema() -> dict[str, str]:
        with sqlite3.connect(f"file:{legacy}?mode=ro", uri=True) as connection:
            rows = connection.execute("SELECT name, sql FROM sqlite_master WHERE type='table'")
            return dict(rows.fetchall())

    old = schema()
    assert "lease" not in old
    with open_store(legacy, create=False) as store:
        assert len(store.export_frame()) == 36
    assert schema() == old
    open_store(legacy, create=True).close()
    new = schema()
    assert set(new) == {*old, "lease", "platform"}
    # Nothing that was there changed, so the revolt that wrote the file reads it still.
    assert {name: new[name] for name in old} == old
    with sqlite3.connect(legacy) as connection:
        assert dict(connection.execute("SELECT key, value FROM meta"))["schema_version"] == "1"


# --- a server that accepts connections and never answers ------------------------------------


@pytest.fixture
def silent_server() -> Iterator[int]:
    """A TCP port whose connections the kernel accepts and nobody ever answers."""
    pytest.importorskip("psycopg")
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(64)
    try:
        yield int(server.getsockname()[1])
    finally:
        server.close()


@pytest.mark.parametrize(
    ("command", "timeout"),
    [
        (["runs"], 2),
        (["evolve", "--config", str(CONFIG), "--profile", "tiny"], 3),
        (["runs"], None),
    ],
    ids=["runs", "evolve", "default-timeout"],
)
def test_a_silent_server_is_given_up_on_naming_the_host(
    silent_server: int, command: list[str], timeout: int | None
) -> None:
    url = f"postgresql+psycopg://revolt:s3cret@127.0.0.1:{silent_server}/revolt"
    bound = ["--db-timeout", str(timeout)] if timeout is not None else []
    started = time.monotonic()
    done = subprocess.run(
        [sys.executable, "-m", "revolt", *command, "--db", url, *bound],
        capture_output=True,
        text=True,
        timeout=120,
    )
    waited = time.monotonic() - started
    assert done.returncode == 1, done.stderr
    expected = 10 if timeout is None else timeout
    assert done.stderr == (
        f"Error: no answer from the database server 127.0.0.1:{silent_server} "
        f"within {expected} s (--db-timeout)\n"
    )
    assert "s3cret" not in done.stderr + done.stdout
    assert expected <= waited < expected + 30


def test_the_library_names_its_own_setting(silent_server: int) -> None:
    url = f"postgresql+psycopg://revolt:x@127.0.0.1:{silent_server}/revolt"
    with pytest.raises(RevoltError, match=r"within 2 s \(timeout\)$") as caught:
        open_store(url, create=False, timeout=1.5)
    assert caught.value.exit_code == 1
    assert not isinstance(caught.value, StoreError)
