"""Where evaluations run: the local process pool, or a Ray cluster.

Both give the evolution the same thing, a ``map`` from evaluation tasks to measures in
input order, so the choice never changes results, only where the work happens.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Protocol

from revolt.config import ExecutorSettings
from revolt.sim import Measures
from revolt.sim.pool import EvalTask, EvaluationPool


class Executor(Protocol):
    """Evaluates a batch of tasks and returns their measures in input order."""

    def map(self, tasks: Sequence[EvalTask]) -> list[Measures]:
        """Evaluate ``tasks``; failures come back as invalid measures, never as errors."""
        ...


@contextmanager
def open_executor(settings: ExecutorSettings) -> Iterator[Executor]:
    """Start the executor ``settings`` describe and stop it on exit."""
    if settings.kind == "ray":
        from revolt.ray_executor import RayExecutor

        with RayExecutor(settings) as ray_executor:
            yield ray_executor
        return
    with EvaluationPool(settings.workers, settings.timeout) as pool:
        yield pool
