"""Where MuJoCo's full physics state vector (``mjSTATE_FULLPHYSICS``) holds what a
revolt episode reads and writes: time, then ``qpos``, ``qvel`` and the rest.

The places are slices wherever they follow one another (:func:`as_slice`): a slice reads
a view and writes in place, where an index array makes a copy, and the episode reads
them at every control period.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np
import numpy.typing as npt

__all__ = ["Places", "as_slice", "places"]

Index = npt.NDArray[np.intp]


class _Compiled(Protocol):
    """What :func:`places` reads of a compiled robot (a
    :class:`~revolt.sim.mujoco_model.MujocoRobot`; named by shape, as the model module
    imports this one)."""

    @property
    def model(self) -> mujoco.MjModel: ...
    @property
    def angles(self) -> Index: ...
    @property
    def dofs(self) -> Index: ...
    @property
    def references(self) -> Index: ...
    @property
    def shared(self) -> bool: ...


@dataclass(frozen=True)
class Places:
    """The places in a state vector of one robot's model."""

    qpos: slice
    qvel: slice
    free: slice  # the core's free joint in qpos: its position, then its quaternion w first
    quaternion: slice
    angles: slice | Index  # each hinge's angle, in joint order
    angle_at: tuple[int, ...]  # the same places as ints, to read a state in plain floats
    velocities: slice | Index  # each hinge's velocity
    references: slice | Index  # the reference hinges' velocities
    reference: int  # the shared reference's velocity (-1 without one)


def places(robot: _Compiled) -> Places:
    """Where ``robot``'s state vector holds its parts."""
    model = robot.model
    qpos_at = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_TIME.value)
    qvel_at = qpos_at + model.nq
    references = qvel_at + robot.references
    angles = qpos_at + robot.angles
    return Places(
        qpos=slice(qpos_at, qvel_at),
        qvel=slice(qvel_at, qvel_at + model.nv),
        free=slice(qpos_at, qpos_at + 7),
        quaternion=slice(qpos_at + 3, qpos_at + 7),
        angles=as_slice(angles),
        angle_at=tuple(int(i) for i in angles),
        velocities=as_slice(qvel_at + robot.dofs),
        references=as_slice(references),
        reference=int(references[0]) if robot.shared else -1,
    )


def as_slice(index: Index) -> slice | Index:
    """``index`` as a slice when its entries are evenly spaced and increasing, else
    itself."""
    if len(index) == 0:
        return index
    step = int(index[1] - index[0]) if len(index) > 1 else 1
    if step > 0 and np.array_equal(np.diff(index), np.full(len(index) - 1, step)):
        return slice(int(index[0]), int(index[-1]) + 1, step)
    return index
