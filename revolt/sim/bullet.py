"""PyBullet, imported without its start-up banner, and a way to silence its C code.

PyBullet's C module prints its build date on the process's stderr when it loads, and a
trace of every merged link on stdout when it loads a URDF with fixed links merged. Every
worker process does both, so cron logs and the live progress table would fill with those
lines; they are sent to /dev/null while those calls run. Errors are still raised as usual.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any


@contextmanager
def silenced(fd: int) -> Iterator[None]:
    """Send what C code writes to file descriptor ``fd`` (1 or 2) to /dev/null meanwhile."""
    (sys.stdout if fd == 1 else sys.stderr).flush()
    saved = os.dup(fd)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, fd)
        yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)
        os.close(null)


def _import_quietly() -> Any:
    with silenced(2):
        import pybullet
    return pybullet


pb = _import_quietly()

__all__ = ["pb", "silenced"]
