"""The experiment driver: config + store + executor + evolution loop.

This is what ``revolt evolve`` calls. For every selected experiment and repetition it
creates (or, with ``resume``, finds) the stored run, evolves it one generation at a time and
commits each generation in one transaction, so the database is the only state: after a
crash the run continues from the last committed generation and ends with exactly the
robots and measures an uninterrupted run gives.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator, Sequence
from contextlib import ExitStack, contextmanager, nullcontext
from dataclasses import dataclass
from typing import Any

from revolt import __version__, interrupts
from revolt.config import MAX_NAME_LENGTH, ExperimentConfig, experiment_key
from revolt.errors import ConfigError, LeaseLost, StoreError, UsageError
from revolt.evolution import (
    GenerationResult,
    Individual,
    Population,
    evolve,
    repetition_seeds,
)
from revolt.executors import EvalTask, Executor, ExecutorSettings, Outcome, evaluate_tasks
from revolt.executors import open_executor as _open_executor
from revolt.executors.cache import PhenotypeCache, outcome_checksum
from revolt.genotype import Genotype, LSystemVariation, to_json
from revolt.measures import GenerationSummary
from revolt.meter import Meter, Progress, ProgressCallback
from revolt.seeding import check_seed_genotypes, check_seed_sources, seed_genotypes, seeded_cache
from revolt.store import (
    DEFAULT_STALE_AFTER,
    Lease,
    RobotRow,
    RunRecord,
    Store,
    robot_id,
    sqlite_file,
)
from revolt.store.cells import decode_genotype
from revolt.store.reserve import Reserve, kept
from revolt.store.rows import stored_job_key
from revolt.versions import platform_info

__all__ = [
    "ExperimentExists",
    "Progress",
    "ProgressCallback",
    "check_configs",
    "check_finished",
    "experiment_seeds",
    "refuse_stored",
    "run_experiments",
]

Robot = Individual[Genotype, Outcome]
#: Starts the executor of given settings (a context manager); tests swap it.
ExecutorFactory = Callable[[ExecutorSettings], Any]


def run_experiments(
    configs: Sequence[ExperimentConfig],
    store: Store,
    resume: bool = False,
    on_progress: ProgressCallback | None = None,
    open_executor: ExecutorFactory = _open_executor,
    stale_after: float = DEFAULT_STALE_AFTER,
    on_notice: Callable[[str], None] | None = None,
) -> None:
    """Evolve every repetition of every experiment in ``configs`` into ``store``.

    ``on_notice`` is told, in one line, what the user should know that stops nothing
    (stored outcomes that fail their checksum).

    Without ``resume`` an experiment already in the store is refused; with it, a stored
    experiment must have been created with the same science config, and each of its runs
    continues after its last committed generation (finished runs are skipped, once their
    stored generations are checked). Each experiment is evaluated on its own executor
    settings; consecutive experiments with the same settings share one executor.

    Each run is worked on under its lease (:meth:`Store.holding`): a run another live
    driver works on is refused with :class:`~revolt.errors.RunBusy` before anything about
    it changes; one whose driver is gone (no heartbeat for ``stale_after`` seconds, or its
    process on this machine has ended) is taken over.
    """
    report = on_progress or (lambda _p: None)
    check_configs(configs)
    check_seed_sources(configs, lambda name: store.find_experiment(name) is not None, store.label)
    # Everything read before anything is written: a stored cell that does not read back
    # (cells.CorruptCell) leaves the database as it was, without an empty experiment.
    cache = seeded_cache(store, configs, on_notice or (lambda _text: None))
    for config in configs:
        check_seed_genotypes(store, config)
    experiment_ids = [_prepare_experiment(store, config, resume) for config in configs]
    for config in configs:  # the whole plan is on show from the start
        for repetition in range(config.repetitions):
            generations = config.evolution.generations
            report(Progress(config.name, repetition, 0, generations, "waiting"))
    with kept(sqlite_file(store.label)) as reserve, ExitStack() as stack:
        current: tuple[ExecutorSettings, Executor] | None = None
        for config, experiment_id in zip(configs, experiment_ids, strict=True):
            if current is None or current[0] != config.executor:
                stack.close()
                current = (config.executor, stack.enter_context(open_executor(config.executor)))
            seeds = experiment_seeds(config)
            for repetition, seed in enumerate(seeds):
                where = _Where(store, current[1], cache, stale_after, reserve)
                _run_repetition(where, config, experiment_id, repetition, seed, report)


@dataclass(frozen=True)
class _Where:
    """Where a run's work goes: store, executor, cache, lease limit, room for the last writes."""

    store: Store
    executor: Executor
    cache: PhenotypeCache | None
    stale_after: float
    reserve: Reserve


