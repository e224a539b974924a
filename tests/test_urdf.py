"""URDF of developed robots, loaded into PyBullet."""

from __future__ import annotations

import math
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pybullet as pb
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from revolt.body import (
    HINGE_EFFORT,
    HINGE_LIMIT,
    HINGE_VELOCITY,
    MASS,
    BodySettings,
    Robot,
    develop,
    to_urdf,
)
from revolt.genotype import GenotypeSettings, crossover, from_text, mutate, random_genotype

SNAKE = "C addf AJ1(2,2,2) addf AJ2(2,2,2) addf B addf AJ1(2,2,2)"
FLAT = BodySettings(layout="flat")
ROBOGEN = BodySettings()


@pytest.fixture(scope="module")
def client() -> Iterator[int]:
    cid = pb.connect(pb.DIRECT)
    yield cid
    pb.disconnect(cid)


def load(robot: Robot, client: int) -> int:
    """Load the robot's URDF from its own file (PyBullet caches files by path)."""
    pb.resetSimulation(physicsClientId=client)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "robot.urdf"
        path.write_text(to_urdf(robot))
        return int(pb.loadURDF(str(path), physicsClientId=client))


def revolute(body_id: int, client: int) -> list[tuple[int, str]]:
    joints = []
    for i in range(pb.getNumJoints(body_id, physicsClientId=client)):
        info = pb.getJointInfo(body_id, i, physicsClientId=client)
        if info[2] == pb.JOINT_REVOLUTE:
            joints.append((i, info[1].decode()))
    return joints


def link_ids(body_id: int, client: int) -> range:
    return range(-1, pb.getNumJoints(body_id, physicsClientId=client))


@settings(max_examples=15, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    steps=st.integers(0, 40),
    layout=st.sampled_from(["flat", "robogen"]),
)
@example(seed=36, steps=0, layout="flat")  # branches: PyBullet's link order is not the file's
def test_every_robot_loads_with_its_joints_and_mass(
    client: int, seed: int, steps: int, layout: str
) -> None:
    rng = np.random.default_rng(seed)
    config = GenotypeSettings()
    genotype = random_genotype(rng, config)
    for _ in range(steps):
        genotype = mutate(crossover(genotype, random_genotype(rng, config), rng), rng, config)
    robot = develop(genotype, BodySettings(layout=layout), 3)
    body_id = load(robot, client)
    # PyBullet numbers links depth first, not in file order, so joints are matched by name:
    # jointK must turn the servo of the K-th hinge of the body.
    servo_of = {
        name: pb.getJointInfo(body_id, index, physicsClientId=client)[12].decode()
        for index, name in revolute(body_id, client)
    }
    assert servo_of == {f"joint{k}": f"servo{h.index}" for k, h in enumerate(robot.body.hinges)}
    total = sum(
        pb.getDynamicsInfo(body_id, i, physicsClientId=client)[0] for i in link_ids(body_id, client)
    )
    assert total == pytest.approx(sum(MASS[m.kind] for m in robot.body.modules), abs=1e-9)
    bottoms = [
        pb.getAABB(body_id, i, physicsClientId=client)[0][2] for i in link_ids(body_id, client)
    ]
    if layout == "flat":
        # Every box rests on the plane of the core's bottom.
        assert max(bottoms) - min(bottoms) < 1e-6
    else:
        # Nothing hangs below the core: the robot rests on it until something bends.
        assert min(bottoms) == pytest.approx(bottoms[0], abs=1e-9)


@pytest.mark.parametrize(
    ("layout", "expected"),
    [
        # revolt 0.1: AJ1 turns about z; AJ2, attached along +x, about the horizontal y axis.
        (FLAT, [(0, 0, 1), (0, 1, 0), (0, 0, 1)]),
        # The original: AJ1 lies flat and lifts (axis across the limb), AJ2 swings about z.
        (ROBOGEN, [(0, 1, 0), (0, 0, 1), (0, 1, 0)]),
    ],
)
def test_hinge_limits_and_axes(
    client: int, layout: BodySettings, expected: list[tuple[int, int, int]]
) -> None:
    robot = develop(from_text({"C": SNAKE}), layout, 1)
    body_id = load(robot, client)
    axes = []
    for index, _ in revolute(body_id, client):
        info = pb.getJointInfo(body_id, index, physicsClientId=client)
        assert (info[8], info[9]) == (-HINGE_LIMIT, HINGE_LIMIT)
        assert info[10] == pytest.approx(HINGE_EFFORT)
        assert info[11] == pytest.approx(HINGE_VELOCITY)
        axes.append(tuple(abs(round(v, 9)) for v in info[13]))
    assert axes == expected


