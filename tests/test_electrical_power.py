"""``power = "electrical"``: what a hobby servo draws from the battery, on both engines.

Each engine's energy is checked against the DC-motor model computed by hand, from the
datasheet's figures, on the torques and velocities the engine itself reports; a limb held
still against gravity costs under this measure and nothing under the paper's.
"""

from __future__ import annotations

import json
import math
import sqlite3
from contextlib import closing
from pathlib import Path

import numpy as np
import pytest
from helpers import Log, Still, assert_one_line, cli

from revolt.body import BodySettings, develop, to_urdf
from revolt.config import ExperimentConfig, load_config
from revolt.errors import ConfigError
from revolt.executors.cache import job_key
from revolt.genotype import GenotypeSettings, from_text, random_genotype
from revolt.sim import Job, SimSettings, make_meter, simulate, step_work
from revolt.sim.battery import ServoModel, block_meter, servo_power
from revolt.sim.mujoco_engine import simulate_mujoco

ENGINES = ["pybullet", "mujoco"]
# The datasheet's figures (an SG90-class servo at 4.8 V), written out again on purpose.
VOLTS, STALL_TORQUE, STALL_AMPS, NO_LOAD = 4.8, 0.17658, 0.65, math.radians(60) / 0.1
IDLE_AMPS, CONTROLLER_AMPS = 0.006, 0.010
# A limb held out: the lifting hinge at its zero angle holds a brick horizontally.
HOLDER = develop(from_text({"C": "C addf AJ1(2, 1, 10) addf B"}), BodySettings(), 1)
# Two limbs on the core, one lifting and one swinging hinge, each carrying a brick.
SWINGER = develop(
    from_text({"C": "C addf AJ1(2, 1, 10) addf B addl AJ2(3, 0.5, 10) addl B"}),
    BodySettings(),
    1,
)
BRICKS = develop(from_text({"C": "C addf B addl B"}), BodySettings(), 1)
# A random 9-joint robot that moves a lot (seed 13, as in tests/test_mujoco.py).
MOVER = develop(random_genotype(np.random.default_rng(13), GenotypeSettings()), BodySettings(), 3)


def _settings(engine: str, **changes: object) -> SimSettings:
    base: dict[str, object] = {"duration": 4.0, "capacity": 1000.0, "engine": engine}
    return SimSettings(**(base | {"power": "electrical"} | changes))  # type: ignore[arg-type]


def _by_hand(log: Log, joints: int, dt: float, recovered: bool = False) -> tuple[float, list[int]]:
    """The model's energy from the recorded steps: R = V / I_s, k_t = M_s / I_s, k_e =
    V / w_0; each servo draws min(V |I|, max(0, R I^2 + k_e I w)) with I = M / k_t at the
    mid-step speed w, plus the idle currents. ``recovered`` keeps regenerated power (what
    the model does not do). Also counts the steps that regenerate, that the supply
    bounds, and the others."""
    resistance, k_t, k_e = VOLTS / STALL_AMPS, STALL_TORQUE / STALL_AMPS, VOLTS / NO_LOAD
    previous = np.zeros(joints)
    energy, counts = 0.0, [0, 0, 0]
    for _, torques, velocities, _ in log.steps:
        current = np.asarray(torques) / k_t
        speed = (previous + np.asarray(velocities)) / 2
        previous = np.asarray(velocities)
        winding = resistance * current**2 + k_e * current * speed
        bound = VOLTS * np.abs(current)
        counts[0] += int((winding < 0).sum())
        counts[1] += int((winding > bound).sum())
        counts[2] += int(((winding >= 0) & (winding <= bound)).sum())
        drawn = np.minimum(winding, bound) if recovered else np.clip(winding, 0.0, bound)
        idle = VOLTS * (joints * IDLE_AMPS + CONTROLLER_AMPS)
        energy += (float(drawn.sum()) + idle) * dt
    return energy, counts


# --- the model, step by step -------------------------------------------------------------


