"""URDF text of a robot: one link per brick and core, two per hinge (frame and servo).

Layout. The core's link is the URDF root, at the origin. Every link frame is
axis-aligned with the robot (no rotations anywhere), so each box is written with its
extents already turned into the robot's x, y, z, and each joint origin is a plain offset.
Modules are placed along the chain with their real sizes (the grid only decides which
cells are taken), and every box's bottom lies on the plane of the core's bottom, so the
robot is flat at rest.

Hinges. The frame is fixed to its parent's face; the servo turns about the hinge axis at
the joint between frame and servo and carries the hinge's child. A horizontal hinge (AJ1)
turns about the robot's z axis, so it swings its child left and right in the ground
plane; a vertical hinge (AJ2) is the same hinge turned 90 degrees about its attachment
axis: it turns about the horizontal axis perpendicular to the attachment direction, so it
lifts its child up and down. Its boxes stand on edge (their width becomes their height).

Modules of different lengths can overlap physically though their cells differ; the
simulator loads robots without self-collision, so such overlaps exert no forces.
"""

from __future__ import annotations

from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

from revolt.body.develop import Body, Module, Robot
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
    HINGE_EFFORT,
    HINGE_LIMIT,
    HINGE_VELOCITY,
    SERVO_MASS,
    SERVO_SIZE,
)

Vec = tuple[float, float, float]

COLOURS = {
    CORE: "1 0.85 0 1",
    BRICK: "0.1 0.3 0.9 1",
    "frame": "0.85 0.1 0.1 1",
    "servo": "0.6 0.05 0.05 1",
}
#: The plane every box rests on, relative to the core's centre.
BOTTOM = -CORE_SIZE[2] / 2
HINGE_LENGTH = FRAME_SIZE[0] + SERVO_SIZE[0]


@dataclass(frozen=True)
class _Box:
    """A link: its frame position, its box centre relative to that frame, extents, mass."""

    name: str
    frame: Vec
    offset: Vec
    extents: Vec
    mass: float
    colour: str


def to_urdf(robot: Robot, name: str = "robot") -> str:
    """The robot as URDF text; a pure function (the same robot gives the same text).

    Revolute joints are named ``joint0..jointN-1`` in joint order.
    """
    # The name may come from an experiment's name (replays): escape it for the attribute.
    lines = ['<?xml version="1.0"?>', f"<robot name={quoteattr(name)}>"]
    core = _Box("core", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), CORE_SIZE, CORE_MASS, COLOURS[CORE])
    lines += _link(core)
    # The link (and its frame position) that each module's children hang from.
    mount_link: dict[int, _Box] = {0: core}
    anchors = _anchors(robot.body)
    joint = 0
    for module in robot.body.modules[1:]:
        parent = mount_link[module.parent if module.parent is not None else 0]
        anchor = anchors[module.index]
        if module.kind == BRICK:
            brick = _brick(module, anchor)
            lines += _link(brick) + _fixed(parent, brick)
            mount_link[module.index] = brick
        else:
            frame, servo = _hinge(module, anchor)
            lines += _link(frame) + _fixed(parent, frame)
            lines += _link(servo) + _revolute(f"joint{joint}", frame, servo, _axis(module))
            mount_link[module.index] = servo
            joint += 1
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def _anchors(body: Body) -> dict[int, tuple[float, float]]:
    """Where each module's back face touches its parent, in the robot frame (x, y)."""
    anchors = {0: (0.0, 0.0)}
    # Parents are placed before their children, so one pass in module order suffices.
    for module in body.modules[1:]:
        assert module.parent is not None
        parent = body.modules[module.parent]
        anchors[module.index] = _attach_point(parent, anchors[parent.index], module.direction)
    return anchors


def _attach_point(
    parent: Module, anchor: tuple[float, float], direction: tuple[int, int]
) -> tuple[float, float]:
    """The point on ``parent``'s face in ``direction`` (a hinge's only face is its front)."""
    if parent.kind == HINGE:
        px, py = parent.direction
        return (anchor[0] + px * HINGE_LENGTH, anchor[1] + py * HINGE_LENGTH)
    cx, cy = _centre(parent, anchor)
    reach = (CORE_SIZE if parent.kind == CORE else BRICK_SIZE)[0] / 2
    return (cx + direction[0] * reach, cy + direction[1] * reach)


def _centre(module: Module, anchor: tuple[float, float]) -> tuple[float, float]:
    """The centre of a core or brick whose back face touches ``anchor``."""
    if module.kind == CORE:
        return (0.0, 0.0)
    dx, dy = module.direction
    half = BRICK_SIZE[0] / 2
    return (anchor[0] + dx * half, anchor[1] + dy * half)


