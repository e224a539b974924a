"""What several test modules share: a recording recorder, variants of the tiny profile,
fresh PostgreSQL databases, filling a file system, and checking one-line CLI errors."""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np
from click.testing import CliRunner, Result
from sqlalchemy import URL, create_engine, text

from revolt.sim import ControlState, Pose, Scene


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


REPO = Path(__file__).resolve().parents[1]
TINY_GENERATIONS = "[profiles.tiny.evolution]\nmu = 4\nlam = 4\ngenerations = 2"
TINY_DURATION = "[profiles.tiny.simulation]\nduration = 2.0"
#: What `revolt evolve` prints when SIGTERM stops it.
TERMINATED = (
    "Terminated: every committed generation is kept; "
    "run the same command with --resume to continue.\n"
)


def tiny_variant(
    folder: Path, generations: int | None = None, duration: float | None = None
) -> Path:
    """experiments.toml with the tiny profile's generations or episode length changed,
    written into ``folder``: long enough runs for a signal or a second driver to meet."""
    text_ = (REPO / "experiments.toml").read_text()
    assert TINY_GENERATIONS in text_ and TINY_DURATION in text_
    if generations is not None:
        text_ = text_.replace(TINY_GENERATIONS, TINY_GENERATIONS[:-1] + str(generations))
    if duration is not None:
        text_ = text_.replace(TINY_DURATION, TINY_DURATION[:-3] + repr(float(duration)))
    path = folder / "experiments.toml"
    path.write_text(text_)
    return path


def fresh_pg_database(admin: URL) -> Iterator[str]:
    """Create an empty database beside ``admin``'s, yield its URL, drop it afterwards."""
    name = f"revolt_test_{uuid.uuid4().hex[:12]}"
    engine = create_engine(admin, isolation_level="AUTOCOMMIT")
    try:
        with engine.connect() as connection:
            connection.execute(text(f'CREATE DATABASE "{name}"'))
        yield admin.set(database=name).render_as_string(hide_password=False)
        with engine.connect() as connection:
            connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
    finally:
        engine.dispose()


def fill_disk(path: Path, leave: int = 0) -> None:
    """Take every free byte of the file system ``path`` is on, then give ``leave`` back."""
    descriptor = os.open(path, os.O_WRONLY | os.O_CREAT)
    try:
        for chunk in (65536, 512):  # big writes first, then the last scraps
            try:
                while True:
                    os.write(descriptor, b"\0" * chunk)
            except OSError:
                pass
    finally:
        os.close(descriptor)
    if leave:
        os.truncate(path, max(0, path.stat().st_size - leave))


def cli(*args: str | Path) -> Result:
    """Run ``revolt ARGS`` in this process with Click's runner."""
    from revolt.cli import cli as group

    return CliRunner().invoke(group, [str(arg) for arg in args])


def assert_one_line(result: Result, code: int, *fragments: str) -> str:
    """The command failed with ``code`` and one line ``Error: ...`` holding ``fragments``."""
    assert result.exit_code == code, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error: "), result.output
    assert "Traceback" not in result.output
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


class Still:
    """A brain that holds every joint at angle 0."""

    def __init__(self, joints: int) -> None:
        self.joints = joints

    def targets(self, t: float) -> np.ndarray:
        return np.zeros(self.joints)