def test_the_constants_come_from_the_datasheets_figures() -> None:
    servo = ServoModel()
    resistance, k_t = VOLTS / STALL_AMPS, STALL_TORQUE / STALL_AMPS
    assert servo.copper == pytest.approx(resistance / k_t**2, rel=1e-15)
    assert servo.emf == pytest.approx(VOLTS / NO_LOAD / k_t, rel=1e-15)
    assert servo.supply == pytest.approx(VOLTS / k_t, rel=1e-15)
    # At stall the copper losses are the whole supply's power: the two bounds meet.
    assert servo_power(STALL_TORQUE, 0.0, servo.copper, servo.emf, servo.supply) == (
        pytest.approx(VOLTS * STALL_AMPS, rel=1e-12)
    )
    assert servo.idle_power(9) == pytest.approx(VOLTS * (9 * IDLE_AMPS + CONTROLLER_AMPS))


def test_holding_costs_copper_losses_and_regenerated_power_is_not_recovered() -> None:
    servo = ServoModel()
    constants = (servo.copper, servo.emf, servo.supply)
    held = servo_power(0.1, 0.0, *constants)
    assert held == pytest.approx(VOLTS / STALL_AMPS * (0.1 * STALL_AMPS / STALL_TORQUE) ** 2)
    # Braking hard at speed: the winding would give power back; the servo takes 0.
    assert servo_power(0.05, -5.0, *constants) == 0.0
    assert servo_power(-0.05, 5.0, *constants) == 0.0
    # So a braking servo beside a holding one adds nothing to the step.
    dt, idle = 0.005, servo.idle_power(2)
    both = step_work([0.1, 0.05], [0.0, -5.0], [0.0, -5.0], dt, "electrical")
    assert both == pytest.approx((held + idle) * dt, rel=1e-12)
    # Driving fast at full torque would need more than the supply's voltage: V |I| at most.
    assert servo_power(STALL_TORQUE, 5.0, *constants) == pytest.approx(VOLTS * STALL_AMPS)
    # The paper's measure counts the held limb as nothing.
    assert step_work([0.1], [0.0], [0.0], dt) == 0.0


def test_zero_torque_draws_exactly_the_idle_power() -> None:
    servo = ServoModel(idle_current=0.02, controller_current=0.05)
    states = [(0.0, 1.5, (0.0,) * 6, 0.0)] * 4
    assert make_meter("electrical", servo)(states, [1.5] * 4) == servo.idle_power(4)
    assert servo.idle_power(4) == pytest.approx(4.8 * (4 * 0.02 + 0.05))


@pytest.mark.parametrize("joints", [0, 1, 9])
def test_the_block_meter_gives_the_per_step_meters_bits(joints: int) -> None:
    rng = np.random.default_rng(joints)
    rows = 60
    torques = rng.uniform(-0.2, 0.2, (rows, joints))
    torques[::7] = 0.0  # holding nothing
    velocities = rng.uniform(-6.0, 6.0, (rows, joints))
    start = rng.uniform(-1.0, 1.0, joints)
    servo = ServoModel(voltage=6.0, idle_current=0.004)
    drawn, totals = block_meter("electrical", torques, velocities, start, 0.25, servo)
    meter, carried, work = make_meter("electrical", servo), start.tolist(), 0.25
    for row in range(rows):
        states = [(0.0, v, (), tau) for tau, v in zip(torques[row], velocities[row], strict=True)]
        per_dt = meter(states, carried)
        work += per_dt
        assert drawn[row] == per_dt and totals[row] == work
    assert carried == velocities[-1].tolist()


# --- real robots on both engines -----------------------------------------------------------


