"""Development of genotypes into bodies and brains, and the body descriptors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from revolt.body import BRICK, CORE, HINGE, SENSOR, Body, BodySettings, descriptors, develop
from revolt.body.descriptors import DESCRIPTOR_NAMES
from revolt.brain import Oscillator
from revolt.errors import ConfigError
from revolt.genotype import GenotypeSettings, crossover, from_text, mutate, random_genotype

SEEDS = st.integers(min_value=0, max_value=2**32 - 1)


def cells(body: Body) -> list[tuple[str, tuple[int, int]]]:
    return [(m.kind, m.cell) for m in body.modules]


def test_snake_of_hinges_and_a_brick() -> None:
    genotype = from_text({"C": "C addf AJ1(2,3,4) addf AJ2(5,6,7) addf B addf AJ1(8,9,1.5)"})
    robot = develop(genotype, BodySettings(), 1)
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
    body = develop(from_text({"C": rule}), BodySettings(), 1).body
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
    body = develop(from_text({"C": rule}), BodySettings(), 1).body
    assert cells(body)[1:] == [(BRICK, (1, 0)), (BRICK, (2, 0)), (BRICK, (1, 1)), (BRICK, (1, -1))]
    d = descriptors(body)
    assert d["branching_modules"] == 1.0
    assert d["branching"] == 1.0  # floor((5 - 2) / 3) = 1 possible
    lopsided = develop(from_text({"C": "C addf B addl B"}), BodySettings(), 1).body
    assert descriptors(lopsided)["symmetry"] == 0.0


#: revolt 0.1's interpretation: separate limits, a mount used up by any module symbol.
SEPARATE = BodySettings(limit_rule="separate", mount="used", back_slot=False)


def test_separate_joint_limit_skips_further_joints_but_not_bricks() -> None:
    rule = "C addf AJ1(2,2,2) addf AJ1(3,3,3) addf AJ2(4,4,4) brainperperturb(1.5) addf B"
    limits = dataclasses.replace(SEPARATE, max_joints=2)
    robot = develop(from_text({"C": rule}), limits, 1)
    assert cells(robot.body) == [(CORE, (0, 0)), (HINGE, (1, 0)), (HINGE, (2, 0)), (BRICK, (3, 0))]
    # The skipped joint has no oscillator, so the perturbation hits the last placed one.
    assert robot.brain.oscillators == (Oscillator(2, 2, 2), Oscillator(4.5, 3, 3))


def test_separate_brick_limit() -> None:
    limits = dataclasses.replace(SEPARATE, max_bricks=2)
    body = develop(from_text({"C": "C addf B addf B addf B"}), limits, 1).body
    assert body.bricks == 2


def test_the_original_counts_joints_from_one_and_then_places_nothing() -> None:
    # Ten joint symbols in a row under the paper's limit of 10: the original's joint
    # counter starts at 1 and must stay below the limit, so 9 are placed; once it is full
    # no module of any kind is (the brick and the sensor at the end are skipped).
    snake = " ".join(f"addf AJ{1 + k % 2}(2,2,2)" for k in range(10))
    genotype = from_text({"C": f"C addl B moveb {snake} addf B addf ST"}, sensors=True)
    body = develop(genotype, BodySettings(), 1).body
    assert body.joints == 9 == BodySettings().joint_cap
    assert body.bricks == 1 and body.sensors == 0
    # Bricks and joints share the original's structural cap of max_bricks.
    few = develop(
        from_text({"C": "C addf B addf AJ1(2,2,2) addf B addf B"}), BodySettings(max_bricks=3), 1
    )
    assert (few.body.bricks, few.body.joints) == (2, 1)


def test_a_failed_mount_keeps_its_command_until_a_module_is_placed() -> None:
    # The core's front is taken, so the second brick fails; the original keeps "front",
    # and after the cursor moves onto the first brick the third symbol uses it there.
    rule = "C addf B moveb addf B movef B"
    kept = develop(from_text({"C": rule}), BodySettings(), 1).body
    assert cells(kept)[1:] == [(BRICK, (1, 0)), (BRICK, (2, 0))]
    # revolt 0.1 used the command up on the failed brick: the third one has no mount.
    used = develop(from_text({"C": rule}), SEPARATE, 1).body
    assert cells(used)[1:] == [(BRICK, (1, 0))]
    # A module placed clears the command: the next module symbol needs a new one.
    once = develop(from_text({"C": "C addf B B"}), BodySettings(), 1).body
    assert cells(once)[1:] == [(BRICK, (1, 0))]


def test_the_core_back_is_taken_once_front_left_and_right_are() -> None:
    rule = "C addf B moveb addl B moveb addr B moveb addf AJ1(2,2,2) addf B"
    body = develop(from_text({"C": rule}), BodySettings(), 1).body
    assert [(m.kind, m.slot, m.cell) for m in body.modules[4:]] == [
        (HINGE, "back", (-1, 0)),
        (BRICK, "front", (-2, 0)),
    ]
    assert [m.facing for m in body.modules[4:]] == [2, 2]
    # Without the original's rule the core's back is out of reach.
    without = develop(from_text({"C": rule}), SEPARATE, 1).body
    assert all(m.slot != "back" for m in without.modules)


def test_random_genotypes_sometimes_reach_the_core_back() -> None:
    rng = np.random.default_rng(0)
    backs = 0
    for _ in range(300):
        body = develop(random_genotype(rng, GenotypeSettings()), BodySettings(), 3).body
        backs += any(m.slot == "back" and m.parent == 0 for m in body.modules)
    assert 10 <= backs < 300


def test_a_sensor_takes_a_slot_but_no_cell_and_the_cursor_stays() -> None:
    genotype = from_text(
        {"C": "C addf ST addl B movef addr B moveb addl AJ1(2,2,2) addf ST addf B"}, sensors=True
    )
    body = develop(genotype, BodySettings(), 1).body
    assert [(m.kind, m.parent, m.slot) for m in body.modules] == [
        (CORE, None, None),
        (SENSOR, 0, "front"),
        (BRICK, 0, "left"),  # the cursor stayed on the core; movef cannot enter a sensor
        (BRICK, 2, "right"),
        (HINGE, 2, "left"),
        (BRICK, 4, "front"),  # a sensor cannot go on a hinge: its mount was kept for the brick
    ]
    assert body.sensors == 1
    d = descriptors(body)
    assert (d["size"], d["bricks"], d["joints"], d["sensors"]) == (5.0, 3.0, 1.0, 1.0)


def test_module_on_a_taken_cell_is_skipped() -> None:
    # Turning left three times comes back to the core's cell: that brick is skipped and the
    # cursor stays, so the next brick goes in front of the third one.
    rule = "C addf B addl B addl B addl B addf B"
    body = develop(from_text({"C": rule}), BodySettings(), 1).body
    assert cells(body)[1:] == [
        (BRICK, (1, 0)),
        (BRICK, (1, 1)),
        (BRICK, (0, 1)),
        (BRICK, (-1, 1)),
    ]


def test_taken_slot_and_unmounted_module_are_skipped() -> None:
    body = develop(from_text({"C": "C addf B moveb addf B B addl B"}), BodySettings(), 1).body
    assert cells(body)[1:] == [(BRICK, (1, 0)), (BRICK, (0, 1))]


def test_left_and_right_on_a_hinge_mean_front() -> None:
    # addl and movel/mover on the hinge all use its front; the brick in front of it faces
    # +y, so that brick's right slot is at +x.
    body = develop(
        from_text({"C": "C addl AJ1(2,2,2) addl B moveb moveb movel mover addr B"}),
        BodySettings(),
        1,
    ).body
    assert cells(body)[1:] == [(HINGE, (0, 1)), (BRICK, (0, 2)), (BRICK, (1, 2))]


def test_brain_commands_clamp_and_ignore_missing_joints() -> None:
    rule = "C brainampperturb(3) addf AJ1(5,5,5) brainperperturb(100) brainoffperturb(-100)"
    robot = develop(from_text({"C": rule}), BodySettings(), 1)
    assert robot.brain.oscillators == (Oscillator(10.0, 1.0, 5.0),)


def test_rewriting_grows_the_body_through_rules() -> None:
    # C -> C addf AJ1 and AJ1 -> AJ1 addf AJ1: every joint symbol doubles each iteration
    # and the C rule adds one more, so 1, 3, 7 joints in a straight line.
    genotype = from_text({"C": "C addf AJ1(2,2,2)", "AJ1": "AJ1(3,3,3) addf AJ1(4,4,4)"})
    robots = [develop(genotype, BodySettings(), n) for n in (1, 2, 3)]
    assert [r.body.joints for r in robots] == [1, 3, 7]
    assert [r.brain.joints for r in robots] == [1, 3, 7]
    assert [m.cell for m in robots[2].body.modules] == [(x, 0) for x in range(8)]
    assert robots[2].brain.oscillators[0] == Oscillator(2, 2, 2)


def limits_strategy() -> st.SearchStrategy[BodySettings]:
    return st.builds(
        BodySettings,
        max_joints=st.integers(0, 10),
        max_bricks=st.integers(0, 20),
        limit_rule=st.sampled_from(["revolve", "separate"]),
        mount=st.sampled_from(["kept", "used"]),
        back_slot=st.booleans(),
    )


@settings(max_examples=40, deadline=None)
@given(seed=SEEDS, steps=st.integers(0, 40), limits=limits_strategy())
def test_developed_bodies_are_valid(seed: int, steps: int, limits: BodySettings) -> None:
    rng = np.random.default_rng(seed)
    config = GenotypeSettings()
    genotype = random_genotype(rng, config)
    for _ in range(steps):
        genotype = mutate(crossover(genotype, random_genotype(rng, config), rng), rng, config)
    robot = develop(genotype, limits, 3)
    body = robot.body
    assert [m.kind for m in body.modules].count(CORE) == 1
    assert body.modules[0].kind == CORE and body.modules[0].cell == (0, 0)
    # The limits as each rule counts them: never more than the cap.
    assert body.joints <= limits.joint_cap <= limits.max_joints
    if limits.limit_rule == "revolve":
        assert body.joints + body.bricks <= limits.max_bricks
    else:
        assert body.bricks <= limits.max_bricks
    # One module per cell; sensors take none.
    assert len({m.cell for m in body.structure}) == len(body.structure)
    assert [m.index for m in body.modules] == list(range(len(body.modules)))
    for module in body.modules[1:]:
        assert module.parent is not None and module.parent < module.index
        parent = body.modules[module.parent]
        step = (module.cell[0] - parent.cell[0], module.cell[1] - parent.cell[1])
        assert step == module.direction  # neighbours on the grid, facing away from the parent
        assert parent.kind != SENSOR
        assert module.kind != SENSOR or parent.kind in (CORE, BRICK)
        if module.slot == "back":
            assert limits.back_slot and parent.kind == CORE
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
    body = develop(genotype, BodySettings(), 3).body
    d = descriptors(body)
    assert tuple(d) == DESCRIPTOR_NAMES
    assert d["size"] == d["bricks"] + d["joints"] + 1
    assert d["sensors"] == body.sensors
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
        BodySettings(**kwargs)  # type: ignore[arg-type]
    assert error.value.key == field
