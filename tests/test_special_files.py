"""Devices, FIFOs and sockets are never written, renamed over or opened as a database; a
file's folder must exist while a folder named as one is made; a closed pipe is no error.

Every special file is made here, in a temporary folder (mknod needs root: skipped
elsewhere); no test points at the machine's own /dev entries.
"""

from __future__ import annotations

import fcntl
import os
import socket
import stat
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from helpers import assert_one_line, cli

ROBOT = "battery-r0-g2-i1"  # in the shared tiny evolution and in filled_db


def _device(path: Path, kind: int, major: int, minor: int) -> None:
    try:
        os.mknod(path, 0o666 | kind, os.makedev(major, minor))
    except PermissionError:
        pytest.skip("mknod needs root")


@pytest.fixture
def listening() -> Iterator[list[socket.socket]]:
    """Keeps the sockets a test binds open until it ends."""
    sockets: list[socket.socket] = []
    yield sockets
    for bound in sockets:
        bound.close()


# name -> (what the error calls it, how to make it at a path)
SPECIALS: dict[str, tuple[str, Callable[[Path, list[socket.socket]], None]]] = {
    "null device": ("a character device", lambda p, _s: _device(p, stat.S_IFCHR, 1, 3)),
    "block device": ("a block device", lambda p, _s: _device(p, stat.S_IFBLK, 7, 0)),
    "fifo": ("a FIFO", lambda p, _s: os.mkfifo(p)),
    "socket": ("a socket", lambda p, s: _bind(p, s)),
}


def _bind(path: Path, sockets: list[socket.socket]) -> None:
    bound = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    bound.bind(str(path))
    sockets.append(bound)


# Every output option that takes a file ("X" is replaced by the special file).
WRITERS = [
    ["export", "--out", "X"],
    ["export", "--out", "X", "--format", "parquet"],
    ["replay", ROBOT, "--trajectory", "X"],
    ["replay", ROBOT, "--urdf", "X"],
    ["replay", ROBOT, "--png", "X"],
    ["analyze", "--table", "summary", "--format", "csv", "--out", "X"],
    ["analyze", "--figure", "speed", "--out", "X.png"],
]


@pytest.mark.parametrize("special", list(SPECIALS))
@pytest.mark.parametrize("args", WRITERS, ids=lambda a: " ".join(a))
def test_a_special_file_is_never_a_target_even_with_force(
    tiny_evolved_db: Path,
    tmp_path: Path,
    listening: list[socket.socket],
    special: str,
    args: list[str],
) -> None:
    what, make = SPECIALS[special]
    target = tmp_path / ("x.png" if "X.png" in args else "x")
    make(target, listening)
    before = os.stat(target)
    swapped = [str(target) if a in ("X", "X.png") else a for a in args]
    for force in ([], ["--force"]):
        result = cli(*swapped, "--db", tiny_evolved_db, *force)
        assert_one_line(result, 2, f"refusing to write {target}: it is {what}")
        after = os.stat(target)
        assert (after.st_mode, after.st_ino, after.st_rdev) == (
            before.st_mode,
            before.st_ino,
            before.st_rdev,
        )
        assert [p.name for p in tmp_path.iterdir()] == [target.name]


@pytest.mark.parametrize("special", ["fifo", "null device"])
def test_a_report_with_a_special_file_inside_is_refused_before_anything(
    filled_db: Path, tmp_path: Path, listening: list[socket.socket], special: str
) -> None:
    report = tmp_path / "rep"
    report.mkdir()
    what, make = SPECIALS[special]
    make(report / "speed.csv", listening)
    result = cli("analyze", "--db", filled_db, "--all", "--no-videos", "--out", report)
    assert_one_line(result, 2, f"rep/speed.csv: it is {what}")
    assert [p.name for p in report.iterdir()] == ["speed.csv"]


@pytest.mark.parametrize("command", [["runs"], ["export", "--out", "-"], ["evolve"]])
def test_a_database_that_is_not_a_regular_file_is_never_opened(
    tmp_path: Path, command: list[str]
) -> None:
    fifo = tmp_path / "db.fifo"
    os.mkfifo(fifo)
    extra = ["--config", "experiments.toml", "--profile", "tiny"] if command == ["evolve"] else []
    # A real process: opening the FIFO would block it until the timeout fails the test.
    done = subprocess.run(
        [sys.executable, "-m", "revolt", *command, "--db", str(fifo), *extra],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=Path(__file__).resolve().parents[1],
    )
    assert done.returncode == 2, done.stderr
    assert done.stderr == f"Error: {fifo} is a FIFO (named pipe), not a database file\n"
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_a_missing_folder_is_refused_by_every_command_and_a_named_folder_is_made(
    filled_db: Path, tmp_path: Path
) -> None:
    missing = tmp_path / "nodir"
    for args in (
        ["export", "--out", missing / "x.csv"],
        ["analyze", "--figure", "speed", "--out", missing / "x.png"],
        ["analyze", "--table", "summary", "--format", "csv", "--out", missing / "s.csv"],
        ["replay", ROBOT, "--trajectory", missing / "t.csv"],
    ):
        assert_one_line(cli(*args, "--db", filled_db), 2, f"folder {missing} does not exist")
        assert not missing.exists()
    named = tmp_path / "figs" / "speed"
    done = cli("analyze", "--db", filled_db, "--figure", "speed", "--out", named)
    assert done.exit_code == 0, done.output
    assert sorted(p.name for p in named.iterdir()) == ["speed.csv", "speed.png"]


def test_a_closed_pipe_on_standard_output_is_not_an_error(filled_db: Path) -> None:
    reader, writer = os.pipe()
    # The smallest pipe (one page), so the export cannot fit in it before the reader closes.
    fcntl.fcntl(writer, fcntl.F_SETPIPE_SZ, 4096)
    export = subprocess.Popen(
        [sys.executable, "-m", "revolt", "export", "--db", str(filled_db), "--out", "-"],
        stdout=writer,
        stderr=subprocess.PIPE,
    )
    os.close(writer)
    with os.fdopen(reader, "rb") as pipe:
        first = pipe.readline()  # what `head -n 1` reads before it closes the pipe
    assert export.stderr is not None
    error = export.stderr.read().decode()
    assert export.wait(timeout=60) == 0, error
    assert first.startswith(b"experiment,")
    assert error == ""
