"""Robots in motion: `analyze --all` replays the chosen robots of a real evolution."""

from __future__ import annotations

import re
from pathlib import Path

import imageio.v3 as iio
import pytest
from click.testing import CliRunner, Result
from PIL import Image

from revolt.analysis import (
    VideoSettings,
    load_analysis,
    pareto_points,
    video_subjects,
    write_report,
)
from revolt.analysis.videos import MOVING_SPEED
from revolt.cli import cli
from revolt.errors import UsageError
from revolt.store import RobotRecord, open_store


def run(*args: str | Path) -> Result:
    return CliRunner().invoke(cli, ["analyze", *(str(a) for a in args)])


@pytest.fixture(scope="module")
def report(views_db: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Result]:
    out = tmp_path_factory.mktemp("videos-report")
    result = run("--db", views_db, "--all", "--out", out, "--video-seconds", "0.6")
    assert result.exit_code == 0, result.output
    return out, result


def test_the_fastest_and_the_most_economical_moving_robot_are_chosen(views_db: Path) -> None:
    with open_store(views_db, create=False) as store:
        data = load_analysis(store)
        fastest = {name: store.best_robot(name) for name in ("baseline", "battery")}
    subjects, skipped = video_subjects(data)
    assert "economical" in set(subjects["role"])  # else the check below would be idle
    points = pareto_points(data)
    for name in ("baseline", "battery"):
        mine = subjects[subjects["experiment"] == name].set_index("role")
        first = "both" if "both" in mine.index else "fastest"
        assert mine.at[first, "robot_id"] == fastest[name]
        front = points[(points["experiment"] == name) & points["non_dominated"]]
        moving = front[front["speed"] >= MOVING_SPEED]
        if moving.empty:
            assert f"video {name} economical" in skipped
            continue
        ranked = moving.sort_values(
            ["remaining_charge", "speed", "robot_id"], ascending=[False, False, True]
        )
        best = ranked.iloc[0]
        chosen = mine.at["economical", "robot_id"] if first == "fastest" else fastest[name]
        assert chosen == best["robot_id"]
        # The economical robot really has the most charge among the moving front robots.
        assert (moving["remaining_charge"] <= best["remaining_charge"]).all()


def test_videos_are_written_as_gif_and_mp4_of_the_asked_length(
    report: tuple[Path, Result], views_db: Path
) -> None:
    out, _ = report
    with open_store(views_db, create=False) as store:
        subjects, _ = video_subjects(load_analysis(store))
    for row in subjects.itertuples():
        stem = out / "videos" / f"{row.experiment}-{row.role}"
        with Image.open(stem.with_suffix(".gif")) as gif:
            assert gif.size == (240, 180)
            # A frame every 0.1 s of simulated time, from 0 to 0.6 s.
            assert gif.n_frames == 7
        frames = iio.imread(stem.with_suffix(".mp4"), index=None)
        assert frames.shape[0] == 7 and frames.shape[1:3] == (180, 240)
        assert frames.std() > 5  # a rendered scene, not a blank frame


def test_the_report_shows_each_video_with_its_id_and_measures(
    report: tuple[Path, Result], views_db: Path
) -> None:
    out, result = report
    text = (out / "report.md").read_text()
    with open_store(views_db, create=False) as store:
        robots = store.export_frame().set_index("robot_id")
    shown = re.findall(r"Robot (\S+): ([\d.]+) cm/s, ([\d.]+) J remaining", text)
    assert len(shown) >= 2
    for robot_id, speed, charge in shown:
        assert float(speed) == pytest.approx(robots.at[robot_id, "speed"], abs=0.005)
        assert float(charge) == pytest.approx(robots.at[robot_id, "remaining_charge"], abs=0.005)
    for gif in re.findall(r"!\[[^]]*\]\((videos/[^)]+\.gif)\)", text):
        assert (out / gif).is_file()
    assert re.search(r"videos: \d robots rendered in \d+\.\d s", result.output)


def test_no_videos_skips_them_and_says_nothing_of_their_time(
    views_db: Path, tmp_path: Path
) -> None:
    result = run("--db", views_db, "--all", "--out", tmp_path, "--no-videos")
    assert result.exit_code == 0, result.output
    assert not (tmp_path / "videos").exists()
    assert "videos:" not in result.output
    assert "Robots in motion" not in (tmp_path / "report.md").read_text()


def test_a_video_length_of_zero_is_refused(views_db: Path, tmp_path: Path) -> None:
    result = run("--db", views_db, "--all", "--out", tmp_path, "--video-seconds", "0")
    assert result.exit_code == 2
    assert "--video-seconds: must be more than 0" in result.output
    assert not list(tmp_path.iterdir())


def test_subjects_are_one_row_per_experiment_and_role(views_db: Path) -> None:
    with open_store(views_db, create=False) as store:
        subjects, _ = video_subjects(load_analysis(store))
    assert not subjects.duplicated(["experiment", "role"]).any()
    assert set(subjects["role"]) <= {"fastest", "economical", "both"}


def test_a_robot_that_cannot_be_replayed_is_skipped_and_the_others_render(
    views_db: Path, tmp_path: Path
) -> None:
    with open_store(views_db, create=False) as store:
        data = load_analysis(store)
        subjects, _ = video_subjects(data)
        broken = str(subjects["robot_id"].iloc[0])

        def records(robot_id: str) -> RobotRecord:
            if robot_id == broken:
                raise UsageError("cannot write video: no ffmpeg")
            return store.robot(robot_id)

        result = write_report(
            data, tmp_path, records=records, video_settings=VideoSettings(seconds=0.3)
        )
    assert [v.robot_id for v in result.videos] == subjects["robot_id"].iloc[1:].tolist()
    reasons = [reason for key, reason in result.skipped.items() if key.startswith("video ")]
    assert reasons == [f"{broken}: cannot write video: no ffmpeg"]
    assert all(v.gif.is_file() and v.mp4.is_file() for v in result.videos)
    assert f"{broken}: cannot write video" in (tmp_path / "report.md").read_text()
