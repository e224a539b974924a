"""What the live display is told about a run: where it is and how fast it goes."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from revolt.config import ExperimentConfig
from revolt.evolution import GenerationResult
from revolt.executors import Outcome
from revolt.genotype import Genotype

__all__ = ["Meter", "Progress", "ProgressCallback"]


@dataclass(frozen=True)
class Progress:
    """One line of the live display: where a run is and how fast it goes."""

    experiment: str
    repetition: int
    generation: int  # last committed generation (0 = the initial population)
    generations: int
    status: str  # "waiting", "starting", "running", "resumed", "finished", "skipped"
    evaluations: int = 0  # evaluations done by this process for this run
    evals_per_s: float = 0.0
    best_speed: float | None = None
    hypervolume: float | None = None
    eta_s: float | None = None
    batch_done: int = 0  # robots of the batch in progress answered so far
    batch_size: int = 0  # 0: no batch in progress
    batch_reused: int = 0  # of those, taken from the cache
    reused: int = 0  # robots reused from the cache by this process for this run


ProgressCallback = Callable[[Progress], None]


class Meter:
    """Counts evaluations and times generations for the progress display."""

    #: Seconds between two reports of a batch's progress (the display redraws 4 times a s).
    EVERY = 0.25

    def __init__(self, config: ExperimentConfig, repetition: int, report: ProgressCallback):
        self.config = config
        self.repetition = repetition
        self.report = report
        self.evaluations = 0
        self.reused = 0
        self.started = time.perf_counter()
        self.generation_started = self.started
        self.generations_done = 0
        self.last: Progress | None = None
        self._reported = 0.0

    def counted(self, outcomes: Sequence[Outcome]) -> None:
        self.evaluations += len(outcomes)
        self.reused += sum(1 for outcome in outcomes if outcome.reused)

    def batch(self, done: int, total: int, reused: int) -> None:
        """Show how far the batch in progress is (at most every :attr:`EVERY` seconds)."""
        now = time.perf_counter()
        if done < total and now - self._reported < self.EVERY:
            return
        self._reported = now
        generations = self.config.evolution.generations
        base = self.last or Progress(self.config.name, self.repetition, 0, generations, "")
        status = "running" if self.last is not None else "starting"
        self.report(
            dataclasses.replace(
                base, status=status, batch_done=done, batch_size=total, batch_reused=reused
            )
        )

    def generation_time(self) -> float:
        now = time.perf_counter()
        elapsed, self.generation_started = now - self.generation_started, now
        return elapsed

    def committed(self, result: GenerationResult[Genotype, Outcome]) -> None:
        self.generations_done += 1
        elapsed = time.perf_counter() - self.started
        total = self.config.evolution.generations
        remaining = total - result.generation
        per_generation = elapsed / self.generations_done
        best = result.stats.get("speed_max")
        self.last = Progress(
            experiment=self.config.name,
            repetition=self.repetition,
            generation=result.generation,
            generations=total,
            status="running",
            evaluations=self.evaluations,
            evals_per_s=self.evaluations / elapsed if elapsed > 0 else 0.0,
            best_speed=best,
            hypervolume=result.hypervolume,
            eta_s=remaining * per_generation,
            reused=self.reused,
        )
        self.report(self.last)
