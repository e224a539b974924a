"""A database written by an earlier revolt still replays bit for bit.

``tests/data/legacy-0.1.0.db`` was written by revolt 0.1.0 (``tests/data/legacy.toml``),
before any change to the body layout or the genotype's semantics; ``legacy-0.2.0.db`` by
revolt 0.2.0 (``tests/data/legacy-0.2.0.toml``: both experiments on both engines), before
the survivor tournament size, the original's mutation mix, the experiments' own random
streams and the original's energy measure. Their stored configs lack the settings added
since, and a missing setting means the behaviour of the version that wrote it, so every
robot in them must still reproduce its stored measures exactly.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from revolt.replay import replay
from revolt.store import open_store

DATA = Path(__file__).parent / "data"

# database -> (robots in it, experiments in it)
LEGACY = {
    "legacy-0.1.0.db": (36, {"baseline", "battery"}),
    "legacy-0.2.0.db": (48, {"baseline", "battery", "baseline-mujoco", "battery-mujoco"}),
}


def _copy(name: str, tmp_path: Path) -> Path:
    # Reading a WAL database may create -wal/-shm files: work on a copy.
    target = tmp_path / name
    shutil.copyfile(DATA / name, target)
    return target


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(LEGACY))
def test_every_robot_of_an_earlier_database_replays_bit_for_bit(name: str, tmp_path: Path) -> None:
    count, experiments = LEGACY[name]
    with open_store(_copy(name, tmp_path), create=False) as store:
        frame = store.export_frame()
        records = [store.robot(robot_id) for robot_id in frame["robot_id"]]
    assert len(records) == count
    assert set(frame["experiment"]) == experiments
    mismatched = {}
    for record in records:
        result = replay(record)
        assert result.checked
        if not result.matched:
            mismatched[record.row.id] = result.differences
    assert mismatched == {}
