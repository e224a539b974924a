"""What a recorder sees of a run: the control state, and a read-only view of the scene.

Recorders (trajectory files, videos, a viewer window, battery checks) watch a simulation
through these hooks. They are called only when a recorder is given, so a plain evaluation
does none of this work, and they only read the world between steps, so a run with
recorders gives the same measures as one without.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

from revolt.measures import Pose

__all__ = ["Camera", "ControlState", "Frame", "Recorder", "Scene"]

#: An RGB image, height x width x 3.
Frame = npt.NDArray[np.uint8]


@dataclass(frozen=True)
class ControlState:
    """The run at one control step, before the brain's new targets are sent.

    ``power`` (W) is what the servos drew during the last physics step and ``charge`` (J)
    what is left in the battery.
    """

    t: float
    pose: Pose
    joint_angles: tuple[float, ...]
    power: float
    charge: float


@dataclass(frozen=True)
class Camera:
    """A camera that looks at the core from ``distance`` m, turned by ``yaw`` and
    tilted by ``pitch`` degrees, rendering ``width`` x ``height`` pixels."""

    width: int = 320
    height: int = 240
    distance: float = 0.8
    yaw: float = 45.0
    pitch: float = -30.0


class Scene(Protocol):
    """A read-only view of the world being simulated, valid for the run it came with."""

    def core_pose(self) -> Pose:
        """The core's position and orientation now."""
        ...

    def joint_angles(self) -> tuple[float, ...]:
        """The hinge angles (rad) now, in joint order."""
        ...

    def render(self, camera: Camera) -> Frame:
        """The scene as a picture, without a display (software rendering)."""
        ...


class Recorder(Protocol):
    """Hooks called during a run that is being recorded."""

    def on_control(self, state: ControlState, scene: Scene) -> None:
        """At each control step; ``scene`` stays readable until the run's measures exist."""

    def on_step(
        self, t: float, torques: Sequence[float], velocities: Sequence[float], energy: float
    ) -> None:
        """After each physics step ending at ``t``: the servos' delivered torques (N m),
        the joint velocities at the end of the step (rad/s) and the step's energy (J)."""
