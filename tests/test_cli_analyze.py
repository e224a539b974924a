"""`revolt analyze` through Click's test runner on real SQLite files."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner, Result
from PIL import Image
from test_analysis import synthetic_generations, synthetic_population
from test_analysis_db import fill_database

from revolt.analysis import FIGURES, TABLES, load_analysis, make_figure
from revolt.cli import cli
from revolt.store import open_store

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def rows() -> pd.DataFrame:
    return synthetic_population(seed=21, repetitions=2, generations=3, size=10)


@pytest.fixture(scope="module")
def database(rows: pd.DataFrame, tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("cli") / "results.db"
    fill_database(path, rows, synthetic_generations(rows))
    return path


@pytest.fixture(scope="module")
def single(rows: pd.DataFrame, tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("cli-single") / "battery.db"
    battery = rows[rows["experiment"] == "battery"]
    fill_database(path, battery, synthetic_generations(battery), {"battery": "nsga2"})
    return path


def run(*args: str | Path) -> Result:
    return CliRunner().invoke(cli, ["analyze", *(str(a) for a in args)])


def assert_one_line_error(result: Result, *fragments: str) -> None:
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1, result.output
    assert lines[0].startswith("Error: ")
    assert "Traceback" not in result.output
    for fragment in fragments:
        assert fragment in lines[0]


@pytest.mark.parametrize("name", list(FIGURES))
def test_each_figure_writes_an_image_and_its_data(
    database: Path, name: str, tmp_path: Path
) -> None:
    result = run("--db", database, "--figure", name, "--out", tmp_path)
    assert result.exit_code == 0, result.output
    image = tmp_path / f"{name}.png"
    assert image.read_bytes().startswith(PNG_SIGNATURE)
    assert image.stat().st_size > 5_000
    assert len(pd.read_csv(tmp_path / f"{name}.csv")) > 0
    assert f"wrote {image}" in result.output


@pytest.mark.parametrize(("args", "suffix"), [(("--format", "pdf"), "pdf"), ((), "svg")])
def test_figure_formats(database: Path, tmp_path: Path, args: tuple[str, ...], suffix: str) -> None:
    out = tmp_path / "plot.svg" if not args else tmp_path / "plots"
    result = run("--db", database, "--figure", "pareto", "--out", out, *args)
    assert result.exit_code == 0, result.output
    image = out if not args else out / "pareto.pdf"
    head = image.read_bytes()[:2000]
    assert head.startswith(b"%PDF") if suffix == "pdf" else b"<svg" in head
    assert image.with_suffix(".csv").exists()


@pytest.mark.parametrize("name", list(TABLES))
def test_each_table_prints_as_rich_csv_json_and_markdown(database: Path, name: str) -> None:
    rich = run("--db", database, "--table", name)
    assert rich.exit_code == 0, rich.output
    assert "experiment" in rich.output and "battery" in rich.output
    csv = run("--db", database, "--table", name, "--format", "csv")
    assert csv.exit_code == 0, csv.output
    frame = pd.read_csv(pd.io.common.StringIO(csv.output))
    # The findings have a row per finding and a column of values per experiment.
    names = set(frame["experiment"]) if name != "findings" else set(frame.columns)
    assert {"baseline", "battery"} <= names
    document = json.loads(run("--db", database, "--table", name, "--format", "json").output)
    assert document["table"] == name
    assert len(document["rows"]) == len(frame)
    markdown = run("--db", database, "--table", name, "--format", "md").output
    # A header and one line per row, and as much again for the per-repetition rows.
    repetitions = document["repetitions"] or []
    tables = 2 if document["repetitions"] is not None else 1
    assert markdown.count("\n| ") == len(frame) + len(repetitions) + tables


def test_table_values_match_a_direct_computation(database: Path, rows: pd.DataFrame) -> None:
    result = run("--db", database, "--table", "joints", "--joints", "5", "--format", "json")
    document = json.loads(result.output)
    final = rows[rows["generation"] == 2]
    for row in document["rows"]:
        speeds = final.loc[
            (final["experiment"] == row["experiment"]) & (final["joints"] == 5), "speed"
        ]
        assert row["robots"] == len(speeds)
        if len(speeds):
            assert row["mean_speed"] == pytest.approx(speeds.mean())
    assert document["welch"] is not None


def test_min_joints_takes_every_robot_with_that_many_or_more(
    database: Path, rows: pd.DataFrame
) -> None:
    result = run("--db", database, "--table", "joints", "--min-joints", "5", "--format", "json")
    document = json.loads(result.output)
    assert "at least 5 joints" in document["title"]
    final = rows[rows["generation"] == 2]
    for row in document["rows"]:
        mine = final[(final["experiment"] == row["experiment"]) & (final["joints"] >= 5)]
        assert row["robots"] == len(mine)
    both = run("--db", database, "--table", "joints", "--joints", "5", "--min-joints", "5")
    assert both.exit_code == 2 and "not both" in both.output


def test_table_to_a_file_takes_the_format_from_the_suffix(database: Path, tmp_path: Path) -> None:
    out = tmp_path / "tables" / "summary.json"
    out.parent.mkdir()  # a file's folder must exist (tests/test_special_files.py)
    result = run("--db", database, "--table", "summary", "--out", out)
    assert result.exit_code == 0, result.output
    assert json.loads(out.read_text())["table"] == "summary"


def test_all_writes_every_figure_table_and_the_report(database: Path, tmp_path: Path) -> None:
    out = tmp_path / "report"
    result = run("--db", database, "--all", "--out", out, "--no-videos")
    assert result.exit_code == 0, result.output
    assert not (out / "videos").exists() and "videos:" not in result.output
    report = (out / "report.md").read_text()
    for name in FIGURES:
        assert (out / f"{name}.png").exists() and (out / f"{name}.csv").exists()
        assert f"### {name}" in report and f"]({name}.png)" in report
    for name in TABLES:
        assert (out / f"{name}.csv").exists() and f"### {name}" in report
    assert "2021" in report  # the seed, from the stored config
    assert "Skipped" not in report


def test_all_on_one_experiment_skips_comparisons_and_says_why(single: Path, tmp_path: Path) -> None:
    result = run("--db", single, "--all", "--out", tmp_path, "--no-videos")
    assert result.exit_code == 0, result.output
    report = (tmp_path / "report.md").read_text()
    assert "## Skipped" in report
    for name in ("speed", "battery", "balance", "size-speed"):
        assert f"**figure {name}**" in report and not (tmp_path / f"{name}.png").exists()
        assert f"skipped figure {name}" in result.output
    for name in ("pareto", "bodies", "hypervolume", "lineage", "morphology", "morphospace"):
        assert (tmp_path / f"{name}.png").exists()
    assert "**table joints**" in report and (tmp_path / "summary.csv").exists()


def test_explicit_comparison_on_one_experiment_is_an_error(single: Path) -> None:
    assert_one_line_error(run("--db", single, "--figure", "speed"), "only 1", "battery")
    assert_one_line_error(run("--db", single, "--table", "joints"), "only 1")


def test_missing_database_is_one_line(tmp_path: Path) -> None:
    missing = tmp_path / "nothing.db"
    assert_one_line_error(run("--db", missing, "--figure", "speed"), str(missing))
    assert not missing.exists()


def test_a_file_that_is_not_revolts_is_refused(tmp_path: Path) -> None:
    other = tmp_path / "other.db"
    with sqlite3.connect(other) as connection:
        connection.execute("CREATE TABLE things (x INTEGER)")
    before = other.read_bytes()
    assert_one_line_error(run("--db", other, "--table", "summary"))
    assert other.read_bytes() == before


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (("--figure", "speed", "--experiment", "ghost"), "no experiment named ghost"),
        (("--figure", "pareto", "--generation", "7"), "has no generation 7"),
        (("--figure", "nope"), "unknown figure nope"),
        (("--table", "nope"), "unknown table nope"),
        (("--figure", "speed", "--format", "csv"), "figures take --format"),
        (("--table", "summary", "--format", "png"), "tables take --format"),
        (("--all", "--format", "md"), "--all writes figures"),
        (("--figure", "speed", "--table", "summary"), "exactly one of"),
        ((), "exactly one of"),
        (("--figure", "speed", "--generation", "-1"), "--generation"),
        (("--figure", "balance", "--battery-experiment", "ghost"), "no experiment named ghost"),
    ],
)
def test_bad_requests_are_one_line_exit_2(
    database: Path, args: tuple[str, ...], fragment: str
) -> None:
    assert_one_line_error(run("--db", database, *args), fragment)


def test_experiment_option_restricts_the_data(database: Path) -> None:
    result = run(
        "--db", database, "--table", "summary", "--experiment", "battery", "--format", "csv"
    )
    assert result.exit_code == 0, result.output
    assert set(pd.read_csv(pd.io.common.StringIO(result.output))["experiment"]) == {"battery"}


def assert_full_report(db: Path, out: Path, *options: str) -> str:
    """``revolt analyze --all`` on any two-experiment database: every file, named in the report."""
    result = run("--db", db, "--all", "--out", out, *options)
    assert result.exit_code == 0, result.output
    report = (out / "report.md").read_text()
    for name in FIGURES:
        image = out / f"{name}.png"
        assert image.read_bytes().startswith(PNG_SIGNATURE), name
        assert image.stat().st_size > 5_000, name
        assert len(pd.read_csv(out / f"{name}.csv")) > 0, name
        assert f"![{name}]({name}.png)" in report
    for name in TABLES:
        assert (out / f"{name}.csv").exists() and f"### {name}" in report
    return report


def test_report_on_stored_rows_with_failed_robots(filled_db: Path, tmp_path: Path) -> None:
    # filled_db holds a failed robot (NaN balance, valid False) in every generation.
    report = assert_full_report(filled_db, tmp_path / "report", "--no-videos")
    assert "## Skipped" not in report
    summary = pd.read_csv(tmp_path / "report" / "summary.csv")
    assert summary["balance_median"].notna().all()


@pytest.mark.slow
def test_report_from_a_real_tiny_evolution(tiny_evolved_db: Path, tmp_path: Path) -> None:
    report = assert_full_report(tiny_evolved_db, tmp_path / "report")
    assert "| baseline | speed |" in report and "| battery | nsga2 |" in report
    pareto = pd.read_csv(tmp_path / "report" / "pareto.csv")
    assert set(pareto["generation"]) == {2}  # tiny: generations 0..2
    assert pareto.groupby("experiment")["non_dominated"].any().all()


def test_json_is_the_one_machine_readable_flag(database: Path, tmp_path: Path) -> None:
    base = ["analyze", "--db", str(database)]
    as_json = CliRunner().invoke(cli, [*base, "--table", "summary", "--json"])
    as_format = CliRunner().invoke(cli, [*base, "--table", "summary", "--format", "json"])
    assert as_json.exit_code == 0, as_json.output
    assert as_json.output == as_format.output and json.loads(as_json.output)
    clash = CliRunner().invoke(cli, [*base, "--table", "summary", "--json", "--format", "csv"])
    assert clash.exit_code == 2 and "drop --format csv" in clash.output
    out = tmp_path / "speed.png"
    drawn = CliRunner().invoke(cli, [*base, "--figure", "speed", "--out", str(out), "--json"])
    assert drawn.exit_code == 0, drawn.output
    document = json.loads(drawn.output)
    assert document["files"] == [str(out), str(out.with_suffix(".csv"))]
    assert all(Path(path).stat().st_size > 0 for path in document["files"])


@pytest.mark.parametrize("command", ["runs", "sample", "replay", "calibrate", "analyze", "regress"])
def test_every_command_that_prints_data_takes_json(command: str) -> None:
    result = CliRunner().invoke(cli, [command, "--help"])
    assert result.exit_code == 0 and "--json" in result.output


def test_dpi_sets_the_resolution_and_svg_is_vector(database: Path, tmp_path: Path) -> None:
    sizes = {}
    for dpi in (40, 80):
        out = tmp_path / f"speed-{dpi}.png"
        args = ["analyze", "--db", str(database), "--figure", "speed", "--out", str(out)]
        result = CliRunner().invoke(cli, [*args, "--dpi", str(dpi)])
        assert result.exit_code == 0, result.output
        with Image.open(out) as picture:
            sizes[dpi] = picture.size
    assert sizes[80] == (2 * sizes[40][0], 2 * sizes[40][1])
    svg = tmp_path / "speed.svg"
    args = ["analyze", "--db", str(database), "--figure", "speed", "--out", str(svg)]
    assert CliRunner().invoke(cli, args).exit_code == 0
    assert "<svg" in svg.read_text(encoding="utf-8")


@pytest.mark.parametrize("name", ["bodies", "lineage"])
def test_drawings_of_bodies_have_a_title_and_a_key(tiny_evolved_db: Path, name: str) -> None:
    with open_store(tiny_evolved_db) as store:
        result = make_figure(name, load_analysis(store))
    assert result.figure.get_suptitle()
    [key] = result.figure.legends
    labels = [text.get_text() for text in key.get_texts()]
    assert labels[:5] == ["core", "brick", "hinge, horizontal", "hinge, vertical", "touch sensor"]
    assert ("line of descent" in labels) == (name == "lineage")


def _store_with_a_stopped_run(db_path: Path, fill_run, tiny_config) -> None:  # type: ignore[no-untyped-def]
    # baseline: repetition 0 finished, repetition 1 stopped after 2 of its generations;
    # battery: only a stopped repetition.
    with open_store(db_path, create=True) as store:
        for name, statuses in (
            ("baseline", ("finished", "interrupted")),
            ("battery", ("interrupted",)),
        ):
            experiment = store.create_experiment(tiny_config(name), "0.3.0")
            for repetition, status in enumerate(statuses):
                run = store.create_run(experiment, repetition, seed=7 + repetition)
                fill_run(
                    store,
                    run,
                    name,
                    repetition,
                    3 if status == "finished" else 2,
                    4,
                    seed=repetition,
                )
                store.set_run_status(run, status)


def test_finished_leaves_out_the_repetitions_that_did_not_finish(  # type: ignore[no-untyped-def]
    db_path: Path, fill_run, tiny_config
) -> None:
    _store_with_a_stopped_run(db_path, fill_run, tiny_config)
    with open_store(db_path) as store:
        everything = load_analysis(store, ("baseline",))
        finished = load_analysis(store, ("baseline",), finished=True)
    assert set(everything.population["repetition"]) == {0, 1}
    assert set(finished.population["repetition"]) == {0}
    assert set(finished.generations["repetition"]) == {0}
    assert set(finished.robots["repetition"]) == {0}
    kept = everything.population[everything.population["repetition"] == 0]
    assert len(finished.population) == len(kept) == 3 * 4
    summary = CliRunner().invoke(
        cli,
        [
            "analyze",
            "--db",
            str(db_path),
            "--experiment",
            "baseline",
            "--finished",
            "--table",
            "summary",
            "--format",
            "csv",
        ],
    )
    assert summary.exit_code == 0, summary.output
    assert "generation" in summary.output


def test_finished_names_an_experiment_without_a_finished_repetition(  # type: ignore[no-untyped-def]
    db_path: Path, fill_run, tiny_config
) -> None:
    _store_with_a_stopped_run(db_path, fill_run, tiny_config)
    result = CliRunner().invoke(
        cli, ["analyze", "--db", str(db_path), "--finished", "--table", "summary"]
    )
    assert result.exit_code != 0
    assert "experiment battery has no finished repetition" in result.output
    assert "Traceback" not in result.output
