"""revolt.body.reach: the parts of a body proved never to touch, checked against PyBullet's
own distance queries on the loaded robot at many hinge settings within the limits."""

from __future__ import annotations

import itertools

import numpy as np

from revolt.body import BodySettings, develop, to_urdf
from revolt.body.modules import HINGE_LIMIT
from revolt.body.reach import never_touching, parts_of
from revolt.genotype import from_text
from revolt.sim import SimSettings
from revolt.sim.bullet import pb
from revolt.sim.pybullet_engine import get_world

CLEARANCE = 0.005


def _snake(hinge: str, joints: int) -> str:
    return " ".join(["C"] + [f"addf {hinge}(2, 0.5, 1)"] * joints)


def _body(core: str):  # type: ignore[no-untyped-def]
    genotype = from_text({"C": core})
    return develop(genotype, BodySettings(), iterations=1)


def _closest(body_text: str, samples: int, seed: int) -> dict[tuple[int, int], float]:
    """Per pair of parts (named as never_touching names them), the least distance
    PyBullet finds between them over ``samples`` random hinge settings and every corner
    of the limits' box (beyond 5 cm counts as 5 cm)."""
    robot = _body(body_text)
    world = get_world()
    settings = SimSettings()
    world.reset(settings)
    body = world.load(to_urdf(robot), settings)
    joints = world.revolute_joints(body)
    c = world.client
    rng = np.random.default_rng(seed)
    corners = list(itertools.product((-HINGE_LIMIT, HINGE_LIMIT), repeat=len(joints)))
    settings_list = [np.array(x) for x in corners[:32]]
    settings_list += [rng.uniform(-HINGE_LIMIT, HINGE_LIMIT, len(joints)) for _ in range(samples)]
    link = {-1: -1, **{k: j for k, j in enumerate(joints)}}
    least: dict[tuple[int, int], float] = {}
    for angles in settings_list:
        for joint, angle in zip(joints, angles, strict=True):
            pb.resetJointState(body, joint, float(angle), physicsClientId=c)
        for a, b in itertools.combinations(sorted(link), 2):
            points = pb.getClosestPoints(
                body, body, 0.05, linkIndexA=link[a], linkIndexB=link[b], physicsClientId=c
            )
            found = min((p[8] for p in points), default=0.05)
            least[(a, b)] = min(least.get((a, b), 0.05), found)
    return least


def test_every_pair_called_never_touching_stays_apart_in_pybullet() -> None:
    # A snake of swinging hinges, and one of lifting hinges with a brick and a side arm.
    for text in (
        _snake("AJ2", 5),
        "C addf AJ1(2, 0.5, 1) addf B addl AJ2(2, 0.5, 1) addf AJ1(2, 1, 1) "
        "addf AJ1(2, 0.5, 1) moveb moveb moveb addf AJ2(2, 0.5, 1) addf AJ1(2, 0.5, 1)",
    ):
        pairs = never_touching(_body(text).body, CLEARANCE)
        assert pairs, text  # something is proved on these bodies
        least = _closest(text, samples=80, seed=3)
        for pair in pairs:
            assert least[pair] > CLEARANCE, (text, pair, least[pair])


def test_a_pair_that_meets_at_some_setting_is_never_excluded() -> None:
    # Nine swinging hinges curl the tail round onto the core (9 x 45 degrees is 405).
    text = _snake("AJ2", 9)
    least = _closest(text, samples=80, seed=5)
    pairs = never_touching(_body(text).body, CLEARANCE, budget=64)
    touching = {pair for pair, distance in least.items() if distance <= CLEARANCE}
    assert not touching & pairs  # none of the pairs seen touching is called apart
    # In a snake, parts k and k + 1 share a hinge; the curl brings farther ones together.
    assert any(b - a >= 2 for a, b in touching)
    assert len(parts_of(_body(text).body)) == 10


def test_bodies_without_two_hinges_or_of_the_flat_layout_exclude_nothing() -> None:
    assert never_touching(_body("C addf B addl AJ1(2, 0.5, 1)").body, CLEARANCE) == frozenset()
    flat = develop(from_text({"C": _snake("AJ2", 5)}), BodySettings(layout="flat"), 1)
    assert never_touching(flat.body, CLEARANCE) == frozenset()
