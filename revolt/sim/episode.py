"""The rules of one episode, whatever engine steps the physics.

Every engine runs the same episode: the robot starts at rest; every ``control_every``
steps the state is checked for exploits (:class:`Watch`) and the brain's targets at
``t = step * dt`` (:class:`Targets`) go to the servos, the velocity servo turning them
into joint velocities by :func:`servo_velocities`; the battery drains by the servos'
work each step (:mod:`revolt.sim.battery`) and the run stops on the step it runs dry;
the core's roll and pitch (:func:`euler_angles`) are sampled every ``sample_every``
steps (:class:`Tilts`); what happened becomes measures in :func:`outcome`, with the last
pose that passed a check. A backend builds its model, steps its physics and reads its
state into these functions; it decides nothing an outcome depends on.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from revolt.brain import Brain
from revolt.errors import RevoltError
from revolt.measures import Measures, Pose
from revolt.sim.scoring import PAPER_TASK, completed, exploit, failed
from revolt.sim.settings import SimSettings
from revolt.sim.tasks import TaskSettings

__all__ = [
    "GRAVITY",
    "End",
    "Targets",
    "Tilts",
    "Watch",
    "euler_angles",
    "outcome",
    "roll_pitch",
    "servo_velocities",
    "servo_velocity_list",
]

Array = npt.NDArray[np.float64]

#: Gravity along z (m/s^2) in every engine's world.
GRAVITY = -9.81


class Targets:
    """The brain's joint targets at each control step, checked against the joint count.

    An open-loop :class:`~revolt.brain.Brain` is asked once for every control step's
    targets (``Brain.targets_at``, the numbers ``Brain.targets`` gives one time at a
    time); anything else that answers ``targets(t)`` (a test's stand-in) is asked at
    each control step.
    """

    def __init__(self, brain: Brain, settings: SimSettings, joints: int) -> None:
        self.brain, self.joints = brain, joints
        self.dt, self.every = settings.timestep, settings.control_every
        self.table: Array | None = None
        self.finite: npt.NDArray[np.bool_] | None = None
        self._listed: tuple[list[list[float]], list[bool]] | None = None
        if isinstance(brain, Brain):
            # The same times as a step-by-step loop: the integer step times the time step.
            times = np.arange(0, settings.steps, self.every) * self.dt
            self.table = brain.targets_at(np.asarray(times, dtype=np.float64))
            self.finite = np.asarray(np.isfinite(self.table).all(axis=1), dtype=np.bool_)
            self._check(self.table.shape[1])

    def at(self, step: int) -> tuple[Array, bool]:
        """The targets commanded at control step ``step``, and whether all are finite."""
        if self.table is not None and self.finite is not None:
            period = step // self.every
            return self.table[period], bool(self.finite[period])
        wanted = np.asarray(self.brain.targets(step * self.dt), dtype=np.float64)
        self._check(wanted.size if wanted.ndim == 1 else -1)
        return wanted, bool(np.isfinite(wanted).all())

    def listed(self, step: int) -> tuple[list[float], bool]:
        """:meth:`at` in plain floats (the same numbers), for a loop that works in floats."""
        if self.table is None or self.finite is None:
            wanted, finite = self.at(step)
            return wanted.tolist(), finite
        if self._listed is None:  # converted once, not a row at each control step
            self._listed = (self.table.tolist(), self.finite.tolist())
        rows, finite_rows = self._listed
        period = step // self.every
        return rows[period], finite_rows[period]

    def _check(self, given: int) -> None:
        if given != self.joints:
            raise RevoltError(f"brain gave {given} targets for {self.joints} joints")


def servo_velocities(wanted: Array, angles: Array, settings: SimSettings) -> Array:
    """The original's velocity servo: ``servo_gain`` x (target - angle), at most
    ``servo_speed`` rad/s either way, held until the next command."""
    top = settings.servo_speed
    velocity: Array = np.minimum(np.maximum(settings.servo_gain * (wanted - angles), -top), top)
    return velocity


def servo_velocity_list(
    wanted: Sequence[float], angles: Sequence[float], gain: float, top: float
) -> list[float]:
    """:func:`servo_velocities` in plain floats, the same bits, for a loop that asks every
    control period: for a robot's few joints numpy's cost is per call, and most of it
    goes to making arrays and converting floats.

    The clamp keeps a NaN as NaN, as numpy's ``maximum`` and ``minimum`` do (a NaN
    compares false both ways).
    """
    low = -top
    velocities = []
    for w, a in zip(wanted, angles, strict=True):
        v = gain * (w - a)
        velocities.append(top if v > top else low if v < low else v)
    return velocities


class Watch:
    """The check before each command, and the last pose that passed one.

    A state is an exploit when the core is too high or too fast for the servos, or when
    anything in it is not finite; a command that was not finite counts as such too (an
    engine may drop a NaN command where another's state turns NaN).
    """

    def __init__(self, settings: SimSettings, start: Pose) -> None:
        self.height, self.speed = settings.max_core_height, settings.max_core_speed
        self.last_pose = start

    def judge(
        self, pose: Pose, velocity: Sequence[float], joint_values: float, commanded: bool
    ) -> str | None:
        """Why the state is an exploit, or None; remembers nothing."""
        values = joint_values if commanded else math.nan
        return exploit(pose[:3], velocity, values, self.height, self.speed)

    def check(
        self, pose: Pose, velocity: Sequence[float], joint_values: float, commanded: bool
    ) -> str | None:
        """:meth:`judge`, remembering ``pose`` as the last sane one if it passes."""
        reason = self.judge(pose, velocity, joint_values, commanded)
        if reason is None:
            self.last_pose = pose
        return reason


def euler_angles(quaternion: Sequence[float]) -> tuple[float, float, float]:
    """Roll, pitch and yaw (rad, about x, y and z, z-y-x convention) of a unit quaternion
    ``(x, y, z, w)``."""
    x, y, z, w = (float(v) for v in quaternion)
    roll, pitch = roll_pitch(x, y, z, w)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def roll_pitch(x: float, y: float, z: float, w: float) -> tuple[float, float]:
    """:func:`euler_angles`' roll and pitch of the unit quaternion ``(x, y, z, w)``, the
    two a balance sample needs."""
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    return roll, pitch


@dataclass
class Tilts:
    """The core's sampled rolls and pitches (rad), for the balance."""

    rolls: list[float] = field(default_factory=list)
    pitches: list[float] = field(default_factory=list)

    def add(self, roll: float, pitch: float) -> None:
        self.rolls.append(roll)
        self.pitches.append(pitch)


@dataclass(frozen=True)
class End:
    """How a run ended: steps run, the work demanded (J), whether the battery ran dry,
    and the exploit found (None if none)."""

    steps: int
    work: float
    depleted: bool
    reason: str | None


def outcome(
    settings: SimSettings,
    start: Pose,
    watch: Watch,
    tilts: Tilts,
    end: End,
    sample_now: Callable[[], None],
    task: TaskSettings = PAPER_TASK,
) -> Measures:
    """The measures of a run that ended as ``end`` says (after its final check).

    An exploit fails the run at the last sane pose; a run too short for any pose sample
    takes one of its final state (``sample_now``). ``task`` decides the first objective
    (the paper's speed by default).
    """
    lifetime = end.steps * settings.timestep
    if end.reason is not None:
        return failed(end.reason, settings.capacity, lifetime, watch.last_pose)
    if not tilts.rolls:
        sample_now()
    pose = watch.last_pose
    tilt = (tilts.rolls, tilts.pitches)
    return completed(settings, start, pose, lifetime, end.work, end.depleted, tilt, task)
