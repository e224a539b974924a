"""Where a stored robot's electrical energy goes: idle, holding, moving, by replay.

A replay re-simulates the stored run exactly; :class:`SplitRecorder` keeps each step's
torques and velocities and :func:`revolt.sim.battery.electrical_split` divides what the
electrical model draws over them. It works for a run charged by any measure: the split is
a diagnostic of what a real servo would draw along that run (the run itself, and when its
battery ran dry, are the measure's own).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from revolt.errors import RevoltError
from revolt.measures import Measures
from revolt.replay.check import PreparedReplay, ReplayRecorder, ReplayResult, prepare
from revolt.sim import ControlState, Scene, SimSettings
from revolt.sim.battery import HOLDING_SPEED, EnergySplit, electrical_split
from revolt.store import Store

__all__ = ["HOLDING_SPEED", "EnergySplit", "SplitRecorder", "energy_split", "split_run"]


class SplitRecorder:
    """Keeps a run's per-step torques and velocities; :attr:`split` once it is over."""

    def __init__(self, settings: SimSettings, threshold: float = HOLDING_SPEED) -> None:
        self.settings, self.threshold = settings, threshold
        self.torques: list[Sequence[float]] = []
        self.velocities: list[Sequence[float]] = []
        self.split: EnergySplit | None = None

    def on_control(self, state: ControlState, scene: Scene) -> None:
        """Nothing: the split needs the steps only."""

    def on_step(
        self, t: float, torques: Sequence[float], velocities: Sequence[float], energy: float
    ) -> None:
        self.torques.append(torques)
        self.velocities.append(velocities)

    def finish(self, measures: Measures) -> None:
        """Split the steps run. A run that is not metered step by step (no servos, under a
        mechanical measure) still ran its lifetime's steps: the controller's idle draw."""
        dt = self.settings.timestep
        if self.torques:
            torques = np.asarray(self.torques, dtype=np.float64)
            velocities = np.asarray(self.velocities, dtype=np.float64)
        else:
            torques = velocities = np.zeros((round(measures.lifetime / dt), 0))
        servo = self.settings.servo_model
        self.split = electrical_split(torques, velocities, dt, servo, self.threshold)

    def close(self) -> None:
        """Nothing to release."""


def split_run(
    prepared: PreparedReplay,
    threshold: float = HOLDING_SPEED,
    recorders: Sequence[ReplayRecorder] = (),
) -> tuple[ReplayResult, EnergySplit]:
    """Replay ``prepared`` (with ``recorders`` too) and split its electrical energy."""
    splitter = SplitRecorder(prepared.job.settings, threshold)
    result = prepared.run([*recorders, splitter])
    assert splitter.split is not None  # finish() ran: the run completed
    return result, splitter.split


def energy_split(
    store: Store,
    robot_ids: Iterable[str],
    threshold: float = HOLDING_SPEED,
    check: bool = True,
) -> dict[str, EnergySplit]:
    """The electrical energy split of each stored robot, by replay, keyed by robot id.

    Robots of one experiment with the same genotype have the same run, so each is
    simulated once. ``check``: a replay that does not reproduce its stored measures is an
    error (its split would not be the stored run's).
    """
    splits: dict[str, EnergySplit] = {}
    done: dict[tuple[str, str], EnergySplit] = {}
    for robot_id in robot_ids:
        record = store.robot(robot_id)
        key = (record.experiment.name, record.row.genotype_json)
        if key not in done:
            result, done[key] = split_run(prepare(record), threshold)
            if check and result.matched is False:
                wrong = ", ".join(result.differences)
                raise RevoltError(f"replay of {robot_id} does not reproduce its stored {wrong}")
        splits[robot_id] = done[key]
    return splits
