"""Where evaluations run: the local process pool, or a Ray cluster.

Both give the driver the same thing, a ``map`` from simulation jobs to answers in input
order, so the choice never changes results, only where the work happens. The contract
(tasks, jobs, answers, retries) is in :mod:`revolt.executors.task`.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from revolt.executors.pool import EvaluationPool
from revolt.executors.settings import EXECUTOR_KINDS, ExecutorSettings
from revolt.executors.task import (
    RETRIES,
    EvalTask,
    EvaluateFn,
    Executor,
    Ledger,
    OnResult,
    Outcome,
    Simulated,
    evaluate_tasks,
    run_safely,
    simulate_jobs,
    task_failed,
)

__all__ = [
    "EXECUTOR_KINDS",
    "RETRIES",
    "EvalTask",
    "EvaluateFn",
    "EvaluationPool",
    "Executor",
    "ExecutorSettings",
    "Ledger",
    "OnResult",
    "Outcome",
    "Simulated",
    "evaluate_tasks",
    "open_executor",
    "run_safely",
    "simulate_jobs",
    "task_failed",
]


@contextmanager
def open_executor(settings: ExecutorSettings) -> Iterator[Executor]:
    """Start the executor ``settings`` describe and stop it on exit."""
    if settings.kind == "ray":
        from revolt.executors.ray_cluster import RayExecutor

        with RayExecutor(settings) as ray_executor:
            yield ray_executor
        return
    with EvaluationPool(settings.workers, settings.timeout) as pool:
        yield pool
