"""Open-loop oscillator brain: one oscillator per joint.

Each oscillator outputs y(t) = 0.5 + (a / 2) sin(2 pi t / T - 2 pi phi), clamped to
[0, 1] and mapped linearly onto the hinge range [-pi/4, pi/4]. With amplitude a >= 1 the
clamp turns the sine into a square-ish wave, as in the original system.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

#: Half the hinge range in radians: outputs 0 and 1 map to -/+ this angle.
JOINT_LIMIT = math.pi / 4


@dataclass(frozen=True)
class Oscillator:
    """Period ``T`` in seconds, phase offset ``phi`` in periods, amplitude ``a``."""

    period: float
    phase: float
    amplitude: float


@dataclass(frozen=True)
class Brain:
    """The oscillators of a robot in joint order (the order of hinges in the body)."""

    oscillators: tuple[Oscillator, ...] = ()
    _angular: npt.NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _offset: npt.NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _half_amplitude: npt.NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # Precomputed once, so targets() is three array operations at the control rate.
        periods = np.array([o.period for o in self.oscillators], dtype=np.float64)
        phases = np.array([o.phase for o in self.oscillators], dtype=np.float64)
        amplitudes = np.array([o.amplitude for o in self.oscillators], dtype=np.float64)
        object.__setattr__(self, "_angular", 2.0 * math.pi / periods)
        object.__setattr__(self, "_offset", 2.0 * math.pi * phases)
        object.__setattr__(self, "_half_amplitude", amplitudes / 2.0)

    @property
    def joints(self) -> int:
        """Number of joints the brain drives."""
        return len(self.oscillators)

    def outputs(self, t: float | npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Oscillator outputs y(t) in [0, 1], one per joint (a column of times gives a row
        per time)."""
        y = 0.5 + self._half_amplitude * np.sin(self._angular * t - self._offset)
        return np.clip(y, 0.0, 1.0)

    def targets(self, t: float) -> npt.NDArray[np.float64]:
        """Joint target angles in radians at time ``t``, in joint order."""
        return (2.0 * self.outputs(t) - 1.0) * JOINT_LIMIT

    def targets_at(self, times: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """The targets at many times at once, one row per time: the numbers :meth:`targets`
        gives for each (numpy works element by element), for an engine that wants all of
        an open-loop brain's targets in advance."""
        column = np.asarray(times, dtype=np.float64).reshape(-1, 1)
        return (2.0 * self.outputs(column) - 1.0) * JOINT_LIMIT