def test_robogen_children_sit_at_their_parent_height_on_its_slot_face(client: int) -> None:
    robot = develop(from_text({"C": "C addf B addf B moveb moveb addl AJ1(2,2,2)"}), ROBOGEN, 1)
    root = ET.fromstring(to_urdf(robot))
    origins = {
        j.find("child").get("link"): j.find("origin").get("xyz")  # type: ignore[union-attr]
        for j in root.findall("joint")
    }
    # In the URDF: the brick's centre 44.5 + 19 mm in front of the core's, the next one
    # 38 mm further (RoboGen's brick slots lie 1.5 mm inside the box), the hinge frame 11 mm
    # beyond the core's left face; all at the core's height.
    assert origins["brick1"] == "0.0635 0 0"
    assert origins["brick2"] == "0.038 0 0"
    assert origins["frame3"] == "0 0.0555 0"
    body_id = load(robot, client)
    # In PyBullet, after loading: every link's box centred at the core's height.
    centres = [
        (low[2] + high[2]) / 2
        for low, high in (
            pb.getAABB(body_id, i, physicsClientId=client) for i in link_ids(body_id, client)
        )
    ]
    names = [
        "core",
        *(
            pb.getJointInfo(body_id, i, physicsClientId=client)[12].decode()
            for i in range(pb.getNumJoints(body_id, physicsClientId=client))
        ),
    ]
    by_name = dict(zip(names, centres, strict=True))
    for name in ("core", "brick1", "brick2", "frame3", "servo3"):
        assert by_name[name] == pytest.approx(by_name["core"], abs=1e-9), name


def test_robogen_snake_follows_the_slot_offsets(client: int) -> None:
    robot = develop(from_text({"C": SNAKE}), ROBOGEN, 1)
    body_id = load(robot, client)
    low, high = pb.getAABB(body_id, _link_named(body_id, client, "brick3"), physicsClientId=client)
    # From the core's face: two hinges of 38.775 mm, then the brick's centre 19 mm on.
    assert (low[0] + high[0]) / 2 == pytest.approx(0.0445 + 2 * 0.038775 + 0.019, abs=1e-12)
    assert high[0] - low[0] == pytest.approx(0.041, abs=1e-12)
    # The last hinge's axis is 15.65 mm beyond the brick's front slot (19 mm from its centre).
    axes = [
        pb.getJointInfo(body_id, j, physicsClientId=client) for j, _ in revolute(body_id, client)
    ]
    pivot = pb.getLinkState(body_id, axes[-1][0], physicsClientId=client)[4]
    assert pivot[0] == pytest.approx(0.0445 + 2 * 0.038775 + 0.038 + 0.01565, abs=1e-6)


def _link_named(body_id: int, client: int, name: str) -> int:
    for index in range(pb.getNumJoints(body_id, physicsClientId=client)):
        if pb.getJointInfo(body_id, index, physicsClientId=client)[12].decode() == name:
            return index
    raise AssertionError(f"no link {name}")


def test_snake_links_follow_the_module_sizes(client: int) -> None:
    robot = develop(from_text({"C": SNAKE}), FLAT, 1)
    body_id = load(robot, client)
    far_x = max(
        pb.getAABB(body_id, i, physicsClientId=client)[1][0] for i in link_ids(body_id, client)
    )
    # Core half-width, three hinges (frame 22 mm + servo 24.5 mm) and one 41 mm brick.
    assert far_x == pytest.approx(0.0445 + 3 * 0.0465 + 0.041, abs=1e-3)
    core_min, core_max = pb.getAABB(body_id, -1, physicsClientId=client)
    assert core_max[0] - core_min[0] == pytest.approx(0.089, abs=1e-3)


