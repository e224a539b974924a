"""An engine that cannot start stops only the runs that use it, in one line.

``MUJOCO_GL`` chooses MuJoCo's OpenGL back-end when MuJoCo is imported; a value it does
not know makes the import fail. A PyBullet run never imports MuJoCo (a worker opens only
the engines of its jobs); a MuJoCo run, a replay of a MuJoCo robot and a MuJoCo
calibration name the variable and its value in one line and exit 1, with no traceback.
Each command runs as a subprocess, whose environment is its own.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from test_mujoco import TINY_MUJOCO

from revolt.store import open_store

REPO = Path(__file__).resolve().parents[1]
EXPERIMENTS = REPO / "experiments.toml"
BOGUS = "MUJOCO_GL='bogus'"

pytestmark = pytest.mark.slow


def revolt(*args: str, gl: str | None = "bogus") -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    if gl is not None:
        env["MUJOCO_GL"] = gl
    command = [sys.executable, "-m", "revolt", *args]
    return subprocess.run(command, capture_output=True, text=True, env=env, timeout=600)


def one_line_naming_the_variable(done: subprocess.CompletedProcess[str]) -> None:
    assert done.returncode == 1, done.stderr
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, done.stderr
    assert BOGUS in lines[0] and "mujoco" in lines[0]
    assert "Traceback" not in done.stderr + done.stdout


def test_a_pybullet_run_does_not_need_mujoco(tmp_path: Path) -> None:
    db = tmp_path / "x.db"
    done = revolt(
        "evolve", "--config", str(EXPERIMENTS), "--profile", "tiny", "--workers", "1",
        "--experiment", "baseline", "--db", str(db), "--quiet",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    with open_store(db, create=False) as store:
        assert len(store.export_frame()) == 4 + 2 * 4


def test_a_mujoco_run_names_the_variable(tmp_path: Path) -> None:
    config = tmp_path / "mujoco.toml"
    config.write_text(TINY_MUJOCO, encoding="utf-8")
    db = tmp_path / "x.db"
    done = revolt("evolve", "--config", str(config), "--workers", "1", "--db", str(db), "--quiet")
    one_line_naming_the_variable(done)


def test_an_in_process_calibration_names_the_variable() -> None:
    done = revolt(
        "calibrate", "--config", str(EXPERIMENTS), "--profile", "tiny", "--samples", "2",
        "--engine", "mujoco", "--workers", "0",
    )  # fmt: skip
    one_line_naming_the_variable(done)


def test_a_replay_of_a_mujoco_robot_names_the_variable(tmp_path: Path) -> None:
    config = tmp_path / "mujoco.toml"
    config.write_text(TINY_MUJOCO, encoding="utf-8")
    db = tmp_path / "x.db"
    made = revolt(
        "evolve", "--config", str(config), "--workers", "0", "--experiment", "baseline",
        "--db", str(db), "--quiet", gl=None,
    )  # fmt: skip
    assert made.returncode == 0, made.stderr
    one_line_naming_the_variable(revolt("replay", "--best", "--db", str(db)))
    # The database is untouched: without the variable the same robot replays exactly.
    again = revolt("replay", "--best", "--db", str(db), gl=None)
    assert again.returncode == 0, again.stderr
