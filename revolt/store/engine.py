"""Opening a database safely: recognise revolt's files, refuse everything else untouched.

A plain path is a SQLite file; anything with ``://`` is a SQLAlchemy URL. Before anything
is written, the database is inspected (a SQLite file read-only): a file that is not SQLite,
a SQLite database with someone else's tables, or a newer revolt schema is refused with a
:class:`~revolt.errors.StoreError`, and the file is left as it was.
"""

from __future__ import annotations

import sqlite3
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sqlalchemy import Engine, create_engine, event, insert, inspect, select
from sqlalchemy.engine import URL, make_url
from sqlalchemy.exc import ArgumentError, SQLAlchemyError

from revolt.errors import StoreError, UsageError
from revolt.store.models import APPLICATION, SCHEMA_VERSION, Base, MetaModel

__all__ = ["Engines", "connect"]

# Writers wait this long for another process's transaction (one generation) to commit.
BUSY_TIMEOUT_MS = 60_000
_SQLITE_MAGIC = b"SQLite format 3\x00"


@dataclass(frozen=True)
class Engines:
    """A read engine and a write engine (the same one except for SQLite).

    On SQLite the write engine starts every transaction with ``BEGIN IMMEDIATE``: a writer
    takes the lock before it reads, so two processes writing at once queue on the busy
    timeout instead of failing on a read-to-write upgrade.
    """

    read: Engine
    write: Engine
    label: str
    tables: frozenset[str] = frozenset()

    @property
    def has_platform(self) -> bool:
        """Whether the database records each experiment's platform (newer databases do)."""
        return "platform" in self.tables


def connect(target: str | Path, create: bool) -> Engines:
    """Open ``target`` (path or URL); create revolt's tables only if ``create`` is true."""
    url, label = _parse(target)
    if url.get_backend_name() == "sqlite":
        path = url.database
        if path and path != ":memory:":
            _check_sqlite_file(Path(path), create, label)
        engines = _sqlite_engines(url, label)
    else:
        engine = _engine(url, label)
        engines = Engines(read=engine, write=engine, label=label)
    state, names = _inspect(engines.read, label)
    if state == "empty" and not create:
        raise UsageError(f"no revolt database at {label}")
    if create and not set(Base.metadata.tables) <= names:
        # A new database, or one written before some table existed: add what is missing.
        # Existing tables are never altered, so older databases stay readable.
        _initialise(engines.write, label)
        names = set(Base.metadata.tables)
    return Engines(engines.read, engines.write, engines.label, frozenset(names))


def _parse(target: str | Path) -> tuple[URL, str]:
    text = str(target)
    if "://" not in text:
        return URL.create("sqlite", database=text), text
    try:
        url = make_url(text)
    except ArgumentError as exc:
        raise UsageError(f"not a database URL or path: {text!r} ({exc})") from None
    return url, url.render_as_string(hide_password=True)


def _check_sqlite_file(path: Path, create: bool, label: str) -> None:
    if not path.exists():
        if not create:
            raise UsageError(f"no database at {label}")
        if not path.parent.exists():
            raise UsageError(f"cannot create {label}: no directory {path.parent}")
        return
    if path.is_dir():
        raise UsageError(f"{label} is a directory, not a database file")
    with path.open("rb") as handle:
        header = handle.read(len(_SQLITE_MAGIC))
    if not header:
        # An empty file is an empty database: revolt may initialise it, but a read must
        # not turn it into a database.
        if not create:
            raise UsageError(f"no revolt database at {label} (empty file)")
        return
    if header != _SQLITE_MAGIC:
        raise StoreError(f"{label} is not a SQLite database (corrupt or another format)")
    _inspect_sqlite_readonly(path, label)


def _inspect_sqlite_readonly(path: Path, label: str) -> None:
    """Look at an existing file without any chance of writing to it."""
    uri = f"file:{path.resolve().as_posix()}?mode=ro"
    try:
        connection = sqlite3.connect(uri, uri=True, timeout=BUSY_TIMEOUT_MS / 1000)
        try:
            names = {
                row[0]
                for row in connection.execute("SELECT name FROM sqlite_master WHERE type='table'")
            }
            meta = (
                dict(connection.execute("SELECT key, value FROM meta")) if "meta" in names else {}
            )
        finally:
            connection.close()
    except sqlite3.DatabaseError as exc:
        raise StoreError(f"{label} is corrupt or unreadable ({exc})") from None
    _judge(names, meta, label)