def child_position(robot: Robot, client: int, angle: float) -> tuple[float, float, float]:
    """Where the last link ends up when the first joint is turned by ``angle``."""
    body_id = load(robot, client)
    first = revolute(body_id, client)[0][0]
    pb.resetJointState(body_id, first, angle, physicsClientId=client)
    last = pb.getNumJoints(body_id, physicsClientId=client) - 1
    x, y, z = pb.getLinkState(body_id, last, physicsClientId=client)[4]
    return (x, y, z)


@pytest.mark.parametrize(("layout", "swinging"), [(FLAT, "AJ1"), (ROBOGEN, "AJ2")])
def test_one_hinge_swings_and_the_other_lifts(
    client: int, layout: BodySettings, swinging: str
) -> None:
    lifting = "AJ2" if swinging == "AJ1" else "AJ1"
    swing = develop(from_text({"C": f"C addf {swinging}(2,2,2) addf B"}), layout, 1)
    lift = develop(from_text({"C": f"C addf {lifting}(2,2,2) addf B"}), layout, 1)
    rest, turned = child_position(swing, client, 0.0), child_position(swing, client, 0.5)
    assert turned[2] == pytest.approx(rest[2], abs=1e-9)
    assert abs(turned[1] - rest[1]) > 0.01
    rest, turned = child_position(lift, client, 0.0), child_position(lift, client, -0.5)
    assert abs(turned[2] - rest[2]) > 0.01
    assert turned[1] == pytest.approx(rest[1], abs=1e-9)


def test_brick_inertia_is_a_solid_box(client: int) -> None:
    robot = develop(from_text({"C": "C addf B"}), BodySettings(), 1)
    body_id = load(robot, client)
    mass, _, inertia = pb.getDynamicsInfo(body_id, 0, physicsClientId=client)[:3]
    x, y, z = 0.041, 0.041, 0.0355
    expected = (
        mass * (y * y + z * z) / 12,
        mass * (x * x + z * z) / 12,
        mass * (x * x + y * y) / 12,
    )
    assert mass == pytest.approx(0.0102)
    assert inertia == pytest.approx(expected, rel=1e-6)


def test_urdf_is_a_pure_function_and_well_formed() -> None:
    genotype = random_genotype(np.random.default_rng(9), GenotypeSettings())
    text = to_urdf(develop(genotype, BodySettings(), 3), name="r9")
    assert text == to_urdf(develop(genotype, BodySettings(), 3), name="r9")
    root = ET.fromstring(text)
    assert root.get("name") == "r9"
    links = root.findall("link")
    assert links[0].get("name") == "core"
    colours = {link.get("name"): link.find("visual/material/color") for link in links}
    # Every link with a shape is coloured; a hinge's turning link has none (its servo's
    # boxes hang from it in a link of their own, centred on the servo).
    shaped = {link.get("name") for link in links if link.find("collision") is not None}
    assert all(colours[name] is not None for name in shaped)
    assert all(name in shaped or str(name).startswith("servo") for name in colours)
    core_colour = colours["core"]
    assert core_colour is not None
    red, green, blue, _ = (float(v) for v in (core_colour.get("rgba") or "").split())
    assert red > 0.8 and green > 0.6 and blue < 0.2  # yellow


def test_robot_name_is_escaped(client: int) -> None:
    robot = develop(from_text({"C": "C addf AJ1(2,2,2)"}), BodySettings(), 1)
    name = 'run "a&b" <1>'
    text = to_urdf(robot, name=name)
    assert ET.fromstring(text).get("name") == name
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "named.urdf"
        path.write_text(text)
        body_id = pb.loadURDF(str(path), physicsClientId=client)
    assert len(revolute(body_id, client)) == 1


def test_bodies_without_joints_load(client: int) -> None:
    for rule in ("C", "C addf B addl B"):
        robot = develop(from_text({"C": rule}), BodySettings(), 1)
        body_id = load(robot, client)
        assert revolute(body_id, client) == []
        assert math.isclose(
            sum(
                pb.getDynamicsInfo(body_id, i, physicsClientId=client)[0]
                for i in link_ids(body_id, client)
            ),
            sum(MASS[m.kind] for m in robot.body.modules),
        )
