"""The store: everything revolt writes and reads, behind one object.

The database is the only state of an experiment. The driver writes it one generation at a
time (:meth:`Store.save_generation`, one transaction: robots, their evaluations, the
population and the generation row together), so a run killed at any moment loses at most
the generation in progress, and :meth:`Store.last_generation` gives back everything a
resume needs. Analysis reads it through the frames in :mod:`revolt.store.frames`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager, suppress
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import pandas as pd
from sqlalchemy import func, insert, select
from sqlalchemy.exc import IntegrityError, SQLAlchemyError
from sqlalchemy.orm import Session

from revolt import __version__
from revolt.config import ExperimentConfig
from revolt.errors import ConfigError, RevoltError, StoreError, UsageError
from revolt.measures import (
    BEST_BY,
    FLAG_MEASURES,
    FLOAT_MEASURES,
    MEASURE_NAMES,
    Measures,
    best_robot,
    quartiles,
    valid_mask,
)
from revolt.store import frames, lease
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
#: What :meth:`Store.best_robot` can rank by; the other objective breaks ties.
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

    def close(self) -> None:
        """Release the database connections."""
        self._engines.read.dispose()
        self._engines.write.dispose()

    def __enter__(self) -> Store:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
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
            return None if model is None else self._experiment_record(session, model)

    def experiments(self) -> list[ExperimentRecord]:
        """Every stored experiment, by name."""
        with self._reading() as session:
            models = session.scalars(select(ExperimentModel).order_by(ExperimentModel.name))
            return [self._experiment_record(session, model) for model in models]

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
            return None if model is None else _run_record(model)

    def runs(self, experiment_id: int) -> list[RunRecord]:
        """Every stored repetition of an experiment, by repetition."""
        with self._reading() as session:
            models = session.scalars(
                select(RunModel)
                .where(RunModel.experiment_id == experiment_id)
                .order_by(RunModel.repetition)
            )
            return [_run_record(model) for model in models]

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
    ) -> None:
        """Commit one generation in ONE transaction: all of it is stored, or none of it.

        ``new_robots`` are the robots born in this generation, with their measures;
        ``population`` lists, in order, the ids of the generation's members (new ones or
        survivors stored earlier in the same run). Generations must come in order 0, 1, ...
        With ``held``, the generation is stored only while that lease is still held, and
        its heartbeat is refreshed in the same transaction.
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
            _insert_robots(s, run_id, index, new_robots)
            speed, charge = self._member_quartiles(s, run_id, index, population)
            if population:
                s.execute(insert(PopulationModel), _population_rows(run_id, index, population))
            s.execute(
                insert(GenerationModel),
                [
                    {
                        "run_id": run_id,
                        "index": index,
                        "hypervolume": _optional_float(hypervolume),
                        "median_speed": speed["median"],
                        "median_charge": charge["median"],
                        "best_speed": speed["max"],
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
            query = (
                select(GenerationModel.index)
                .where(GenerationModel.run_id == run_id)
                .order_by(GenerationModel.index)
            )
            return [int(index) for index in session.scalars(query)]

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
                .join(EvaluationModel, _evaluation_column("robot_id") == RobotModel.id)
                .where(PopulationModel.run_id == run_id, PopulationModel.generation == last)
                .order_by(PopulationModel.position)
            )
            return last, [_robot_row(robot, ev) for robot, ev in session.execute(query)]

    def robot(self, robot_id: str) -> RobotRecord:
        """One stored robot with its experiment's config (for replay and drawing)."""
        with self._reading() as session:
            query = (
                select(RobotModel, EvaluationModel, RunModel, ExperimentModel)
                .join(EvaluationModel, _evaluation_column("robot_id") == RobotModel.id)
                .join(RunModel, RunModel.id == RobotModel.run_id)
                .join(ExperimentModel, ExperimentModel.id == RunModel.experiment_id)
                .where(RobotModel.id == robot_id)
            )
            found = session.execute(query).first()
            if found is None:
                raise UsageError(f"no robot {robot_id!r} in {self.label}")
            robot, evaluation, run, experiment = found
            return RobotRecord(
                row=_robot_row(robot, evaluation),
                experiment=self._experiment_record(session, experiment),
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

    def known_outcomes(self) -> list[tuple[str, Measures]]:
        """Every stored evaluation that records its job key: ``(key, measures)``.

        What a driver seeds its cache with, so that a robot simulated by an earlier run
        of the database (with the same settings: they are part of the key) is not
        simulated again. Evaluations stored before keys were recorded are left out.
        """
        extra = _evaluation_column("extra")
        query = select(RobotModel, EvaluationModel).join(
            EvaluationModel, _evaluation_column("robot_id") == RobotModel.id
        )
        known: list[tuple[str, Measures]] = []
        with self._reading() as session:
            for robot, evaluation in session.execute(query.where(extra.like('%"key"%'))):
                row = _robot_row(robot, evaluation)
                key = row.extra.get("key")
                if isinstance(key, str):
                    known.append((key, row.measures))
        return known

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

    def genotype_frame(self, experiments: Sequence[str] | None = None) -> pd.DataFrame:
        """``robot_id`` and ``genotype`` (JSON) of every evaluated robot."""
        with self._reading() as session:
            return frames.genotype_frame(session, self._experiment_ids(session, experiments))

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
        """A session in one transaction, committed at the end or rolled back on any error."""
        try:
            with Session(self._engines.write, expire_on_commit=False) as session, session.begin():
                yield session
        except RevoltError:
            raise
        except IntegrityError as exc:
            message = conflict or f"{self.label}: constraint violated"
            raise StoreError(f"{message} ({_first_line(exc)})") from None
        except SQLAlchemyError as exc:
            raise database_error(exc, f"{self.label}: cannot write") from None

    def _run(self, session: Session, run_id: int) -> RunModel:
        run = session.get(RunModel, run_id)
        if run is None:
            raise UsageError(f"no run with id {run_id} in {self.label}")
        return run

    def _member_quartiles(
        self, session: Session, run_id: int, index: int, population: Sequence[str]
    ) -> tuple[dict[str, float | None], dict[str, float | None]]:
        """Quartiles of the valid members' speed and charge (the evolution's statistics),
        checking that each member is a robot of this run."""
        columns = ("valid", "speed", "remaining_charge", "energy")
        query = (
            select(RobotModel.id, *(_evaluation_column(c) for c in columns))
            .join(EvaluationModel, _evaluation_column("robot_id") == RobotModel.id)
            .where(RobotModel.run_id == run_id, RobotModel.id.in_(set(population)))
        )
        found = {row[0]: row[1:] for row in session.execute(query)}
        missing = [rid for rid in population if rid not in found]
        if missing:
            raise StoreError(
                f"run {run_id}: generation {index} lists robots that are not stored in this "
                f"run: {', '.join(missing[:5])}"
            )
        members = pd.DataFrame([found[rid] for rid in population], columns=list(columns))
        valid = members[valid_mask(members)] if len(members) else members
        return quartiles(valid["speed"]), quartiles(valid["remaining_charge"])

    def _experiment_record(self, session: Session, model: ExperimentModel) -> ExperimentRecord:
        info = session.get(PlatformModel, model.id) if self._engines.has_platform else None
        return ExperimentRecord(
            id=model.id,
            name=model.name,
            formulation=model.formulation,
            config=self._parsed_config(model),
            version=model.version,
            created=model.created,
            platform={} if info is None else dict(json.loads(info.info)),
        )

    def _parsed_config(self, model: ExperimentModel) -> ExperimentConfig:
        """The stored config, parsed; one this revolt cannot read is refused by version."""
        try:
            return ExperimentConfig.from_stored(json.loads(model.config))
        except (ConfigError, ValueError) as exc:
            raise StoreError(
                f"experiment {model.name!r} in {self.label} was written by revolt "
                f"{model.version} and cannot be read by revolt {__version__} ({exc})"
            ) from None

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


# --- conversions ---------------------------------------------------------------------------


def _insert_robots(session: Session, run_id: int, born: int, robots: Sequence[RobotRow]) -> None:
    if not robots:
        return
    session.execute(
        insert(RobotModel),
        [_robot_values(run_id, born, ordinal, row) for ordinal, row in enumerate(robots)],
    )
    session.execute(insert(EvaluationModel), [_evaluation_values(row) for row in robots])


def _robot_values(run_id: int, born: int, ordinal: int, row: RobotRow) -> dict[str, Any]:
    if row.born != born:
        raise ValueError(f"robot {row.id} is born in {row.born}, saved with generation {born}")
    return {
        "id": row.id,
        "run_id": run_id,
        "born": born,
        "ordinal": ordinal,
        "genotype": row.genotype_json,
        "parents": json.dumps(list(row.parents)),
        "descriptors": json.dumps(row.descriptors),
        "joints": _optional_int(row.descriptors.get("joints")),
        "bricks": _optional_int(row.descriptors.get("bricks")),
        "size": _optional_int(row.descriptors.get("size")),
    }


def _evaluation_column(name: str) -> Any:
    return EvaluationModel.__table__.c[name]


#: The key in ``extra`` that lists float measures stored as -0.0 (see _evaluation_values).
_NEGATIVE_ZERO = "negative_zero"


def _evaluation_values(row: RobotRow) -> dict[str, Any]:
    measures = row.measures
    values: dict[str, Any] = {name: float(getattr(measures, name)) for name in FLOAT_MEASURES}
    values.update({name: bool(getattr(measures, name)) for name in FLAG_MEASURES})
    extra = dict(row.extra)
    # SQLite keeps an integral REAL as an integer, which has no sign of zero: the measures
    # that are -0.0 are named beside them, so they read back bit for bit.
    negative = [name for name, v in values.items() if v == 0.0 and math.copysign(1.0, v) < 0]
    if negative:
        extra[_NEGATIVE_ZERO] = negative
    values.update(
        robot_id=row.id,
        failure=None if measures.failure is None else str(measures.failure),
        final_pose=json.dumps(_plain(measures.final_pose)),
        extra=json.dumps(_plain(extra)),
    )
    return values


def _robot_row(robot: RobotModel, evaluation: EvaluationModel) -> RobotRow:
    stored = {name: getattr(evaluation, name) for name in MEASURE_NAMES}
    for name in FLOAT_MEASURES:
        stored[name] = _nan_if_none(stored[name])
    stored["final_pose"] = json.loads(stored["final_pose"])
    extra = json.loads(getattr(evaluation, "extra"))  # noqa: B009 (a derived column)
    for name in extra.pop(_NEGATIVE_ZERO, []):
        stored[name] = -0.0
    return RobotRow(
        id=robot.id,
        genotype_json=robot.genotype,
        parents=tuple(json.loads(robot.parents)),
        born=robot.born,
        measures=Measures.from_dict(stored),
        descriptors=json.loads(robot.descriptors),
        extra=extra,
    )


def _population_rows(run_id: int, index: int, population: Sequence[str]) -> list[dict[str, Any]]:
    return [
        {"run_id": run_id, "generation": index, "position": position, "robot_id": rid}
        for position, rid in enumerate(population)
    ]


def _run_record(model: RunModel) -> RunRecord:
    return RunRecord(
        id=model.id,
        experiment_id=model.experiment_id,
        repetition=model.repetition,
        seed=model.seed,
        status=model.status,
        started=model.started,
        finished=model.finished,
        generations_done=model.generations_done,
    )


def _plain(value: Any) -> Any:
    """numpy scalars and arrays, tuples -> JSON-ready Python values."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


def _optional_float(value: float | None) -> float | None:
    return None if value is None else float(value)


def _optional_int(value: Any) -> int | None:
    return None if value is None else round(float(value))


def _nan_if_none(value: float | None) -> float:
    # SQLite stores NaN as NULL; the measures are never genuinely absent.
    return math.nan if value is None else float(value)


def _now() -> datetime:
    return datetime.now(UTC)


def _first_line(exc: BaseException) -> str:
    text = str(getattr(exc, "orig", None) or exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__
