"""The MuJoCo engine on real robots: servos, battery, depletion, checks, determinism."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
import xml.etree.ElementTree as ElementTree
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

# The engine's own modules first: MuJoCo chooses its OpenGL backend when it is imported.
pytest.importorskip("revolt.sim.mujoco_engine")

import mujoco
from click.testing import CliRunner
from helpers import Log

from revolt.body import BodySettings, Robot, develop, to_urdf
from revolt.cli import cli
from revolt.errors import RevoltError
from revolt.genotype import GenotypeSettings, from_text, random_genotype
from revolt.replay import TrajectoryRecorder, VideoRecorder
from revolt.sim import (
    ENGINES,
    Job,
    Measures,
    Recorder,
    SimSettings,
    get_engine,
    simulate,
)
from revolt.sim.mujoco_engine import PERIODS_PER_BLOCK, simulate_mujoco
from revolt.sim.mujoco_model import compile_robot
from revolt.store import open_store

EXPERIMENTS_TOML = Path(__file__).resolve().parents[1] / "experiments.toml"

SHORT = SimSettings(duration=2.0, engine="mujoco")
LIMITS = BodySettings()
# A random genotype (seed 13) that develops into a 9-joint robot which moves a lot.
MOVER_SEED = 13
BLOCK = PERIODS_PER_BLOCK * SHORT.control_every  # physics steps between two meter runs


def random_robot(seed: int) -> Robot:
    return develop(random_genotype(np.random.default_rng(seed), GenotypeSettings()), LIMITS, 3)


def mover() -> Robot:
    robot = random_robot(MOVER_SEED)
    assert robot.body.joints == 9
    return robot


def hinge_with_brick() -> tuple[Robot, str]:
    """One square-wave hinge swinging a brick, its URDF speed limit raised out of the way."""
    robot = develop(from_text({"C": "C addf AJ2(2, 1, 10) addf B"}), LIMITS, 1)
    return robot, to_urdf(robot).replace('velocity="5.236"', 'velocity="50"')


class Driven:
    """A brain-shaped stand-in whose targets are any function of time."""

    def __init__(self, targets: Callable[[float], np.ndarray]) -> None:
        self.targets = targets


def run(
    robot: Robot, settings: SimSettings, recorder: Recorder | None = None, stepped: bool = False
) -> Measures:
    return simulate_mujoco(Job.of(robot, settings), recorder, stepped=stepped)


def energies(log: Log) -> list[float]:
    return [step[3] for step in log.steps]


def test_a_missing_mujoco_is_one_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    import importlib.util

    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *args: None)
    with pytest.raises(RevoltError, match=r"pip install 'revolt\[mujoco\]'"):
        get_engine("mujoco")


@pytest.mark.parametrize(
    "settings",
    [
        SHORT,
        dataclasses.replace(SHORT, servo="position"),
        dataclasses.replace(SHORT, power="absolute", control_hz=7.0, sample_hz=3.0),
        dataclasses.replace(SHORT, self_collision=False, speed_time="duration"),
    ],
    ids=["paper", "position", "odd-rates", "revolt-0.1"],
)
def test_rollouts_and_plain_steps_give_the_same_bits(settings: SimSettings) -> None:
    for seed in (MOVER_SEED, 9):
        robot = random_robot(seed)
        assert run(robot, settings) == run(robot, settings, stepped=True)


@pytest.mark.parametrize(("short", "long", "margin"), [(1, 1, 4.0), (1, 5, 0.0), (3, 2, 0.5)])
def test_the_block_size_does_not_change_the_result(
    monkeypatch: pytest.MonkeyPatch, short: int, long: int, margin: float
) -> None:
    settings = dataclasses.replace(SHORT, duration=4.0)
    for capacity in (1e6, 0.1):  # long blocks from the second on; a battery running dry
        expected = run(mover(), dataclasses.replace(settings, capacity=capacity))
        assert expected.depleted == (capacity < 1.0)
        with monkeypatch.context() as patch:
            patch.setattr("revolt.sim.mujoco_engine.PERIODS_PER_BLOCK", short)
            patch.setattr("revolt.sim.mujoco_engine.PERIODS_PER_LONG_BLOCK", long)
            patch.setattr("revolt.sim.mujoco_engine.LONG_BLOCK_MARGIN", margin)
            assert run(mover(), dataclasses.replace(settings, capacity=capacity)) == expected


def _capacity_running_dry_at(robot: Robot, settings: SimSettings, step: int) -> float:
    """A capacity that the battery reaches during physics step ``step`` (0-based)."""
    log = Log()
    run(robot, dataclasses.replace(settings, capacity=1e6), log)
    drawn = np.cumsum(energies(log))
    assert drawn[step] - drawn[step - 1] > 1e-7  # the step really draws power
    return float(drawn[step - 1] + drawn[step]) / 2.0


# The last step of a block, steps inside one, one before a sample and a control step,
# and one on a sample step (which then takes no sample).
@pytest.mark.parametrize("step", [BLOCK - 1, BLOCK + 133, 2 * BLOCK - 2, 359])
@pytest.mark.parametrize("power", ["positive", "absolute"])
def test_a_robot_running_dry_stops_on_the_same_step_in_rollouts_and_plain_steps(
    step: int, power: str
) -> None:
    robot = mover()
    settings = dataclasses.replace(SHORT, duration=3.0, power=power)
    settings = dataclasses.replace(
        settings, capacity=_capacity_running_dry_at(robot, settings, step)
    )
    rolled_log, stepped_log = Log(), Log()
    rolled = run(robot, settings, rolled_log)
    stepped = run(robot, settings, stepped_log, stepped=True)
    assert rolled == stepped == run(robot, settings)  # recorded or not
    assert rolled.valid and rolled.depleted
    assert rolled.lifetime == pytest.approx((step + 1) * settings.timestep)
    assert rolled.energy == settings.capacity and rolled.remaining_charge == 0.0
    assert rolled_log.steps == stepped_log.steps
    assert rolled_log.controls == stepped_log.controls
    assert len(rolled_log.steps) == step + 1


def _friction_torques(model: mujoco.MjModel, data: mujoco.MjData, joints: int) -> np.ndarray:
    """The velocity servos' torques of the last step, read from the solver's forces."""
    torques = np.zeros(joints)
    for row in range(data.nefc):
        if data.efc_type[row] == mujoco.mjtConstraint.mjCNSTR_FRICTION_TENDON:
            torques[data.efc_id[row]] = data.efc_force[row]
    return torques


def _by_hand(robot: Robot, settings: SimSettings) -> tuple[list[float], float]:
    """Step the compiled model in plain Python and integrate the servos' delivered power
    (torques straight from MuJoCo, not as the engine derives them). Returns every step's
    torques (flattened) and the energy in J."""
    compiled = compile_robot(to_urdf(robot), settings)
    model, data = compiled.model, mujoco.MjData(compiled.model)
    data.qpos[:] = compiled.start
    energy, torques = 0.0, []
    v_prev = np.zeros(compiled.joints)
    for step in range(settings.steps):
        if step % settings.control_every == 0:
            wanted = robot.brain.targets(step * settings.timestep)
            if settings.servo == "position":
                data.ctrl[:] = wanted
            else:
                error = settings.servo_gain * (wanted - data.qpos[compiled.angles])
                if compiled.shared:
                    model.wrap_prm[compiled.coefficients] = -np.clip(error, -1.0, 1.0)
                    data.qvel[compiled.references] = 1.0
                else:
                    data.qvel[compiled.references] = np.clip(error, -1.0, 1.0)
        mujoco.mj_step(model, data)
        v = data.qvel[compiled.dofs].copy()
        if settings.servo == "position":
            tau = data.actuator_force - compiled.damping * v  # the motor's back-EMF
        else:
            tau = _friction_torques(model, data, compiled.joints)
        power = tau * (v_prev + v) / 2.0
        power = np.abs(power) if settings.power == "absolute" else np.maximum(power, 0.0)
        energy += float(power.sum()) * settings.timestep
        torques.extend(tau.tolist())
        v_prev = v
    return torques, energy


@pytest.mark.parametrize(
    ("integrator", "reference"),
    [("euler", "shared"), ("euler", "per-joint"), ("implicitfast", "per-joint")],
)
@pytest.mark.parametrize(
    ("servo", "power"),
    [("velocity", "positive"), ("velocity", "absolute"), ("position", "positive")],
)
def test_energy_is_the_integral_of_the_delivered_power(
    servo: str, power: str, integrator: str, reference: str
) -> None:
    settings = dataclasses.replace(
        SHORT, servo=servo, power=power, mujoco_integrator=integrator, mujoco_reference=reference
    )
    log = Log()
    m = run(mover(), settings, log)
    torques, expected = _by_hand(mover(), settings)
    assert m.valid and not m.depleted
    assert expected > 0.05
    # Under Euler a velocity servo's torque, read back from its reference's change of
    # velocity, differs from the solver's friction force by the solver's residual: at
    # worst 1e-4 N m on a step where the friction saturates (0.06% of the effort).
    # A shared reference's torques come from torque sensors, which follow the solver's
    # accelerations too: up to 1e-3 N m on such a step.
    rel, tau_abs = (2e-5, 2e-4) if (servo, integrator) == ("velocity", "euler") else (1e-7, 1e-9)
    if (servo, reference) == ("velocity", "shared"):
        rel, tau_abs = 5e-5, 1.5e-3
    assert m.energy == pytest.approx(expected, rel=rel)
    assert sum(energies(log)) == pytest.approx(expected, rel=rel)
    recorded = [tau for step in log.steps for tau in step[1]]
    assert recorded == pytest.approx(torques, rel=1e-6, abs=tau_abs)


def _peak_torque(servo: str, driving: bool = False, reference: str = "shared") -> float:
    log = Log()
    settings = dataclasses.replace(SHORT, duration=4.0, servo=servo, mujoco_reference=reference)
    run(mover(), settings, log)
    return max(
        abs(tau)
        for _, torques, velocities, _ in log.steps
        for tau, v in zip(torques, velocities, strict=True)
        if tau * v > 0.0 or not driving
    )


@pytest.mark.parametrize(("reference", "over"), [("per-joint", 1e-9), ("shared", 1e-3)])
def test_a_velocity_servo_gives_at_most_its_effort_and_reaches_it(
    reference: str, over: float
) -> None:
    # A shared reference reads its torques from sensors: within 1e-3 N m of the friction.
    peak = _peak_torque("velocity", reference=reference)
    assert 0.9 * 0.17658 < peak <= 0.17658 + over


def test_a_shared_reference_reads_the_torque_against_a_hinge_limit() -> None:
    # Pushed into either bound, the servo's read torque is its friction force, not the
    # limit's reaction added to it.
    _, urdf = hinge_with_brick()
    compiled = compile_robot(urdf, SHORT)
    model = compiled.model
    assert compiled.shared
    for command in (1.0, -1.0):
        data = mujoco.MjData(model)
        data.qpos[:] = compiled.start
        model.wrap_prm[compiled.coefficients] = -command
        pushed = 0.0
        for _ in range(600):
            data.qvel[compiled.references] = 1.0
            mujoco.mj_step(model, data)
            readings = data.sensordata.reshape(compiled.joints, 4)
            angle = data.qpos[compiled.angles]
            torque = (readings[:, :3] * compiled.axes).sum(1) + np.sign(angle) * readings[:, 3]
            friction = _friction_torques(model, data, compiled.joints)
            assert torque == pytest.approx(friction, abs=1e-4)
            pushed = max(pushed, float(readings[:, 3].max()))
        assert pushed > 0.1  # the limit did push back


def test_a_driving_position_servo_gives_at_most_its_stall_torque() -> None:
    # Along the motion the back-EMF only lowers what the clamped actuator gives (when the
    # hinge is driven backwards it adds to it, as in a motor).
    assert 0.9 * 0.17658 < _peak_torque("position", driving=True) <= 0.17658 + 1e-12


def _servo_run(settings: SimSettings) -> tuple[Log, Robot]:
    robot, urdf = hinge_with_brick()
    log = Log()
    simulate(Job(urdf, robot.brain, settings), log)
    return log, robot


def test_velocity_servos_approach_the_target_as_the_first_order_law_and_pybullet_do() -> None:
    # Held for a control period T, the command moves the hinge by clamp(g (target - a)) T.
    settings = dataclasses.replace(SHORT, duration=4.0)
    log, robot = _servo_run(settings)
    angles = np.array([c[2][0] for c in log.controls])
    times = np.array([c[0] for c in log.controls])
    targets = np.array([robot.brain.targets(t)[0] for t in times])
    period = settings.control_every * settings.timestep
    law = angles[:-1] + np.clip(0.9 * (targets[:-1] - angles[:-1]), -1.0, 1.0) * period
    assert np.abs(angles[1:] - law).max() < 3e-4  # a step's lag at most
    assert np.abs(angles).max() > 0.4  # it really swings
    bullet, _ = _servo_run(dataclasses.replace(settings, engine="pybullet"))
    assert np.abs(angles - np.array([c[2][0] for c in bullet.controls])).max() < 5e-4


def test_targets_asked_in_advance_are_the_targets_asked_one_at_a_time() -> None:
    # An open-loop brain's targets are computed for the whole run in one call; anything
    # else with targets(t) is asked at every control step. Both must be the same run.
    robot = mover()
    times = np.arange(0, SHORT.steps, SHORT.control_every) * SHORT.timestep
    table = robot.brain.targets_at(times)
    assert all(np.array_equal(table[k], robot.brain.targets(t)) for k, t in enumerate(times))
    stand_in = Job(to_urdf(robot), Driven(robot.brain.targets), SHORT)  # type: ignore[arg-type]
    assert simulate_mujoco(stand_in) == run(robot, SHORT)


def test_a_blown_up_solver_is_invalid_the_same_way_in_both_loops() -> None:
    # Servos a million times too strong fling the robot away until the solver gives up
    # (a rollout stops at MuJoCo's first warning, so that period is stepped by hand).
    robot = mover()
    urdf = to_urdf(robot).replace('effort="0.17658"', 'effort="1e6"')
    settings = dataclasses.replace(
        SHORT, servo="position", capacity=1e6, max_core_height=100.0, max_core_speed=1000.0
    )
    job = Job(urdf, robot.brain, settings)
    rolled, stepped = simulate_mujoco(job), simulate_mujoco(job, stepped=True)
    assert rolled == stepped
    assert not rolled.valid and str(rolled.failure).startswith("exploit")


@pytest.mark.parametrize("servo", ["velocity", "position"])
def test_exploits_non_finite_targets_and_jointless_bodies_agree_in_both_loops(servo: str) -> None:
    # The contract's cases (test_engines.py) on the rollouts, against plain steps.
    settings = dataclasses.replace(SHORT, servo=servo)

    def broken(t: float) -> np.ndarray:
        return np.full(9, math.nan) if t > 0.5 else np.zeros(9)

    jobs = [
        Job(to_urdf(mover()), Driven(broken), settings),  # type: ignore[arg-type]
        Job.of(mover(), dataclasses.replace(settings, max_core_speed=0.02)),
        Job.of(mover(), dataclasses.replace(settings, max_core_height=0.01)),
        Job.of(develop(from_text({"C": "C addf B addl B"}), LIMITS, 1), settings),
    ]
    for job in jobs:
        assert simulate_mujoco(job) == simulate_mujoco(job, stepped=True)


def _urdf_mass(urdf: str) -> float:
    return sum(float(m.get("value", "0")) for m in ElementTree.fromstring(urdf).iter("mass"))


@pytest.mark.parametrize("seed", [MOVER_SEED, 9, 1])
def test_the_model_has_the_urdf_mass_and_starts_on_the_ground(seed: int) -> None:
    urdf = to_urdf(random_robot(seed))
    links = ElementTree.fromstring(urdf).findall("link")
    assert any(len(link.findall("collision")) == 2 for link in links)  # servo and its plate
    for servo in ("velocity", "position"):
        robot = compile_robot(urdf, dataclasses.replace(SHORT, servo=servo))
        assert robot.mass == pytest.approx(_urdf_mass(urdf), rel=1e-12)
        assert robot.start[3:7] == pytest.approx([1, 0, 0, 0])
        data = mujoco.MjData(robot.model)
        data.qpos[:] = robot.start
        mujoco.mj_kinematics(robot.model, data)
        bottoms = [
            data.geom_xpos[g, 2]
            - np.abs(data.geom_xmat[g].reshape(3, 3)[2]) @ robot.model.geom_size[g]
            for g in range(robot.model.ngeom)
            if robot.model.geom_bodyid[g] != 0
        ]
        assert min(bottoms) == pytest.approx(SHORT.drop_height, abs=1e-12)


def test_parts_collide_unless_a_hinge_joins_them() -> None:
    # Two yawing hinges turned 45 degrees each bend the limb's bricks back into the first
    # hinge's frame part: parts two hinges apart collide, adjacent ones never do.
    rule = "C addf AJ2(2,2,2) addf AJ2(2,2,2) addf B addl B addl B addl B"
    urdf = to_urdf(develop(from_text({"C": rule}), LIMITS, 1))

    def self_contacts(settings: SimSettings, angle: float) -> int:
        robot = compile_robot(urdf, settings)
        data = mujoco.MjData(robot.model)
        data.qpos[:] = robot.start
        data.qpos[robot.angles] = angle
        mujoco.mj_forward(robot.model, data)
        ground = {0}
        return sum(
            1
            for c in data.contact[: data.ncon]
            if not {robot.model.geom_bodyid[c.geom[0]], robot.model.geom_bodyid[c.geom[1]]} & ground
        )

    assert self_contacts(SHORT, 0.0) == 0
    assert self_contacts(SHORT, 0.785) > 0
    assert self_contacts(dataclasses.replace(SHORT, self_collision=False), 0.785) == 0


def test_trajectory_and_headless_video(tmp_path: Path) -> None:
    import imageio.v3 as iio

    from revolt.replay.check import _Fanout

    settings = dataclasses.replace(SHORT, duration=1.0)
    trajectory = TrajectoryRecorder(settings.capacity)
    video = VideoRecorder(tmp_path / "run.gif", settings.capacity, fps=10, size=(96, 64))
    m = simulate(Job.of(mover(), settings), _Fanout([trajectory, video]))
    for recorder in (trajectory, video):
        recorder.finish(m)
        recorder.close()
    assert m == run(mover(), settings)
    trajectory.write_csv(tmp_path / "run.csv")
    rows = trajectory.rows
    assert [row[0] for row in rows] == pytest.approx([k * 0.125 for k in range(8)] + [1.0])
    power = np.array([row[-2] for row in rows])
    times = np.array([row[0] for row in rows])
    assert float(np.sum(power[1:] * np.diff(times))) == pytest.approx(m.energy, rel=1e-9)
    assert rows[-1][-1] == m.remaining_charge
    assert rows[-1][1:4] == pytest.approx(m.final_pose[:3])
    frames = iio.imread(tmp_path / "run.gif", index=None)
    assert frames.shape[0] == 11 and frames.shape[1:3] == (64, 96)  # 0, 0.1, ..., 1 s
    assert frames[0].std() > 5  # a picture, not a blank frame
    assert not np.array_equal(frames[0], frames[-1])  # the robot moved


_CHILD = """
import json, sys
import numpy as np
from revolt.body import BodySettings, develop
from revolt.genotype import GenotypeSettings, random_genotype
from revolt.sim import Job, SimSettings, simulate

