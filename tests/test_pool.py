"""The worker pool: input order, determinism across processes, crash and hang recovery."""

from __future__ import annotations

import math
import os
import signal
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

from revolt.body import BodySettings, descriptors
from revolt.brain import Brain
from revolt.errors import ConfigError
from revolt.executors import EvalTask, EvaluationPool, OnResult, evaluate_tasks
from revolt.genotype import GenotypeSettings, random_genotype, to_json
from revolt.sim import Job, Measures, SimSettings, simulate

SETTINGS = SimSettings(duration=1.0)
LIMITS = BodySettings()


def eval_task(seed: int) -> EvalTask:
    genotype = random_genotype(np.random.default_rng(seed), GenotypeSettings())
    return EvalTask(to_json(genotype), GenotypeSettings(), LIMITS, SETTINGS)


def task(seed: int) -> Job:
    """The simulation job of a random robot."""
    evaluation = eval_task(seed)
    return evaluation.job(evaluation.develop())


def marked(marker: str) -> Job:
    """A job whose URDF text tells the injected functions below what to do."""
    return Job(marker, Brain(), SETTINGS)


def run(pool: EvaluationPool, jobs: list[Job], on_result: OnResult | None = None) -> list[Measures]:
    """The measures of a batch (the CPU seconds beside them differ from run to run)."""
    return [answer.measures for answer in pool.map(jobs, on_result)]


# Injected worker functions: module-level so that spawned workers can unpickle them.
def crashing(jobs: Sequence[Job]) -> list[Measures]:
    return [crashing_one(job) for job in jobs]


def crashing_one(job: Job) -> Measures:
    if job.urdf == "crash":
        os._exit(3)
    if job.urdf.startswith("crash-once:"):
        flag = Path(job.urdf.split(":", 1)[1])
        if not flag.exists():
            flag.write_text("crashed")
            os._exit(4)
        return simulate(task(1))
    return simulate(job)


def hanging(jobs: Sequence[Job]) -> list[Measures]:
    return [hanging_one(job) for job in jobs]


def hanging_one(job: Job) -> Measures:
    if job.urdf == "hang":
        time.sleep(3600)
    return simulate(job)


def raising(jobs: Sequence[Job]) -> list[Measures]:
    return [raising_one(job) for job in jobs]


def raising_one(job: Job) -> Measures:
    if job.urdf == "raise":
        raise ValueError("no such robot")
    return simulate(job)


@pytest.fixture(scope="module")
def expected() -> dict[int, Measures]:
    """Measures of a few robots computed in this process (no worker)."""
    return {seed: simulate(task(seed)) for seed in (1, 2, 3, 4)}


def test_results_are_identical_across_processes_and_orders(
    expected: dict[int, Measures],
) -> None:
    seeds = [1, 2, 3, 4]
    with EvaluationPool(workers=2) as pool:
        forward = run(pool, [task(s) for s in seeds])
        backward = run(pool, [task(s) for s in reversed(seeds)])
    assert forward == [expected[s] for s in seeds]
    assert backward == [expected[s] for s in reversed(seeds)]
    assert len({m.speed for m in forward}) == 4  # four different robots, in input order


def test_in_process_pool_gives_the_same_results(expected: dict[int, Measures]) -> None:
    seen: list[int] = []
    pool = EvaluationPool(workers=0)
    results = run(pool, [task(2), task(1)], lambda i, m: seen.append(i))
    assert results == [expected[2], expected[1]]
    assert seen == [0, 1]


def test_a_crashing_evaluation_is_retried_then_recorded_as_failed(
    expected: dict[int, Measures],
) -> None:
    seen: list[int] = []
    with EvaluationPool(workers=2, evaluate_fn=crashing) as pool:
        results = run(
            pool, [task(1), marked("crash"), task(2), task(3)], lambda i, m: seen.append(i)
        )
        assert results[0] == expected[1]
        assert results[2:] == [expected[2], expected[3]]
        failure = results[1]
        assert not failure.valid
        assert failure.failure == "worker crashed (exit code 3), retried 1x"
        assert (failure.speed, failure.remaining_charge) == (0.0, 0.0)
        assert sorted(seen) == [0, 1, 2, 3]
        # The replaced workers serve the next batch.
        assert len(pool.worker_pids()) == 2
        assert run(pool, [task(4)]) == [expected[4]]


