"""Robots in motion: short videos of each experiment's fastest and most economical robot.

Choosing the robots is a pure function of :class:`AnalysisData`; rendering them replays
the stored robots (:func:`revolt.replay.replay` with its :class:`~revolt.replay.VideoRecorder`)
and so needs their stored records, which the caller passes in as a lookup: only the
report writer and the CLI, at the edge, render.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from revolt.analysis.data import AnalysisData, best_final_robot, require_experiments
from revolt.analysis.figures import pareto_points
from revolt.errors import ConfigError, RevoltError
from revolt.outputs import Outputs
from revolt.store import RobotRecord

#: A robot that covers less than this (cm/s) stands still for the eye: a front's most
#: economical robot is usually one that never moves, which is not worth watching.
MOVING_SPEED = 0.5
VIDEO_DIRECTORY = "videos"
ROLES = {
    "fastest": "fastest robot of the final generation",
    "economical": "most economical moving robot of the final Pareto front",
    "both": "fastest robot of the final generation, and the front's most economical moving one",
}

RecordLookup = Callable[[str], RobotRecord]


@dataclass(frozen=True)
class VideoSettings:
    """How long (simulated s), how smooth and how large the videos are."""

    seconds: float = 4.0
    fps: float = 10.0
    size: tuple[int, int] = (240, 180)

    def __post_init__(self) -> None:
        if not self.seconds > 0:
            raise ConfigError("seconds", f"must be more than 0 (got {self.seconds:g})")


@dataclass(frozen=True)
class Video:
    """One rendered robot: who it is, why it was chosen, and its two files."""

    experiment: str
    role: str
    robot_id: str
    speed: float
    remaining_charge: float
    joints: int
    seconds: float
    size: tuple[int, int]
    gif: Path
    mp4: Path

    @property
    def title(self) -> str:
        """``battery: most economical moving robot of the final Pareto front``."""
        return f"{self.experiment}: {ROLES[self.role]}"


def video_subjects(data: AnalysisData) -> tuple[pd.DataFrame, dict[str, str]]:
    """The robots to film, one row per experiment and role, and what could not be chosen.

    ``fastest`` is the fastest valid robot of the final generation (as ``replay --best``);
    ``economical`` the front's robot with the most remaining charge among those moving at
    least :data:`MOVING_SPEED`. A robot that is both is filmed once, as ``both``.
    """
    columns = ["experiment", "role", "robot_id", "speed", "remaining_charge", "joints"]
    chosen: list[pd.DataFrame] = []
    skipped: dict[str, str] = {}
    points = pareto_points(data)
    for name in require_experiments(data, "videos"):
        mine = points[points["experiment"] == name]
        fastest = best_final_robot(data, name)
        first = mine[mine["robot_id"] == fastest].head(1)
        moving = mine[mine["non_dominated"] & (mine["speed"] >= MOVING_SPEED)]
        ranked = moving.sort_values(
            ["remaining_charge", "speed", "robot_id"], ascending=[False, False, True]
        )
        if ranked.empty:
            skipped[f"video {name} economical"] = (
                f"no robot on the final front moves at {MOVING_SPEED:g} cm/s or more"
            )
        if not ranked.empty and str(ranked["robot_id"].iloc[0]) == fastest:
            chosen.append(first.assign(role="both"))
            continue
        chosen.append(first.assign(role="fastest"))
        if not ranked.empty:
            chosen.append(ranked.head(1).assign(role="economical"))
    return pd.concat(chosen, ignore_index=True)[columns], skipped


@dataclass(frozen=True)
class RenderedVideos:
    """The videos written, the robots that could not be filmed (why), and the wall time."""

    videos: list[Video]
    failed: dict[str, str]
    seconds: float


def render_videos(
    subjects: pd.DataFrame,
    records: RecordLookup,
    out: Path,
    settings: VideoSettings | None = None,
    outputs: Outputs | None = None,
) -> RenderedVideos:
    """Replay each subject headless into ``out/videos`` as a gif and an mp4.

    Each replay runs the stored robot with its experiment's settings for
    ``settings.seconds`` (or its whole stored evaluation if that is shorter); both files
    are recorded from one replay. A robot that cannot be replayed or written (no ffmpeg,
    a config this version cannot read) is listed in ``failed``; the others still render.
    Each file goes through ``outputs``: it replaces only a video, and appears whole.
    """
    chosen = settings or VideoSettings()
    outputs = outputs or Outputs()
    started = time.perf_counter()
    directory = outputs.make_folder(out / VIDEO_DIRECTORY)
    for _, row in subjects.iterrows():
        for path in _files(directory, row):
            outputs.check(path, path.suffix.lstrip("."))
    videos: list[Video] = []
    failed: dict[str, str] = {}
    for _, row in subjects.iterrows():
        try:
            videos.append(_render(row, records(str(row["robot_id"])), directory, chosen, outputs))
        except RevoltError as exc:
            failed[f"video {row['experiment']} {row['role']}"] = f"{row['robot_id']}: {exc}"
    return RenderedVideos(videos, failed, time.perf_counter() - started)


def _files(directory: Path, row: pd.Series) -> tuple[Path, Path]:
    stem = directory / f"{row['experiment']}-{row['role']}"
    return stem.with_suffix(".gif"), stem.with_suffix(".mp4")


def _render(
    row: pd.Series,
    record: RobotRecord,
    directory: Path,
    settings: VideoSettings,
    outputs: Outputs,
) -> Video:
    from revolt.replay import VideoRecorder, prepare, robot_extent

    simulation = record.config.simulation
    seconds = min(settings.seconds, simulation.duration)
    gif, mp4 = _files(directory, row)
    prepared = prepare(record, duration=seconds)
    extent = robot_extent(prepared.robot.body)
    with outputs.replacing(gif, "gif") as gif_part, outputs.replacing(mp4, "mp4") as mp4_part:
        recorders = [
            VideoRecorder(path, simulation.capacity, settings.fps, settings.size, extent=extent)
            for path in (gif_part, mp4_part)
        ]
        prepared.run(recorders)
    return Video(
        experiment=str(row["experiment"]),
        role=str(row["role"]),
        robot_id=str(row["robot_id"]),
        speed=float(row["speed"]),
        remaining_charge=float(row["remaining_charge"]),
        joints=int(row["joints"]),
        seconds=seconds,
        size=settings.size,
        gif=gif,
        mp4=mp4,
    )
