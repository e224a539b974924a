"""The RoboGen layout: where each module of a body sits, as the original system lays it out.

A child is attached at the centre of its parent's slot face, so with every joint at zero
all module centres lie at the core's height (the robot frame's z = 0 is the core centre)
and the robot rests on whatever reaches the ground. The slot faces and offsets are
RoboGen's, measured along the attachment direction from the parent's slot face:

- core: slot faces on its box faces, 44.5 mm from its centre;
- brick: centre 19 mm beyond its parent's face; its own slots are 19 mm from its centre,
  1.5 mm inside its 41 mm box, so bricks in a row are 38 mm apart;
- active hinge: frame box centre at 11 mm, rotation axis at 15.65 mm, servo box centre at
  26.525 mm (frame and servo overlap; they are joined by the hinge joint), the servo's
  34 x 34 x 1 mm plate (no mass) at 38.275 mm, and the face its child attaches to at
  38.775 mm;
- touch sensor: a 4.1 mm plate, 15.5 mm wide and 31 mm tall, centred 5 mm out from its
  parent's face.

Hinges follow the original's orientations: ``AJ1`` lies flat and turns about the
horizontal axis across the limb, so it lifts its child; ``AJ2`` is the same hinge rolled
90 degrees about the limb, standing on edge, and turns about the vertical axis, so it
swings its child sideways.
"""

from __future__ import annotations

from dataclasses import dataclass

from revolt.body.develop import Body, Module
from revolt.body.modules import (
    BRICK,
    BRICK_MASS,
    BRICK_SIZE,
    CORE,
    CORE_MASS,
    CORE_SIZE,
    FRAME_MASS,
    FRAME_SIZE,
    HINGE,
    PLATE_SIZE,
    SENSOR,
    SENSOR_MASS,
    SENSOR_SIZE,
    SERVO_MASS,
    SERVO_SIZE,
)

__all__ = ["COLOURS", "Box", "Link", "links"]

Vec = tuple[float, float, float]

COLOURS = {
    CORE: "1 0.85 0 1",
    BRICK: "0.1 0.3 0.9 1",
    SENSOR: "0.55 0.55 0.55 1",
    "frame": "0.85 0.1 0.1 1",
    "servo": "0.6 0.05 0.05 1",
}

#: Distance from a module's centre to the faces its children attach to.
CORE_REACH = CORE_SIZE[0] / 2
BRICK_REACH = 0.019
#: Offsets along the attachment direction from the parent's slot face (see above).
BRICK_CENTRE = 0.019
FRAME_CENTRE = FRAME_SIZE[0] / 2
HINGE_AXIS = 0.01565
SERVO_CENTRE = 0.026525
PLATE_CENTRE = 0.038275
PLATE_SHIFT = 0.001  # the plate sits 1 mm to one side of the hinge's centre line
HINGE_REACH = 0.038775
SENSOR_CENTRE = 0.005


@dataclass(frozen=True)
class Box:
    """One box of a link: its centre relative to the link frame, extents, mass, colour."""

    offset: Vec
    extents: Vec
    mass: float
    colour: str


@dataclass(frozen=True)
class Link:
    """A rigid link: its frame in the robot frame, its boxes, and how it joins its parent.

    ``joint`` names the revolute joint to the parent (turning about ``axis``), or is None
    for a fixed joint; the root link has no parent.
    """

    name: str
    frame: Vec
    boxes: tuple[Box, ...]
    parent: str | None = None
    joint: str | None = None
    axis: Vec = (0.0, 0.0, 1.0)


def links(body: Body) -> list[Link]:
    """The body's links in module order: one per core, brick and sensor, three per hinge
    (its frame, the turning link on the hinge axis, and the servo's boxes fixed to it)."""
    core = Link("core", (0.0, 0.0, 0.0), (Box((0.0, 0.0, 0.0), CORE_SIZE, CORE_MASS, "core"),))
    out = [core]
    # For each module: the link its children hang from and the point of its child face.
    holder: dict[int, Link] = {0: core}
    centre: dict[int, Vec] = {0: (0.0, 0.0, 0.0)}
    joints = 0
    for module in body.modules[1:]:
        assert module.parent is not None
        parent = body.modules[module.parent]
        face = _face(parent, centre[parent.index], module.direction)
        mount = holder[parent.index]
        if module.kind == HINGE:
            frame, servo, servo_body = _hinge(module, face, mount.name, f"joint{joints}")
            joints += 1
            out += [frame, servo, servo_body]
            holder[module.index] = servo
            # A hinge's "centre" is its axis point; its child face lies beyond it.
            centre[module.index] = _along(face, module.direction, HINGE_AXIS)
        else:
            link = _block(module, face, mount.name)
            out.append(link)
            holder[module.index] = link
            centre[module.index] = link.frame
    return out


