"""The engine contract: what every engine must do the same, run on each of them.

Each test takes the engine by name and simulates real robots through ``simulate`` (the
registry's way in). What only one engine does, or how it does it, is tested in
``test_sim.py`` (PyBullet) and ``test_mujoco.py`` (MuJoCo).
"""

from __future__ import annotations

import dataclasses
import importlib.util
import itertools
import math
from collections.abc import Callable

import numpy as np
import pytest
from helpers import Log

from revolt.body import BodySettings, Robot, develop, to_urdf
from revolt.brain import Brain, Oscillator
from revolt.errors import RevoltError
from revolt.genotype import GenotypeSettings, from_text, random_genotype
from revolt.sim import ENGINES, Job, Measures, Recorder, SimSettings, engine_version, simulate
from revolt.sim.engine import get_engine

LIMITS = BodySettings()
# A random genotype (seed 13) that develops into a 9-joint robot (the most the original's
# counting allows under the paper's limit of 10) which moves a lot.
MOVER_SEED = 13
CURLED = "C addf AJ2(2,2,2) addf B addl B addl AJ2(2,2,2) addf B"

ENGINE = pytest.mark.parametrize(
    "engine",
    [
        pytest.param(
            name,
            marks=pytest.mark.skipif(
                importlib.util.find_spec(name) is None, reason=f"{name} is not installed"
            ),
        )
        for name in ENGINES
    ],
)


def short(engine: str, **changes: object) -> SimSettings:
    return dataclasses.replace(SimSettings(duration=2.0, engine=engine), **changes)  # type: ignore[arg-type]


def mover() -> Robot:
    genotype = random_genotype(np.random.default_rng(MOVER_SEED), GenotypeSettings())
    robot = develop(genotype, LIMITS, 3)
    assert robot.body.joints == 9
    return robot


def run(robot: Robot, settings: SimSettings, recorder: Recorder | None = None) -> Measures:
    return simulate(Job.of(robot, settings), recorder)


class Driven:
    """A brain-shaped stand-in whose targets are any function of time."""

    def __init__(self, targets: Callable[[float], np.ndarray]) -> None:
        self.targets = targets


def driven(urdf: str, targets: Callable[[float], np.ndarray], settings: SimSettings) -> Job:
    return Job(urdf, Driven(targets), settings)  # type: ignore[arg-type]


@ENGINE
def test_the_engine_is_registered_and_versioned(engine: str) -> None:
    found = get_engine(engine)
    assert found.name == engine
    found.warm_up()
    assert engine_version(engine) != "not installed"
    job = Job.of(mover(), short(engine))
    assert simulate(job) == found.run([job])[0] == found.run([job, job])[1]


@ENGINE
def test_a_moving_robot_gives_plausible_measures(engine: str) -> None:
    settings = short(engine)
    m = run(mover(), settings)
    assert m.valid and not m.depleted
    assert m.lifetime == settings.duration
    assert m.speed > 0.2  # cm/s: it really moves
    assert 0.0 < m.energy < settings.capacity
    assert m.energy + m.remaining_charge == settings.capacity
    assert 0.0 < m.balance < 1.0


@ENGINE
def test_control_steps_come_at_the_control_rate_with_a_falling_charge(engine: str) -> None:
    settings = short(engine)
    log = Log()
    m = run(mover(), settings, log)
    # 2 s at 8 Hz: control steps at 0, 0.125, ..., 1.875 s; a step report after each step.
    assert [c[0] for c in log.controls] == pytest.approx([k * 0.125 for k in range(16)])
    assert len(log.steps) == settings.steps
    charges = [c[4] for c in log.controls]
    assert charges[0] == settings.capacity
    assert all(a >= b for a, b in itertools.pairwise(charges))
    assert charges[-1] > m.remaining_charge
    assert all(len(c[2]) == 9 for c in log.controls)  # one angle per joint
    assert sum(step[3] for step in log.steps) == pytest.approx(m.energy, rel=1e-9)


@ENGINE
def test_a_recorder_does_not_change_the_result(engine: str) -> None:
    settings = short(engine)
    assert run(mover(), settings, Log()) == run(mover(), settings)


@ENGINE
def test_velocity_servos_move_at_most_their_speed(engine: str) -> None:
    # The original's servo: 0.9 x the angle error, at most 1 rad/s, whatever the URDF says.
    robot = develop(from_text({"C": "C addf AJ2(2, 1, 10) addf B"}), LIMITS, 1)
    urdf = to_urdf(robot).replace('velocity="5.236"', 'velocity="50"')

    def peak(settings: SimSettings) -> float:
        log = Log()
        simulate(Job(urdf, robot.brain, settings), log)
        return max(abs(v) for _, _, velocities, _ in log.steps for v in velocities)

    assert peak(short(engine, duration=4.0)) == pytest.approx(1.0, rel=2e-3)
    fast = short(engine, duration=4.0, servo_speed=2.5, servo_gain=10.0)
    assert peak(fast) == pytest.approx(2.5, rel=2e-3)
    slow = short(engine, duration=4.0, servo_gain=0.2)  # never at the cap
    assert peak(slow) < 0.2 * (math.pi / 2) * 1.01


@ENGINE
def test_absolute_power_uses_more_than_positive(engine: str) -> None:
    positive = run(mover(), short(engine))
    absolute = run(mover(), short(engine, power="absolute"))
    assert absolute.energy > positive.energy > 0.0


@ENGINE
def test_a_robot_holding_still_uses_about_nothing(engine: str) -> None:
    robot = mover()
    still = Brain(tuple(Oscillator(1.0, 1.0, 0.0) for _ in robot.brain.oscillators))
    holding = run(dataclasses.replace(robot, brain=still), short(engine))
    assert holding.valid
    assert holding.energy < 1e-3 < run(robot, short(engine)).energy
    assert holding.speed < 0.05
    assert holding.balance > 0.98