class ExperimentExists(UsageError):
    """The experiment is stored already and the caller did not ask to resume it."""


def experiment_seeds(config: ExperimentConfig) -> list[int]:
    """The repetitions' seeds: the experiment's own streams, or the shared ones if paired."""
    stream = None if config.evolution.paired else config.name
    return repetition_seeds(config.seed, config.repetitions, stream)


def refuse_stored(store: Store, configs: Sequence[ExperimentConfig]) -> None:
    """Raise :class:`ExperimentExists` for the first of ``configs`` the store holds."""
    for config in configs:
        if store.find_experiment(config.name) is not None:
            raise ExperimentExists(
                f"experiment {config.name!r} already exists in {store.label}; resume it, or "
                "use another database"
            )


def check_configs(configs: Sequence[ExperimentConfig]) -> None:
    """What the store needs of a config beyond the config's own checks (before opening it).

    Robot ids carry the experiment's name: the longest one a config makes must fit the
    database's id column, or the first write of that robot would fail mid-run.
    """
    for config in configs:
        evolution = config.evolution
        last = max(evolution.mu, evolution.lam) - 1
        longest = robot_id(config.name, config.repetitions - 1, evolution.generations, last)
        if len(longest) > MAX_NAME_LENGTH:
            raise ConfigError(
                experiment_key(config.name),
                f"the name is too long for its robot ids ({len(longest)} characters, as in "
                f"'...{longest[-20:]}'; at most {MAX_NAME_LENGTH})",
            )


def _prepare_experiment(store: Store, config: ExperimentConfig, resume: bool) -> int:
    """The id of the experiment's stored record, creating it on a first run."""
    wanted = config.science_dict()
    stored = store.find_experiment(config.name)
    if stored is None:
        return store.create_experiment(config, __version__, platform_info())
    if not resume:
        refuse_stored(store, [config])
    differences = _differences(stored.config.science_dict(), wanted)
    if differences == ["repetitions"] and config.repetitions > stored.config.repetitions:
        # Repetition r's seed does not depend on how many there are (experiment_seeds), so
        # more repetitions add runs and change nothing stored.
        store.extend_experiment(stored.id, config.repetitions)
        return stored.id
    if differences == ["repetitions"]:
        raise ConfigError(
            "repetitions",
            f"{config.repetitions} is fewer than the {stored.config.repetitions} of the stored "
            f"experiment {config.name!r}; a resume may add repetitions, not drop them",
        )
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
    where: _Where,
    config: ExperimentConfig,
    experiment_id: int,
    repetition: int,
    seed: int,
    report: ProgressCallback,
) -> None:
    store = where.store
    run = store.find_run(experiment_id, repetition)
    if run is not None and run.status == "finished":
        _skip_finished(store, run, config, report)
        return
    meter = Meter(config, repetition, report)
    with ExitStack() as stack:
        claimed = _claim(stack, where, experiment_id, (repetition, seed), run)
        if isinstance(claimed, RunRecord):  # finished by another driver before the lease came
            _skip_finished(store, claimed, config, report)
            return
        _evolve_run(where, config, claimed, seed, meter)
    generations = config.evolution.generations
    final = meter.last or Progress(config.name, repetition, generations, generations, "")
    report(dataclasses.replace(final, status="finished", eta_s=0.0))


