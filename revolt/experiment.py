"""The experiment driver: config + store + executor + evolution loop.

This is what ``revolt evolve`` calls. For every selected experiment and repetition it
creates (or, with ``resume``, finds) the stored run, evolves it one generation at a time and
commits each generation in one transaction, so the database is the only state: after a
crash the run continues from the last committed generation and ends with exactly the
robots and measures an uninterrupted run gives.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from typing import Any

from revolt import __version__
from revolt.config import ExperimentConfig
from revolt.errors import ConfigError, UsageError
from revolt.evolution import (
    GenerationResult,
    Individual,
    Population,
    evolve,
    repetition_seeds,
)
from revolt.executors import EvalTask, Executor, ExecutorSettings, Outcome, evaluate_tasks
from revolt.executors import open_executor as _open_executor
from revolt.genotype import Genotype, LSystemVariation, from_json, to_json
from revolt.store import RobotRow, Store, robot_id
from revolt.versions import platform_info

Robot = Individual[Genotype, Outcome]
#: Starts the executor of given settings (a context manager); tests swap it.
ExecutorFactory = Callable[[ExecutorSettings], Any]


@dataclass(frozen=True)
class Progress:
    """One line of the live display: where a run is and how fast it goes."""

    experiment: str
    repetition: int
    generation: int  # last committed generation (0 = the initial population)
    generations: int
    status: str  # "starting", "running", "resumed", "finished", "skipped"
    evaluations: int = 0  # evaluations done by this process for this run
    evals_per_s: float = 0.0
    best_speed: float | None = None
    hypervolume: float | None = None
    eta_s: float | None = None


ProgressCallback = Callable[[Progress], None]


def run_experiments(
    configs: Sequence[ExperimentConfig],
    store: Store,
    resume: bool = False,
    on_progress: ProgressCallback | None = None,
    open_executor: ExecutorFactory = _open_executor,
) -> None:
    """Evolve every repetition of every experiment in ``configs`` into ``store``.

    Without ``resume`` an experiment already in the store is refused; with it, a stored
    experiment must have been created with the same science config, and each of its runs
    continues after its last committed generation (finished runs are skipped). Each
    experiment is evaluated on its own executor settings; consecutive experiments with the
    same settings share one executor.
    """
    report = on_progress or (lambda _p: None)
    experiment_ids = [_prepare_experiment(store, config, resume) for config in configs]
    with ExitStack() as stack:
        current: tuple[ExecutorSettings, Executor] | None = None
        for config, experiment_id in zip(configs, experiment_ids, strict=True):
            if current is None or current[0] != config.executor:
                stack.close()
                current = (config.executor, stack.enter_context(open_executor(config.executor)))
            seeds = repetition_seeds(config.seed, config.repetitions)
            for repetition, seed in enumerate(seeds):
                _run_repetition(store, current[1], config, experiment_id, repetition, seed, report)


class ExperimentExists(UsageError):
    """The experiment is stored already and the caller did not ask to resume it."""


def _prepare_experiment(store: Store, config: ExperimentConfig, resume: bool) -> int:
    """The id of the experiment's stored record, creating it on a first run."""
    wanted = config.science_dict()
    stored = store.find_experiment(config.name)
    if stored is None:
        return store.create_experiment(config, __version__, platform_info())
    if not resume:
        raise ExperimentExists(
            f"experiment {config.name!r} already exists in {store.label}; resume it, or "
            "use another database"
        )
    differences = _differences(stored.config.science_dict(), wanted)
    if differences:
        raise ConfigError(
            differences[0],
            f"differs from the stored experiment {config.name!r} "
            f"({len(differences)} setting(s) differ); resume needs the same config",
        )
    return stored.id


def _differences(stored: Any, wanted: Any, path: str = "") -> list[str]:
    """Dotted keys whose values differ between two nested config dicts."""
    if isinstance(stored, dict) and isinstance(wanted, dict):
        keys = sorted(set(stored) | set(wanted))
        found: list[str] = []
        for key in keys:
            where = f"{path}.{key}" if path else str(key)
            found += _differences(stored.get(key), wanted.get(key), where)
        return found
    # Stored JSON turns tuples into lists; compare the plain forms.
    if isinstance(stored, list | tuple) and isinstance(wanted, list | tuple):
        same = list(stored) == list(wanted)
    else:
        same = stored == wanted
    return [] if same else [path or "config"]


