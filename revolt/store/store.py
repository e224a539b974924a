"""The store: everything revolt writes and reads, behind one object.

The database is the only state of an experiment. The driver writes it one generation at a
time (:meth:`Store.save_generation`, one transaction: robots, their evaluations, the
population and the generation row together), so a run killed at any moment loses at most
the generation in progress, and :meth:`Store.last_generation` gives back everything a
resume needs. Analysis reads it through the frames in :mod:`revolt.store.frames`.
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager, suppress
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pandas as pd
from sqlalchemy import func, insert, select
from sqlalchemy.exc import IntegrityError, SQLAlchemyError
from sqlalchemy.orm import Session

from revolt import __version__, interrupts
from revolt.config import ExperimentConfig
from revolt.errors import ConfigError, RevoltError, StoreError, UsageError
from revolt.measures import BEST_BY, GenerationSummary, Measures, best_robot
from revolt.store import chunks, connection, frames, lease, rows
from revolt.store.capabilities import Capabilities
from revolt.store.connection import DEFAULT_CONNECT_TIMEOUT, Engines, connect, database_error
from revolt.store.lease import DEFAULT_STALE_AFTER, Heartbeat, Lease, Owner
from revolt.store.models import (
    EvaluationModel,
    ExperimentModel,
    GenerationModel,
    PlatformModel,
    PopulationModel,
    RobotModel,
    RunModel,
)
from revolt.store.records import (
    RUN_STATUSES,
    ExperimentRecord,
    RobotRecord,
    RobotRow,
    RunOverview,
    RunRecord,
)

__all__ = ["BEST_BY", "DEFAULT_DATABASE", "Store", "open_store"]

DEFAULT_DATABASE = "results.db"
_MAX_SEED = 2**63 - 1


def open_store(
    url_or_path: str | Path = DEFAULT_DATABASE,
    create: bool = False,
    timeout: float = DEFAULT_CONNECT_TIMEOUT,
) -> Store:
    """Open a revolt database: a SQLite file path or any SQLAlchemy URL.

    By default (``create`` false: reading, as in a notebook) a missing SQLite file or an
    empty database is a :class:`UsageError` naming it, and nothing is created, so a typo
    in a path never leaves an empty database behind. With ``create`` true (what a writer
    such as the experiment driver asks for) it gets revolt's tables instead. A database
    that is corrupt or not revolt's raises :class:`StoreError` and is left untouched.
    ``timeout`` bounds the seconds a database server may take to answer a connection
    (:class:`~revolt.errors.WaitTimeout`).
    """
    return Store(connect(url_or_path, create, timeout))


class Store:
    """A revolt database. Use :func:`open_store` to get one; close it when done."""

    def __init__(self, engines: Engines) -> None:
        self._engines = engines

    @property
    def label(self) -> str:
        """The path or URL (password hidden) the store was opened from."""
        return self._engines.label

    @property
    def capabilities(self) -> Capabilities:
        """What this database can hold (an older one opened for reading lacks some)."""
        return self._engines.capabilities

    def close(self) -> None:
        """Release the database connections."""
        self._engines.read.dispose()
        self._engines.write.dispose()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # --- experiments and runs --------------------------------------------------------------

    def create_experiment(
        self,
        config: ExperimentConfig,
        version: str = __version__,
        platform: Mapping[str, str] | None = None,
    ) -> int:
        """Store a new experiment with its resolved science config; return its id.

        ``platform`` (engine and library versions, see :mod:`revolt.versions`) is kept
        beside it, so a later replay can name what changed when results differ.
        """
        name = config.name
        model = ExperimentModel(
            name=name,
            formulation=config.formulation,
            config=json.dumps(config.science_dict(), sort_keys=True),
            version=version,
            created=_now(),
        )
        with self._writing(f"experiment {name!r} already exists in {self.label}") as session:
            session.add(model)
            session.flush()
            if platform:
                session.add(PlatformModel(experiment_id=model.id, info=json.dumps(platform)))
            return model.id

    def find_experiment(self, name: str) -> ExperimentRecord | None:
        """The stored experiment called ``name``, or ``None``."""
        with self._reading() as session:
            model = session.scalars(
                select(ExperimentModel).where(ExperimentModel.name == name)
            ).first()
            return None if model is None else self._record(session, model)

    def extend_experiment(self, experiment_id: int, repetitions: int) -> None:
        """Record that the experiment now has ``repetitions`` repetitions (more, never fewer)."""
        with self._writing() as session:
            model = session.get(ExperimentModel, experiment_id)
            stored = {} if model is None else json.loads(model.config)
            if model is None or repetitions < stored["repetitions"]:
                raise UsageError(f"experiment {experiment_id} cannot grow to {repetitions}")
            model.config = json.dumps({**stored, "repetitions": repetitions}, sort_keys=True)

    def experiments(self) -> list[ExperimentRecord]:
        """Every stored experiment, by name."""
        with self._reading() as session:
            models = session.scalars(select(ExperimentModel).order_by(ExperimentModel.name))
            return [self._record(session, model) for model in models]

    def experiment_configs(self) -> dict[str, ExperimentConfig]:
        """``{experiment name: its resolved config}`` for every experiment."""
        return {record.name: record.config for record in self.experiments()}

    def create_run(self, experiment_id: int, repetition: int, seed: int) -> int:
        """Store a new repetition (status ``running``); return its id."""
        if not 0 <= seed <= _MAX_SEED:
            raise UsageError(f"seed {seed} cannot be stored: it must be in 0..{_MAX_SEED}")
        model = RunModel(
            experiment_id=experiment_id,
            repetition=repetition,
            seed=seed,
            status="running",
            started=_now(),
            finished=None,
            generations_done=0,
        )
        conflict = f"repetition {repetition} of experiment {experiment_id} already exists"
        with self._writing(conflict) as session:
            if session.get(ExperimentModel, experiment_id) is None:
                raise UsageError(f"no experiment with id {experiment_id} in {self.label}")
            session.add(model)
            session.flush()
            return model.id

    def find_run(self, experiment_id: int, repetition: int) -> RunRecord | None:
        """The stored repetition ``repetition`` of an experiment, or ``None``."""
        with self._reading() as session:
            model = session.scalars(
                select(RunModel).where(
                    RunModel.experiment_id == experiment_id, RunModel.repetition == repetition
                )
            ).first()
            return None if model is None else rows.run_record(model)

    def runs(self, experiment_id: int) -> list[RunRecord]:
        """Every stored repetition of an experiment, by repetition."""
        with self._reading() as session:
            models = session.scalars(
                select(RunModel)
                .where(RunModel.experiment_id == experiment_id)
                .order_by(RunModel.repetition)
            )
            return [rows.run_record(model) for model in models]

    def set_run_status(self, run_id: int, status: str, held: Lease | None = None) -> None:
        """Mark a run ``running``, ``finished``, ``interrupted`` or ``failed``.

        Leaving ``running`` records the finish time; going back to it (a resume) clears it.
        With ``held``, the change is made only while that lease is still held
        (:class:`~revolt.errors.LeaseLost` otherwise).
        """
        if status not in RUN_STATUSES:
            raise UsageError(f"run status {status!r}; allowed: {', '.join(RUN_STATUSES)}")
        with self._writing() as session:
            if held is not None:
                lease.check(session, held)
            run = self._run(session, run_id)
            run.status = status
            run.finished = None if status == "running" else _now()

    # --- leases ----------------------------------------------------------------------------

    def take_lease(self, run_id: int, stale_after: float = DEFAULT_STALE_AFTER) -> Lease:
        """Become the run's only driver, or raise :class:`~revolt.errors.RunBusy`.

        A lease held by a live driver is refused; one whose owner is gone (no heartbeat for
        ``stale_after`` seconds of its own, or its process on this machine has ended) is
        taken over. See :mod:`revolt.store.lease`.
        """
        self.capabilities.require("leases", self.label)
        with self._writing() as session:
            return lease.take(session, run_id, Owner.current(), stale_after)

    def renew_lease(self, held: Lease) -> None:
        """Refresh the heartbeat of ``held``; :class:`~revolt.errors.LeaseLost` if it is not."""
        with self._writing() as session:
            lease.check(session, held)

    def release_lease(self, held: Lease) -> None:
        """Give ``held`` back, so that another driver may take the run at once."""
        with self._writing() as session:
            lease.release(session, held)

    @contextmanager
    def holding(self, run_id: int, stale_after: float = DEFAULT_STALE_AFTER) -> Iterator[Lease]:
        """Hold the run's lease for the block, with a background heartbeat; release after.

        Taking it is the first thing that happens, so a refused driver
        (:class:`~revolt.errors.RunBusy`) has changed nothing.
        """
        held = self.take_lease(run_id, stale_after)
        heartbeat = Heartbeat(lambda: self.renew_lease(held), held.interval)
        heartbeat.start()
        try:
            yield held
        finally:
            heartbeat.stop()
            # A lease that cannot be given back (the server is gone) goes stale by itself.
            with suppress(RevoltError):
                self.release_lease(held)

    # --- generations -----------------------------------------------------------------------

    def save_generation(
        self,
        run_id: int,
        index: int,
        new_robots: Sequence[RobotRow],
        population: Sequence[str],
        hypervolume: float | None,
        stats: Mapping[str, Any],
        wall_time: float,
        evaluations: int,
        held: Lease | None = None,
        *,
        summary: GenerationSummary,
    ) -> None:
        """Commit one generation in ONE transaction: all of it is stored, or none of it.

        ``new_robots`` are the robots born in this generation, with their measures;
        ``population`` lists, in order, the ids of its members (new ones or survivors
        stored earlier in the run), ``summary`` their medians (written as given).
        Generations come in order 0, 1, ... With ``held``, it is stored only while that
        lease is held, and the lease's heartbeat is refreshed in the same transaction.
        """
        with self._writing(f"generation {index} of run {run_id} clashes with stored data") as s:
            if held is not None:
                lease.check(s, held)
            run = self._run(s, run_id)
            last = s.scalar(
                select(func.max(GenerationModel.index)).where(GenerationModel.run_id == run_id)
            )
            expected = 0 if last is None else last + 1
            if index != expected:
                raise StoreError(
                    f"run {run_id}: generation {index} saved out of order, expected {expected}"
                )
            rows.insert_robots(s, run_id, index, new_robots)
            rows.check_members(s, run_id, index, population)
            if population:
                s.execute(insert(PopulationModel), rows.population_rows(run_id, index, population))
            s.execute(
                insert(GenerationModel),
                [
                    {
                        "run_id": run_id,
                        "index": index,
                        "hypervolume": rows.optional_float(hypervolume),
                        "median_speed": summary.median_speed,
                        "median_charge": summary.median_charge,
                        "best_speed": summary.best_speed,
                        "stats": json.dumps(stats, sort_keys=True),
                        "wall_time": float(wall_time),
                        "evaluations": int(evaluations),
                        "committed": _now(),
                    }
                ],
            )
            run.generations_done = index + 1

    def generation_indices(self, run_id: int) -> list[int]:
        """The indices of a run's stored generations, in order (0, 1, ... when intact)."""
        with self._reading() as session:
            query = select(GenerationModel.index).where(GenerationModel.run_id == run_id)
            return [int(i) for i in session.scalars(query.order_by(GenerationModel.index))]

    def last_generation(self, run_id: int) -> tuple[int, list[RobotRow]] | None:
        """The last committed generation of a run: its index and its members, in order.

        Each member comes with its genotype, parents, birth generation and measures, so a
        resume can rebuild the population without evaluating anything again.
        """
        with self._reading() as session:
            last = session.scalar(
                select(func.max(GenerationModel.index)).where(GenerationModel.run_id == run_id)
            )
            if last is None:
                return None
            query = (
                select(RobotModel, EvaluationModel)
                .join(PopulationModel, PopulationModel.robot_id == RobotModel.id)
                .join(EvaluationModel, rows.evaluation_column("robot_id") == RobotModel.id)
                .where(PopulationModel.run_id == run_id, PopulationModel.generation == last)
                .order_by(PopulationModel.position)
            )
            return last, [rows.robot_row(robot, ev) for robot, ev in session.execute(query)]

    def robot(self, robot_id: str) -> RobotRecord:
        """One stored robot with its experiment's config (for replay and drawing)."""
        with self._reading() as session:
            query = (
                select(RobotModel, EvaluationModel, RunModel, ExperimentModel)
                .join(EvaluationModel, rows.evaluation_column("robot_id") == RobotModel.id)
                .join(RunModel, RunModel.id == RobotModel.run_id)
                .join(ExperimentModel, ExperimentModel.id == RunModel.experiment_id)
                .where(RobotModel.id == robot_id)
            )
            found = session.execute(query).first()
            if found is None:
                raise UsageError(f"no robot {robot_id!r} in {self.label}")
            robot, evaluation, run, experiment = found
            return RobotRecord(
                row=rows.robot_row(robot, evaluation),
                experiment=rows.experiment_record(
                    session, experiment, self._engines.capabilities.platform, self.label
                ),
                repetition=run.repetition,
            )

    def best_robot(self, experiment: str | None = None, by: str = "speed") -> str:
        """The id of the best robot (:func:`revolt.measures.best_robot`) of the last
        generation of every repetition. ``experiment`` may be left out only when the
        database holds a single experiment."""
        if by not in BEST_BY:
            raise ConfigError("by", f"one of {', '.join(BEST_BY)} (got {by!r})")
        found = self._chosen_experiment(experiment)
        members: list[RobotRow] = []
        for run in self.runs(found.id):
            last = self.last_generation(run.id)
            if last is not None:
                members.extend(last[1])
        chosen = best_robot([row.id for row in members], [row.measures for row in members], by)
        if chosen is None:
            raise UsageError(
                f"experiment {found.name!r} has no valid robot in a stored last generation"
            )
        return chosen

    def _chosen_experiment(self, name: str | None) -> ExperimentRecord:
        if name is not None:
            found = self.find_experiment(name)
            if found is None:
                known = ", ".join(e.name for e in self.experiments()) or "none"
                raise UsageError(f"no experiment {name!r} in {self.label}; stored: {known}")
            return found
        stored = self.experiments()
        if not stored:
            raise UsageError(f"{self.label} holds no experiment")
        if len(stored) > 1:
            names = ", ".join(e.name for e in stored)
            raise ConfigError(
                "experiment", f"{self.label} holds several experiments ({names}): choose one"
            )
        return stored[0]

    def known_outcomes(self) -> list[tuple[str, Measures, str | None, str]]:
        """Every stored evaluation that records its job key: ``(key, measures, checksum,
        robot id)``, the checksum None where it was stored without one.

        What a driver seeds its cache with, so that a robot simulated by an earlier run
        of the database (with the same settings: they are part of the key) is not
        simulated again. Evaluations stored before keys were recorded are left out.
        """
        with self._reading() as session:
            return rows.stored_outcomes(session)

    # --- overviews and frames --------------------------------------------------------------

    def runs_overview(self) -> list[RunOverview]:
        """One entry per run (and per experiment without runs), for ``revolt runs``."""
        configs = self.experiment_configs()
        with self._reading() as session:
            return frames.runs_overview(session, configs)

    def export_frame(self, experiments: Sequence[str] | None = None) -> pd.DataFrame:
        """One tidy row per evaluated robot; descriptors expanded to columns."""
        with self._reading() as session:
            return frames.export_frame(session, self._experiment_ids(session, experiments))

    def export_chunks(
        self,
        experiments: Sequence[str] | None = None,
        genotype: bool = False,
        rows: int = 0,
        table: str = "robots",
    ) -> Iterator[pd.DataFrame]:
        """:meth:`export_frame` (``genotype``: with the genotype; ``table="population"``: the
        members) in frames of at most ``rows`` rows (0: 5000), in one read transaction."""
        with self._reading() as session:
            ids = self._experiment_ids(session, experiments)
            size = rows or chunks.EXPORT_CHUNK
            yield from chunks.table_chunks(session, table, ids, genotype, size)

    def population_frame(self, experiments: Sequence[str] | None = None) -> pd.DataFrame:
        """One row per member of each stored generation, with its measures and body size."""
        with self._reading() as session:
            return frames.population_frame(session, self._experiment_ids(session, experiments))

    def generation_frame(self, experiments: Sequence[str] | None = None) -> pd.DataFrame:
        """One row per stored generation: hypervolume, medians, wall time, evaluations."""
        with self._reading() as session:
            return frames.generation_frame(session, self._experiment_ids(session, experiments))

    def cost_frame(self, experiments: Sequence[str] | None = None) -> pd.DataFrame:
        """One row per evaluated robot: simulated seconds, CPU seconds, reused or not."""
        with self._reading() as session:
            return frames.cost_frame(session, self._experiment_ids(session, experiments))

    # --- helpers ---------------------------------------------------------------------------

    @contextmanager
    def _reading(self) -> Iterator[Session]:
        try:
            with Session(self._engines.read) as session:
                yield session
        except SQLAlchemyError as exc:
            raise database_error(exc, f"{self.label}: cannot read") from None

    @contextmanager
    def _writing(self, conflict: str = "") -> Iterator[Session]:
        """A session in one transaction, committed at the end or rolled back on any error.

        A stop signal (Ctrl-C, SIGTERM, SIGHUP) waits until the transaction is over: one
        raised inside the driver's commit could otherwise leave the session half closed
        and the status write that follows it failing.
        """
        with interrupts.deferred():
            try:
                with (
                    Session(self._engines.write, expire_on_commit=False) as session,
                    session.begin(),
                ):
                    yield session
            except RevoltError:
                raise
            except IntegrityError as exc:
                message = conflict or f"{self.label}: constraint violated"
                raise StoreError(f"{message} ({connection.first_line(exc)})") from None
            except SQLAlchemyError as exc:
                raise database_error(exc, f"{self.label}: cannot write") from None

    def _run(self, session: Session, run_id: int) -> RunModel:
        run = session.get(RunModel, run_id)
        if run is None:
            raise UsageError(f"no run with id {run_id} in {self.label}")
        return run

    def _record(self, session: Session, model: ExperimentModel) -> ExperimentRecord:
        return rows.experiment_record(
            session, model, self._engines.capabilities.platform, self.label
        )

    def _experiment_ids(self, session: Session, names: Sequence[str] | None) -> list[int] | None:
        if names is None:
            return None
        rows = session.execute(select(ExperimentModel.name, ExperimentModel.id))
        stored = {name: experiment_id for name, experiment_id in rows}
        for name in names:
            if name not in stored:
                known = ", ".join(sorted(stored)) or "none"
                raise UsageError(f"no experiment {name!r} in {self.label}; stored: {known}")
        return [stored[name] for name in names]


def _now() -> datetime:
    return datetime.now(UTC)
