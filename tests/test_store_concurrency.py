"""Several processes writing different experiments into one SQLite file at once."""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from revolt.store import open_store

WRITERS = 3
GENERATIONS = 8


@pytest.mark.parametrize("fresh", [True, False], ids=["fresh-file", "existing-schema"])
def test_concurrent_writers_all_commit(
    fresh: bool,
    db_path: Path,
    fill_run: Callable[..., list[list[str]]],
    tiny_config: Callable[..., Any],
) -> None:
    if not fresh:
        open_store(db_path, create=True).close()
    context = multiprocessing.get_context("fork")
    start = context.Barrier(WRITERS)

    def write(name: str) -> None:
        start.wait()
        with open_store(db_path, create=True) as store:
            experiment = store.create_experiment(tiny_config("baseline", stored_as=name), "0.1.0")
            run = store.create_run(experiment, 0, seed=1)
            fill_run(store, run, name, 0, GENERATIONS, 4, seed=len(name))
            store.set_run_status(run, "finished")

    names = [f"writer{'x' * i}" for i in range(WRITERS)]
    processes = [context.Process(target=write, args=(name,)) for name in names]
    for process in processes:
        process.start()
    for process in processes:
        process.join(timeout=120)
    assert [process.exitcode for process in processes] == [0] * WRITERS

    with open_store(db_path, create=False) as store:
        overview = store.runs_overview()
        frame = store.export_frame()
        generations = store.generation_frame()
    assert sorted(o.experiment for o in overview) == sorted(names)
    assert {o.status for o in overview} == {"finished"}
    assert {o.generation for o in overview} == {GENERATIONS - 1}
    assert len(frame) == WRITERS * GENERATIONS * 4
    assert len(generations) == WRITERS * GENERATIONS
