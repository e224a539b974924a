"""The Ray executor on a real local cluster: same results as the pool, crash and hang recovery.

One local Ray cluster (2 CPUs) serves the whole session; starting one takes seconds.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from revolt.body import BodySettings
from revolt.brain import Brain
from revolt.cli import cli
from revolt.errors import ConfigError, UsageError
from revolt.executors import EvalTask, ExecutorSettings
from revolt.executors.ray_cluster import RayExecutor
from revolt.genotype import GenotypeSettings, random_genotype, to_json
from revolt.sim import Job, Measures, SimSettings, simulate
from revolt.store import open_store

ray = pytest.importorskip("ray", reason="ray is not installed (pip install 'revolt[ray]')")

pytestmark = pytest.mark.ray

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "experiments.toml"
SETTINGS = SimSettings(duration=1.0)
LIMITS = BodySettings()


@pytest.fixture(scope="session")
def ray_cluster() -> Iterator[None]:
    """A local Ray cluster of 2 CPUs for the session; executors join it and leave it up."""
    ray.init(num_cpus=2, include_dashboard=False, logging_level=logging.WARNING)
    # The injected functions below live in a test module the workers cannot import.
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    yield
    ray.shutdown()


def task(seed: int) -> Job:
    genotype = random_genotype(np.random.default_rng(seed), GenotypeSettings())
    evaluation = EvalTask(to_json(genotype), GenotypeSettings(), LIMITS, SETTINGS)
    return evaluation.job(evaluation.develop())


def marked(marker: str) -> Job:
    """A job whose URDF text tells :func:`misbehaving` what to do."""
    return Job(marker, Brain(), SETTINGS)


def misbehaving(jobs: Sequence[Job]) -> list[Measures]:
    return [misbehaving_one(job) for job in jobs]


def misbehaving_one(job: Job) -> Measures:
    """Simulates real robots; hangs, kills its worker or raises on marked jobs."""
    if job.urdf == "hang":
        time.sleep(3600)
    if job.urdf == "crash":
        os._exit(3)
    if job.urdf == "raise":
        raise ValueError("no such robot")
    return simulate(job)


def evolve(db: Path, *extra: str) -> None:
    args = ["evolve", "--config", str(CONFIG), "--profile", "tiny", "--db", str(db), "--quiet"]
    result = CliRunner().invoke(cli, [*args, *extra])
    assert result.exit_code == 0, result.output


def tables(db: Path, *experiments: str) -> list[pd.DataFrame]:
    """Everything a run stores (of some experiments, or all), minus the timing columns."""
    chosen = list(experiments) or None
    with open_store(db, create=False) as store:
        generations = store.generation_frame(chosen).drop(columns=["wall_time"])
        return [store.export_frame(chosen), store.population_frame(chosen), generations]


@pytest.mark.slow
def test_tiny_profile_on_ray_equals_the_pool(
    ray_cluster: None, tiny_evolved_db: Path, tmp_path: Path
) -> None:
    # The shared tiny evolution ran in process; the pool gives the same (test_cli_evolve).
    evolve(tmp_path / "ray.db", "--executor", "ray", "--workers", "2")
    local, on_ray = tables(tiny_evolved_db), tables(tmp_path / "ray.db")
    assert len(local[0]) == 2 * (4 + 2 * 4)  # two experiments, mu + generations * lam robots
    assert local[0]["valid"].any()
    for expected, got in zip(local, on_ray, strict=True):
        pd.testing.assert_frame_equal(got, expected)


@pytest.mark.slow
def test_a_driver_process_starts_and_stops_its_own_local_cluster(
    tiny_evolved_db: Path, tmp_path: Path
) -> None:
    """Without --address, a driver starts a private cluster (even beside the session's)."""
    command = [sys.executable, "-m", "revolt", "evolve", "--config", str(CONFIG)]
    command += ["--profile", "tiny", "--experiment", "battery", "--quiet"]
    db = tmp_path / "ray.db"
    done = subprocess.run(
        [*command, "--executor", "ray", "--workers", "2", "--db", str(db)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    for expected, got in zip(tables(tiny_evolved_db, "battery"), tables(db), strict=True):
        pd.testing.assert_frame_equal(got, expected)


def test_results_come_back_in_input_order(ray_cluster: None) -> None:
    tasks = [task(seed) for seed in (5, 6, 7, 8, 9)]
    with RayExecutor(ExecutorSettings(kind="ray", workers=2)) as executor:
        got = [answer.measures for answer in executor.map(tasks)]
    assert got == [simulate(t) for t in tasks]
    assert ray.is_initialized()  # a cluster the executor joined is left running


@pytest.mark.slow
def test_hang_crash_and_error_become_failed_measures(ray_cluster: None) -> None:
    tasks = [task(1), marked("hang"), marked("crash"), marked("raise"), task(2)]
    # A lost worker's replacement is started before the next job's clock runs, so the
    # timeout measures evaluations even where starting a Ray worker takes 20 s (a loaded
    # machine).
    settings = ExecutorSettings(kind="ray", workers=2, timeout=8.0)
    finished: list[int] = []
    with RayExecutor(settings, evaluate_fn=misbehaving) as executor:
        answers = executor.map(tasks, on_result=lambda index, _m: finished.append(index))
    got = [answer.measures for answer in answers]
    assert sorted(finished) == list(range(len(tasks)))
    assert got[0] == simulate(tasks[0]), got[0].failure
    assert got[4] == simulate(tasks[4]), got[4].failure
    hang, crash, error = got[1], got[2], got[3]
    assert not hang.valid and hang.failure == "timed out after 8 s, retried 1x"
    assert not crash.valid and crash.failure is not None
    assert crash.failure.startswith("worker crashed") and crash.failure.endswith("retried 1x")
    assert not error.valid and error.failure == "error: ValueError: no such robot"
    assert hang.remaining_charge == 0.0 and hang.energy == SETTINGS.capacity


def test_an_empty_batch_needs_no_cluster() -> None:
    assert RayExecutor(ExecutorSettings(kind="ray")).map([]) == []


def test_a_local_cluster_needs_a_worker() -> None:
    with pytest.raises(ConfigError, match="workers: at least 1 for the Ray executor"):
        RayExecutor(ExecutorSettings(kind="ray", workers=0))


def test_missing_ray_is_a_one_line_hint(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # makes `import ray` fail
    with pytest.raises(UsageError, match=r"pip install 'revolt\[ray\]'"):
        RayExecutor(ExecutorSettings(kind="ray")).start()
