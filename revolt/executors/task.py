"""The evaluation contract shared by every executor.

Evaluating a genotype has two halves. The driver *develops* it: :class:`EvalTask` holds
a genotype and the experiment settings that decide its body and brain, and
:meth:`EvalTask.develop` is the one place where a stored or new genotype becomes a robot
(evolution, replay, analysis, calibration and ``revolt sample`` all call it). The robot
becomes a :class:`~revolt.sim.Job`, which the executors hand to their workers; a worker
*simulates* it and sends back a :class:`Simulated` (measures and CPU seconds).

Failures never escape a batch: a Python exception inside a simulation becomes failed
measures at once (:func:`run_safely`; exceptions are deterministic, so retrying is
pointless), and a worker that crashes or hangs is retried :data:`RETRIES` times and then
recorded as failed (:class:`Ledger`), by the process pool and by Ray alike.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

from revolt.body import BodySettings, Robot, descriptors, develop
from revolt.genotype import GenotypeSettings, from_json
from revolt.measures import Measures
from revolt.sim import Job, SimSettings, failed, simulate

if TYPE_CHECKING:
    from revolt.config import ExperimentConfig

__all__ = [
    "RETRIES",
    "EvalTask",
    "EvaluateFn",
    "Executor",
    "Ledger",
    "OnResult",
    "Outcome",
    "Simulated",
    "evaluate_tasks",
    "run_safely",
    "simulate_job",
    "task_failed",
]

#: Retries of a job whose worker crashed or hung, before it is recorded as failed.
RETRIES = 1


@dataclass(frozen=True)
class EvalTask:
    """A genotype (its JSON form) and the settings that develop and simulate it."""

    genotype_json: str
    genotype: GenotypeSettings
    body: BodySettings
    simulation: SimSettings

    @classmethod
    def of(cls, config: ExperimentConfig, genotype_json: str) -> EvalTask:
        """The task of evaluating ``genotype_json`` in the experiment ``config``."""
        return cls(genotype_json, config.genotype, config.body, config.simulation)

    def develop(self) -> Robot:
        """The robot this genotype develops into under the experiment's settings."""
        return develop(from_json(self.genotype_json), self.body, self.genotype.iterations)

    def job(self, robot: Robot) -> Job:
        """What a worker simulates for the developed ``robot``."""
        return Job.of(robot, self.simulation)


@dataclass(frozen=True)
class Simulated:
    """A worker's answer: the measures of a job and the CPU seconds they took."""

    measures: Measures
    cpu_s: float = 0.0


@dataclass(frozen=True)
class Outcome:
    """What evaluating one genotype gave: its measures, its body, what it cost.

    ``body`` holds the developed body's descriptors (empty when the genotype could not
    develop). It is what evolution ranks (speed, remaining charge, energy and validity
    are those of the measures) and what the store writes.
    """

    measures: Measures
    body: Mapping[str, float] = field(default_factory=dict)
    cpu_s: float = 0.0

    @property
    def speed(self) -> float:
        """Speed in cm/s."""
        return self.measures.speed

    @property
    def remaining_charge(self) -> float:
        """Battery charge left at the end, in J."""
        return self.measures.remaining_charge

    @property
    def energy(self) -> float:
        """Energy used, in J."""
        return self.measures.energy

    @property
    def valid(self) -> bool:
        """False when the evaluation failed or the simulation misbehaved."""
        return self.measures.valid


EvaluateFn = Callable[[Job], Measures]
OnResult = Callable[[int, Simulated], None]


class Executor(Protocol):
    """Simulates a batch of jobs and returns what each gave, in input order."""

    def map(self, jobs: Sequence[Job], on_result: OnResult | None = None) -> list[Simulated]:
        """Simulate ``jobs``; failures come back as invalid measures, never as errors."""
        ...


def simulate_job(job: Job) -> Measures:
    """The default work of a worker: simulate the job with its settings' engine."""
    return simulate(job)


def task_failed(job: Job, reason: str) -> Simulated:
    """The answer for a job that could not be simulated: the worst measures."""
    return Simulated(failed(reason, job.settings.capacity))


def run_safely(evaluate_fn: EvaluateFn, job: Job) -> Simulated:
    """Run one job; a Python exception becomes failed measures instead of a crash."""
    started = time.process_time()
    try:
        measures = evaluate_fn(job)
    except Exception as exc:
        return task_failed(job, f"error: {type(exc).__name__}: {exc}")
    return Simulated(measures, time.process_time() - started)


class Ledger:
    """The bookkeeping of one batch: which jobs wait, how often each was tried, results.

    The process pool and the Ray executor both dispatch from it, so they retry and fail
    in exactly the same way.
    """

    def __init__(self, jobs: Sequence[Job], on_result: OnResult | None) -> None:
        self.jobs = list(jobs)
        self.on_result = on_result
        self.pending = deque(range(len(self.jobs)))
        self.attempts = [0] * len(self.jobs)
        self.results: list[Simulated | None] = [None] * len(self.jobs)
        self.done = 0

    @property
    def complete(self) -> bool:
        """Whether every job has its answer."""
        return self.done == len(self.jobs)

    def take(self) -> int:
        """The next job to run (the caller checks ``pending`` first)."""
        return self.pending.popleft()

    def give_back(self, index: int) -> None:
        """A job that never ran (its worker died while idle): first in line, no retry used."""
        self.pending.appendleft(index)

    def lost(self, index: int, reason: str) -> None:
        """A job whose worker crashed or hung: retry it, or record it as failed."""
        self.attempts[index] += 1
        if self.attempts[index] <= RETRIES:
            self.pending.appendleft(index)
            return
        self.finish(index, task_failed(self.jobs[index], f"{reason}, retried {RETRIES}x"))

    def finish(self, index: int, result: Simulated) -> None:
        """Record a job's answer."""
        self.results[index] = result
        self.done += 1
        if self.on_result is not None:
            self.on_result(index, result)

    def answers(self) -> list[Simulated]:
        """Every answer, in input order."""
        return [result for result in self.results if result is not None]


def evaluate_tasks(tasks: Sequence[EvalTask], executor: Executor) -> list[Outcome]:
    """Develop every task here, simulate the robots on ``executor``, in input order.

    A genotype that cannot develop gets failed measures and no body, without reaching
    the executor.
    """
    robots: list[Robot | None] = []
    reasons: dict[int, str] = {}
    for index, task in enumerate(tasks):
        try:
            robots.append(task.develop())
        except Exception as exc:
            robots.append(None)
            reasons[index] = f"error: {type(exc).__name__}: {exc}"
    jobs = [
        (i, task.job(robot))
        for i, (task, robot) in enumerate(zip(tasks, robots, strict=True))
        if robot is not None
    ]
    answers = dict(zip((i for i, _ in jobs), executor.map([job for _, job in jobs]), strict=True))
    outcomes = []
    for index, (task, robot) in enumerate(zip(tasks, robots, strict=True)):
        if robot is None:
            outcomes.append(Outcome(failed(reasons[index], task.simulation.capacity)))
            continue
        answer = answers[index]
        outcomes.append(Outcome(answer.measures, descriptors(robot.body), answer.cpu_s))
    return outcomes