@pytest.mark.parametrize("engine", ENGINES)
def test_holding_a_limb_against_gravity_costs_under_electrical_only(engine: str) -> None:
    urdf = to_urdf(HOLDER)
    electrical = simulate(Job(urdf, Still(1), _settings(engine)), log := Log())  # type: ignore[arg-type]
    positive = simulate(Job(urdf, Still(1), _settings(engine, power="positive")))  # type: ignore[arg-type]
    assert electrical.valid and positive.valid
    # The limb does not move, yet its hinge holds it: torque without speed.
    torques = np.array([step[1][0] for step in log.steps[100:]])
    speeds = np.array([step[2][0] for step in log.steps[100:]])
    assert np.abs(torques).min() > 0.003 and np.abs(speeds).max() < 0.05
    idle = VOLTS * (IDLE_AMPS + CONTROLLER_AMPS) * 4.0
    held = electrical.energy - idle
    assert held > 0.005  # copper losses of the held limb
    assert positive.energy < 1e-4  # the paper's measure: (almost) nothing
    assert held > 50 * positive.energy
    assert electrical.speed == positive.speed  # the measure only reads


@pytest.mark.parametrize("engine", ENGINES)
def test_each_engines_energy_is_the_model_by_hand(engine: str) -> None:
    settings = _settings(engine, duration=6.0)
    counts = np.zeros(3, dtype=int)
    for robot in (SWINGER, MOVER):
        log = Log()
        measured = simulate(Job.of(robot, settings), log)
        expected, branches = _by_hand(log, robot.body.joints, settings.timestep)
        counts += branches
        assert measured.valid and not measured.depleted
        assert measured.energy == pytest.approx(expected, rel=1e-9)
        recovered, _ = _by_hand(log, robot.body.joints, settings.timestep, recovered=True)
        assert recovered < expected - 0.002  # regeneration is left out, and it counts
        paper = simulate(Job.of(robot, _settings(engine, duration=6.0, power="positive")))
        assert paper.speed == measured.speed and paper.energy < measured.energy / 5
    # The runs go through every branch of the model: regenerating, bounded, in between.
    regenerating, bounded, between = counts
    assert regenerating > 100 and bounded > 10 and between > 1000


@pytest.mark.parametrize("engine", ENGINES)
def test_a_robot_without_servos_draws_the_controllers_idle_power(engine: str) -> None:
    log = Log()
    measured = simulate(Job.of(BRICKS, _settings(engine, duration=3.0)), log)
    assert measured.valid and BRICKS.body.joints == 0
    assert measured.energy == pytest.approx(VOLTS * CONTROLLER_AMPS * 3.0, rel=1e-9)
    assert len(log.steps) == 600 and all(step[1] == [] for step in log.steps)
    assert simulate(Job.of(BRICKS, _settings(engine, power="positive"))).energy == 0.0


@pytest.mark.parametrize("engine", ENGINES)
def test_idle_power_runs_the_battery_dry_on_time(engine: str) -> None:
    # 0.048 W from a 0.06 J battery: 1.25 s, that is 250 steps of 5 ms.
    measured = simulate(Job.of(BRICKS, _settings(engine, capacity=0.06)))
    assert measured.depleted and measured.remaining_charge == 0.0
    assert measured.lifetime == pytest.approx(1.25, abs=0.0051)


def test_mujocos_rollouts_and_plain_steps_give_the_same_bits() -> None:
    for robot in (SWINGER, BRICKS):
        job = Job.of(robot, _settings("mujoco", duration=3.0))
        assert simulate_mujoco(job) == simulate_mujoco(job, stepped=True)


def test_the_servo_constants_change_the_energy() -> None:
    job = Job.of(SWINGER, _settings("pybullet", duration=2.0))
    weaker = Job.of(SWINGER, _settings("pybullet", duration=2.0, electrical_stall_current=0.8))
    assert simulate(job).energy != simulate(weaker).energy
    assert job_key(job) != job_key(weaker)


# --- settings, stored configs, replay ------------------------------------------------------


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("electrical_voltage", 0.0),
        ("electrical_stall_torque", -0.1),
        ("electrical_stall_current", math.inf),
        ("electrical_no_load_speed", "fast"),
        ("electrical_idle_current", -0.001),
        ("electrical_controller_current", 11.0),
    ],
)
def test_bad_constants_name_their_key(key: str, value: object) -> None:
    with pytest.raises(ConfigError) as caught:
        SimSettings(power="electrical", **{key: value})  # type: ignore[arg-type]
    assert caught.value.key == key
    assert SimSettings(electrical_idle_current=0.0).servo_model.idle_current == 0.0


