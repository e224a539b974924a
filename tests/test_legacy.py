"""A database written by an earlier revolt still replays bit for bit.

``tests/data/legacy-0.1.0.db`` was written by revolt 0.1.0 (``tests/data/legacy.toml``),
before any change to the body layout or the genotype's semantics. Its stored configs lack
the settings added since, and a missing setting means the behaviour of the version that
wrote it, so every robot in it must still reproduce its stored measures exactly.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from revolt.replay import replay
from revolt.store import open_store

LEGACY_DB = Path(__file__).parent / "data" / "legacy-0.1.0.db"


@pytest.fixture(scope="module")
def legacy_copy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    # Reading a WAL database may create -wal/-shm files: work on a copy.
    target = tmp_path_factory.mktemp("legacy") / LEGACY_DB.name
    shutil.copyfile(LEGACY_DB, target)
    return target


@pytest.mark.slow
def test_every_robot_of_a_0_1_0_database_replays_bit_for_bit(legacy_copy: Path) -> None:
    with open_store(legacy_copy, create=False) as store:
        ids = store.export_frame()["robot_id"].tolist()
        records = [store.robot(robot_id) for robot_id in ids]
    assert len(records) == 36
    mismatched = {}
    for record in records:
        result = replay(record)
        assert result.checked
        if not result.matched:
            mismatched[record.row.id] = result.differences
    assert mismatched == {}
