"""`revolt replay` through the real CLI group (and once as its own process)."""

from __future__ import annotations

import json
import os
import sqlite3
import subprocess
import sys
from contextlib import closing
from pathlib import Path
from typing import Any

import imageio.v3 as iio
import pandas as pd
import pybullet as pb
import pytest
from click.testing import CliRunner, Result
from PIL import Image

from revolt.cli import cli
from revolt.store import open_store

REPO = Path(__file__).resolve().parents[1]
EXPERIMENTS_TOML = REPO / "experiments.toml"
REVOLT = Path(sys.executable).with_name("revolt")


@pytest.fixture(scope="module")
def evolved_db(tiny_evolved_db: Path) -> Path:
    """Both experiments under the tiny profile, evolved by `revolt evolve` (2 s runs).

    The evolution is shared by the whole test run (tests/conftest.py): a test that
    changes the database works on a copy.
    """
    return tiny_evolved_db


@pytest.fixture(scope="module")
def members(evolved_db: Path) -> pd.DataFrame:
    with open_store(evolved_db, create=False) as store:
        return store.population_frame()


@pytest.fixture(scope="module")
def mover(members: pd.DataFrame) -> str:
    """The id of the robot that used the most energy (it has joints and moves)."""
    return str(members.sort_values("energy").iloc[-1]["robot_id"])


def _replay(*args: str, env: dict[str, str] | None = None) -> Result:
    return CliRunner().invoke(cli, ["replay", *args], env=env)


def _one_line_error(result: Result, code: int, *needles: str) -> None:
    assert result.exit_code == code, result.output
    assert "Traceback" not in result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1, result.output
    for needle in needles:
        assert needle in lines[0]


def test_table_shows_stored_and_replayed_side_by_side(evolved_db: Path, mover: str) -> None:
    result = _replay(mover, "--db", str(evolved_db))
    assert result.exit_code == 0, result.output
    assert "matches the stored measures exactly" in result.output
    with open_store(evolved_db, create=False) as store:
        stored = store.robot(mover).row.measures
    for key in ("speed", "energy", "final_pose.qw"):
        assert key in result.output
    # Full precision, twice on the line: stored and replayed.
    speed_line = next(line for line in result.output.splitlines() if " speed " in line)
    assert speed_line.count(repr(stored.speed)) == 2
    assert " NO " not in result.output


def test_json_has_both_sets_of_measures(evolved_db: Path, members: pd.DataFrame) -> None:
    for experiment in ("baseline", "battery"):
        robot_id = str(members[members.experiment == experiment].iloc[-1]["robot_id"])
        result = _replay(robot_id, "--db", str(evolved_db), "--json")
        assert result.exit_code == 0, result.output
        report = json.loads(result.output)
        assert report["matched"] is True and report["checked"] is True
        assert report["robot_id"] == robot_id and report["experiment"] == experiment
        assert report["differences"] == [] and report["files"] == {}
        assert report["stored"] == report["replayed"]
        assert report["replayed"]["lifetime"] == 2.0


def test_urdf_and_png_are_written(evolved_db: Path, mover: str, tmp_path: Path) -> None:
    urdf, png = tmp_path / "robot.urdf", tmp_path / "robot.png"
    result = _replay(mover, "--db", str(evolved_db), "--urdf", str(urdf), "--png", str(png))
    assert result.exit_code == 0, result.output
    unwrapped = result.output.replace("\n", "")  # Rich wraps long paths at the width
    assert f"urdf: {urdf}" in unwrapped and f"png: {png}" in unwrapped
    client = pb.connect(pb.DIRECT)
    try:
        body = pb.loadURDF(str(urdf), physicsClientId=client)
        kinds = [
            pb.getJointInfo(body, j, physicsClientId=client)[2]
            for j in range(pb.getNumJoints(body, physicsClientId=client))
        ]
    finally:
        pb.disconnect(client)
    with open_store(evolved_db, create=False) as store:
        joints = store.robot(mover).row.descriptors["joints"]
    assert kinds.count(pb.JOINT_REVOLUTE) == joints > 0
    assert f'<robot name="{mover}"' in urdf.read_text()
    with Image.open(png) as picture:
        assert picture.format == "PNG" and min(picture.size) >= 100


def test_trajectory_and_gif_from_the_command_line(
    evolved_db: Path, mover: str, tmp_path: Path
) -> None:
    csv, gif = tmp_path / "run.csv", tmp_path / "run.gif"
    args = ["--trajectory", str(csv), "--video", str(gif), "--fps", "4", "--size", "96x64"]
    result = _replay(mover, "--db", str(evolved_db), "--json", *args)
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert report["matched"] is True
    assert report["files"] == {"trajectory": str(csv), "video": str(gif)}
    trajectory = pd.read_csv(csv)
    energy = (trajectory["power"] * trajectory["time"].diff().fillna(0.0)).sum()
    assert energy == pytest.approx(report["stored"]["energy"], rel=1e-9)
    assert iio.imread(gif).shape == (9, 64, 96, 3)  # 2 s at 4 frames per second, and t = 0


