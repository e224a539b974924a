"""A video that cannot be written whole is an error (exit 1, one line) and the old file
stays: the encoder's exit status and the file it leaves are both checked."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
from helpers import fill_disk

from revolt.replay.video import mp4_problem

ROBOT = "battery-r0-g2-i0"


def replay(db: Path, video: Path) -> subprocess.CompletedProcess[str]:
    # A real process: ffmpeg writes to the process's own stderr, which a runner in this
    # process would not see.
    command = [sys.executable, "-m", "revolt", "replay", ROBOT, "--db", str(db)]
    return subprocess.run(
        [*command, "--duration", "3", "--video", str(video)],
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.fixture(scope="module")
def good_video(tiny_evolved_db: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    video = tmp_path_factory.mktemp("video") / "v.mp4"
    done = replay(tiny_evolved_db, video)
    assert done.returncode == 0, done.stderr
    assert mp4_problem(video) is None
    return video


@pytest.mark.parametrize("share", [0.5, 0.0], ids=["half the room it needs", "no room"])
def test_a_full_disk_exits_1_in_one_line_and_keeps_the_old_video(
    tiny_evolved_db: Path, good_video: Path, tmpfs: Callable[..., Path], share: float
) -> None:
    full = tmpfs(size="512k", files={"v.mp4": good_video})
    fill_disk(full / "filler", leave=int(good_video.stat().st_size * share))
    target = full / "v.mp4"
    done = replay(tiny_evolved_db, target)
    assert done.returncode == 1, done.stdout + done.stderr
    assert done.stderr == f"Error: cannot write {target}: No space left on device\n"
    assert "video:" not in done.stdout
    assert target.read_bytes() == good_video.read_bytes()
    assert sorted(p.name for p in full.iterdir()) == ["filler", "v.mp4"]


def test_an_mp4_cut_short_or_without_its_index_is_found(good_video: Path, tmp_path: Path) -> None:
    data = good_video.read_bytes()
    ftyp = int.from_bytes(data[:4], "big")  # the first box alone: a file with no index
    cases = {
        "cut.mp4": (data[: len(data) // 2], "an MP4 file cut short"),
        "empty.mp4": (b"", "an empty file"),
        "text.mp4": (b"not a video at all", "no MP4 file"),
        "head.mp4": (data[:ftyp], "an MP4 file without its index (no moov box)"),
    }
    for name, (content, problem) in cases.items():
        (tmp_path / name).write_bytes(content)
        assert mp4_problem(tmp_path / name) == problem, name
