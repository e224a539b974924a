"""The RoboGen modules: kinds, box sizes (metres) and masses (kilograms), and the settings
that decide how a developed sentence becomes a body.

Sizes are (length along the module's facing, width across it, height). A hinge is two
boxes: the frame, fixed to its parent, and the servo, which turns about the hinge axis
and carries the hinge's child (plus, in the RoboGen layout, the servo's thin plate, which
has no mass). A touch sensor is one small box on its parent's face.
"""

from __future__ import annotations

from dataclasses import dataclass

from revolt.errors import ConfigError

CORE = "core"
BRICK = "brick"
HINGE = "hinge"
SENSOR = "sensor"
KINDS = (CORE, BRICK, HINGE, SENSOR)

CORE_SIZE = (0.089, 0.089, 0.045)
CORE_MASS = 0.090
BRICK_SIZE = (0.041, 0.041, 0.0355)
BRICK_MASS = 0.0102
FRAME_SIZE = (0.022, 0.03575, 0.010)
FRAME_MASS = 0.0017
SERVO_SIZE = (0.0245, 0.02575, 0.015)
SERVO_MASS = 0.009
HINGE_MASS = FRAME_MASS + SERVO_MASS
#: The plate on the servo's far face (RoboGen layout), a collision box without mass.
PLATE_SIZE = (0.001, 0.034, 0.034)
SENSOR_SIZE = (0.0041, 0.0155, 0.031)  # along the face normal, across, height
SENSOR_MASS = 0.003

HINGE_LIMIT = 0.7854  # rad, +-45 degrees
HINGE_EFFORT = 0.17658  # N m, a 1.8 kg cm servo
HINGE_VELOCITY = 5.236  # rad/s, 50 rpm

MASS = {CORE: CORE_MASS, BRICK: BRICK_MASS, HINGE: HINGE_MASS, SENSOR: SENSOR_MASS}

LAYOUTS = ("robogen", "flat")
LIMIT_RULES = ("revolve", "separate")
MOUNTS = ("kept", "used")


@dataclass(frozen=True)
class BodySettings:
    """How a developed sentence becomes a body: limits, interpretation and layout.

    ``max_joints`` and ``max_bricks`` are the paper's limits (10 and 20). How they are
    counted is ``limit_rule``: ``revolve`` as the original system counts them (its joint
    counter starts at one, so a body has at most ``max_joints - 1`` joints, and once that
    is reached nothing more is placed; ``max_bricks`` caps bricks and joints together);
    ``separate`` caps each kind on its own (at most ``max_joints`` joints and
    ``max_bricks`` bricks; revolt 0.1).

    ``mount``: a mounting command is ``kept`` until a module is placed with it (the
    original) or ``used`` by the next module symbol whether or not it is placed (revolt
    0.1). ``back_slot``: when the core's front, left and right are taken, the next module
    placed on the core goes to its back (the original); without it the back is never
    used (revolt 0.1).

    ``layout`` is where modules sit: ``robogen`` attaches each child at the centre of its
    parent's slot face, at its parent's height, with RoboGen's slot offsets (the
    original); ``flat`` puts every box's bottom on the ground plane, modules end to end
    (revolt 0.1). The two also differ in which hinge lifts: see :mod:`revolt.body.urdf`.
    """

    max_joints: int = 10
    max_bricks: int = 20
    limit_rule: str = "revolve"
    mount: str = "kept"
    back_slot: bool = True
    layout: str = "robogen"

    def __post_init__(self) -> None:
        for key in ("max_joints", "max_bricks"):
            value = getattr(self, key)
            if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value <= 1000:
                raise ConfigError(key, f"an integer in [0, 1000] (got {value!r})")
        for key, allowed in (("limit_rule", LIMIT_RULES), ("mount", MOUNTS), ("layout", LAYOUTS)):
            value = getattr(self, key)
            if value not in allowed:
                choices = ", ".join(repr(a) for a in allowed)
                raise ConfigError(key, f"one of {choices} (got {value!r})")
        if not isinstance(self.back_slot, bool):
            raise ConfigError("back_slot", f"true or false (got {self.back_slot!r})")

    @property
    def joint_cap(self) -> int:
        """The most joints a body can have under ``limit_rule``."""
        return max(0, self.max_joints - 1) if self.limit_rule == "revolve" else self.max_joints
