"""Tasks and terrains (``[task]``): their measures, both engines' ground, the whole CLI path."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
from helpers import REPO, Log, assert_one_line, cli

from revolt.analysis import load_analysis, make_figure, make_table
from revolt.analysis.data import select_experiments
from revolt.config import ExperimentConfig, load_config
from revolt.executors.cache import job_key
from revolt.executors.task import EvalTask
from revolt.genotype import random_genotype, to_json
from revolt.measures import TASK_MEASURES, Measures
from revolt.sim import Job, SimSettings, simulate
from revolt.sim.bullet import pb
from revolt.sim.mujoco_engine import simulate_mujoco
from revolt.sim.mujoco_model import compile_robot
from revolt.sim.pybullet_engine import World
from revolt.sim.pybullet_viewer import BulletViewer
from revolt.sim.scoring import speed_cm_s
from revolt.sim.tasks import (
    TaskSettings,
    directed_cm_s,
    distance_gained_cm,
    distance_left_cm,
)
from revolt.sim.terrain import (
    _bullet_data,
    _grid,
    _mujoco_data,
    add_to_bullet,
    clearance,
    heights,
    surface_height,
)
from revolt.store import open_store

ROUGH = TaskSettings(terrain="rough", amplitude=0.03, cell=0.1, terrain_size=4.0, terrain_seed=7)


# --- the measures, by hand -----------------------------------------------------------------


def test_directed_speed_is_the_projection_on_the_heading() -> None:
    start, end = (1.0, 2.0, 0.1), (1.3, 2.4, 0.1)  # 0.3 m along x, 0.4 m along y
    assert directed_cm_s(start, end, 10.0, 0.0) == pytest.approx(3.0)
    assert directed_cm_s(start, end, 10.0, 90.0) == pytest.approx(4.0)
    assert directed_cm_s(start, end, 10.0, 180.0) == pytest.approx(-3.0)
    along = math.degrees(math.atan2(0.4, 0.3))  # straight along the path: the whole 5 cm/s
    assert directed_cm_s(start, end, 10.0, along) == pytest.approx(5.0)
    assert directed_cm_s(start, end, 10.0, along + 90.0) == pytest.approx(0.0, abs=1e-12)
    assert directed_cm_s(start, end, 0.0, 0.0) == 0.0


def test_target_distance_left_and_gained_by_hand() -> None:
    start, end = (0.5, 0.5, 0.0), (0.8, 0.9, 0.0)
    target = (0.6, 0.8)  # relative to the start: 1 m away, the end 0.3 x 0.4 = 0.5 m short
    assert distance_left_cm(start, end, target) == pytest.approx(50.0)
    assert distance_gained_cm(start, end, target) == pytest.approx(50.0)
    assert distance_gained_cm(start, start, target) == pytest.approx(0.0)
    away = (0.5 - 0.6, 0.5 - 0.8, 0.0)  # 1 m the other way: 2 m left, 1 m lost
    assert distance_left_cm(start, away, target) == pytest.approx(200.0)
    assert distance_gained_cm(start, away, target) == pytest.approx(-100.0)


def test_each_task_declares_its_measure_once() -> None:
    assert set(TASK_MEASURES) == {"speed", "directed", "target"}
    assert TASK_MEASURES["speed"].axis == "Speed (cm/s)"
    assert (TASK_MEASURES["directed"].unit, TASK_MEASURES["directed"].direction) == ("cm/s", "max")
    target = TASK_MEASURES["target"]
    assert (target.name, target.unit, target.direction) == ("distance_left", "cm", "min")
    assert target.axis == "Distance gained toward the target (cm)"


# --- on real robots ------------------------------------------------------------------------


def _task(config: ExperimentConfig, task: TaskSettings, engine: str, seed: int) -> EvalTask:
    genotype = to_json(random_genotype(np.random.default_rng(seed), config.genotype))
    simulation = dataclasses.replace(config.simulation, engine=engine)
    return EvalTask(genotype, config.genotype, config.body, simulation, task)


def _run(task: EvalTask) -> tuple[Measures, tuple[float, ...]]:
    """The measures and the core's start pose (the first control's) of a recorded run."""
    log = Log()
    measures = simulate(task.job(task.develop()), log)
    return measures, tuple(log.controls[0][1])


@pytest.fixture(scope="module")
def quick() -> ExperimentConfig:
    return load_config(REPO / "experiments.toml", "quick", ["battery"])[0]


@pytest.mark.parametrize("engine", ["pybullet", "mujoco"])
def test_directed_and_target_on_a_real_robot_match_its_stored_pose(
    quick: ExperimentConfig, engine: str
) -> None:
    paper, start = _run(_task(quick, TaskSettings(), engine, 3))
    assert paper.valid and paper.speed > 0.05
    seconds = paper.lifetime
    assert paper.speed == speed_cm_s(start, paper.final_pose, seconds)
    path = math.degrees(math.atan2(paper.final_pose[1] - start[1], paper.final_pose[0] - start[0]))
    for heading in (0.0, 90.0, path, path + 180.0):
        directed, again = _run(
            _task(quick, TaskSettings(kind="directed", heading=heading), engine, 3)
        )
        # The same run (the task changes only what is measured): the same pose, to the bit.
        assert directed.final_pose == paper.final_pose and again == start
        assert directed.speed == directed_cm_s(start, directed.final_pose, seconds, heading)
    # Along the path the speed along the heading is the whole speed, backwards its negative.
    along = _run(_task(quick, TaskSettings(kind="directed", heading=path), engine, 3))[0]
    assert along.speed == pytest.approx(paper.speed, rel=1e-9)
    goal = (0.3, -0.2)
    target, _ = _run(_task(quick, TaskSettings(kind="target", target=goal), engine, 3))
    left = distance_left_cm(start, target.final_pose, goal)
    assert target.speed == pytest.approx(100.0 * math.hypot(*goal) - left, abs=1e-9)
    assert left == pytest.approx(
        100.0
        * math.hypot(
            start[0] + goal[0] - paper.final_pose[0], start[1] + goal[1] - paper.final_pose[1]
        )
    )


def test_the_paper_task_keeps_its_cache_key_and_others_get_their_own(
    quick: ExperimentConfig,
) -> None:
    task = _task(quick, TaskSettings(), "pybullet", 3)
    robot = task.develop()
    paper = Job.of(robot, quick.simulation)
    assert job_key(task.job(robot)) == job_key(paper)
    directed = dataclasses.replace(task, task=TaskSettings(kind="directed"))
    rough = dataclasses.replace(task, task=ROUGH)
    keys = {job_key(paper), job_key(directed.job(robot)), job_key(rough.job(robot))}
    assert len(keys) == 3


# --- the terrain ---------------------------------------------------------------------------


def test_the_heightfield_is_a_pure_function_of_its_seed() -> None:
    first = np.array(heights(ROUGH))
    _grid.cache_clear()
    again = heights(ROUGH)
    assert again is not first and np.array_equal(first, again)
    other = heights(dataclasses.replace(ROUGH, terrain_seed=8))
    assert first.shape == other.shape == (41, 41) and not np.array_equal(first, other)
    assert first.max() <= ROUGH.amplitude and first.min() == 0.0
    assert not first[0].any() and not first[:, -1].any()  # level with the plane at its border
    assert heights(TaskSettings()).shape == (1, 1) and clearance(TaskSettings(), "") == 0.0
    # The engines' forms of the grid are built once per task (an equal task finds them).
    again_task = dataclasses.replace(ROUGH)
    assert _bullet_data(again_task) is _bullet_data(ROUGH) == tuple(first.ravel())
    turned = tuple((np.rot90(first) / first.max()).ravel())
    assert _mujoco_data(again_task) is _mujoco_data(ROUGH) == turned


def _bullet_heights(points: np.ndarray, task: TaskSettings) -> list[float]:
    world = World(pb.DIRECT)  # its own scratch folder: the process's world keeps its own
    try:
        world.reset(_task_settings())
        add_to_bullet(world.client, task, 1.0)
        starts = [(x, y, 1.0) for x, y in points]
        ends = [(x, y, -1.0) for x, y in points]
        hits = pb.rayTestBatch(starts, ends, physicsClientId=world.client)
        return [float(hit[3][2]) for hit in hits]
    finally:
        world.close()


def _task_settings() -> SimSettings:
    return load_config(REPO / "experiments.toml", "tiny", ["battery"])[0].simulation


def _mujoco_heights(points: np.ndarray, task: TaskSettings, urdf: str) -> list[float]:
    robot = compile_robot(urdf, _task_settings(), task=task)
    model = robot.model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    out = []
    for x, y in points:
        geom = np.zeros(1, dtype=np.int32)
        # Static geoms only: the ground and the terrain, never the robot.
        distance = mujoco.mj_ray(
            model, data, np.array([x, y, 1.0]), np.array([0.0, 0.0, -1.0]), None, 1, -1, geom
        )
        out.append(1.0 - float(distance))
    return out


def test_both_engines_see_the_same_surface(quick: ExperimentConfig) -> None:
    task = _task(quick, TaskSettings(), "pybullet", 3)
    urdf = task.job(task.develop()).urdf
    rng = np.random.default_rng(0)
    points = rng.uniform(-2.2, 2.2, size=(300, 2))  # inside the field, and over its edge
    points = points[np.hypot(points[:, 0], points[:, 1]) > 0.6]  # away from the robot
    expected = [surface_height(ROUGH, x, y) for x, y in points]
    bullet = _bullet_heights(points, ROUGH)
    muj = _mujoco_heights(points, ROUGH, urdf)
    assert max(expected) > 0.02  # the rays do meet bumps
    np.testing.assert_allclose(bullet, expected, atol=1e-6)
    np.testing.assert_allclose(muj, expected, atol=1e-6)


@pytest.mark.parametrize("engine", ["pybullet", "mujoco"])
def test_the_robot_is_dropped_clear_of_the_terrain(quick: ExperimentConfig, engine: str) -> None:
    flat = _task(quick, TaskSettings(), engine, 3)
    rough = dataclasses.replace(flat, task=ROUGH)
    lift = clearance(ROUGH, flat.job(flat.develop()).urdf)
    assert 0.0 < lift <= ROUGH.amplitude
    start_flat = _run(flat)[1]
    start_rough = _run(rough)[1]
    assert start_rough[2] - start_flat[2] == pytest.approx(lift, abs=1e-9)
    assert start_rough[:2] == pytest.approx(start_flat[:2], abs=1e-9)


# --- config --------------------------------------------------------------------------------


def _config_with(tmp_path: Path, extra: str) -> Path:
    text = (REPO / "experiments.toml").read_text() + "\n" + extra
    path = tmp_path / "experiments.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("extra", "key"),
    [
        ('[experiments.battery.task]\nkind = "sprint"', "experiments.battery.task.kind"),
        ("[experiments.battery.task]\nheadng = 3.0", "experiments.battery.task.headng"),
        ('[profiles.tiny.task]\nterrain = "hilly"', "profiles.tiny.task.terrain"),
        ("[profiles.tiny.task]\namplitude = -0.1", "profiles.tiny.task.amplitude"),
        ("[profiles.tiny.task]\ntarget = [0.5, 5000.0]", "profiles.tiny.task.target"),
        ("[profiles.tiny.task]\ncell = 0.0001", "profiles.tiny.task.cell"),
        (
            '[experiments.baseline.task]\nkind = "target"\ntarget = [0.0, 0.0]',
            "experiments.baseline.task.target",
        ),
    ],
)
def test_a_bad_task_key_is_one_line_naming_it(tmp_path: Path, extra: str, key: str) -> None:
    config = _config_with(tmp_path, extra)
    db = tmp_path / "x.db"
    result = cli("evolve", "--config", config, "--profile", "tiny", "--db", db, "--quiet")
    assert_one_line(result, 2, key)
    assert not db.exists()


def test_a_stored_config_without_a_task_is_the_paper_task(quick: ExperimentConfig) -> None:
    stored = quick.science_dict()
    assert "task" not in stored  # the paper's task is not written
    assert ExperimentConfig.from_stored(stored).task == TaskSettings()
    directed = dataclasses.replace(quick, task=TaskSettings(kind="directed", heading=30.0))
    again = ExperimentConfig.from_stored(json.loads(json.dumps(directed.science_dict())))
    assert again.task == directed.task and again == directed


# --- the whole path: evolve, replay, analyze -------------------------------------------------

EXPERIMENTS = """
[experiments.directed]
formulation = "nsga2"
optional = true