def _claim(
    stack: ExitStack,
    where: _Where,
    experiment_id: int,
    repetition_seed: tuple[int, int],
    run: RunRecord | None,
) -> RunRecord | tuple[int, Lease]:
    """Create (or find) the run, take its lease (a refused driver has changed nothing) and
    mark it running: ``(run id, lease)``; a run finished meanwhile comes back untouched.

    A stop signal waits for these steps (stopped between them, the run would stay
    ``running``); then the stack marks it finished, interrupted or failed as it closes.
    """
    store = where.store
    repetition, seed = repetition_seed
    with interrupts.deferred():
        run_id = run.id if run is not None else store.create_run(experiment_id, repetition, seed)
        # A new run is stored "running" and known to this driver alone: a failure to take
        # its lease or to mark it (a full disk) marks it failed. A stored one is left as is.
        guard = _status_on_exit(store, run_id, None, where.reserve, True) if run is None else None
        with guard or nullcontext():
            lease = stack.enter_context(store.holding(run_id, where.stale_after))
            now = store.find_run(experiment_id, repetition)
            if now is not None and now.status == "finished":
                return now
            store.set_run_status(run_id, "running", lease)
        stack.enter_context(_status_on_exit(store, run_id, lease, where.reserve))
    return run_id, lease


def _evolve_run(
    where: _Where,
    config: ExperimentConfig,
    claimed: tuple[int, Lease],
    seed: int,
    meter: Meter,
) -> None:
    """Evolve a run whose lease is held from its last committed generation to the end."""
    store = where.store
    run_id, lease = claimed
    cache = where.cache if config.executor.cache else None
    generations, repetition = config.evolution.generations, meter.repetition
    start = _stored_population(store, run_id)
    if start is not None:
        meter.report(Progress(config.name, repetition, start.generation, generations, "resumed"))
    else:
        # The initial population takes a whole generation's evaluations: show the run now.
        meter.report(Progress(config.name, repetition, 0, generations, "starting"))
    if start is None or start.generation < generations:
        seeds = seed_genotypes(store, config, repetition) if start is None else None
        evolve(
            config.evolution,
            LSystemVariation(config.genotype),
            _evaluate_map(where.executor, cache, config, meter),
            seed,
            on_generation=_committer(store, run_id, meter, lease),
            start=start,
            new_id=lambda g, i: robot_id(config.name, repetition, g, i),
            seeds=seeds,
        )


def _skip_finished(
    store: Store, run: RunRecord, config: ExperimentConfig, report: ProgressCallback
) -> None:
    """Report a finished run as such, once its stored generations bear the status out."""
    check_finished(store, run, config)
    last = run.generations_done - 1
    report(Progress(config.name, run.repetition, last, config.evolution.generations, "skipped"))


def check_finished(store: Store, run: RunRecord, config: ExperimentConfig) -> None:
    """Raise :class:`StoreError` unless a run marked finished holds every generation.

    Generations 0..N must all be stored, agree with the run's record, and the last must
    hold a full population that reads back: a damaged or truncated database is reported
    instead of being called done.
    """
    where = f"{config.name} rep {run.repetition} in {store.label}"
    expected = list(range(config.evolution.generations + 1))
    stored = store.generation_indices(run.id)
    if stored != expected or run.generations_done != len(expected):
        raise StoreError(
            f"{where} is marked finished but holds generations {_span(stored)} of "
            f"{_span(expected)} (its record says {run.generations_done}): the database is "
            "damaged; it is left as it is"
        )
    last = store.last_generation(run.id)
    members = 0 if last is None else len(last[1])
    if members != config.evolution.mu:
        raise StoreError(
            f"{where} is marked finished but its last generation has {members} of "
            f"{config.evolution.mu} members: the database is damaged; it is left as it is"
        )