results = []
for seed in (int(s) for s in sys.argv[1:]):
    genotype = random_genotype(np.random.default_rng(seed), GenotypeSettings())
    robot = develop(genotype, BodySettings(), 3)
    settings = SimSettings(duration=3.0, capacity=0.1, engine="mujoco")
    results.append(simulate(Job.of(robot, settings)).to_dict())
print(json.dumps(results))
"""


def test_results_are_bit_identical_across_processes() -> None:
    seeds = [str(MOVER_SEED), "9", "3"]

    def child() -> list[dict[str, object]]:
        done = subprocess.run(
            [sys.executable, "-c", _CHILD, *seeds], capture_output=True, text=True, check=True
        )
        results: list[dict[str, object]] = json.loads(done.stdout)
        return results

    first, second = child(), child()
    # JSON writes floats with repr, so equal text means equal bits.
    assert json.dumps(first) == json.dumps(second)
    here = run(mover(), SimSettings(duration=3.0, capacity=0.1, engine="mujoco"))
    assert Measures.from_dict(first[0]) == here
    assert any(r["depleted"] for r in first) and not all(r["depleted"] for r in first)


TINY_MUJOCO = """
[protocol]
seed = 11
repetitions = 1

[protocol.evolution]
mu = 4
lam = 4
generations = 2

