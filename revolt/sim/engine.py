"""The engine interface: robots and settings in, measures out, in order.

A :class:`Job` is everything that decides a simulated outcome: the robot's URDF, its
brain and the simulation settings. An engine turns a batch of jobs into measures; the
worker pool, the Ray executor, the cache and the store only ever see this interface, so
another physics engine, or a batched one, slots in here without touching them. Engines are
imported lazily: nothing outside ``revolt.sim`` imports a physics library.
"""

from __future__ import annotations

import functools
import importlib.metadata
import importlib.util
import os
import shutil
import tempfile
import xml.etree.ElementTree as ElementTree
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from revolt.body import Robot, to_urdf
from revolt.brain import Brain
from revolt.errors import RevoltError
from revolt.measures import Measures
from revolt.sim.collisions import first_overlap
from revolt.sim.measures import failed
from revolt.sim.recording import Recorder
from revolt.sim.settings import ENGINES, SimSettings

__all__ = [
    "ENGINES",
    "MODEL_VERSION",
    "Engine",
    "Job",
    "engine_version",
    "get_engine",
    "refused",
    "remove_scratch",
    "scratch_dir",
    "simulate",
    "warm_up",
]

#: The version of revolt's simulation model: bumped whenever a change to the simulation
#: code gives other measures for the same job, so results cached by an older model are
#: never reused.
MODEL_VERSION = "2"
#: The Python distribution that carries each engine (its version is recorded with results).
_DISTRIBUTIONS = {"pybullet": "pybullet", "mujoco": "mujoco"}


@dataclass(frozen=True)
class Job:
    """One robot to simulate: its URDF text, the brain that drives its joints, the settings.

    A pure value (picklable, comparable): the same job gives the same measures on any
    worker of the same platform.
    """

    urdf: str
    brain: Brain
    settings: SimSettings

    @classmethod
    def of(cls, robot: Robot, settings: SimSettings) -> Job:
        """The job of simulating a developed robot."""
        return cls(to_urdf(robot), robot.brain, settings)


class Engine(Protocol):
    """A physics engine: simulates jobs and measures them."""

    name: str

    def run(self, jobs: Sequence[Job]) -> list[Measures]:
        """Simulate each job; measures in input order."""
        ...

    def run_recorded(self, job: Job, recorder: Recorder) -> Measures:
        """Simulate one job with ``recorder`` watching (replays, trajectories, videos)."""
        ...

    def warm_up(self) -> None:
        """Prepare this process to simulate (open clients), so the first job is not slower."""
        ...


def get_engine(name: str) -> Engine:
    """The engine called ``name`` (one of :data:`ENGINES`)."""
    if name == "pybullet":
        from revolt.sim.pybullet_engine import PYBULLET

        return PYBULLET
    if name == "mujoco":
        if importlib.util.find_spec("mujoco") is None:
            raise RevoltError("engine 'mujoco' needs MuJoCo: pip install 'revolt[mujoco]'")
        from revolt.sim.mujoco_engine import MUJOCO

        return MUJOCO
    raise ValueError(f"unknown engine {name!r}; known: {', '.join(ENGINES)}")


@functools.cache
def engine_version(name: str) -> str:
    """The installed version of an engine's Python package (recorded with results)."""
    try:
        return importlib.metadata.version(_DISTRIBUTIONS[name])
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def simulate(job: Job, recorder: Recorder | None = None) -> Measures:
    """Simulate one job with its settings' engine, optionally recorded."""
    engine = get_engine(job.settings.engine)
    if recorder is None:
        return engine.run([job])[0]
    return engine.run_recorded(job, recorder)


def warm_up() -> None:
    """Open every installed engine in this process, so that neither imports nor client
    start-up count against the first evaluation's timeout."""
    for name in ENGINES:
        if engine_version(name) != "not installed":
            get_engine(name).warm_up()


def refused(job: Job) -> Measures | None:
    """The failed measures of a body refused at birth, or None if it may be simulated.

    With self-collision on, a body two of whose unhinged parts already overlap is
    discarded before anything moves, as the original's body analyzer does. Every engine
    asks this first, so they refuse exactly the same bodies with the same reason.
    """
    if not job.settings.self_collision:
        return None
    try:
        overlap = first_overlap(job.urdf)
    except ElementTree.ParseError as exc:
        raise RevoltError(f"the robot's URDF is not well-formed XML ({exc})") from None
    if overlap is None:
        return None
    reason = f"body: {overlap[0]} and {overlap[1]} overlap at birth"
    return failed(reason, job.settings.capacity)


def scratch_dir(pid: int) -> str:
    """The folder where process ``pid`` writes the files its engines load (URDF).

    Named after the process so that whoever kills a worker can remove it.
    """
    return os.path.join(tempfile.gettempdir(), f"revolt-sim-{pid}")


def remove_scratch(pid: int) -> None:
    """Remove a process's scratch folder (a killed worker skips its own clean-up)."""
    shutil.rmtree(scratch_dir(pid), ignore_errors=True)