def test_best_picks_the_fastest_of_the_last_generation(
    evolved_db: Path, members: pd.DataFrame
) -> None:
    rows = members[members.experiment == "baseline"]
    last = rows[rows.generation == rows.generation.max()]
    fastest = last.sort_values(
        ["speed", "remaining_charge", "robot_id"], ascending=[False, False, True]
    )
    result = _replay("--best", "--experiment", "baseline", "--db", str(evolved_db), "--json")
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert report["robot_id"] == fastest.iloc[0]["robot_id"]
    assert report["matched"] is True
    rows = members[members.experiment == "battery"]
    last = rows[rows.generation == rows.generation.max()]
    thriftiest = last.sort_values(
        ["remaining_charge", "speed", "robot_id"], ascending=[False, False, True]
    )
    args = ["--best", "--experiment", "battery", "--by", "charge", "--db", str(evolved_db)]
    by_charge = json.loads(_replay(*args, "--json").output)
    assert by_charge["robot_id"] == thriftiest.iloc[0]["robot_id"]


def test_best_needs_an_experiment_when_several_are_stored(evolved_db: Path) -> None:
    _one_line_error(_replay("--best", "--db", str(evolved_db)), 2, "--experiment", "baseline")


def test_duration_override_says_nothing_was_compared(evolved_db: Path, mover: str) -> None:
    result = _replay(mover, "--db", str(evolved_db), "--duration", "0.5")
    assert result.exit_code == 0, result.output
    assert "Duration overridden (0.5 s instead of the stored 2 s): measures not compared" in (
        " ".join(result.output.split())
    )
    report = json.loads(
        _replay(mover, "--db", str(evolved_db), "--duration", "0.5", "--json").output
    )
    assert report["checked"] is False and report["matched"] is None
    assert report["replayed"]["lifetime"] == 0.5
    _one_line_error(_replay(mover, "--db", str(evolved_db), "--duration", "0"), 2, "--duration")


def test_a_stored_measure_that_differs_fails_with_status_1(
    tiny_evolved_copy: Path, mover: str
) -> None:
    copy = tiny_evolved_copy
    with closing(sqlite3.connect(copy)) as connection, connection:
        connection.execute(
            "UPDATE evaluation SET speed = speed * (1 + 1e-15) WHERE robot_id = ?", (mover,)
        )
    result = _replay(mover, "--db", str(copy))
    assert result.exit_code == 1
    assert "Replay DIFFERS" in result.output
    assert f"replay of {mover} differs from the stored measures in: speed" in result.output
    assert "Traceback" not in result.output


def test_unknown_robot_and_missing_database(evolved_db: Path, tmp_path: Path) -> None:
    _one_line_error(_replay("nobody-r0-g0-i0", "--db", str(evolved_db)), 2, "nobody-r0-g0-i0")
    missing = tmp_path / "missing.db"
    _one_line_error(_replay("baseline-r0-g0-i0", "--db", str(missing)), 2, "missing.db")
    assert not missing.exists()


def test_choosing_the_robot_is_checked(evolved_db: Path) -> None:
    db = ["--db", str(evolved_db)]
    _one_line_error(_replay(*db), 2, "ROBOT_ID")
    _one_line_error(_replay("baseline-r0-g0-i0", "--best", *db), 2, "not both")
    _one_line_error(_replay("baseline-r0-g0-i0", "--experiment", "battery", *db), 2, "--best")
    bad_size = _replay("baseline-r0-g0-i0", *db, "--video", "x.gif", "--size", "big")
    _one_line_error(bad_size, 2, "--size")
    _one_line_error(_replay("baseline-r0-g0-i0", *db, "--video", "x.avi"), 2, ".mp4 or .gif")


def test_gui_without_a_display_is_one_line(
    evolved_db: Path, mover: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr("sys.platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    _one_line_error(_replay(mover, "--db", str(evolved_db), "--gui"), 2, "DISPLAY", "--video")


@pytest.mark.slow
def test_replay_as_its_own_process(evolved_db: Path, mover: str, tmp_path: Path) -> None:
    video = tmp_path / "run.mp4"
    env: dict[str, Any] = {**os.environ}
    env.pop("DISPLAY", None)
    command = [str(REVOLT), "replay", mover, "--db", str(evolved_db), "--json"]
    done = subprocess.run(
        [*command, "--video", str(video), "--size", "128x96"],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert report["matched"] is True and report["robot_id"] == mover
    assert iio.imread(video).shape == (21, 96, 128, 3)
    gui = subprocess.run(
        [*command, "--gui"], capture_output=True, text=True, env=env, timeout=120, check=False
    )
    assert gui.returncode == 2 and "DISPLAY" in gui.stderr and "Traceback" not in gui.stderr


@pytest.mark.slow
def test_gui_on_a_display_nobody_serves_is_one_line(evolved_db: Path, mover: str) -> None:
    # Without the check, PyBullet's GUI would end the process itself with status 1.
    env: dict[str, Any] = {**os.environ, "DISPLAY": ":987"}
    command = [str(REVOLT), "replay", mover, "--db", str(evolved_db), "--gui"]
    done = subprocess.run(command, capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 2, done.stdout + done.stderr
    assert "cannot open the display :987" in done.stderr and "Traceback" not in done.stderr
