"""Battery accounting (paper section 2.2): pure functions, no simulator.

Each physics step a servo delivers mechanical power torque x angular velocity. The paper
counts only positive work, ``dC = sum_j max(0, M_j w_j) dt``; ``power="absolute"`` counts
``|M_j w_j| dt`` (braking too). The velocity is the mid-step one, ``(v_prev + v) / 2``:
the end-of-step velocity overstates positive work by O(dt), while the mid-step one
matches the change of kinetic energy.

The original code charged neither: at each controller update it drew |commanded
velocity| x |the joint's 3-D reaction torque| for the configured update period
(``PositionMotor::DoUpdate``, ``Battery::Update``), so holding a limb against gravity
costs even when nothing moves. That is ``power="original"`` (:func:`update_drain`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import numpy.typing as npt

from revolt.errors import ConfigError

Array = npt.NDArray[np.float64]

#: One joint state as PyBullet's ``getJointStates`` returns it:
#: (position, velocity, reaction forces, applied motor torque).
JointState = tuple[float, float, tuple[float, ...], float]

#: ``meter(states, v_prev) -> joules / dt``; updates ``v_prev`` in place.
Meter = Callable[[Sequence[JointState], list[float]], float]


def step_work(
    torques: Sequence[float],
    v_prev: Sequence[float],
    v: Sequence[float],
    dt: float,
    power: str = "positive",
) -> float:
    """Energy in J drawn by all servos over one step of ``dt`` seconds.

    ``torques`` are the motors' applied torques of the step, ``v_prev`` and ``v`` the joint
    velocities at its start and end.
    """
    mode = _mode(power)
    total = 0.0
    for tau, v0, v1 in zip(torques, v_prev, v, strict=True):
        p = tau * (v0 + v1) * 0.5
        total += abs(p) if mode == "absolute" else max(0.0, p)
    return total * dt


def make_meter(power: str) -> Meter:
    """The per-step form of :func:`step_work` used by the simulation's hot loop.

    It reads PyBullet joint-state tuples directly (no copies), returns the step's work
    divided by ``dt`` (the caller multiplies once) and stores the end velocities into
    ``v_prev`` for the next step.
    """
    if _mode(power) == "absolute":
        return _absolute_meter
    return _positive_meter


def _positive_meter(states: Sequence[JointState], v_prev: list[float]) -> float:
    total = 0.0
    for k, state in enumerate(states):
        v = state[1]
        p = state[3] * (v + v_prev[k])
        if p > 0.0:
            total += p
        v_prev[k] = v
    return total * 0.5


def _absolute_meter(states: Sequence[JointState], v_prev: list[float]) -> float:
    total = 0.0
    for k, state in enumerate(states):
        v = state[1]
        total += abs(state[3] * (v + v_prev[k]))
        v_prev[k] = v
    return total * 0.5


def update_drain(
    commands: Sequence[float], reactions: Sequence[Sequence[float]], period: float
) -> float:
    """Energy in J the original charges at one controller update (``power="original"``).

    ``sum_j |commands[j]| x |reactions[j]| x period``: ``commands`` are the velocities
    (rad/s) the servos are commanded at the update, ``reactions`` the 3-D reaction
    torques (N m) across each hinge as the last physics step left them, ``period`` the
    configured update period, 1 / control_hz (0.125 s), which the original charged
    whatever the actual interval.
    """
    total = 0.0
    for command, (x, y, z) in zip(commands, reactions, strict=True):
        total += abs(command) * math.hypot(x, y, z)
    return total * period


def block_meter(
    power: str, torques: Array, velocities: Array, v_prev: Array, work: float
) -> tuple[Array, Array]:
    """:func:`make_meter`'s sums over a block of steps at once (one row per step).

    Each step's work / dt and the running total after it (starting from ``work``), added
    in the scalar meter's order (joint by joint, then step by step; a non-positive term
    adds 0.0, which changes no sum), so that both give the same bits. ``v_prev`` is the
    joint velocities before the block's first step.
    """
    rows = len(torques)
    if torques.shape[1] == 0:
        return np.zeros(rows), np.full(rows, work)
    before = np.vstack([v_prev[None], velocities[:-1]])
    with np.errstate(all="ignore"):  # a blown-up robot overflows; the checks catch it
        p = torques * (velocities + before)
    drawn = np.abs(p) if _mode(power) == "absolute" else np.where(p > 0.0, p, 0.0)
    total = np.zeros(rows)
    for k in range(drawn.shape[1]):
        total += drawn[:, k]
    total *= 0.5
    return total, np.add.accumulate(np.concatenate(([work], total)))[1:]


def _mode(power: str) -> str:
    if power not in ("positive", "absolute"):
        raise ConfigError("power", f"must be 'positive' or 'absolute' (got {power!r})")
    return power


def discharge(capacity: float, work: float) -> tuple[float, float, bool]:
    """Energy used, remaining charge and depletion after ``work`` J was demanded.

    The battery cannot deliver more than it holds: the last step is cut at what was left,
    so ``energy + remaining == capacity`` and the remaining charge is never negative.
    """
    energy = min(capacity, max(0.0, work))
    return energy, capacity - energy, work >= capacity
