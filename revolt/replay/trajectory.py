"""A replay's trajectory: the run at each control step, as rows and as a CSV file."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

from revolt.measures import Measures
from revolt.replay.files import opened
from revolt.sim import ControlState, Scene, discharge, euler_angles

__all__ = ["Tally", "TrajectoryRecorder", "euler_angles"]


class Tally:
    """Energy the battery delivered so far, from the per-step energies.

    The battery's own rule (:func:`revolt.sim.discharge`): it cannot give more than it
    holds, so the tally stops at the capacity, like the stored energy does.
    """

    def __init__(self, capacity: float) -> None:
        self.capacity = capacity
        self.drawn = 0.0

    def add(self, energy: float) -> None:
        self.drawn += energy

    @property
    def used(self) -> float:
        return discharge(self.capacity, self.drawn)[0]

    @property
    def charge(self) -> float:
        return discharge(self.capacity, self.drawn)[1]


class TrajectoryRecorder:
    """The run at each control step: time, core pose, joint angles, power and charge.

    Row ``k`` holds the state at time ``t_k`` (s): core position (m) and roll, pitch, yaw
    (rad), joint angles (rad, joint order), ``power``, the mean power (W) drawn over the
    interval ``(t_{k-1}, t_k]`` (0 in the first row), and ``charge``, what is left in the
    battery (J). So ``sum(power_k * (t_k - t_{k-1}))`` is the energy used. A last row at
    the end of the run covers the steps after the last control step.
    """

    def __init__(self, capacity: float) -> None:
        self.tally = Tally(capacity)
        self.rows: list[list[float]] = []
        self.joints = 0
        self._scene: Scene | None = None
        self._logged = 0.0

    @property
    def columns(self) -> list[str]:
        """The CSV header: ``time, x, y, z, roll, pitch, yaw, joint0.., power, charge``."""
        joints = [f"joint{k}" for k in range(self.joints)]
        return ["time", "x", "y", "z", "roll", "pitch", "yaw", *joints, "power", "charge"]

    def on_control(self, state: ControlState, scene: Scene) -> None:
        """One row per control step; the simulation gives the charge."""
        self._scene = scene
        self.joints = len(state.joint_angles)
        self._add_row(state.t, state.pose, state.joint_angles, state.charge)

    def on_step(
        self, t: float, torques: Sequence[float], velocities: Sequence[float], energy: float
    ) -> None:
        """Count the step's energy towards the next row's power."""
        self.tally.add(energy)

    def finish(self, measures: Measures) -> None:
        """Add the row at the end of the run (unless it ended on a control step)."""
        if self._scene is None or (self.rows and measures.lifetime <= self.rows[-1][0]):
            return
        # A valid run's stored charge is the exact one; an invalid run stores the worst
        # objective (no charge), so the row keeps what was physically left instead.
        charge = measures.remaining_charge if measures.valid else self.tally.charge
        scene = self._scene
        self._add_row(measures.lifetime, scene.core_pose(), scene.joint_angles(), charge)

    def close(self) -> None:
        """Nothing to release: the rows stay in memory until :meth:`write_csv`."""

    def _add_row(
        self, t: float, pose: Sequence[float], angles: Sequence[float], charge: float
    ) -> None:
        used = self.tally.used
        interval = t - self.rows[-1][0] if self.rows else 0.0
        power = (used - self._logged) / interval if interval > 0.0 else 0.0
        self._logged = used
        roll, pitch, yaw = euler_angles(pose[3:7])
        self.rows.append([t, *pose[:3], roll, pitch, yaw, *angles, power, charge])

    def write_csv(self, path: str | Path) -> None:
        """Write the rows with a header; floats keep full precision."""
        with opened(path, "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(self.columns)
            writer.writerows([repr(float(v)) for v in row] for row in self.rows)
