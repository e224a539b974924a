"""PyBullet, imported without its start-up banner.

PyBullet's C module prints its build date on the process's stderr when it loads. Every
worker process loads it, so cron logs and the live progress table would fill with that line;
it is sent to /dev/null for the import alone. An import error is still raised as usual.
"""

from __future__ import annotations

import os
import sys
from typing import Any


def _import_quietly() -> Any:
    sys.stderr.flush()
    saved = os.dup(2)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 2)
        import pybullet
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(null)
    return pybullet


pb = _import_quietly()

__all__ = ["pb"]