def _judge(names: set[str], meta: dict[str, str], label: str) -> str:
    """``empty`` or ``revolt``; any other content raises :class:`StoreError`."""
    if not names:
        return "empty"
    if meta.get("application") != APPLICATION:
        shown = ", ".join(sorted(names)[:5])
        raise StoreError(f"{label} is not a revolt database (it has tables: {shown})")
    version = meta.get("schema_version", "")
    if not version.isdigit() or int(version) > SCHEMA_VERSION:
        raise StoreError(
            f"{label} has revolt schema version {version!r}; this revolt reads up to "
            f"{SCHEMA_VERSION}: upgrade revolt"
        )
    return "revolt"


def _inspect(engine: Engine, label: str) -> tuple[str, set[str]]:
    """``empty`` or ``revolt`` (see :func:`_judge`), and the tables the database has."""
    try:
        with engine.connect() as connection:
            names = set(inspect(connection).get_table_names())
            meta: dict[str, str] = {}
            if "meta" in names:
                rows = connection.execute(select(MetaModel.key, MetaModel.value))
                meta = {str(key): str(value) for key, value in rows}
    except SQLAlchemyError as exc:
        raise StoreError(f"{label} cannot be read ({_first_line(exc)})") from None
    return _judge(names, meta, label), names


def _initialise(engine: Engine, label: str) -> None:
    try:
        with engine.begin() as connection:
            if connection.dialect.name == "postgresql":
                # Two drivers opening an empty database at once would both create the
                # tables; a transaction-scoped lock makes the second wait and find them.
                connection.exec_driver_sql("SELECT pg_advisory_xact_lock(7266)")
            Base.metadata.create_all(connection)
            present = {str(k) for k in connection.execute(select(MetaModel.key)).scalars()}
            rows = {"application": APPLICATION, "schema_version": str(SCHEMA_VERSION)}
            missing = [{"key": k, "value": v} for k, v in rows.items() if k not in present]
            if missing:
                connection.execute(insert(MetaModel), missing)
    except SQLAlchemyError as exc:
        raise StoreError(f"cannot create revolt's tables in {label} ({_first_line(exc)})") from None


def _engine(url: URL, label: str, **kwargs: Any) -> Engine:
    try:
        return create_engine(url, **kwargs)
    except (ArgumentError, ImportError) as exc:
        raise UsageError(f"cannot open {label} ({_first_line(exc)})") from None


def _sqlite_engines(url: URL, label: str) -> Engines:
    args = {"connect_args": {"timeout": BUSY_TIMEOUT_MS / 1000}}
    read = _engine(url, label, **args)
    write = _engine(url, label, **args)
    for engine, begin in ((read, "BEGIN"), (write, "BEGIN IMMEDIATE")):
        _configure_sqlite(engine, begin)
    return Engines(read=read, write=write, label=label)


def _configure_sqlite(engine: Engine, begin: str) -> None:
    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_connection: Any, _record: Any) -> None:
        # Let SQLAlchemy's "begin" event issue BEGIN itself (the driver's own implicit
        # BEGIN is always DEFERRED), and set the per-connection pragmas.
        dbapi_connection.isolation_level = None
        cursor = dbapi_connection.cursor()
        cursor.execute(f"PRAGMA busy_timeout = {BUSY_TIMEOUT_MS}")
        cursor.execute("PRAGMA foreign_keys = ON")
        _use_wal(cursor)
        cursor.close()

    @event.listens_for(engine, "begin")
    def _on_begin(connection: Any) -> None:
        connection.exec_driver_sql(begin)


def _use_wal(cursor: Any) -> None:
    """Put the file in WAL mode, waiting up to the busy timeout for other processes.

    The switch needs the file to itself, and SQLite reports "database is locked" at once,
    without waiting on its busy handler, when another connection holds it at that moment
    (several writers opening a fresh file together), so the wait is done here.
    """
    deadline = time.monotonic() + BUSY_TIMEOUT_MS / 1000
    while True:
        try:
            cursor.execute("PRAGMA journal_mode = WAL")
            return
        except sqlite3.OperationalError as exc:
            if "locked" not in str(exc) or time.monotonic() > deadline:
                raise
            time.sleep(0.01)


def _first_line(exc: BaseException) -> str:
    text = str(getattr(exc, "orig", None) or exc)
    return text.strip().splitlines()[0] if text.strip() else type(exc).__name__
