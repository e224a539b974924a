"""Files that are not revolt's are refused and left exactly as they were."""

from __future__ import annotations

import re
import sqlite3
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from revolt.errors import StoreError, UsageError
from revolt.store import SCHEMA_VERSION, open_store


def _foreign_sqlite(path: Path) -> bytes:
    connection = sqlite3.connect(path)
    connection.execute("CREATE TABLE invoices (id INTEGER PRIMARY KEY, total REAL)")
    connection.execute("INSERT INTO invoices (total) VALUES (12.5)")
    connection.commit()
    connection.close()
    return path.read_bytes()


def _files(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir())


@pytest.mark.parametrize("create", [True, False])
def test_another_applications_sqlite_file_is_refused_untouched(
    tmp_path: Path, create: bool
) -> None:
    path = tmp_path / "other.db"
    before = _foreign_sqlite(path)
    with pytest.raises(StoreError, match=r"is not a revolt database \(it has tables: invoices\)"):
        open_store(path, create=create)
    assert path.read_bytes() == before
    assert _files(tmp_path) == ["other.db"]


def test_a_meta_table_without_revolts_marker_is_not_enough(tmp_path: Path) -> None:
    path = tmp_path / "meta.db"
    connection = sqlite3.connect(path)
    connection.execute("CREATE TABLE meta (key TEXT, value TEXT)")
    connection.execute("INSERT INTO meta VALUES ('application', 'something-else')")
    connection.commit()
    connection.close()
    before = path.read_bytes()
    with pytest.raises(StoreError, match="is not a revolt database"):
        open_store(path, create=True)
    assert path.read_bytes() == before


@pytest.mark.parametrize(
    "content",
    [b"definitely not a database\n" * 40, b"SQLite format 3\x00" + b"\xff" * 4000],
    ids=["garbage", "corrupt-header"],
)
def test_garbage_and_corrupt_files_are_refused_untouched(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "results.db"
    path.write_bytes(content)
    with pytest.raises(StoreError) as caught:
        open_store(path, create=True)
    message = str(caught.value)
    assert str(path) in message and "\n" not in message
    assert path.read_bytes() == content
    assert _files(tmp_path) == ["results.db"]


def test_a_newer_schema_is_refused(db_path: Path) -> None:
    open_store(db_path, create=True).close()
    connection = sqlite3.connect(db_path)
    connection.execute(
        "UPDATE meta SET value = ? WHERE key = 'schema_version'", (str(SCHEMA_VERSION + 1),)
    )
    connection.commit()
    connection.close()
    with pytest.raises(StoreError, match=r"schema version '2'.*upgrade revolt"):
        open_store(db_path, create=True)


def test_reading_a_missing_database_creates_nothing(tmp_path: Path) -> None:
    path = tmp_path / "missing.db"
    with pytest.raises(UsageError, match=f"^no database at {re.escape(str(path))}$"):
        open_store(path, create=False)
    assert _files(tmp_path) == []


def test_reading_an_empty_file_leaves_it_empty(tmp_path: Path) -> None:
    path = tmp_path / "empty.db"
    path.write_bytes(b"")
    with pytest.raises(UsageError, match=r"no revolt database at .*empty file"):
        open_store(path, create=False)
    assert path.read_bytes() == b""
    # Writing into it is allowed: an empty file is an empty database.
    open_store(path, create=True).close()
    assert open_store(path, create=False).experiments() == []


def test_creating_in_a_missing_directory_is_a_usage_error(tmp_path: Path) -> None:
    with pytest.raises(UsageError, match="no directory"):
        open_store(tmp_path / "nowhere" / "results.db", create=True)


def test_sqlite_urls_work_like_paths(db_path: Path, tiny_config: Callable[..., Any]) -> None:
    config = tiny_config("baseline")
    with open_store(f"sqlite:///{db_path}", create=True) as store:
        store.create_experiment(config, "0.1.0")
    with open_store(db_path, create=False) as store:
        assert store.experiment_configs() == {"baseline": config}
