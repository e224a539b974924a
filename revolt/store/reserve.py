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
from pathlib import Path
from types import TracebackType

__all__ = ["RESERVE_BYTES", "Reserve"]

#: Enough for a status change and a lease release with their log frames, many times over.
RESERVE_BYTES = 256 * 1024


class Reserve:
    """A file of :data:`RESERVE_BYTES` beside ``database`` (None: a server, no file)."""

    def __init__(self, database: Path | None) -> None:
        self.path = None if database is None else database.with_name(f".{database.name}.reserve")

    def __enter__(self) -> Reserve:
        if self.path is not None and not self._take(self.path):
            self.path = None
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.free()

    def free(self) -> None:
        """Give the room back to the file system (idempotent)."""
        if self.path is not None:
            with contextlib.suppress(OSError):
                self.path.unlink()
            self.path = None

    @staticmethod
    def _take(path: Path) -> bool:
        try:
            descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        except OSError:
            return False
        try:
            # Blocks the file system really holds for it (a sparse file would hold none).
            os.posix_fallocate(descriptor, 0, RESERVE_BYTES)
        except OSError:
            os.close(descriptor)
            with contextlib.suppress(OSError):
                path.unlink()
            return False
        os.close(descriptor)
        return True
