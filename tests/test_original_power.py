"""``power = "original"``: the original's energy measure on both engines.

At each controller update the original charged |commanded velocity| x |the hinge's 3-D
reaction torque| x its configured period (``PositionMotor::DoUpdate``,
``Battery::Update``). Each engine's result is checked against that sum computed by hand
from the same engine's own reaction torques on a hand-made robot.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np
import pybullet as pb
import pytest

from revolt.body import BodySettings, develop, to_urdf
from revolt.errors import ConfigError
from revolt.genotype import from_text
from revolt.sim import ControlState, Job, Scene, SimSettings, simulate
from revolt.sim.battery import update_drain
from revolt.sim.mujoco_model import compile_robot

# Two limbs on the core, one lifting and one swinging hinge, each carrying a brick.
ROBOT = develop(
    from_text({"C": "C addf AJ1(2, 1, 10) addf B addl AJ2(3, 0.5, 10) addl B"}),
    BodySettings(),
    1,
)
URDF = to_urdf(ROBOT)
PERIOD = 0.125  # the original's 1 / 8 Hz


def _settings(engine: str, **changes: object) -> SimSettings:
    base: dict[str, object] = {"duration": 6.0, "capacity": 100.0, "engine": engine}
    return SimSettings(**(base | {"power": "original"} | changes))  # type: ignore[arg-type]


def _commands(t: float, angles: Sequence[float]) -> np.ndarray:
    # The original's velocity servo: 0.9 x (target - angle), within +-1 rad/s.
    return np.clip(0.9 * (ROBOT.brain.targets(t) - np.asarray(angles)), -1.0, 1.0)


class _PyBulletReactions:
    """Sums the original's charge from PyBullet's own force-torque sensors at each update."""

    def __init__(self) -> None:
        self.energy = 0.0
        self.updates = 0

    def on_control(self, state: ControlState, scene: Scene) -> None:
        bullet = scene  # a BulletScene: the client, body and joints of the run
        states = pb.getJointStates(
            bullet.body,  # type: ignore[attr-defined]
            bullet.joints,  # type: ignore[attr-defined]
            physicsClientId=bullet.client,  # type: ignore[attr-defined]
        )
        torques = [np.linalg.norm(reaction[3:]) for _, _, reaction, _ in states]
        commands = _commands(state.t, state.joint_angles)
        self.energy += float(np.sum(np.abs(commands) * torques)) * PERIOD
        self.updates += 1

    def on_step(self, t: float, torques: object, velocities: object, energy: float) -> None:
        pass


def test_pybullet_charges_the_commands_times_its_force_torque_sensors() -> None:
    settings = _settings("pybullet")
    hand = _PyBulletReactions()
    measured = simulate(Job(URDF, ROBOT.brain, settings), hand)
    assert hand.updates == 48  # 6 s at 8 Hz
    assert hand.energy > 0.01  # the limbs load their hinges: there is something to count
    assert measured.energy == pytest.approx(hand.energy, rel=1e-9)
    # Recording changes nothing, and the paper's measure is another number.
    assert simulate(Job(URDF, ROBOT.brain, settings)).energy == measured.energy
    paper = simulate(Job(URDF, ROBOT.brain, _settings("pybullet", power="positive")))
    assert paper.energy != pytest.approx(measured.energy, rel=0.05)
    assert paper.speed == measured.speed  # the sensors only read: the same motion


def test_mujoco_charges_the_commands_times_its_hinge_torque_sensors() -> None:
    # By hand: step the engine's own model, command the shared reference as the servo
    # law says, and read each hinge's 3-D torque sensor after every step.
    settings = _settings("mujoco")
    robot = compile_robot(URDF, settings)
    model, data = robot.model, mujoco.MjData(robot.model)
    data.qpos[:] = robot.start
    reactions = np.zeros((robot.joints, 3))
    energy = 0.0
    for step in range(settings.steps):
        if step % settings.control_every == 0:
            commands = _commands(step * settings.timestep, data.qpos[robot.angles])
            energy += update_drain(commands.tolist(), reactions.tolist(), PERIOD)
            model.wrap_prm[robot.coefficients] = -commands
            data.qvel[robot.references] = 1.0
        mujoco.mj_step(model, data)
        reactions = data.sensordata.reshape(robot.joints, 4)[:, :3].copy()
    measured = simulate(Job(URDF, ROBOT.brain, settings))
    assert energy > 0.01
    assert measured.energy == pytest.approx(energy, rel=1e-9)
    paper = simulate(Job(URDF, ROBOT.brain, _settings("mujoco", power="positive")))
    assert paper.speed == measured.speed


def test_update_drain_is_the_commanded_speed_times_the_torques_magnitude() -> None:
    # 1 rad/s against a 3-4-5 torque and -0.5 rad/s against 2 N m, for 0.125 s.
    assert update_drain([1.0, -0.5], [(3.0, 4.0, 0.0), (0.0, 0.0, 2.0)], 0.125) == 0.75
    assert update_drain([], [], 0.125) == 0.0


@pytest.mark.parametrize("engine", ["pybullet", "mujoco"])
def test_the_original_measure_runs_the_battery_dry_at_an_update(engine: str) -> None:
    full = simulate(Job(URDF, ROBOT.brain, _settings(engine)))
    half = simulate(Job(URDF, ROBOT.brain, _settings(engine, capacity=full.energy / 2)))
    assert half.depleted and half.remaining_charge == 0.0
    assert half.energy == pytest.approx(full.energy / 2)
    # The charge falls at updates, paid on each period's first step (every 25 steps).
    assert round(half.lifetime / 0.005) % 25 == 1


def test_the_original_measure_needs_the_velocity_servo_and_mujocos_shared_reference() -> None:
    with pytest.raises(ConfigError, match=r"power.*servo = 'velocity'"):
        SimSettings(power="original", servo="position")
    with pytest.raises(ConfigError, match=r"power.*mujoco_reference = 'shared'"):
        SimSettings(power="original", engine="mujoco", mujoco_reference="per-joint")
    with pytest.raises(ConfigError, match="power"):
        SimSettings(power="reaction")
