"""What a report is made of: its figure, table and video entries, and the lines every page
format shows (an overview of the experiments, their stored configs, a video's caption).
The Markdown page (:mod:`revolt.analysis.report`) and the HTML page
(:mod:`revolt.analysis.html`) both build on them."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from revolt.analysis.data import AnalysisData, experiment_config
from revolt.analysis.tables import Table
from revolt.analysis.videos import Video

__all__ = [
    "FigureEntry",
    "ReportResult",
    "TableEntry",
    "config_text",
    "overview",
    "video_line",
]


@dataclass(frozen=True)
class FigureEntry:
    """A written figure: its image, the CSV of what it plots, and notes."""

    name: str
    caption: str
    image: Path
    table: Path
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class TableEntry:
    """A written table (as shown on the page) and its full CSV."""

    name: str
    table: Table
    csv: Path


@dataclass
class ReportResult:
    """What the report wrote and what it left out (name -> reason).

    ``video_time`` is the wall time (s) spent rendering videos, None when none were asked.
    """

    path: Path
    written: list[Path] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)
    figures: list[FigureEntry] = field(default_factory=list)
    tables: list[TableEntry] = field(default_factory=list)
    videos: list[Video] = field(default_factory=list)
    video_time: float | None = None


def overview(data: AnalysisData) -> list[dict[str, Any]]:
    """One row per experiment: formulation, seed, repetitions, generations, final robots."""
    pop = data.population
    rows = []
    for name in data.experiments:
        mine = pop[pop["experiment"] == name]
        rows.append(
            {
                "experiment": name,
                "formulation": str(mine["formulation"].iloc[0]),
                "seed": _seed(data, name),
                "repetitions": int(mine["repetition"].nunique()),
                "generations": int(mine["generation"].nunique()),
                "final robots": int((mine["generation"] == mine["generation"].max()).sum()),
            }
        )
    return rows


def _seed(data: AnalysisData, name: str) -> Any:
    config = experiment_config(data, name)
    return "?" if config is None else config.seed


def config_text(data: AnalysisData, name: str) -> str | None:
    """The experiment's stored config as indented JSON, or None when none was stored."""
    config = experiment_config(data, name)
    if config is None:
        return None
    return json.dumps(config.science_dict(), indent=2, sort_keys=True)


def video_line(video: Video) -> str:
    """What a video shows, in one line: id, measures, simulated time."""
    return (
        f"Robot {video.robot_id}: {video.speed:.2f} cm/s, {video.remaining_charge:.2f} J "
        f"remaining, {video.joints} joints; the first {video.seconds:g} s of its evaluation."
    )
