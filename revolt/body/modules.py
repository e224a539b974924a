"""The RoboGen modules: kinds, box sizes (metres) and masses (kilograms).

Sizes are (length along the module's facing, width across it, height). A hinge is two
boxes: the frame, fixed to its parent, and the servo, which turns about the hinge axis
and carries the hinge's child.
"""

from __future__ import annotations

from dataclasses import dataclass

from revolt.errors import ConfigError

CORE = "core"
BRICK = "brick"
HINGE = "hinge"
KINDS = (CORE, BRICK, HINGE)

CORE_SIZE = (0.089, 0.089, 0.045)
CORE_MASS = 0.090
BRICK_SIZE = (0.041, 0.041, 0.0355)
BRICK_MASS = 0.0102
FRAME_SIZE = (0.022, 0.03575, 0.010)
FRAME_MASS = 0.0017
SERVO_SIZE = (0.0245, 0.02575, 0.015)
SERVO_MASS = 0.009
HINGE_MASS = FRAME_MASS + SERVO_MASS

HINGE_LIMIT = 0.7854  # rad, +-45 degrees
HINGE_EFFORT = 0.17658  # N m, a 1.8 kg cm servo
HINGE_VELOCITY = 5.236  # rad/s, 50 rpm

MASS = {CORE: CORE_MASS, BRICK: BRICK_MASS, HINGE: HINGE_MASS}


@dataclass(frozen=True)
class BodyLimits:
    """Most joints and bricks a body may have (the paper: 10 and 20)."""

    max_joints: int = 10
    max_bricks: int = 20

    def __post_init__(self) -> None:
        for key in ("max_joints", "max_bricks"):
            value = getattr(self, key)
            if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value <= 1000:
                raise ConfigError(key, f"an integer in [0, 1000] (got {value!r})")