def _along(point: Vec, direction: tuple[int, int], distance: float) -> Vec:
    return (point[0] + direction[0] * distance, point[1] + direction[1] * distance, point[2])


def _face(parent: Module, centre: Vec, direction: tuple[int, int]) -> Vec:
    """The centre of ``parent``'s slot face in ``direction`` (a hinge's is its front)."""
    if parent.kind == HINGE:
        return _along(centre, parent.direction, HINGE_REACH - HINGE_AXIS)
    reach = CORE_REACH if parent.kind == CORE else BRICK_REACH
    return _along(centre, direction, reach)


def _turned(module: Module, size: Vec, on_edge: bool = False) -> Vec:
    """Extents in the robot frame of a box (along, across, height) facing the module's way."""
    along, across, height = size
    if on_edge:
        across, height = height, across
    return (along, across, height) if module.direction[0] != 0 else (across, along, height)


def _block(module: Module, face: Vec, parent: str) -> Link:
    """A brick or a sensor: one box, fixed to its parent."""
    if module.kind == BRICK:
        at = _along(face, module.direction, BRICK_CENTRE)
        box = Box((0.0, 0.0, 0.0), BRICK_SIZE, BRICK_MASS, BRICK)
        return Link(f"brick{module.index}", at, (box,), parent)
    at = _along(face, module.direction, SENSOR_CENTRE)
    box = Box((0.0, 0.0, 0.0), _turned(module, SENSOR_SIZE), SENSOR_MASS, SENSOR)
    return Link(f"sensor{module.index}", at, (box,), parent)


def _hinge(module: Module, face: Vec, parent: str, joint: str) -> tuple[Link, Link, Link]:
    """The frame (fixed to the parent), the servo (turning on the hinge joint) and the
    servo's boxes, fixed to it.

    The turning link sits on the axis (a joint turns about its child link's origin) and
    holds no mass; the servo's boxes hang from it in a link of their own, centred on the
    servo box. So every link with mass has its centre at its frame, and an engine that
    merges fixed links into one body (as the original's SDF does) keeps every module's
    mass where it is.
    """
    d = module.direction
    on_edge = module.vertical  # AJ2 is rolled 90 degrees about the limb
    frame_box = Box((0.0, 0.0, 0.0), _turned(module, FRAME_SIZE, on_edge), FRAME_MASS, "frame")
    frame = Link(f"frame{module.index}", _along(face, d, FRAME_CENTRE), (frame_box,), parent)
    axis_at = _along(face, d, HINGE_AXIS)
    servo_box = Box((0.0, 0.0, 0.0), _turned(module, SERVO_SIZE, on_edge), SERVO_MASS, "servo")
    plate_at = PLATE_CENTRE - SERVO_CENTRE
    # The plate's 1 mm shift is across the limb on a flat hinge and upwards on a rolled one.
    shift = (0.0, 0.0, PLATE_SHIFT) if on_edge else (-d[1] * PLATE_SHIFT, d[0] * PLATE_SHIFT, 0.0)
    plate_box = Box(
        (d[0] * plate_at + shift[0], d[1] * plate_at + shift[1], shift[2]),
        _turned(module, PLATE_SIZE),
        0.0,
        "servo",
    )
    # AJ1 lifts (axis across the limb, horizontal); AJ2 swings (axis vertical).
    axis = (0.0, 0.0, 1.0) if on_edge else (float(-d[1]), float(d[0]), 0.0)
    servo = Link(f"servo{module.index}", axis_at, (), frame.name, joint, axis)
    servo_body = Link(
        f"servo{module.index}_body",
        _along(face, d, SERVO_CENTRE),
        (servo_box, plate_box),
        servo.name,
    )
    return frame, servo, servo_body
