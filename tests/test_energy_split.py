"""Where the electrical energy goes: idle, holding a joint still, moving (a diagnostic).

The split is checked by hand on a made-up series, on real robots of both engines (a limb
held against gravity is all holding; the parts add up to what ``power="electrical"``
charges), on stored robots by replay, and through ``revolt replay --energy-split``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from helpers import Log, Still, assert_one_line, cli

from revolt.body import BodySettings, develop, to_urdf
from revolt.genotype import GenotypeSettings, from_text, random_genotype
from revolt.replay import HOLDING_SPEED, SplitRecorder, energy_split, prepare, split_run
from revolt.sim import Job, SimSettings, simulate
from revolt.sim.battery import ServoModel, electrical_split
from revolt.store import open_store

ENGINES = ["pybullet", "mujoco"]
# The datasheet's figures (docs/FIDELITY.md), written out again on purpose.
VOLTS, STALL_TORQUE, STALL_AMPS, NO_LOAD = 4.8, 0.17658, 0.65, math.radians(60) / 0.1
IDLE_AMPS, CONTROLLER_AMPS = 0.006, 0.010
# A brick held out on a lifting hinge at its zero angle: gravity pulls, nothing moves.
HOLDER = develop(from_text({"C": "C addf AJ1(2, 1, 10) addf B"}), BodySettings(), 1)
BRICKS = develop(from_text({"C": "C addf B addl B"}), BodySettings(), 1)
# A random 9-joint robot that moves a lot (seed 13, as in tests/test_mujoco.py).
MOVER = develop(random_genotype(np.random.default_rng(13), GenotypeSettings()), BodySettings(), 3)


def _settings(engine: str, power: str = "electrical", **changes: object) -> SimSettings:
    base: dict[str, object] = {"duration": 4.0, "capacity": 1000.0, "engine": engine}
    return SimSettings(**(base | {"power": power} | changes))  # type: ignore[arg-type]


def _drawn(tau: float, speed: float) -> float:
    """One servo's power by hand: min(V |I|, max(0, R I^2 + k_e I w)), I = tau / k_t."""
    current = tau / (STALL_TORQUE / STALL_AMPS)
    winding = VOLTS / STALL_AMPS * current**2 + VOLTS / NO_LOAD * current * speed
    return min(VOLTS * abs(current), max(0.0, winding))


def _split_of(job: Job) -> tuple[float, float, float, float]:
    """The job's energy under its measure and its split's idle, holding, moving (J)."""
    recorder = SplitRecorder(job.settings)
    measured = simulate(job, recorder)
    recorder.finish(measured)
    split = recorder.split
    assert split is not None
    assert measured == simulate(job)  # watching changes nothing
    return measured.energy, split.idle, split.holding, split.moving


# --- the pure function, by hand ------------------------------------------------------------


def test_a_made_up_series_splits_as_computed_by_hand() -> None:
    dt = 0.01
    # Two servos, three steps, from rest. End-of-step velocities; the split reads the
    # mid-step ones: servo 0 at 0, 0.05 and exactly 0.1 rad/s, servo 1 at 1, 2, -5.
    torques = np.array([[0.1, 0.0], [0.1, 0.05], [0.05, 0.05]])
    velocities = np.array([[0.0, 2.0], [0.1, 2.0], [0.1, -12.0]])
    split = electrical_split(torques, velocities, dt)
    # Servo 0 holds on steps 1 and 2 (slower than 0.1 rad/s) and moves on step 3 (0.1 is
    # not below 0.1); servo 1 holds nothing on step 1, moves on step 2 and brakes on step 3
    # (the winding would give power back: 0).
    holding = (_drawn(0.1, 0.0) + _drawn(0.1, 0.05)) * dt
    moving = (_drawn(0.05, 0.1) + _drawn(0.05, 2.0) + _drawn(0.05, -5.0)) * dt
    assert _drawn(0.05, -5.0) == 0.0 and _drawn(0.1, 0.0) > 0.0
    idle = VOLTS * (2 * IDLE_AMPS + CONTROLLER_AMPS) * 3 * dt
    assert split.holding == pytest.approx(holding, rel=1e-12)
    assert split.moving == pytest.approx(moving, rel=1e-12)
    assert split.idle == pytest.approx(idle, rel=1e-12)
    assert split.total == pytest.approx(holding + moving + idle, rel=1e-12)
    shares = split.shares()
    assert sum(shares.values()) == pytest.approx(1.0) and shares["holding"] > 0.0
    # A higher threshold makes servo 0's third step holding too.
    wider = electrical_split(torques, velocities, dt, threshold=0.2)
    assert wider.holding == pytest.approx(holding + _drawn(0.05, 0.1) * dt, rel=1e-12)
    assert wider.total == pytest.approx(split.total, rel=1e-12)