@ENGINE
def test_a_robot_without_joints_rests_flat_and_uses_nothing(engine: str) -> None:
    settings = short(engine)
    for text in ({"C": "C"}, {"C": "C addf B addl B"}):
        robot = develop(from_text(text), LIMITS, 1)
        assert robot.body.joints == 0
        log = Log()
        m = run(robot, settings, log)
        assert m.valid and not m.depleted
        assert m.energy == 0.0 and m.remaining_charge == settings.capacity
        assert m.lifetime == settings.duration
        assert m.balance == pytest.approx(1.0, abs=1e-3)
        assert m.speed < 0.01
        assert m.final_pose[2] == pytest.approx(0.045 / 2, abs=1e-3)
        assert log.steps == [] and len(log.controls) == 16
    # Dropped from drop_height above its rest height, it settles on the ground.
    log = Log()
    run(develop(from_text({"C": "C"}), LIMITS, 1), settings, log)
    assert log.controls[0][1][2] == pytest.approx(0.045 / 2 + settings.drop_height)


@ENGINE
def test_a_tiny_battery_stops_the_run_on_the_step_it_runs_dry(engine: str) -> None:
    settings = short(engine, duration=5.0, capacity=0.05)
    log = Log()
    m = run(mover(), settings, log)
    assert m.valid and m.depleted
    assert 0.0 < m.lifetime < settings.duration
    assert len(log.steps) == round(m.lifetime / settings.timestep)
    assert m.remaining_charge == 0.0 and m.energy == settings.capacity
    energies = [step[3] for step in log.steps]
    assert sum(energies) >= settings.capacity > sum(energies[:-1])
    start, end = log.controls[0][1], m.final_pose
    distance = math.hypot(end[0] - start[0], end[1] - start[1])
    assert m.speed == pytest.approx(100.0 * distance / m.lifetime)
    assert m.speed > 0.0


@ENGINE
def test_speed_over_the_duration_counts_standing_still_after_depletion(engine: str) -> None:
    settings = short(engine, duration=5.0, capacity=0.05)
    over_life = run(mover(), settings)
    over_run = run(mover(), dataclasses.replace(settings, speed_time="duration"))
    assert over_life.depleted and over_run.depleted
    assert over_run.final_pose == over_life.final_pose
    assert over_run.lifetime == over_life.lifetime < 5.0
    assert over_run.speed == pytest.approx(over_life.speed * over_life.lifetime / 5.0)


@ENGINE
def test_exploit_bounds_mark_the_run_invalid_with_worst_objectives(engine: str) -> None:
    flying = run(mover(), short(engine, max_core_height=0.01))
    assert not flying.valid and "above the ground" in str(flying.failure)
    assert flying.lifetime == 0.0  # the start pose is already above the bound
    too_fast = run(mover(), short(engine, max_core_speed=0.02))
    assert not too_fast.valid and "m/s" in str(too_fast.failure)
    assert (too_fast.speed, too_fast.remaining_charge, too_fast.balance) == (0.0, 0.0, 0.0)
    assert too_fast.energy == SimSettings().capacity
    assert 0.0 < too_fast.lifetime < 2.0


@ENGINE
@pytest.mark.parametrize("servo", ["velocity", "position"])
def test_non_finite_targets_make_the_run_invalid(engine: str, servo: str) -> None:
    robot = mover()

    def broken(t: float) -> np.ndarray:
        return np.full(9, math.nan) if t > 0.5 else np.zeros(9)

    m = simulate(driven(to_urdf(robot), broken, short(engine, servo=servo)))
    assert not m.valid and m.failure == "exploit: non-finite physics state"
    assert m.lifetime == pytest.approx(0.75)  # the check after the first NaN command
    assert all(math.isfinite(x) for x in m.final_pose)
    assert m.speed == 0.0 and m.remaining_charge == 0.0


@ENGINE
def test_bad_joint_names_and_brain_sizes_are_reported(engine: str) -> None:
    robot = mover()
    urdf = to_urdf(robot)
    settings = short(engine)
    with pytest.raises(RevoltError, match="not named jointN"):
        simulate(Job(urdf.replace('name="joint3"', 'name="knee"'), robot.brain, settings))
    three = Brain(tuple(Oscillator(1.0, 0.0, 1.0) for _ in range(3)))
    with pytest.raises(RevoltError, match="brain gave 3 targets for 9 joints"):
        simulate(Job(urdf, three, settings))
    with pytest.raises(RevoltError, match="brain gave 3 targets for 9 joints"):
        simulate(driven(urdf, lambda t: np.zeros(3), settings))


@ENGINE
def test_a_body_that_overlaps_at_birth_is_refused(engine: str) -> None:
    curled = develop(from_text({"C": CURLED}), LIMITS, 1)
    refused = run(curled, short(engine))
    assert not refused.valid and refused.failure == "body: core and brick5 overlap at birth"
    assert refused.lifetime == 0.0
    assert run(curled, short(engine, self_collision=False)).valid


@ENGINE
def test_identical_inputs_give_identical_measures_whatever_ran_before(engine: str) -> None:
    settings = short(engine)
    other = develop(random_genotype(np.random.default_rng(7), GenotypeSettings()), LIMITS, 3)
    first_a, first_b = run(mover(), settings), run(other, settings)
    assert run(mover(), settings) == first_a
    assert run(other, settings) == first_b
    assert first_a.to_dict() != first_b.to_dict()
    assert Measures.from_dict(first_a.to_dict()) == first_a
