"""Simulated evaluations of real robots in PyBullet: battery, measures, exploits."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pytest
from helpers import Log

from revolt.body import BodySettings, Robot, develop, to_urdf
from revolt.executors import EvalTask, EvaluationPool, Outcome, evaluate_tasks
from revolt.genotype import (
    Genotype,
    GenotypeSettings,
    Symbol,
    from_text,
    random_genotype,
    to_json,
)
from revolt.sim import Job, Measures, Recorder, SimSettings, simulate
from revolt.sim.bullet import pb
from revolt.sim.collisions import first_overlap
from revolt.sim.collisions import parts as collision_parts
from revolt.sim.pybullet_engine import get_world

SHORT = SimSettings(duration=2.0)
LIMITS = BodySettings()
# A random genotype (seed 13) that develops into a 9-joint robot (the most the original's
# counting allows under the paper's limit of 10) which moves a lot.
MOVER_SEED = 13


def run(robot: Robot, settings: SimSettings, recorder: Recorder | None = None) -> Measures:
    return simulate(Job.of(robot, settings), recorder)


class Driven:
    """A brain-shaped stand-in whose targets are any function of time."""

    def __init__(self, targets: Callable[[float], np.ndarray]) -> None:
        self.targets = targets


def run_urdf(
    urdf: str,
    targets: Callable[[float], np.ndarray],
    recorder: Recorder | None = None,
    settings: SimSettings = SHORT,
) -> Measures:
    job = Job(urdf, Driven(targets), settings)  # type: ignore[arg-type]
    return simulate(job, recorder)


def evaluate(genotype_json: str) -> Outcome:
    task = EvalTask(genotype_json, GenotypeSettings(), LIMITS, SHORT)
    return evaluate_tasks([task], EvaluationPool(workers=0))[0]


def mover() -> Robot:
    robot = develop(
        random_genotype(np.random.default_rng(MOVER_SEED), GenotypeSettings()), LIMITS, 3
    )
    assert robot.body.joints == 9
    return robot


def core_only_json() -> str:
    rules = {
        "C": (Symbol("C"),),
        "B": (Symbol("B"),),
        "AJ1": (Symbol("AJ1", (2.0, 1.0, 5.0)),),
        "AJ2": (Symbol("AJ2", (2.0, 1.0, 5.0)),),
    }
    return to_json(Genotype(rules))


def recomputed_energy(log: Log, dt: float, absolute: bool = False) -> float:
    """Energy from the logged torques and end-of-step velocities alone."""
    total = 0.0
    v_prev = [0.0] * len(log.steps[0][1])
    for _, torques, velocities, _ in log.steps:
        for tau, v0, v1 in zip(torques, v_prev, velocities, strict=True):
            power = tau * (v0 + v1) / 2.0
            total += (abs(power) if absolute else max(0.0, power)) * dt
        v_prev = velocities
    return total


@pytest.mark.parametrize("power", ["positive", "absolute"])
def test_energy_matches_an_independent_recomputation(power: str) -> None:
    settings = dataclasses.replace(SHORT, power=power)
    log = Log()
    m = run(mover(), settings, log)
    assert m.valid and not m.depleted
    assert len(log.steps) == round(m.lifetime / settings.timestep) == settings.steps
    expected = recomputed_energy(log, settings.timestep, absolute=power == "absolute")
    assert expected > 0.05  # the robot really works
    assert m.energy == pytest.approx(expected, rel=1e-9)
    assert m.remaining_charge == pytest.approx(settings.capacity - expected, rel=1e-9)
    assert sum(step[3] for step in log.steps) == pytest.approx(expected, rel=1e-9)


def test_servos_respect_the_hinge_torque() -> None:
    log = Log()
    run(mover(), SHORT, log)
    peak = max(abs(tau) for _, torques, _, _ in log.steps for tau in torques)
    assert peak == pytest.approx(0.17658, rel=1e-6)  # saturates at, never above, the effort


def _peak_speed(urdf: str, robot: Robot, settings: SimSettings) -> float:
    log = Log()
    simulate(Job(urdf, robot.brain, settings), log)
    return max(abs(v) for _, _, velocities, _ in log.steps for v in velocities)


def test_position_servos_respect_the_hinge_velocity() -> None:
    # A square-wave hinge swinging a brick: its 0.18 N m would spin that brick far past
    # 50 rpm, so the peak speed shows the servo holds the URDF's velocity limit.
    robot = develop(from_text({"C": "C addf AJ2(2, 1, 10) addf B"}), LIMITS, 1)
    settings = SimSettings(duration=4.0, servo="position")
    peaks = {}
    for limit in ("5.236", "50"):
        urdf = to_urdf(robot).replace('velocity="5.236"', f'velocity="{limit}"')
        peaks[limit] = _peak_speed(urdf, robot, settings)
    assert peaks["5.236"] == pytest.approx(5.236, rel=2e-3)
    assert peaks["50"] > 2 * 5.236  # the limit, not the torque, is what held it


def test_a_tilting_robot_has_lower_balance_than_a_flat_one() -> None:
    tilting = run(mover(), SHORT)
    flat = evaluate(core_only_json()).measures
    assert tilting.balance < flat.balance - 0.01
    assert flat.balance > 0.999


def test_a_body_that_can_only_rest_on_a_limb_tip_settles_on_it() -> None:
    # Six bricks in a row in front of the core put the centre of mass 64 mm ahead of the
    # core's centre, past its 44.5 mm half-width: the robot tips forward onto the last
    # brick, whose bottom starts 4.75 mm above the ground (RoboGen layout, joints at rest).
    robot = develop(from_text({"C": "C " + "addf B " * 6}), LIMITS, 1)
    settings = dataclasses.replace(SHORT, self_collision=False)  # one link per brick
    world = get_world()
    world.reset(settings)
    body = world.load(to_urdf(robot), settings)
    tip = pb.getNumJoints(body, physicsClientId=world.client) - 1
    c = world.client
    assert pb.getAABB(body, tip, physicsClientId=c)[0][2] > 0.004
    for _ in range(400):  # 2 s
        pb.stepSimulation(physicsClientId=c)
    touching = pb.getContactPoints(body, world.ground, linkIndexA=tip, physicsClientId=c)
    assert touching, "the tip brick should rest on the ground"
    _, orientation = pb.getBasePositionAndOrientation(body, physicsClientId=c)
    _, pitch, _ = pb.getEulerFromQuaternion(orientation)
    assert abs(pitch) > 0.01  # the core is tilted, resting on its front edge
    middle = pb.getContactPoints(body, world.ground, linkIndexA=tip - 3, physicsClientId=c)
    assert not middle  # the limb does not lie on the ground: only its tip does


def test_modules_that_overlap_at_birth_are_an_invalid_body() -> None:
    # Through two hinges, a limb curls back beside the core and its last brick overlaps
    # the core's box: the original's analyzer discards such bodies. (Within one rigid
    # part, or across a single hinge, overlaps are allowed: those links never collide.)
    rule = "C addf AJ2(2,2,2) addf B addl B addl AJ2(2,2,2) addf B"
    curled = develop(from_text({"C": rule}), LIMITS, 1)
    assert first_overlap(to_urdf(curled)) == ("core", "brick5")
    one_hinge = develop(from_text({"C": "C addf AJ2(2,2,2) addf B addl B addl B"}), LIMITS, 1)
    assert first_overlap(to_urdf(one_hinge)) is None
    refused = run(curled, SHORT)
    assert not refused.valid and refused.failure == "body: core and brick5 overlap at birth"
    assert refused.lifetime == 0.0
    # Without self-collision (revolt 0.1) the same body is simulated.
    assert run(curled, dataclasses.replace(SHORT, self_collision=False)).valid


def _self_contacts(urdf: str, settings: SimSettings, angle: float) -> int:
    world = get_world()
    world.reset(settings)
    body = world.load(urdf, settings)
    for joint in world.revolute_joints(body):
        pb.resetJointState(body, joint, angle, physicsClientId=world.client)
    pb.performCollisionDetection(physicsClientId=world.client)
    return len(pb.getContactPoints(body, body, physicsClientId=world.client))


def test_a_robot_collides_with_itself_unless_a_hinge_joins_the_parts() -> None:
    # Two yawing hinges turned 45 degrees each bend the limb's bricks back into the
    # first hinge's frame part: parts two hinges apart collide, adjacent ones never do.
    rule = "C addf AJ2(2,2,2) addf AJ2(2,2,2) addf B addl B addl B addl B"
    urdf = to_urdf(develop(from_text({"C": rule}), LIMITS, 1))
    parts, hinged = collision_parts(urdf)
    assert len(set(parts.values())) == 3 and len(hinged) == 2
    assert _self_contacts(urdf, SHORT, 0.0) == 0
    assert _self_contacts(urdf, SHORT, 0.785) > 0
    assert _self_contacts(urdf, dataclasses.replace(SHORT, self_collision=False), 0.785) == 0