def test_the_servo_constants_and_an_empty_run() -> None:
    torques, velocities = np.full((5, 1), 0.1), np.zeros((5, 1))
    weaker = electrical_split(torques, velocities, 0.005, ServoModel(stall_current=0.8))
    assert weaker.holding != electrical_split(torques, velocities, 0.005).holding
    nothing = electrical_split(np.zeros((0, 3)), np.zeros((0, 3)), 0.005)
    assert nothing.total == 0.0 and all(math.isnan(v) for v in nothing.shares().values())


# --- real robots on both engines -----------------------------------------------------------


@pytest.mark.parametrize("engine", ENGINES)
def test_a_limb_held_against_gravity_is_holding_not_moving(engine: str) -> None:
    for power in ("electrical", "positive"):
        job = Job(to_urdf(HOLDER), Still(1), _settings(engine, power))  # type: ignore[arg-type]
        _, idle, holding, moving = _split_of(job)
        # The hinge holds the brick out for 4 s: copper losses at (nearly) zero speed.
        assert holding > 0.005 and moving <= 0.01 * holding, (power, holding, moving)
        assert idle == pytest.approx(VOLTS * (IDLE_AMPS + CONTROLLER_AMPS) * 4.0, rel=1e-12)


@pytest.mark.parametrize("engine", ENGINES)
def test_the_parts_add_up_to_what_the_electrical_measure_charges(engine: str) -> None:
    for robot in (HOLDER, MOVER):
        electrical = Job.of(robot, _settings(engine, duration=3.0))
        energy, idle, holding, moving = _split_of(electrical)
        # To rounding: the measure adds step by step, the split part by part.
        assert idle + holding + moving == pytest.approx(energy, rel=1e-12)
        # The paper's measure runs the same episode: the same split, other energy.
        positive = Job.of(robot, _settings(engine, "positive", duration=3.0))
        paper, *parts = _split_of(positive)
        assert parts == [idle, holding, moving] and paper < energy / 5
    # The mover moves most of the time, and holds some of it too.
    assert moving > 2 * holding > 0.0


@pytest.mark.parametrize("engine", ENGINES)
def test_a_robot_without_servos_draws_the_controllers_idle_current(engine: str) -> None:
    for power in ("electrical", "positive"):
        job = Job.of(BRICKS, _settings(engine, power, duration=3.0))
        log = Log()
        simulate(job, log)
        _, idle, holding, moving = _split_of(job)
        assert holding == moving == 0.0
        assert idle == pytest.approx(VOLTS * CONTROLLER_AMPS * 3.0, rel=1e-12)
        # Only the electrical measure meters a robot without servos step by step.
        assert len(log.steps) == (600 if power == "electrical" else 0)


# --- stored robots, by replay ------------------------------------------------------------


def _config(folder: Path) -> Path:
    path = folder / "split.toml"
    path.write_text(
        "[protocol]\nseed = 5\nrepetitions = 1\n"
        "[protocol.evolution]\nmu = 4\nlam = 4\ngenerations = 1\n"
        "[protocol.body]\nmax_joints = 4\nmax_bricks = 4\n"
        '[protocol.simulation]\nduration = 2.0\ncapacity = 50.0\npower = "electrical"\n'
        '[experiments.battery]\nformulation = "nsga2"\n'
        '[experiments.battery-mujoco]\nformulation = "nsga2"\n'
        '[experiments.battery-mujoco.simulation]\nengine = "mujoco"\n'
    )
    return path


