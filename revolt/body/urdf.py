"""URDF text of a robot: one link per brick, sensor and core, two per hinge (frame, servo).

The core's link is the URDF root, at the origin. Every link frame is axis-aligned with
the robot (no rotations anywhere), so each box is written with its extents already turned
into the robot's x, y, z, and each joint origin is a plain offset. Where the modules sit
is the body's layout:

- ``robogen`` (:mod:`revolt.body.robogen`): the original system's layout, each child at
  the centre of its parent's slot face, at its parent's height;
- ``flat`` (revolt 0.1, kept so that its results replay): modules placed end to end with
  their real sizes (the grid only decides which cells are taken), and every box's bottom
  on the plane of the core's bottom, so the robot is flat at rest. Its horizontal hinge
  (AJ1) turns about the robot's z axis and swings its child; its vertical hinge (AJ2)
  turns about the horizontal axis across the limb and lifts it, with its boxes on edge.
"""

from __future__ import annotations

from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

from revolt.body import robogen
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
    SENSOR,
    SENSOR_MASS,
    SENSOR_SIZE,
    SERVO_MASS,
    SERVO_SIZE,
)

Vec = tuple[float, float, float]

COLOURS = robogen.COLOURS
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
    if robot.body.layout == "flat":
        return _flat_urdf(robot, name)
    return _links_urdf(robogen.links(robot.body), name)


def _links_urdf(links: list[robogen.Link], name: str) -> str:
    """URDF text of laid-out links (each joined to its parent, fixed or revolute)."""
    lines = ['<?xml version="1.0"?>', f"<robot name={quoteattr(name)}>"]
    frames = {link.name: link.frame for link in links}
    for link in links:
        lines += _link_of(link)
        if link.parent is not None:
            origin = _vec(_minus(link.frame, frames[link.parent]))
            kind = "fixed" if link.joint is None else "revolute"
            joint = link.joint or f"{link.name}_fixed"
            lines += [
                f'  <joint name="{joint}" type="{kind}">',
                f'    <parent link="{link.parent}"/><child link="{link.name}"/>',
                f'    <origin xyz="{origin}" rpy="0 0 0"/>',
            ]
            if link.joint is not None:
                lines += [
                    f'    <axis xyz="{_vec(link.axis)}"/>',
                    f'    <limit lower="{-HINGE_LIMIT}" upper="{HINGE_LIMIT}" '
                    f'effort="{HINGE_EFFORT}" velocity="{HINGE_VELOCITY}"/>',
                ]
            lines.append("  </joint>")
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def _link_of(link: robogen.Link) -> list[str]:
    """A link with the inertia of its boxes' masses (each a solid box) and every box shape."""
    massive = [box for box in link.boxes if box.mass > 0.0]
    mass = sum(box.mass for box in massive)
    if massive:
        cx, cy, cz = (sum(box.mass * box.offset[k] for box in massive) / mass for k in range(3))
    else:  # a hinge's turning link: its boxes hang from it in a link of their own
        cx = cy = cz = 0.0
    centre = (cx, cy, cz)
    inertia = [0.0, 0.0, 0.0]
    for box in massive:
        x, y, z = box.extents
        dx, dy, dz = (box.offset[k] - centre[k] for k in range(3))
        m = box.mass
        # Solid-box inertia about the box centre, moved to the link's centre of mass.
        inertia[0] += m * (y * y + z * z) / 12 + m * (dy * dy + dz * dz)
        inertia[1] += m * (x * x + z * z) / 12 + m * (dx * dx + dz * dz)
        inertia[2] += m * (x * x + y * y) / 12 + m * (dx * dx + dy * dy)
    lines = [
        f'  <link name="{link.name}">',
        f'    <inertial><origin xyz="{_vec(centre)}" rpy="0 0 0"/><mass value="{_num(mass)}"/>'
        f'<inertia ixx="{_num(inertia[0])}" ixy="0" ixz="0" iyy="{_num(inertia[1])}" iyz="0" '
        f'izz="{_num(inertia[2])}"/></inertial>',
    ]
    for k, box in enumerate(link.boxes):
        origin = f'<origin xyz="{_vec(box.offset)}" rpy="0 0 0"/>'
        geometry = f'<geometry><box size="{_vec(box.extents)}"/></geometry>'
        colour = robogen.COLOURS[box.colour]
        lines.append(
            f"    <visual>{origin}{geometry}"
            f'<material name="{link.name}_colour{k}"><color rgba="{colour}"/></material></visual>'
        )
        lines.append(f"    <collision>{origin}{geometry}</collision>")
    lines.append("  </link>")
    return lines


def _minus(a: Vec, b: Vec) -> Vec:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _flat_urdf(robot: Robot, name: str) -> str:
    """The flat layout of revolt 0.1, unchanged so that its results replay bit for bit."""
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
        if module.kind == SENSOR:
            sensor = _sensor(module, anchor)
            lines += _link(sensor) + _fixed(parent, sensor)
        elif module.kind == BRICK:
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


def _sensor(module: Module, anchor: tuple[float, float]) -> _Box:
    """A sensor on the flat layout: on its parent's face, its bottom on the ground plane."""
    dx, dy = module.direction
    half = SENSOR_SIZE[0] / 2
    extents = _extents(module, SENSOR_SIZE)
    at = (anchor[0] + dx * half, anchor[1] + dy * half, BOTTOM + extents[2] / 2)
    return _Box(f"sensor{module.index}", at, (0.0, 0.0, 0.0), extents, SENSOR_MASS, COLOURS[SENSOR])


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
