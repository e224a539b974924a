"""MuJoCo on evolved robots: the episode gives the bits it gave before its loop was made
leaner, under every power measure and servo model, recorded or not.

``tests/golden/mujoco_evolved.json`` holds what revolt gave (``outcomes()`` below, run on
the code before the change its header names) for a few robots of the evolved set
(``scripts/evolved.jsonl``) in short runs, some of them running the battery dry.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

# The engine's own modules first: MuJoCo chooses its OpenGL backend when it is imported.
pytest.importorskip("revolt.sim.mujoco_engine")

import mujoco
import numpy as np
from helpers import Log

from revolt.config import ExperimentConfig, load_config
from revolt.executors import EvalTask
from revolt.sim import Job, SimSettings
from revolt.sim.episode import servo_velocities, servo_velocity_list
from revolt.sim.mujoco_engine import simulate_mujoco

REPO = Path(__file__).resolve().parents[1]
GOLDEN = REPO / "tests" / "golden" / "mujoco_evolved.json"
ROBOTS = (0, 12, 24, 36, 48)  # rows of the set: 9, 4, 0, 9 and 5 joints
#: Simulation settings over the paper's protocol on MuJoCo: 3 s (three blocks of periods)
#: and a battery small enough that some robots run dry under every measure.
BASE = {"engine": "mujoco", "duration": 3.0, "capacity": 0.15}
VARIANTS: dict[str, dict[str, Any]] = {
    "positive": {},
    "absolute": {"power": "absolute", "capacity": 0.2},
    "original": {"power": "original", "capacity": 0.3},
    "electrical": {"power": "electrical", "capacity": 2.5},
    "per-joint": {"mujoco_reference": "per-joint"},
    "position": {"servo": "position", "capacity": 0.3},
}


def _config(change: dict[str, Any]) -> ExperimentConfig:
    config = load_config(REPO / "experiments.toml", "paper-mujoco")[0]
    settings = dataclasses.replace(SimSettings(), **{**BASE, **change})
    return dataclasses.replace(config, simulation=settings)


def _jobs(change: dict[str, Any]) -> list[Job]:
    lines = (REPO / "scripts" / "evolved.jsonl").read_text(encoding="utf-8").splitlines()[1:]
    rows = [json.loads(lines[i]) for i in ROBOTS]
    config = _config(change)
    tasks = [EvalTask.of(config, row["genotype"]) for row in rows]
    return [task.job(task.develop()) for task in tasks]


def _digest(log: Log) -> str:
    """Everything a recorder was told, as one hash (every float in its shortest repr)."""
    return hashlib.sha256(repr((log.controls, log.steps)).encode()).hexdigest()


def outcomes() -> dict[str, Any]:
    """Each variant's measures of each robot, and what a recorder saw of the first one."""
    result: dict[str, Any] = {}
    for name, change in VARIANTS.items():
        jobs = _jobs(change)
        log = Log()
        recorded = simulate_mujoco(jobs[0], log)
        result[name] = {
            "measures": [simulate_mujoco(job).to_dict() for job in jobs],
            "recorded": recorded.to_dict(),
            "recorder": _digest(log),
        }
    return result


@pytest.fixture(scope="module")
def golden() -> dict[str, Any]:
    data: dict[str, Any] = json.loads(GOLDEN.read_text(encoding="utf-8"))
    return data


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_evolved_robots_give_the_recorded_bits(golden: dict[str, Any], variant: str) -> None:
    expected = golden["outcomes"][variant]
    jobs = _jobs(VARIANTS[variant])
    measures = [simulate_mujoco(job).to_dict() for job in jobs]
    assert measures == expected["measures"]
    log = Log()
    assert simulate_mujoco(jobs[0], log).to_dict() == expected["recorded"] == measures[0]
    assert _digest(log) == expected["recorder"]


def test_the_golden_runs_cover_running_dry_and_every_body_size(golden: dict[str, Any]) -> None:
    for variant in VARIANTS:
        measures = golden["outcomes"][variant]["measures"]
        assert any(m["depleted"] for m in measures), variant
        assert any(not m["depleted"] and m["valid"] for m in measures), variant
    joints = {job.urdf.count('type="revolute"') for job in _jobs({})}
    assert len(joints) >= 3 and 0 in joints


def test_evolved_robots_give_the_same_bits_stepped_by_hand() -> None:
    for job in _jobs({"duration": 1.0}):
        assert simulate_mujoco(job) == simulate_mujoco(job, stepped=True)


def _timed() -> bool:
    """Whether MuJoCo's timers measure anything now."""
    model = mujoco.MjModel.from_xml_string("<mujoco/>")
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data)
    return bool(data.timer[mujoco.mjtTimer.mjTIMER_STEP].duration > 0.0)


def test_a_clock_someone_set_keeps_timing_and_changes_no_bit() -> None:
    job = _jobs({"duration": 0.5})[1]
    timing = _timed()
    plain = simulate_mujoco(job)
    assert _timed() == timing  # the timers are as the episode found them
    ticks: list[float] = []

    def clock() -> float:
        ticks.append(0.0)
        return float(len(ticks))

    mujoco.set_mjcb_time(clock)
    try:
        timed = simulate_mujoco(job)
    finally:
        mujoco.set_mjcb_time(None)
    assert timed == plain
    assert len(ticks) > 100  # MuJoCo's timers read the clock while the episode ran


def test_the_float_servo_gives_numpys_bits_on_edge_values() -> None:
    rng = np.random.default_rng(3)
    special = [math.nan, math.inf, -math.inf, 0.0, -0.0, 1.0 / 0.9, -1.0 / 0.9, 5e-324, 1e308]
    wanted = np.concatenate([rng.normal(0.0, 2.0, 500), special, special])
    angles = np.concatenate([rng.normal(0.0, 2.0, 500), [0.0] * len(special), special[::-1]])
    for settings in (SimSettings(), SimSettings(servo_gain=3.0, servo_speed=0.25)):
        with np.errstate(all="ignore"):  # inf - inf and 1e308 x 3 on purpose
            expected = servo_velocities(wanted, angles, settings)
        got = servo_velocity_list(
            wanted.tolist(), angles.tolist(), settings.servo_gain, settings.servo_speed
        )
        assert np.array(got).tobytes() == expected.tobytes()


def test_the_ab_script_times_two_trees_in_one_process_to_the_same_bits() -> None:
    script = REPO / "scripts" / "mujoco_ab.py"
    args = ["--base", str(REPO), "--robots", "2", "--rounds", "1", "--duration", "0.5"]
    done = subprocess.run(
        [sys.executable, str(script), *args], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["identical"] and result["robots"] == 2
    assert set(result["cpu_s_per_eval"]) == {"base", "this"} and result["this_over_base"] > 0.0