@pytest.fixture(scope="module")
def electrical_db(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny evolution under the electrical measure, on both engines."""
    folder = tmp_path_factory.mktemp("split")
    db = folder / "r.db"
    result = cli("evolve", "--config", _config(folder), "--db", db, "--workers", "0", "--quiet")
    assert result.exit_code == 0, result.output
    return db


def _robot_ids(db: Path) -> list[str]:
    """Every stored robot that was a member of a generation, once, in order."""
    with open_store(db, create=False) as store:
        population = store.population_frame()
    return list(dict.fromkeys(population["robot_id"].astype(str)))


def test_stored_electrical_robots_split_into_their_stored_energy(electrical_db: Path) -> None:
    ids = _robot_ids(electrical_db)
    with open_store(electrical_db, create=False) as store:
        splits = energy_split(store, ids)
        records = {robot_id: store.robot(robot_id) for robot_id in ids}
    assert list(splits) == ids and {r.experiment.name for r in records.values()} == {
        "battery",
        "battery-mujoco",
    }
    compared = 0
    for robot_id, split in splits.items():
        measures = records[robot_id].row.measures
        if measures.valid and not measures.depleted:
            assert split.total == pytest.approx(measures.energy, rel=1e-12), robot_id
            compared += 1
        assert split.threshold == HOLDING_SPEED
    assert compared >= len(ids) // 2
    # Robots with one genotype share a run, so they were simulated once; each is its own.
    robot_id = ids[-1]
    _, alone = split_run(prepare(records[robot_id]))
    assert alone == splits[robot_id]


def test_the_tiny_evolutions_robots_split_whatever_their_measure(tiny_evolved_db: Path) -> None:
    ids = _robot_ids(tiny_evolved_db)[:6]
    with open_store(tiny_evolved_db, create=False) as store:
        splits = energy_split(store, ids)
        rows = {robot_id: store.robot(robot_id).row for robot_id in ids}
        assert store.robot(ids[0]).config.simulation.power == "positive"
    for robot_id, split in splits.items():
        joints, lifetime = rows[robot_id].descriptors["joints"], rows[robot_id].measures.lifetime
        idle = VOLTS * (joints * IDLE_AMPS + CONTROLLER_AMPS) * lifetime
        assert split.idle == pytest.approx(idle, rel=1e-12)
        # A robot with servos draws more than their idle currents; one without, nothing more.
        assert (split.total > split.idle) == (joints > 0), robot_id


# --- the command line --------------------------------------------------------------------


def test_replay_energy_split_prints_the_parts_and_shares(tiny_evolved_db: Path) -> None:
    args = ("replay", "--best", "--experiment", "battery", "--db", tiny_evolved_db)
    shown = cli(*args, "--energy-split")
    assert shown.exit_code == 0, shown.output
    for fragment in ("holding (< 0.1 rad/s)", "moving", "idle", "a diagnostic", "'positive'"):
        assert fragment in shown.output, shown.output
    document = json.loads(cli(*args, "--energy-split", "--holding-speed", "0.5", "--json").output)
    split = document["energy_split"]
    assert document["matched"] is True and split["power"] == "positive"
    parts = split["idle"] + split["holding"] + split["moving"]
    assert split["total"] == pytest.approx(parts, rel=1e-15) and split["holding_speed"] == 0.5
    shares = split["idle_share"] + split["holding_share"] + split["moving_share"]
    assert shares == pytest.approx(1.0)
    joints = document["descriptors"]["joints"]
    idle = VOLTS * (joints * IDLE_AMPS + CONTROLLER_AMPS) * document["replayed"]["lifetime"]
    assert split["idle"] == pytest.approx(idle, rel=1e-12)
    # Without the flag the document is what it was.
    assert "energy_split" not in json.loads(cli(*args, "--json").output)


def test_replay_energy_split_errors_are_one_line(tiny_evolved_db: Path) -> None:
    db = ("--db", tiny_evolved_db)
    missing = cli("replay", "battery-r9-g9-i9", *db, "--energy-split")
    assert_one_line(missing, 2, "no robot 'battery-r9-g9-i9'")
    alone = cli("replay", "battery-r0-g0-i0", *db, "--holding-speed", "0.2")
    assert_one_line(alone, 2, "--holding-speed", "--energy-split")