def test_a_crash_that_does_not_repeat_is_recovered_by_the_retry(
    tmp_path: Path, expected: dict[int, Measures]
) -> None:
    flag = tmp_path / "crashed-once"
    with EvaluationPool(workers=1, evaluate_fn=crashing) as pool:
        results = run(pool, [marked(f"crash-once:{flag}"), task(2)])
    assert flag.exists()
    assert results == [expected[1], expected[2]]


@pytest.mark.slow
def test_a_hanging_evaluation_times_out_and_the_batch_completes(
    expected: dict[int, Measures],
) -> None:
    with EvaluationPool(workers=2, timeout=1.0, evaluate_fn=hanging) as pool:
        results = run(pool, [marked("hang"), task(1), task(2)])
        # The hung workers were killed and replaced: the pool still works.
        assert run(pool, [task(3)]) == [expected[3]]
    assert results[1:] == [expected[1], expected[2]]
    assert not results[0].valid
    assert results[0].failure == "timed out after 1 s, retried 1x"


def wait_until_dead(pid: int) -> None:
    """Until the process is a zombie: it has exited and its pipe is closed, not reaped."""
    for _ in range(1000):
        with open(f"/proc/{pid}/status", encoding="ascii") as status:
            state = next(line for line in status if line.startswith("State:")).split()[1]
        if state == "Z":
            return
        time.sleep(0.01)
    raise AssertionError(f"process {pid} did not die")


def test_a_worker_that_dies_while_idle_is_replaced_without_losing_a_task(
    expected: dict[int, Measures],
) -> None:
    with EvaluationPool(workers=1) as pool:

        def kill_the_worker(index: int, _: object) -> None:
            # Right after the first result, before the next task is sent to it.
            if index == 0:
                (pid,) = pool.worker_pids()
                os.kill(pid, signal.SIGKILL)
                wait_until_dead(pid)

        results = run(pool, [task(1), task(2), task(3)], kill_the_worker)
        assert len(pool.worker_pids()) == 1
    # The task sent to the dead worker never ran: it is evaluated, not marked failed.
    assert results == [expected[1], expected[2], expected[3]]


def test_an_exception_becomes_a_failed_result_without_killing_the_worker(
    expected: dict[int, Measures],
) -> None:
    with EvaluationPool(workers=1, evaluate_fn=raising) as pool:
        pids = pool.worker_pids()
        results = run(pool, [marked("raise"), task(3)])
        assert pool.worker_pids() == pids
    assert results[0].failure == "error: ValueError: no such robot"
    assert results[1] == expected[3]


def test_a_malformed_urdf_fails_cleanly_in_process() -> None:
    (m,) = run(EvaluationPool(workers=0), [marked("<robot")])
    assert not m.valid
    assert m.failure is not None and m.failure.startswith("error: RevoltError: the robot's URDF")


@pytest.mark.parametrize(
    ("workers", "timeout", "key"),
    [
        (-1, None, "workers"),
        (2, 0.0, "timeout"),
        (1.5, None, "workers"),
        (1, "5", "timeout"),
        (1, True, "timeout"),
        (1, math.nan, "timeout"),
    ],
)
def test_bad_pool_settings_name_the_field(workers: int, timeout: float | None, key: str) -> None:
    with pytest.raises(ConfigError) as info:
        EvaluationPool(workers=workers, timeout=timeout)
    assert info.value.key == key


def always_crashing(jobs: Sequence[Job]) -> list[Measures]:
    return [always_crashing_one(job) for job in jobs]


def always_crashing_one(job: Job) -> Measures:
    os._exit(5)


def test_a_failed_robot_keeps_its_body_descriptors() -> None:
    real = eval_task(3)
    unreadable_task = EvalTask("not a genotype", GenotypeSettings(), LIMITS, SETTINGS)
    with EvaluationPool(workers=1, timeout=30.0, evaluate_fn=always_crashing) as pool:
        crashed, unreadable = evaluate_tasks([real, unreadable_task], pool)
    assert not crashed.valid and crashed.measures.failure is not None
    assert crashed.measures.failure.endswith("retried 1x")
    # the body is known even though its simulation failed: analysis counts its joints
    assert crashed.body == descriptors(real.develop().body)
    assert crashed.body["joints"] >= 0
    # a genotype that cannot develop never reaches a worker, and has no body
    assert not unreadable.valid and unreadable.body == {}
    assert str(unreadable.measures.failure).startswith("error: UsageError: genotype")