def _run_repetition(
    store: Store,
    executor: Executor,
    config: ExperimentConfig,
    experiment_id: int,
    repetition: int,
    seed: int,
    report: ProgressCallback,
) -> None:
    generations = config.evolution.generations
    run = store.find_run(experiment_id, repetition)
    if run is not None and run.status == "finished":
        last = run.generations_done - 1
        report(Progress(config.name, repetition, last, generations, "skipped"))
        return
    run_id = run.id if run is not None else store.create_run(experiment_id, repetition, seed)
    start = _stored_population(store, run_id)
    if start is not None:
        report(Progress(config.name, repetition, start.generation, generations, "resumed"))
    else:
        # The initial population takes a whole generation's evaluations: show the run now.
        report(Progress(config.name, repetition, 0, generations, "starting"))
    store.set_run_status(run_id, "running")
    meter = _Meter(config, repetition, report)
    with _status_on_exit(store, run_id):
        if start is None or start.generation < generations:
            evolve(
                config.evolution,
                LSystemVariation(config.genotype),
                _evaluate_map(executor, config, meter),
                seed,
                on_generation=_committer(store, run_id, meter),
                start=start,
                new_id=lambda g, i: robot_id(config.name, repetition, g, i),
            )
    final = meter.last or Progress(config.name, repetition, generations, generations, "")
    report(dataclasses.replace(final, status="finished", eta_s=0.0))


@contextmanager
def _status_on_exit(store: Store, run_id: int) -> Iterator[None]:
    """Leave the run ``finished``, ``interrupted`` (Ctrl-C) or ``failed`` in the store."""
    try:
        yield
    except KeyboardInterrupt:
        store.set_run_status(run_id, "interrupted")
        raise
    except BaseException:
        store.set_run_status(run_id, "failed")
        raise
    store.set_run_status(run_id, "finished")


def _stored_population(store: Store, run_id: int) -> Population[Genotype, Outcome] | None:
    """The population of the run's last committed generation, rebuilt from the store."""
    last = store.last_generation(run_id)
    if last is None:
        return None
    index, rows = last
    return Population(index, tuple(_individual(row) for row in rows))


def _individual(row: RobotRow) -> Robot:
    outcome = Outcome(row.measures, row.descriptors, float(row.extra.get("cpu_s", 0.0)))
    return Individual(row.id, from_json(row.genotype_json), row.parents, row.born, outcome)


def _row(individual: Robot) -> RobotRow:
    outcome = individual.measures
    return RobotRow(
        id=individual.id,
        genotype_json=to_json(individual.genotype),
        parents=individual.parents,
        born=individual.born,
        measures=outcome.measures,
        descriptors=dict(outcome.body),
        extra={"cpu_s": outcome.cpu_s},
    )


class _Meter:
    """Counts evaluations and times generations for the progress display."""

    def __init__(self, config: ExperimentConfig, repetition: int, report: ProgressCallback):
        self.config = config
        self.repetition = repetition
        self.report = report
        self.evaluations = 0
        self.started = time.perf_counter()
        self.generation_started = self.started
        self.generations_done = 0
        self.last: Progress | None = None

    def counted(self, n: int) -> None:
        self.evaluations += n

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
        )
        self.report(self.last)


def _evaluate_map(
    executor: Executor, config: ExperimentConfig, meter: _Meter
) -> Callable[[list[Genotype]], list[Outcome]]:
    def evaluate_map(genotypes: list[Genotype]) -> list[Outcome]:
        tasks = [EvalTask.of(config, to_json(g)) for g in genotypes]
        outcomes = evaluate_tasks(tasks, executor)
        meter.counted(len(tasks))
        return outcomes

    return evaluate_map


def _committer(
    store: Store, run_id: int, meter: _Meter
) -> Callable[[GenerationResult[Genotype, Outcome]], None]:
    def commit(result: GenerationResult[Genotype, Outcome]) -> None:
        store.save_generation(
            run_id,
            result.generation,
            [_row(individual) for individual in result.offspring],
            [individual.id for individual in result.survivors],
            result.hypervolume,
            result.stats,
            wall_time=meter.generation_time(),
            evaluations=len(result.offspring),
        )
        meter.committed(result)

    return commit
