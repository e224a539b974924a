"""A recorder for tests: it keeps everything a simulation reports."""

from __future__ import annotations

from collections.abc import Sequence

from revolt.sim import ControlState, Pose, Scene


class Log:
    """A recorder that keeps everything the simulation reports."""

    def __init__(self) -> None:
        self.controls: list[tuple[float, Pose, list[float], float, float]] = []
        self.steps: list[tuple[float, list[float], list[float], float]] = []

    def on_control(self, state: ControlState, scene: Scene) -> None:
        s = state
        self.controls.append((s.t, s.pose, list(s.joint_angles), s.power, s.charge))
        assert scene.joint_angles() == s.joint_angles and scene.core_pose() == s.pose

    def on_step(
        self, t: float, torques: Sequence[float], velocities: Sequence[float], energy: float
    ) -> None:
        self.steps.append((t, list(torques), list(velocities), energy))