[protocol.body]
max_joints = 4
max_bricks = 4

[protocol.simulation]
engine = "mujoco"
duration = 2.0
capacity = 0.005    # small enough that some robots run dry

[experiments.baseline]
formulation = "speed"

[experiments.battery]
formulation = "nsga2"
"""


@pytest.fixture(scope="module")
def mujoco_db(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Both experiments evolved on MuJoCo by `revolt evolve`, on two worker processes."""
    folder = tmp_path_factory.mktemp("mujoco")
    config = folder / "mujoco.toml"
    config.write_text(TINY_MUJOCO, encoding="utf-8")
    path = folder / "tiny.db"
    args = ["evolve", "--config", str(config), "--db", str(path), "--quiet", "--workers", "2"]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    return path


def test_an_evolution_on_mujoco_replays_bit_for_bit(mujoco_db: Path) -> None:
    with open_store(mujoco_db, create=False) as store:
        robots = store.export_frame()
        configs = store.experiment_configs()
    assert {c.simulation.engine for c in configs.values()} == {"mujoco"}
    assert len(robots) == 2 * (4 + 2 * 4)
    assert robots["valid"].any() and robots["depleted"].any()
    for robot_id in robots["robot_id"]:
        result = CliRunner().invoke(cli, ["replay", robot_id, "--db", str(mujoco_db), "--json"])
        assert result.exit_code == 0, result.output
        data = json.loads(result.output)
        assert data["matched"] is True, (robot_id, data["differences"])


