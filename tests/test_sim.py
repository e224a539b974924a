"""Simulated evaluations of real robots in PyBullet: battery, measures, exploits."""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable, Sequence

import numpy as np
import pytest

from revolt.body import BodyLimits, Robot, develop, to_urdf
from revolt.brain import Brain, Oscillator
from revolt.errors import RevoltError
from revolt.executors import EvalTask, Outcome, Simulated, evaluate_tasks
from revolt.genotype import (
    Genotype,
    GenotypeSettings,
    Symbol,
    from_text,
    random_genotype,
    to_json,
)
from revolt.sim import ControlState, Job, Measures, Pose, Recorder, Scene, SimSettings, simulate

SHORT = SimSettings(duration=2.0)
LIMITS = BodyLimits()
# A random genotype (seed 4) that develops into a 10-joint robot which moves a lot.
MOVER_SEED = 4


class Log:
    """A recorder that keeps everything the simulation reports."""

    def __init__(self) -> None:
        self.controls: list[tuple[float, Pose, list[float], float, float]] = []
        self.steps: list[tuple[float, list[float], list[float], float]] = []

    def on_control(self, state: ControlState, scene: Scene) -> None:
        s = state
        self.controls.append((s.t, s.pose, list(s.joint_angles), s.power, s.charge))
        assert scene.joint_angles() == s.joint_angles and scene.core_pose() == s.pose

    def on_step(
        self, t: float, torques: Sequence[float], velocities: Sequence[float], energy: float
    ) -> None:
        self.steps.append((t, list(torques), list(velocities), energy))


def run(robot: Robot, settings: SimSettings, recorder: Recorder | None = None) -> Measures:
    return simulate(Job.of(robot, settings), recorder)


class Driven:
    """A brain-shaped stand-in whose targets are any function of time."""

    def __init__(self, targets: Callable[[float], np.ndarray]) -> None:
        self.targets = targets


def run_urdf(
    urdf: str, targets: Callable[[float], np.ndarray], recorder: Recorder | None = None
) -> Measures:
    job = Job(urdf, Driven(targets), SHORT)  # type: ignore[arg-type]
    return simulate(job, recorder)


def evaluate(genotype_json: str) -> Outcome:
    task = EvalTask(genotype_json, GenotypeSettings(), LIMITS, SHORT)
    return evaluate_tasks([task], _InProcess())[0]


class _InProcess:
    def map(self, jobs: Sequence[Job], on_result: object = None) -> list[Simulated]:
        return [Simulated(simulate(job)) for job in jobs]


def mover() -> Robot:
    robot = develop(
        random_genotype(np.random.default_rng(MOVER_SEED), GenotypeSettings()), LIMITS, 3
    )
    assert robot.body.joints == 10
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


def test_control_hooks_run_at_the_control_rate_with_a_falling_charge() -> None:
    log = Log()
    m = run(mover(), SHORT, log)
    # 2 s at 8 Hz: control steps at 0, 0.125, ..., 1.875 s.
    assert [c[0] for c in log.controls] == pytest.approx([k * 0.125 for k in range(16)])
    charges = [c[4] for c in log.controls]
    assert charges[0] == SHORT.capacity
    assert all(a >= b for a, b in itertools.pairwise(charges))
    assert charges[-1] > m.remaining_charge
    assert all(len(c[2]) == 10 for c in log.controls)  # one angle per joint


def test_recorder_does_not_change_the_result() -> None:
    assert run(mover(), SHORT, Log()) == run(mover(), SHORT)


def test_servos_respect_the_hinge_torque() -> None:
    log = Log()
    run(mover(), SHORT, log)
    peak = max(abs(tau) for _, torques, _, _ in log.steps for tau in torques)
    assert peak == pytest.approx(0.17658, rel=1e-6)  # saturates at, never above, the effort


def test_servos_respect_the_hinge_velocity() -> None:
    # A square-wave hinge swinging a brick: its 0.18 N m would spin that brick far past
    # 50 rpm, so the peak speed shows the servo holds the URDF's velocity limit.
    robot = develop(from_text({"C": "C addf AJ1(2, 1, 10) addf B"}), LIMITS, 1)
    settings = SimSettings(duration=4.0)
    peaks = {}
    for limit in ("5.236", "50"):
        log = Log()
        urdf = to_urdf(robot).replace('velocity="5.236"', f'velocity="{limit}"')
        simulate(Job(urdf, robot.brain, settings), log)
        peaks[limit] = max(abs(v) for _, _, velocities, _ in log.steps for v in velocities)
    assert peaks["5.236"] == pytest.approx(5.236, rel=2e-3)
    assert peaks["50"] > 2 * 5.236  # the limit, not the torque, is what held it


def test_absolute_power_uses_at_least_as_much_as_positive() -> None:
    positive = run(mover(), SHORT)
    absolute = run(mover(), dataclasses.replace(SHORT, power="absolute"))
    assert absolute.energy > positive.energy > 0.0


