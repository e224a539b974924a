"""Plain records that cross the store's boundary (no SQLAlchemy objects leak out)."""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime
from typing import Any

from revolt.config import ExperimentConfig
from revolt.measures import Measures

__all__ = [
    "RUN_STATUSES",
    "ExperimentRecord",
    "RobotRecord",
    "RobotRow",
    "RunOverview",
    "RunRecord",
    "robot_id",
]

RUN_STATUSES = ("running", "finished", "interrupted", "failed")


def robot_id(experiment: str, repetition: int, generation: int, index: int) -> str:
    """The stable id of the ``index``-th robot born in ``generation`` of a repetition.

    It depends only on where the robot was born, so a resumed run writes exactly the ids an
    uninterrupted one would.
    """
    return f"{experiment}-r{repetition}-g{generation}-i{index}"


@dataclass(frozen=True)
class RobotRow:
    """One evaluated individual as stored: what a resume, an export or a replay needs.

    ``descriptors`` are the body's morphological descriptors (the robot's, not the
    evaluation's); ``extra`` holds facts about the evaluation that are not measures of
    the robot (what it cost, whether it was simulated or reused).
    """

    id: str
    genotype_json: str
    parents: tuple[str, ...]
    born: int
    measures: Measures
    descriptors: dict[str, float] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class ExperimentRecord:
    """A stored experiment with the resolved config it was created with.

    ``config`` is parsed once, when the record is read; ``version`` is the revolt version
    that created the experiment and ``platform`` what it ran on (engine and library
    versions; empty for databases older than that record).
    """

    id: int
    name: str
    formulation: str
    config: ExperimentConfig
    version: str
    created: datetime
    platform: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class RunRecord:
    """A stored repetition of an experiment."""

    id: int
    experiment_id: int
    repetition: int
    seed: int
    status: str
    started: datetime
    finished: datetime | None
    generations_done: int


@dataclass(frozen=True)
class RobotRecord:
    """A robot together with where it comes from and its experiment (for replay)."""

    row: RobotRow
    experiment: ExperimentRecord
    repetition: int

    @property
    def config(self) -> ExperimentConfig:
        """The resolved config the robot was evaluated with."""
        return self.experiment.config


@dataclass(frozen=True)
class RunOverview:
    """One line of ``revolt runs``: a run's status and progress.

    ``generation`` is the index of the last committed generation (``None`` before the
    initial population is stored) and ``generations`` the number the config asks for.
    ``reused`` is the share of the run's robots whose outcome was taken from the cache
    instead of being simulated (``None`` when the run recorded none).
    An experiment without runs yet has ``repetition`` ``None``.
    """

    experiment: str
    formulation: str
    repetition: int | None
    seed: int | None
    status: str
    generation: int | None
    generations: int | None
    best_speed: float | None
    hypervolume: float | None
    started: datetime | None
    finished: datetime | None
    reused: float | None = None  # share of the run's robots taken from the cache
