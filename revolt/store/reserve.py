"""Room kept on a SQLite database's file system for the writes that close a run.

A driver whose disk fills up fails at a commit, and then must still record that the run
failed (or was interrupted) and give its lease back: two small transactions that need
room in the write-ahead log. A full disk has none, so the driver holds a small file of
:data:`RESERVE_BYTES` beside the database while it works (``.NAME.reserve``) and deletes it
before those last writes. Best effort: on a disk too full to hold it, or for a database
server, there is no reserve and nothing else changes. The file is removed when the driver
stops (only a SIGKILL leaves it, and the next driver reuses it).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["RESERVE_BYTES", "Reserve", "kept"]

#: Enough for a status change and a lease release with their log frames, many times over.
RESERVE_BYTES = 256 * 1024


class Reserve:
    """A file of :data:`RESERVE_BYTES` beside a database, while :func:`kept` holds it."""

    def __init__(self, path: Path | None) -> None:
        self.path = path

    def free(self) -> None:
        """Give the room back to the file system (idempotent)."""
        if self.path is not None:
            with contextlib.suppress(OSError):
                self.path.unlink()
            self.path = None


@contextmanager
def kept(database: Path | None) -> Iterator[Reserve]:
    """Hold a reserve beside the SQLite file ``database`` (None: a server, no file)."""
    path = None if database is None else database.with_name(f".{database.name}.reserve")
    reserve = Reserve(path if path is not None and _take(path) else None)
    try:
        yield reserve
    finally:
        reserve.free()


def _take(path: Path) -> bool:
    try:
        descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    except OSError:
        return False
    try:
        # Blocks the file system really holds for it (a sparse file would hold none).
        os.posix_fallocate(descriptor, 0, RESERVE_BYTES)
    except OSError:
        with contextlib.suppress(OSError):
            path.unlink()
        return False
    finally:
        os.close(descriptor)
    return True