def _span(indices: Sequence[int]) -> str:
    if not indices:
        return "none"
    if list(indices) == list(range(indices[0], indices[-1] + 1)):
        return f"{indices[0]}..{indices[-1]}"
    return ", ".join(str(i) for i in indices)


@contextmanager
def _status_on_exit(
    store: Store,
    run_id: int,
    lease: Lease | None,
    reserve: Reserve,
    only_failure: bool = False,
) -> Iterator[None]:
    """Leave the run ``finished`` (unless ``only_failure``), ``interrupted`` (a stop signal)
    or ``failed``; a driver that lost its lease leaves the status to the one that took over.

    The reserve is freed first: a full disk is the likeliest failure, and these last writes
    (and the lease's release after them) need room.
    """
    try:
        yield
    except LeaseLost:
        raise
    except KeyboardInterrupt:
        reserve.free()
        store.set_run_status(run_id, "interrupted", lease)
        raise
    except BaseException:
        reserve.free()
        store.set_run_status(run_id, "failed", lease)
        raise
    if not only_failure:
        store.set_run_status(run_id, "finished", lease)


def _stored_population(store: Store, run_id: int) -> Population[Genotype, Outcome] | None:
    """The population of the run's last committed generation, rebuilt from the store."""
    last = store.last_generation(run_id)
    if last is None:
        return None
    index, rows = last
    return Population(index, tuple(_individual(row) for row in rows))


def _individual(row: RobotRow) -> Robot:
    extra = row.extra
    outcome = Outcome(
        row.measures,
        row.descriptors,
        float(extra.get("cpu_s", 0.0)),
        bool(extra.get("reused", False)),
        stored_job_key(extra),
    )
    genotype = decode_genotype(row.genotype_json, row.id)
    return Individual(row.id, genotype, row.parents, row.born, outcome)


def _row(individual: Robot) -> RobotRow:
    outcome = individual.measures
    extra: dict[str, Any] = {"cpu_s": outcome.cpu_s, "reused": outcome.reused}
    if outcome.key is not None:
        extra["key"] = outcome.key
        extra["sum"] = outcome_checksum(outcome.key, outcome.measures)
    return RobotRow(
        id=individual.id,
        genotype_json=to_json(individual.genotype),
        parents=individual.parents,
        born=individual.born,
        measures=outcome.measures,
        descriptors=dict(outcome.body),
        extra=extra,
    )


def _evaluate_map(
    executor: Executor, cache: PhenotypeCache | None, config: ExperimentConfig, meter: Meter
) -> Callable[[list[Genotype]], list[Outcome]]:
    def evaluate_map(genotypes: list[Genotype]) -> list[Outcome]:
        tasks = [EvalTask.of(config, to_json(g)) for g in genotypes]
        outcomes = evaluate_tasks(tasks, executor, cache, on_progress=meter.batch)
        meter.counted(outcomes)
        return outcomes

    return evaluate_map


def _committer(
    store: Store, run_id: int, meter: Meter, lease: Lease
) -> Callable[[GenerationResult[Genotype, Outcome]], None]:
    def commit(result: GenerationResult[Genotype, Outcome]) -> None:
        born = [individual.measures for individual in result.offspring]
        # What the generation cost: robots simulated or taken from the cache, CPU seconds.
        cost = {
            "reused": float(sum(o.reused for o in born)),
            "cpu_s": float(sum(o.cpu_s for o in born)),
        }
        store.save_generation(
            run_id,
            result.generation,
            [_row(individual) for individual in result.offspring],
            [individual.id for individual in result.survivors],
            result.hypervolume,
            {**result.stats, **cost},
            wall_time=meter.generation_time(),
            evaluations=len(result.offspring),
            held=lease,
            summary=GenerationSummary.of_stats(result.stats),
        )
        meter.committed(result)

    return commit