[experiments.directed.task]
kind = "directed"
heading = 45.0

[experiments.rough]
formulation = "speed"
optional = true

[experiments.rough.task]
terrain = "rough"
amplitude = 0.03
cell = 0.1
terrain_size = 4.0
terrain_seed = 7
"""


@pytest.fixture(scope="module")
def evolved(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("tasks")
    config = _config_with(folder, EXPERIMENTS)
    db = folder / "tasks.db"
    args = ["evolve", "--config", config, "--profile", "tiny", "--db", db, "--quiet"]
    result = cli(*args, "--experiment", "directed", "--experiment", "rough", "--workers", "0")
    assert result.exit_code == 0, result.output
    return db


def test_replay_reproduces_each_task_measure(evolved: Path) -> None:
    with open_store(evolved, create=False) as store:
        members = store.population_frame()
    for experiment in ("directed", "rough"):
        mine = members[members.experiment == experiment].sort_values("energy")
        robot = str(mine.iloc[-1]["robot_id"])
        result = cli("replay", robot, "--db", evolved, "--json")
        assert result.exit_code == 0, result.output
        report = json.loads(result.output)
        assert report["differences"] == [] and report["checked"]
        assert report["replayed"]["speed"] == report["stored"]["speed"]
        with open_store(evolved, create=False) as store:
            task = store.robot(robot).config.task  # stored with the experiment
        assert (task.kind, task.terrain) == (
            ("directed", "flat") if experiment == "directed" else ("speed", "rough")
        )


def test_analyze_labels_the_task_and_draws_the_terrain(evolved: Path, tmp_path: Path) -> None:
    result = cli("analyze", "--db", evolved, "--all", "--out", tmp_path, "--no-videos")
    assert result.exit_code == 0, result.output
    report = (tmp_path / "report.md").read_text()
    assert "### terrain" in report and (tmp_path / "terrain.png").exists()
    assert (tmp_path / "terrain.csv").read_text().startswith("experiments,x,y,height")
    html = tmp_path / "html"
    args = ("analyze", "--db", evolved, "--all", "--format", "html", "--out", html)
    result = cli(*args, "--no-videos")
    assert result.exit_code == 0, result.output
    assert 'id="figure-terrain"' in (html / "report.html").read_text()
    with open_store(evolved, create=False) as store:
        data = load_analysis(store)
    only = select_experiments(data, ["directed"])
    axes = make_figure("pareto", only).figure.axes[0]
    assert axes.get_xlabel() == "Speed along the heading (cm/s)"
    hypervolume = make_figure("hypervolume", only).figure.axes[0]
    assert hypervolume.get_ylabel() == "Hypervolume (cm/s x J)"
    findings = make_table("findings", data).legend[0]
    assert "speed: median task objective (speed along the heading, speed)" in findings
    both = make_figure("pareto", data).figure.axes[0]
    assert both.get_xlabel() == "Task objective (speed along the heading, speed)"


def test_the_viewer_mirrors_a_rough_run_on_the_same_ground(quick: ExperimentConfig) -> None:
    task = dataclasses.replace(_task(quick, ROUGH, "pybullet", 3), simulation=_task_settings())
    job = task.job(task.develop())
    viewer = BulletViewer(job.urdf, job.settings, window=False, realtime=False, task=ROUGH)
    try:
        measures = simulate(job, viewer)
        viewer.finish(measures)
        final = viewer.pose()
        hit = pb.rayTest(
            (1.05, -0.72, 1.0), (1.05, -0.72, -1.0), physicsClientId=viewer.world.client
        )
    finally:
        viewer.close()
    assert final == pytest.approx(measures.final_pose, abs=1e-12)
    ground = surface_height(ROUGH, 1.05, -0.72)
    assert ground > 0.0 and hit[0][3][2] == pytest.approx(ground, abs=1e-6)


def test_mujoco_rolls_out_a_rough_directed_run_as_mj_step_does(quick: ExperimentConfig) -> None:
    goal = dataclasses.replace(ROUGH, kind="directed", heading=30.0)
    task = _task(quick, goal, "mujoco", 5)
    job = task.job(task.develop())
    rolled, stepped = simulate_mujoco(job), simulate_mujoco(job, stepped=True)
    assert rolled.valid and rolled == stepped
    assert simulate(job) == rolled  # the engine's batch path, as evolution runs it


# --- a target's threshold is a distance left ------------------------------------------------


@pytest.fixture(scope="module")
def target_db(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny profile's two experiments asked to reach a point 50 cm ahead."""
    folder = tmp_path_factory.mktemp("target")
    config = _config_with(folder, '[profiles.tiny.task]\nkind = "target"\ntarget = [0.5, 0.0]')
    db = folder / "target.db"
    args = ["evolve", "--config", config, "--profile", "tiny", "--db", db, "--quiet"]
    result = cli(*args, "--workers", "0")
    assert result.exit_code == 0, result.output
    return db


