"""What one evaluation measured, and the pure functions that compute it."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

from revolt.errors import RevoltError

#: Position (x, y, z in m) and orientation quaternion (x, y, z, w) of the core.
Pose = tuple[float, float, float, float, float, float, float]

REST_POSE: Pose = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class Measures:
    """The outcome of simulating one robot, as plain data.

    ``speed`` is in cm/s, ``remaining_charge`` and ``energy`` in J (they add up to the
    capacity), ``lifetime`` is the simulated time actually run in s (shorter than the
    duration when the battery ran out or a physics exploit stopped the run). An invalid
    evaluation (``valid`` False, ``failure`` says why) carries the worst objectives: speed
    0, remaining charge 0, all energy used, balance 0, so evolution never rewards a
    simulator glitch or a crash.
    """

    speed: float
    remaining_charge: float
    energy: float
    balance: float
    lifetime: float
    depleted: bool
    valid: bool = True
    failure: str | None = None
    final_pose: Pose = REST_POSE
    descriptors: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict; :meth:`from_dict` restores an equal object."""
        data = {f.name: getattr(self, f.name) for f in fields(self)}
        data["final_pose"] = list(self.final_pose)
        data["descriptors"] = dict(self.descriptors)
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Measures:
        """Rebuild measures from :meth:`to_dict` output (for instance read from JSON)."""
        names = {f.name for f in fields(cls)}
        missing = sorted(names - set(data))
        unknown = sorted(set(data) - names)
        if missing or unknown:
            raise RevoltError(f"measures: missing keys {missing}, unknown keys {unknown}")
        values = dict(data)
        pose = tuple(float(x) for x in values["final_pose"])
        if len(pose) != 7:
            raise RevoltError(f"measures: final_pose needs 7 numbers (got {len(pose)})")
        values["final_pose"] = pose
        values["descriptors"] = dict(values["descriptors"])
        return cls(**values)

    @property
    def joints(self) -> int:
        """Number of joints of the robot (0 if the descriptors are unknown)."""
        return int(self.descriptors.get("joints", 0))


def failed(
    reason: str,
    capacity: float,
    lifetime: float = 0.0,
    final_pose: Pose = REST_POSE,
    descriptors: Mapping[str, float] | None = None,
) -> Measures:
    """Measures of an invalid evaluation: the worst value of every objective."""
    return Measures(
        speed=0.0,
        remaining_charge=0.0,
        energy=capacity,
        balance=0.0,
        lifetime=lifetime,
        depleted=False,
        valid=False,
        failure=reason,
        final_pose=final_pose,
        descriptors=dict(descriptors or {}),
    )


def speed_cm_s(start: Sequence[float], end: Sequence[float], seconds: float) -> float:
    """Straight-line speed in the ground plane, in cm/s.

    Only the start and end positions count (x and y, in m), so curved paths are
    penalised, as in the paper. Zero time gives zero speed.
    """
    if seconds <= 0.0:
        return 0.0
    return 100.0 * math.hypot(end[0] - start[0], end[1] - start[1]) / seconds


def balance(rolls: Iterable[float], pitches: Iterable[float]) -> float:
    """Balance in [0, 1] from sampled roll and pitch angles in radians.

    REFERENCE's formula, in degrees: ``1 - (sum|roll| + sum|pitch|) / (N * 180 * 2)``.
    1 means the core stayed flat; above 0.9 is a stable gait. No sample gives 1.
    """
    roll_list = [abs(r) for r in rolls]
    pitch_list = [abs(p) for p in pitches]
    if len(roll_list) != len(pitch_list):
        raise ValueError("balance needs as many roll as pitch samples")
    if not roll_list:
        return 1.0
    tilt = math.degrees(sum(roll_list) + sum(pitch_list))
    return max(0.0, 1.0 - tilt / (len(roll_list) * 180.0 * 2.0))


def exploit(
    position: Sequence[float],
    velocity: Sequence[float],
    joint_values: float,
    max_height: float,
    max_speed: float,
) -> str | None:
    """Why a state is a physics exploit, or None if it is physically plausible.

    ``joint_values`` is any sum of the joint readings: NaN or infinity anywhere in it
    shows the solver blew up. ``position`` is the core's (m), ``velocity`` its linear
    velocity (m/s).
    """
    if not (math.isfinite(joint_values) and all(map(math.isfinite, (*position, *velocity)))):
        return "exploit: non-finite physics state"
    if position[2] > max_height:
        return f"exploit: core {position[2]:.3f} m above the ground (bound {max_height:g} m)"
    core_speed = math.sqrt(velocity[0] ** 2 + velocity[1] ** 2 + velocity[2] ** 2)
    if core_speed > max_speed:
        return f"exploit: core moving at {core_speed:.2f} m/s (bound {max_speed:g} m/s)"
    return None