def test_a_robot_holding_still_uses_about_nothing() -> None:
    robot = mover()
    still = Brain(tuple(Oscillator(1.0, 1.0, 0.0) for _ in robot.brain.oscillators))
    assert not np.any(still.targets(0.3))  # every target is 0 rad at all times
    holding = run(dataclasses.replace(robot, brain=still), SHORT)
    moving = run(robot, SHORT)
    assert holding.valid
    assert holding.energy < 1e-3 < moving.energy
    assert holding.speed < 0.05
    assert holding.balance > 0.999


def test_a_body_without_joints_uses_nothing_and_rests_flat() -> None:
    log = Log()
    outcome = evaluate(core_only_json())
    m = outcome.measures
    assert m.valid and not m.depleted
    assert outcome.body["joints"] == 0 and outcome.body["size"] == 1
    assert m.energy == 0.0
    assert m.remaining_charge == SHORT.capacity
    assert m.lifetime == SHORT.duration
    assert m.balance == pytest.approx(1.0, abs=1e-4)
    assert m.speed < 0.01
    # Dropped from drop_height above its rest height, it settles on the ground.
    robot = develop(Genotype({"C": (Symbol("C"),), "B": (), "AJ1": (), "AJ2": ()}), LIMITS, 3)
    run(robot, SHORT, log)
    assert log.controls[0][1][2] == pytest.approx(0.045 / 2 + SHORT.drop_height)
    assert m.final_pose[2] == pytest.approx(0.045 / 2, abs=1e-3)


def test_a_tiny_battery_stops_the_run_and_shortens_the_time() -> None:
    settings = SimSettings(duration=5.0, capacity=0.05)
    log = Log()
    m = run(mover(), settings, log)
    assert m.valid and m.depleted
    assert 0.0 < m.lifetime < settings.duration
    assert m.remaining_charge == 0.0
    assert m.energy == settings.capacity
    start, end = log.controls[0][1], m.final_pose
    distance = math.hypot(end[0] - start[0], end[1] - start[1])
    assert m.speed == pytest.approx(100.0 * distance / m.lifetime)
    assert m.speed > 0.0
    # It stopped on the step that emptied the battery.
    assert recomputed_energy(log, settings.timestep) >= settings.capacity
    log.steps.pop()
    assert recomputed_energy(log, settings.timestep) < settings.capacity


def test_a_tilting_robot_has_lower_balance_than_a_flat_one() -> None:
    tilting = run(mover(), SHORT)
    flat = evaluate(core_only_json()).measures
    assert tilting.balance < 0.95 < flat.balance


def test_exploit_bounds_mark_the_run_invalid_with_worst_objectives() -> None:
    too_fast = run(mover(), dataclasses.replace(SHORT, max_core_speed=0.02))
    assert not too_fast.valid
    assert too_fast.failure is not None and "m/s" in too_fast.failure
    assert (too_fast.speed, too_fast.remaining_charge, too_fast.balance) == (0.0, 0.0, 0.0)
    assert too_fast.energy == SHORT.capacity
    assert 0.0 < too_fast.lifetime < SHORT.duration
    flying = run(mover(), dataclasses.replace(SHORT, max_core_height=0.01))
    assert not flying.valid and "above the ground" in str(flying.failure)


def test_a_physics_blow_up_is_invalid() -> None:
    robot = mover()
    n = robot.brain.joints

    def broken(t: float) -> np.ndarray:
        # NaN servo targets after 0.5 s make the solver's state non-finite.
        return np.full(n, math.nan) if t > 0.5 else np.zeros(n)

    m = run_urdf(to_urdf(robot), broken)
    assert not m.valid and m.failure == "exploit: non-finite physics state"
    assert all(math.isfinite(x) for x in m.final_pose)
    assert m.speed == 0.0 and m.remaining_charge == 0.0


def test_identical_inputs_give_identical_measures_whatever_ran_before() -> None:
    # File caching is off: the one URDF path of the process is rewritten for each robot.
    a = to_json(random_genotype(np.random.default_rng(MOVER_SEED), GenotypeSettings()))
    b = to_json(random_genotype(np.random.default_rng(7), GenotypeSettings()))
    first_a = evaluate(a).measures
    first_b = evaluate(b).measures
    assert evaluate(a).measures == first_a
    assert evaluate(b).measures == first_b
    assert first_a.to_dict() != first_b.to_dict()
    assert Measures.from_dict(first_a.to_dict()) == first_a


def test_bad_urdf_joint_names_and_brain_size_are_reported() -> None:
    robot = mover()
    urdf = to_urdf(robot)
    with pytest.raises(RevoltError, match="not named jointN"):
        run_urdf(urdf.replace('name="joint3"', 'name="knee"'), robot.brain.targets)
    with pytest.raises(RevoltError, match="brain gave 3 targets for 10 joints"):
        run_urdf(urdf, lambda t: np.zeros(3))