def test_a_mujoco_robot_replays_with_trajectory_and_video(mujoco_db: Path, tmp_path: Path) -> None:
    import imageio.v3 as iio

    with open_store(mujoco_db, create=False) as store:
        members = store.population_frame()
    mover = members.sort_values("energy").iloc[-1]
    robot_id, lifetime = str(mover["robot_id"]), float(mover["lifetime"])
    csv, mp4 = tmp_path / "run.csv", tmp_path / "run.mp4"
    args = ["replay", robot_id, "--db", str(mujoco_db), "--trajectory", str(csv)]
    result = CliRunner().invoke(cli, [*args, "--video", str(mp4)])
    assert result.exit_code == 0, result.output
    assert "matches the stored measures exactly" in result.output
    frames = iio.imread(mp4, index=None)
    assert frames.shape[1:3] == (240, 320)
    assert frames.shape[0] == math.floor(lifetime * 10 + 1e-9) + 1  # 10 a second, from 0 s
    assert csv.read_text().splitlines()[0].startswith("time,x,y,z,roll,pitch,yaw,joint0")


def test_calibrate_takes_the_engine_from_the_command_line() -> None:
    args = ["calibrate", "--config", str(EXPERIMENTS_TOML), "--profile", "tiny", "--samples", "2"]
    runs = {}
    for engine in ENGINES:
        result = CliRunner().invoke(cli, [*args, "--engine", engine, "--json", "--workers", "0"])
        assert result.exit_code == 0, result.output
        runs[engine] = json.loads(result.output.strip().splitlines()[-1])
        assert runs[engine]["engine"] == engine
    assert runs["mujoco"]["energies"] != runs["pybullet"]["energies"]
    bad = CliRunner().invoke(cli, [*args, "--engine", "ode"])
    assert bad.exit_code == 2 and "--engine" in bad.output


def test_experiments_has_mujoco_profiles_with_their_own_battery() -> None:
    from revolt.config import load_config

    bullet = {p: load_config(EXPERIMENTS_TOML, p)[0] for p in ("paper", "quick", "repro")}
    for profile, same in (("paper", "paper"), ("quick", "quick"), ("repro", "repro")):
        mujoco_config = load_config(EXPERIMENTS_TOML, f"{profile}-mujoco")[0]
        reference = bullet[same]
        assert mujoco_config.simulation.engine == "mujoco"
        assert reference.simulation.engine == "pybullet"
        assert mujoco_config.evolution == reference.evolution
        assert mujoco_config.simulation.duration == reference.simulation.duration
        assert 0.0 < mujoco_config.simulation.capacity != reference.simulation.capacity
