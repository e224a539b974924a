"""The database schema: one SQLAlchemy 2.0 typed model per concept.

JSON values (configs, genotypes, descriptors, statistics) are stored as text written with
``json.dumps``, whose float formatting round-trips exactly; the measures the analysis
filters on are real columns. Queries use only portable SQL, so the same schema serves a
SQLite file and a PostgreSQL server.
"""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import (
    BigInteger,
    Boolean,
    Column,
    DateTime,
    Float,
    ForeignKey,
    Index,
    Integer,
    String,
    Table,
    Text,
    UniqueConstraint,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column

from revolt.measures import FLAG_MEASURES, FLOAT_MEASURES, MEASURE_NAMES

__all__ = [
    "APPLICATION",
    "SCHEMA_VERSION",
    "Base",
    "EvaluationModel",
    "ExperimentModel",
    "GenerationModel",
    "LeaseModel",
    "MetaModel",
    "PlatformModel",
    "PopulationModel",
    "RobotModel",
    "RunModel",
]

# Written into the meta table so that a database can be recognised as revolt's.
APPLICATION = "revolt"
# Bumped when the schema changes incompatibly; a newer file is refused, not migrated.
# Tables added beside the old ones (``lease``) leave it as it is: revolt 0.1.0 still reads
# and writes such a file, and a 0.1.0 file gets the new tables when it is next written.
SCHEMA_VERSION = 1


class Base(DeclarativeBase):
    """Declarative base of every revolt table."""


class MetaModel(Base):
    """Key/value facts about the database itself (``application``, ``schema_version``)."""

    __tablename__ = "meta"

    key: Mapped[str] = mapped_column(String(64), primary_key=True)
    value: Mapped[str] = mapped_column(Text)


class ExperimentModel(Base):
    """One experiment: its name, formulation and the resolved config it was started with."""

    __tablename__ = "experiment"

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    name: Mapped[str] = mapped_column(String(200), unique=True)
    formulation: Mapped[str] = mapped_column(String(32))
    config: Mapped[str] = mapped_column(Text)
    version: Mapped[str] = mapped_column(String(32))
    created: Mapped[datetime] = mapped_column(DateTime(timezone=True))


class RunModel(Base):
    """One repetition of an experiment."""

    __tablename__ = "run"
    __table_args__ = (UniqueConstraint("experiment_id", "repetition"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    experiment_id: Mapped[int] = mapped_column(ForeignKey("experiment.id"), index=True)
    repetition: Mapped[int] = mapped_column(Integer)
    # Seeds derived by SeedSequence fill 63 bits; BigInteger keeps them on PostgreSQL too.
    seed: Mapped[int] = mapped_column(BigInteger)
    status: Mapped[str] = mapped_column(String(16))
    started: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    finished: Mapped[datetime | None] = mapped_column(DateTime(timezone=True), nullable=True)
    # Number of committed generations (the initial population counts as one).
    generations_done: Mapped[int] = mapped_column(Integer, default=0)


class GenerationModel(Base):
    """One committed generation of a run and its summary."""

    __tablename__ = "generation"
    __table_args__ = (UniqueConstraint("run_id", "index", name="uq_generation_run_index"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("run.id"))
    index: Mapped[int] = mapped_column(Integer)
    hypervolume: Mapped[float | None] = mapped_column(Float, nullable=True)
    median_speed: Mapped[float | None] = mapped_column(Float, nullable=True)
    median_charge: Mapped[float | None] = mapped_column(Float, nullable=True)
    best_speed: Mapped[float | None] = mapped_column(Float, nullable=True)
    stats: Mapped[str] = mapped_column(Text)
    wall_time: Mapped[float] = mapped_column(Float)
    evaluations: Mapped[int] = mapped_column(Integer)
    committed: Mapped[datetime] = mapped_column(DateTime(timezone=True))


class RobotModel(Base):
    """One individual: genotype, lineage and body descriptors."""

    __tablename__ = "robot"
    __table_args__ = (Index("ix_robot_run_born", "run_id", "born", "ordinal"),)

    id: Mapped[str] = mapped_column(String(200), primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("run.id"))
    born: Mapped[int] = mapped_column(Integer)
    # Position among the robots born in the same generation: a stable export order.
    ordinal: Mapped[int] = mapped_column(Integer)
    genotype: Mapped[str] = mapped_column(Text)
    parents: Mapped[str] = mapped_column(Text)
    descriptors: Mapped[str] = mapped_column(Text)
    joints: Mapped[int | None] = mapped_column(Integer, nullable=True)
    bricks: Mapped[int | None] = mapped_column(Integer, nullable=True)
    size: Mapped[int | None] = mapped_column(Integer, nullable=True)


def _measure_column(name: str) -> Column[object]:
    """The column of one measure, by its kind in :class:`revolt.measures.Measures`."""
    if name in FLOAT_MEASURES:
        # Nullable because SQLite stores NaN as NULL; the store reads NULL back as NaN.
        return Column(name, Float, nullable=True)
    if name in FLAG_MEASURES:
        return Column(name, Boolean, nullable=False)
    if name == "failure":
        return Column(name, Text, nullable=True)
    return Column(name, Text, nullable=False)  # final_pose, as a JSON list


class EvaluationModel(Base):
    """The measures of a robot's evaluation (one per robot), a column per measure.

    The columns are derived from :data:`revolt.measures.MEASURE_NAMES`; ``extra`` keeps, as
    JSON, facts about the evaluation that are not measures (its cost, whether it was
    simulated or reused).
    """

    __table__ = Table(
        "evaluation",
        Base.metadata,
        Column("robot_id", String(200), ForeignKey("robot.id"), primary_key=True),
        *(_measure_column(name) for name in MEASURE_NAMES),
        Column("extra", Text, nullable=False, default="{}"),
    )


class PlatformModel(Base):
    """What an experiment was created on: revolt, Python, numpy and engine versions.

    A table of its own, added beside the others, so that databases written before it
    existed open unchanged (they simply have no platform record).
    """

    __tablename__ = "platform"

    experiment_id: Mapped[int] = mapped_column(ForeignKey("experiment.id"), primary_key=True)
    info: Mapped[str] = mapped_column(Text)


class PopulationModel(Base):
    """Membership: robot ``robot_id`` is at ``position`` in generation ``generation``."""

    __tablename__ = "population"

    run_id: Mapped[int] = mapped_column(ForeignKey("run.id"), primary_key=True)
    generation: Mapped[int] = mapped_column(Integer, primary_key=True)
    position: Mapped[int] = mapped_column(Integer, primary_key=True)
    robot_id: Mapped[str] = mapped_column(ForeignKey("robot.id"), index=True)


class LeaseModel(Base):
    """Which driver works on a run: taken when it starts or resumes, refreshed while it works.

    A run has at most one lease. ``heartbeat`` is refreshed every few seconds and at each
    committed generation; after ``stale_after`` seconds without one, or once the owner's
    process is gone (``pid`` in ``pid_space`` on ``host``), another driver may take it.
    """

    __tablename__ = "lease"

    run_id: Mapped[int] = mapped_column(ForeignKey("run.id"), primary_key=True)
    # Told apart from an earlier lease of the same process: only the holder knows it.
    token: Mapped[str] = mapped_column(String(64))
    host: Mapped[str] = mapped_column(String(255))
    pid: Mapped[int] = mapped_column(Integer)
    # The kernel boot and pid namespace the pid belongs to: where "is it alive" can be asked.
    pid_space: Mapped[str] = mapped_column(String(128))
    taken: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    heartbeat: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    stale_after: Mapped[float] = mapped_column(Float)
