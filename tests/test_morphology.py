"""Morphology over time and the morphospace, from a real evolution in a SQLite file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner, Result

from revolt.analysis import load_analysis, make_figure
from revolt.body import DESCRIPTOR_NAMES
from revolt.cli import cli
from revolt.store import open_store

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def run(*args: str | Path) -> Result:
    return CliRunner().invoke(cli, ["analyze", *(str(a) for a in args)])


@pytest.fixture(scope="module")
def members(views_db: Path) -> pd.DataFrame:
    """Every population member with its stored descriptors, read without the analysis."""
    with open_store(views_db, create=False) as store:
        population = store.population_frame()
        robots = store.export_frame()
    extra = [n for n in DESCRIPTOR_NAMES if n not in population.columns]
    return population.merge(robots[["robot_id", *extra]], on="robot_id")


def test_morphology_csv_holds_the_quartiles_of_every_descriptor(
    views_db: Path, members: pd.DataFrame, tmp_path: Path
) -> None:
    result = run("--db", views_db, "--figure", "morphology", "--out", tmp_path)
    assert result.exit_code == 0, result.output
    image = tmp_path / "morphology.png"
    assert image.read_bytes().startswith(PNG_SIGNATURE) and image.stat().st_size > 20_000
    plotted = pd.read_csv(tmp_path / "morphology.csv")
    assert list(dict.fromkeys(plotted["descriptor"])) == list(DESCRIPTOR_NAMES)
    # 2 experiments x 5 generations x every descriptor.
    assert len(plotted) == 2 * 5 * len(DESCRIPTOR_NAMES)
    for row in plotted.itertuples():
        chosen = members[
            (members["experiment"] == row.experiment) & (members["generation"] == row.generation)
        ][row.descriptor].astype(float)
        q1, median, q3 = np.percentile(chosen, [25, 50, 75])
        assert (row.q1, row.median, row.q3) == (
            pytest.approx(q1),
            pytest.approx(median),
            pytest.approx(q3),
        )
        assert row.n == 8  # mu robots of two repetitions


def test_morphology_panels_draw_the_numbers_of_the_csv(views_db: Path) -> None:
    with open_store(views_db, create=False) as store:
        result = make_figure("morphology", load_analysis(store))
    axes = [ax for ax in result.figure.axes if ax.lines]
    assert len(axes) == len(DESCRIPTOR_NAMES)
    for ax, name in zip(axes, DESCRIPTOR_NAMES, strict=True):
        for line in ax.lines:
            rows = result.data[
                (result.data["descriptor"] == name)
                & (result.data["experiment"] == line.get_label())
            ]
            assert list(line.get_ydata()) == pytest.approx(rows["median"].tolist())


def test_the_descriptors_change_over_the_run(views_db: Path) -> None:
    # A morphology figure of flat lines would test nothing: evolution moved some bodies.
    with open_store(views_db, create=False) as store:
        summary = make_figure("morphology", load_analysis(store)).data
    spread = summary.groupby(["experiment", "descriptor"])["median"].agg(np.ptp)
    assert (spread > 0).any()


def test_morphospace_places_the_initial_and_final_robots(
    views_db: Path, members: pd.DataFrame, tmp_path: Path
) -> None:
    result = run("--db", views_db, "--figure", "morphospace", "--out", tmp_path)
    assert result.exit_code == 0, result.output
    assert (tmp_path / "morphospace.png").read_bytes().startswith(PNG_SIGNATURE)
    points = pd.read_csv(tmp_path / "morphospace.csv")
    assert set(points["generation"]) == {0, 4}
    expected = members[members["generation"].isin([0, 4])]
    assert sorted(points["robot_id"]) == sorted(expected["robot_id"])
    lookup = expected.set_index(["generation", "robot_id"])
    for row in points.itertuples():
        stored = lookup.loc[(row.generation, row.robot_id)]
        assert (row.extensiveness, row.coverage) == (stored["extensiveness"], stored["coverage"])
        same = points[
            (points["experiment"] == row.experiment)
            & (points["generation"] == row.generation)
            & (points["extensiveness"] == row.extensiveness)
            & (points["coverage"] == row.coverage)
        ]
        assert row.robots_here == len(same)


def test_morphospace_takes_any_two_descriptors(views_db: Path, tmp_path: Path) -> None:
    args = ["--figure", "morphospace", "--morphospace", "joints,symmetry", "--out", tmp_path]
    result = run("--db", views_db, *args)
    assert result.exit_code == 0, result.output
    columns = pd.read_csv(tmp_path / "morphospace.csv").columns
    assert {"joints", "symmetry"} <= set(columns) and "coverage" not in columns


@pytest.mark.parametrize(
    ("value", "fragment"),
    [("joints,wings", "no descriptor wings"), ("joints", "two descriptors")],
)
def test_a_bad_morphospace_is_a_one_line_error(views_db: Path, value: str, fragment: str) -> None:
    result = run("--db", views_db, "--figure", "morphospace", "--morphospace", value)
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0]