def _write_config(folder: Path, extra: str = "") -> Path:
    path = folder / "electrical.toml"
    path.write_text(
        "[protocol]\nseed = 3\nrepetitions = 1\n"
        "[protocol.evolution]\nmu = 4\nlam = 4\ngenerations = 1\n"
        "[protocol.body]\nmax_joints = 4\nmax_bricks = 4\n"
        '[protocol.simulation]\nduration = 2.0\ncapacity = 2.0\npower = "electrical"\n'
        f"electrical_idle_current = 0.008\n{extra}"
        '[experiments.battery]\nformulation = "nsga2"\n'
        '[experiments.battery-mujoco]\nformulation = "nsga2"\n'
        '[experiments.battery-mujoco.simulation]\nengine = "mujoco"\n'
    )
    return path


def test_a_bad_constant_in_the_file_is_one_line_naming_it(tmp_path: Path) -> None:
    config = _write_config(tmp_path, "electrical_stall_current = -1.0\n")
    db = tmp_path / "r.db"
    result = cli("evolve", "--config", config, "--db", db, "--workers", "0")
    assert_one_line(result, 2, "protocol.simulation.electrical_stall_current", "(0, 100] A")
    assert not db.exists()
    config = _write_config(tmp_path, "electrical_volts = 5.0\n")
    result = cli("evolve", "--config", config, "--db", db, "--workers", "0")
    assert_one_line(result, 2, "protocol.simulation.electrical_volts", "unknown key")


def test_the_constants_are_stored_only_under_the_electrical_measure(tmp_path: Path) -> None:
    (config,) = load_config(_write_config(tmp_path), experiments=["battery"])
    stored = config.science_dict()["simulation"]
    assert stored["power"] == "electrical" and stored["electrical_idle_current"] == 0.008
    assert stored["electrical_voltage"] == VOLTS
    assert ExperimentConfig.from_stored(config.science_dict()) == config
    # Any other measure stores (and hashes) what it did before the constants existed.
    overrides = {"simulation.power": "absolute"}
    (other,) = load_config(_write_config(tmp_path), experiments=["battery"], overrides=overrides)
    assert not any(key.startswith("electrical_") for key in other.science_dict()["simulation"])
    paper = SimSettings(duration=2.0)
    assert job_key(Job.of(SWINGER, paper)) == job_key(
        Job.of(SWINGER, SimSettings(duration=2.0, electrical_voltage=6.0))
    )
    # A stored config without them means the documented defaults.
    plain = config.science_dict()
    plain["simulation"] = {
        k: v for k, v in plain["simulation"].items() if not k.startswith("electrical_")
    }
    assert ExperimentConfig.from_stored(plain).simulation.servo_model == ServoModel()


def test_a_stored_electrical_experiment_replays_bit_for_bit(tmp_path: Path) -> None:
    db = tmp_path / "r.db"
    result = cli("evolve", "--config", _write_config(tmp_path), "--db", db, "--workers", "0")
    assert result.exit_code == 0, result.output
    with closing(sqlite3.connect(db)) as connection:
        rows = connection.execute("SELECT name, config FROM experiment").fetchall()
    for name, text in rows:
        simulation = json.loads(text)["simulation"]
        assert simulation["power"] == "electrical"
        assert simulation["electrical_idle_current"] == 0.008
        for by in ("speed", "charge"):
            args = ("replay", "--best", "--experiment", name, "--by", by, "--db", db, "--json")
            replayed = cli(*args)
            assert replayed.exit_code == 0, replayed.output
            document = json.loads(replayed.output)
            assert document["matched"] == document["checked"] > 0, document
            assert document["differences"] == []
            assert document["stored"]["energy"] > 0.0