def _extents(module: Module, size: Vec) -> Vec:
    """A box's extents in the robot frame: length along the facing, width across it."""
    length, width, height = size
    if module.vertical:
        width, height = height, width
    return (length, width, height) if module.direction[0] != 0 else (width, length, height)


def _brick(module: Module, anchor: tuple[float, float]) -> _Box:
    x, y = _centre(module, anchor)
    z = BOTTOM + BRICK_SIZE[2] / 2
    return _Box(
        f"brick{module.index}", (x, y, z), (0.0, 0.0, 0.0), BRICK_SIZE, BRICK_MASS, COLOURS[BRICK]
    )


def _hinge(module: Module, anchor: tuple[float, float]) -> tuple[_Box, _Box]:
    dx, dy = module.direction
    frame_ext = _extents(module, FRAME_SIZE)
    servo_ext = _extents(module, SERVO_SIZE)
    half_frame = FRAME_SIZE[0] / 2
    frame_at = (anchor[0] + dx * half_frame, anchor[1] + dy * half_frame, BOTTOM + frame_ext[2] / 2)
    # The servo's link frame sits on the hinge axis, where frame and servo meet.
    axis_at = (
        anchor[0] + dx * FRAME_SIZE[0],
        anchor[1] + dy * FRAME_SIZE[0],
        BOTTOM + servo_ext[2] / 2,
    )
    half_servo = SERVO_SIZE[0] / 2
    frame = _Box(
        f"frame{module.index}", frame_at, (0.0, 0.0, 0.0), frame_ext, FRAME_MASS, COLOURS["frame"]
    )
    servo = _Box(
        f"servo{module.index}",
        axis_at,
        (dx * half_servo, dy * half_servo, 0.0),
        servo_ext,
        SERVO_MASS,
        COLOURS["servo"],
    )
    return frame, servo


def _axis(module: Module) -> Vec:
    if not module.vertical:
        return (0.0, 0.0, 1.0)
    dx, dy = module.direction
    return (float(-dy), float(dx), 0.0)


def _num(value: float) -> str:
    text = f"{value:.9g}"
    return "0" if text in ("-0", "0") else text


def _vec(values: Vec) -> str:
    return " ".join(_num(v) for v in values)


def _link(box: _Box) -> list[str]:
    x, y, z = box.extents
    m = box.mass
    ixx, iyy, izz = m * (y * y + z * z) / 12, m * (x * x + z * z) / 12, m * (x * x + y * y) / 12
    origin = f'<origin xyz="{_vec(box.offset)}" rpy="0 0 0"/>'
    geometry = f'<geometry><box size="{_vec(box.extents)}"/></geometry>'
    return [
        f'  <link name="{box.name}">',
        f'    <inertial>{origin}<mass value="{_num(m)}"/>'
        f'<inertia ixx="{_num(ixx)}" ixy="0" ixz="0" iyy="{_num(iyy)}" iyz="0" '
        f'izz="{_num(izz)}"/></inertial>',
        f"    <visual>{origin}{geometry}"
        f'<material name="{box.name}_colour"><color rgba="{box.colour}"/></material></visual>',
        f"    <collision>{origin}{geometry}</collision>",
        "  </link>",
    ]


def _offset(parent: _Box, child: _Box) -> str:
    (cx, cy, cz), (px, py, pz) = child.frame, parent.frame
    return _vec((cx - px, cy - py, cz - pz))


def _fixed(parent: _Box, child: _Box) -> list[str]:
    return [
        f'  <joint name="{child.name}_fixed" type="fixed">',
        f'    <parent link="{parent.name}"/><child link="{child.name}"/>',
        f'    <origin xyz="{_offset(parent, child)}" rpy="0 0 0"/>',
        "  </joint>",
    ]


def _revolute(name: str, parent: _Box, child: _Box, axis: Vec) -> list[str]:
    return [
        f'  <joint name="{name}" type="revolute">',
        f'    <parent link="{parent.name}"/><child link="{child.name}"/>',
        f'    <origin xyz="{_offset(parent, child)}" rpy="0 0 0"/>',
        f'    <axis xyz="{_vec(axis)}"/>',
        f'    <limit lower="{-HINGE_LIMIT}" upper="{HINGE_LIMIT}" '
        f'effort="{HINGE_EFFORT}" velocity="{HINGE_VELOCITY}"/>',
        "  </joint>",
    ]