def _threshold_table(db: Path, threshold: str) -> dict[str, object]:
    args = ("analyze", "--db", db, "--table", "speed-threshold", "--json")
    result = cli(*args, "--threshold", threshold)
    assert result.exit_code == 0, result.output
    document: dict[str, object] = json.loads(result.output)
    return document


def test_a_target_threshold_is_the_distance_left_in_cm(target_db: Path) -> None:
    with open_store(target_db, create=False) as store:
        population = store.population_frame()
    final = population[population["generation"] == population["generation"].max()]
    final = final[final["valid"].astype(bool)]
    left = 50.0 - final["speed"].astype(float)  # the objective is the distance gained
    line = float(left.median())
    document = _threshold_table(target_db, f"{line!r}")
    assert f"ending with less than {line:.4g} cm left to the target" in str(document["title"])
    rows = document["rows"]
    assert isinstance(rows, list)
    counted = {row["experiment"]: row["robots"] for row in rows}
    for name, robots in final.groupby("experiment"):
        assert counted[name] == int((50.0 - robots["speed"] < line).sum()), name
    # Read as a speed the same number would count nothing: no robot gains that many cm/s.
    assert sum(counted.values()) > 0 and (final["speed"] < line).all()
    quantile = _threshold_table(target_db, "q0.5")
    assert "distances gained toward the target" in str(quantile["title"])


def test_a_target_threshold_that_is_not_a_distance_is_one_line(target_db: Path) -> None:
    args = ("analyze", "--db", target_db, "--table", "speed-threshold", "--threshold")
    assert_one_line(cli(*args, "paper"), 2, "not a speed", "cm left to the target")
    assert_one_line(cli(*args, "-1"), 2, "0 cm or more")
