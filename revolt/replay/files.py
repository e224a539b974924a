"""Writing a replay's files: one-line errors instead of tracebacks."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from revolt.errors import UsageError

__all__ = ["check_parent", "opened"]


def check_parent(path: Path) -> None:
    """Refuse a path whose folder does not exist, before any work is done."""
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"cannot write {path}: folder {parent} does not exist")


@contextmanager
def opened(path: str | Path, mode: str, newline: str | None = None) -> Iterator[IO[Any]]:
    """``open`` for writing whose failures are one-line :class:`UsageError` messages."""
    try:
        if "b" in mode:
            handle: IO[Any] = open(path, mode)  # noqa: SIM115
        else:
            handle = open(path, mode, encoding="utf-8", newline=newline)  # noqa: SIM115
    except OSError as exc:
        raise UsageError(f"cannot write {path}: {exc.strerror or exc}") from None
    with handle:
        yield handle
