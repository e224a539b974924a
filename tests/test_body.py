"""Development of genotypes into bodies and brains, and the body descriptors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from revolt.body import BRICK, CORE, HINGE, Body, BodyLimits, descriptors, develop
from revolt.body.descriptors import DESCRIPTOR_NAMES
from revolt.brain import Oscillator
from revolt.errors import ConfigError
from revolt.genotype import GenotypeSettings, crossover, from_text, mutate, random_genotype

SEEDS = st.integers(min_value=0, max_value=2**32 - 1)


def cells(body: Body) -> list[tuple[str, tuple[int, int]]]:
    return [(m.kind, m.cell) for m in body.modules]


def test_snake_of_hinges_and_a_brick() -> None:
    genotype = from_text({"C": "C addf AJ1(2,3,4) addf AJ2(5,6,7) addf B addf AJ1(8,9,1.5)"})
    robot = develop(genotype, BodyLimits(), 1)
    assert cells(robot.body) == [
        (CORE, (0, 0)),
        (HINGE, (1, 0)),
        (HINGE, (2, 0)),
        (BRICK, (3, 0)),
        (HINGE, (4, 0)),
    ]
    assert [m.parent for m in robot.body.modules] == [None, 0, 1, 2, 3]
    assert [h.vertical for h in robot.body.hinges] == [False, True, False]
    assert robot.brain.oscillators == (
        Oscillator(2.0, 3.0, 4.0),
        Oscillator(5.0, 6.0, 7.0),
        Oscillator(8.0, 9.0, 1.5),
    )
    d = descriptors(robot.body)
    assert (d["size"], d["joints"], d["bricks"]) == (5.0, 3.0, 1.0)
    assert (d["width"], d["height"], d["coverage"], d["proportion"]) == (5.0, 1.0, 1.0, 0.2)
    assert (d["extremities"], d["extensiveness"], d["length_of_limbs"]) == (1.0, 3.0, 1.0)
    assert d["limbs"] == 1 / 4  # the most extremities of 5 modules is 4
    assert d["branching"] == 0.0
    assert d["symmetry"] == 1.0  # everything on the x line through the core


def test_t_shape() -> None:
    # Two arms of two bricks to the left and right of the core, a stem of two to the front.
    rule = "C addl B addf B moveb moveb addr B addf B moveb moveb addf B addf B"
    body = develop(from_text({"C": rule}), BodyLimits(), 1).body
    assert sorted(cell for kind, cell in cells(body) if kind == BRICK) == [
        (0, -2), (0, -1), (0, 1), (0, 2), (1, 0), (2, 0),
    ]  # fmt: skip
    assert [m.facing for m in body.modules] == [0, 1, 1, 3, 3, 0, 0]
    d = descriptors(body)
    assert (d["size"], d["width"], d["height"]) == (7.0, 3.0, 5.0)
    assert d["coverage"] == 7 / 15
    assert d["proportion"] == 3 / 5
    assert d["extremities"] == 3.0
    assert d["extensiveness"] == 3.0
    assert d["symmetry"] == 1.0  # the arms mirror each other across the stem's line
    assert d["branching_modules"] == 0.0  # the core uses 3 of its 4 slots


def test_branching_brick_and_asymmetry() -> None:
    rule = "C addf B addf B moveb addl B moveb addr B"
    body = develop(from_text({"C": rule}), BodyLimits(), 1).body
    assert cells(body)[1:] == [(BRICK, (1, 0)), (BRICK, (2, 0)), (BRICK, (1, 1)), (BRICK, (1, -1))]
    d = descriptors(body)
    assert d["branching_modules"] == 1.0
    assert d["branching"] == 1.0  # floor((5 - 2) / 3) = 1 possible
    lopsided = develop(from_text({"C": "C addf B addl B"}), BodyLimits(), 1).body
    assert descriptors(lopsided)["symmetry"] == 0.0


def test_joint_limit_skips_further_joints_but_not_bricks() -> None:
    rule = "C addf AJ1(2,2,2) addf AJ1(3,3,3) addf AJ2(4,4,4) brainperperturb(1.5) addf B"
    robot = develop(from_text({"C": rule}), BodyLimits(max_joints=2), 1)
    assert cells(robot.body) == [(CORE, (0, 0)), (HINGE, (1, 0)), (HINGE, (2, 0)), (BRICK, (3, 0))]
    # The skipped joint has no oscillator, so the perturbation hits the last placed one.
    assert robot.brain.oscillators == (Oscillator(2, 2, 2), Oscillator(4.5, 3, 3))


def test_brick_limit() -> None:
    body = develop(from_text({"C": "C addf B addf B addf B"}), BodyLimits(max_bricks=2), 1).body
    assert body.bricks == 2


def test_module_on_a_taken_cell_is_skipped() -> None:
    # Turning left three times comes back to the core's cell: that brick is skipped and the
    # cursor stays, so the next brick goes in front of the third one.
    rule = "C addf B addl B addl B addl B addf B"
    body = develop(from_text({"C": rule}), BodyLimits(), 1).body
    assert cells(body)[1:] == [
        (BRICK, (1, 0)),
        (BRICK, (1, 1)),
        (BRICK, (0, 1)),
        (BRICK, (-1, 1)),
    ]


def test_taken_slot_and_unmounted_module_are_skipped() -> None:
    body = develop(from_text({"C": "C addf B moveb addf B B addl B"}), BodyLimits(), 1).body
    assert cells(body)[1:] == [(BRICK, (1, 0)), (BRICK, (0, 1))]


def test_left_and_right_on_a_hinge_mean_front() -> None:
    # addl and movel/mover on the hinge all use its front; the brick in front of it faces
    # +y, so that brick's right slot is at +x.
    body = develop(
        from_text({"C": "C addl AJ1(2,2,2) addl B moveb moveb movel mover addr B"}), BodyLimits(), 1
    ).body
    assert cells(body)[1:] == [(HINGE, (0, 1)), (BRICK, (0, 2)), (BRICK, (1, 2))]


def test_brain_commands_clamp_and_ignore_missing_joints() -> None:
    rule = "C brainampperturb(3) addf AJ1(5,5,5) brainperperturb(100) brainoffperturb(-100)"
    robot = develop(from_text({"C": rule}), BodyLimits(), 1)
    assert robot.brain.oscillators == (Oscillator(10.0, 1.0, 5.0),)


def test_rewriting_grows_the_body_through_rules() -> None:
    # C -> C addf AJ1 and AJ1 -> AJ1 addf AJ1: every joint symbol doubles each iteration
    # and the C rule adds one more, so 1, 3, 7 joints in a straight line.
    genotype = from_text({"C": "C addf AJ1(2,2,2)", "AJ1": "AJ1(3,3,3) addf AJ1(4,4,4)"})
    robots = [develop(genotype, BodyLimits(), n) for n in (1, 2, 3)]
    assert [r.body.joints for r in robots] == [1, 3, 7]
    assert [r.brain.joints for r in robots] == [1, 3, 7]
    assert [m.cell for m in robots[2].body.modules] == [(x, 0) for x in range(8)]
    assert robots[2].brain.oscillators[0] == Oscillator(2, 2, 2)


def limits_strategy() -> st.SearchStrategy[BodyLimits]:
    return st.builds(BodyLimits, max_joints=st.integers(0, 10), max_bricks=st.integers(0, 20))


@settings(max_examples=40, deadline=None)
@given(seed=SEEDS, steps=st.integers(0, 40), limits=limits_strategy())
def test_developed_bodies_are_valid(seed: int, steps: int, limits: BodyLimits) -> None:
    rng = np.random.default_rng(seed)
    config = GenotypeSettings()
    genotype = random_genotype(rng, config)
    for _ in range(steps):
        genotype = mutate(crossover(genotype, random_genotype(rng, config), rng), rng, config)
    robot = develop(genotype, limits, 3)
    body = robot.body
    assert [m.kind for m in body.modules].count(CORE) == 1
    assert body.modules[0].kind == CORE and body.modules[0].cell == (0, 0)
    assert body.joints <= limits.max_joints and body.bricks <= limits.max_bricks
    assert len({m.cell for m in body.modules}) == len(body.modules)
    assert [m.index for m in body.modules] == list(range(len(body.modules)))
    for module in body.modules[1:]:
        assert module.parent is not None and module.parent < module.index
        parent = body.modules[module.parent]
        step = (module.cell[0] - parent.cell[0], module.cell[1] - parent.cell[1])
        assert step == module.direction  # neighbours on the grid, facing away from the parent
    assert robot.brain.joints == body.joints
    assert all(1 <= v <= 10 for o in robot.brain.oscillators for v in vars(o).values())
    assert develop(genotype, limits, 3) == robot


@settings(max_examples=40, deadline=None)
@given(seed=SEEDS, steps=st.integers(0, 30))
def test_descriptors_are_consistent(seed: int, steps: int) -> None:
    rng = np.random.default_rng(seed)
    config = GenotypeSettings()
    genotype = random_genotype(rng, config)
    for _ in range(steps):
        genotype = mutate(genotype, rng, config)
    d = descriptors(develop(genotype, BodyLimits(), 3).body)
    assert tuple(d) == DESCRIPTOR_NAMES
    assert d["size"] == d["bricks"] + d["joints"] + 1
    assert d["joints"] == d["horizontal_joints"] + d["vertical_joints"]
    for key in ("branching", "limbs", "length_of_limbs", "coverage", "proportion", "symmetry"):
        assert 0.0 <= d[key] <= 1.0, key
    assert d["width"] * d["height"] >= d["size"]


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"max_joints": -1}, "max_joints"), ({"max_bricks": 2.5}, "max_bricks")],
)
def test_limits_out_of_range_name_the_field(kwargs: dict[str, float], field: str) -> None:
    with pytest.raises(ConfigError) as error:
        BodyLimits(**kwargs)  # type: ignore[arg-type]
    assert error.value.key == field
