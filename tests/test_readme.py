"""The README's Python example, run as written, and the reading path it promises."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from revolt.errors import UsageError
from revolt.store import open_store

README = Path(__file__).resolve().parents[1] / "README.md"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _python_example() -> str:
    section = README.read_text(encoding="utf-8").split("### From Python", 1)[1]
    found = re.search(r"```python\n(.*?)```", section, re.DOTALL)
    assert found is not None, "README has no Python example under 'From Python'"
    return found.group(1)


def test_the_readme_example_runs_as_written(tiny_evolved_db: Path, tmp_path: Path) -> None:
    example = _python_example()
    assert "results.db" in example
    shutil.copy(tiny_evolved_db, tmp_path / "results.db")
    before = sorted(p.name for p in tmp_path.iterdir())
    # A fresh interpreter in the folder, as a notebook would be.
    done = subprocess.run(
        [sys.executable, "-c", example],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
        env=os.environ.copy(),
    )
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "speed.png").read_bytes()[:8] == PNG_SIGNATURE
    # The database was only read: nothing new beside it but the figure (and SQLite's
    # companions of an open WAL database).
    after = {p.name for p in tmp_path.iterdir()} - set(before)
    assert after - {"results.db-wal", "results.db-shm"} == {"speed.png"}


def test_a_mistyped_path_is_refused_and_nothing_is_created(tmp_path: Path) -> None:
    typo = tmp_path / "reslts.db"
    with pytest.raises(UsageError, match=f"^no database at {re.escape(str(typo))}$"):
        open_store(typo)
    assert not typo.exists()
    assert list(tmp_path.iterdir()) == []
