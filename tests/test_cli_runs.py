"""`revolt runs` on a database filled through the store's API."""

from __future__ import annotations

import io
import json
from collections.abc import Callable
from pathlib import Path

from click.testing import CliRunner
from rich.console import Console

from revolt.cli import cli
from revolt.cli.runs import render_table
from revolt.config import ExperimentConfig
from revolt.store import open_store


def test_runs_lists_every_run_with_status_and_progress(filled_db: Path) -> None:
    with open_store(filled_db, create=True) as store:
        experiment = store.find_experiment("battery")
        assert experiment is not None
        store.set_run_status(store.runs(experiment.id)[1].id, "interrupted")
    result = CliRunner().invoke(cli, ["runs", "--db", str(filled_db)])
    assert result.exit_code == 0, result.output
    header, *rows = result.output.strip().splitlines()
    assert header.split("\t")[:6] == [
        "experiment",
        "formulation",
        "rep",
        "seed",
        "status",
        "generation",
    ]
    cells = [row.split("\t") for row in rows]
    assert [(c[0], c[2], c[4], c[5]) for c in cells] == [
        ("baseline", "0", "finished", "2/2"),
        ("baseline", "1", "finished", "2/2"),
        ("battery", "0", "finished", "2/2"),
        ("battery", "1", "interrupted", "2/2"),
    ]
    assert cells[0][7] == "0.200"  # the hypervolume of the last generation


def test_runs_reads_the_database_from_the_environment(filled_db: Path) -> None:
    result = CliRunner().invoke(cli, ["runs"], env={"REVOLT_DB": str(filled_db)})
    assert result.exit_code == 0, result.output
    named = CliRunner().invoke(cli, ["runs", "--db", str(filled_db)])
    assert result.output == named.output
    assert len(result.output.splitlines()) == 5  # the header and four runs


def test_rich_table_in_a_terminal(filled_db: Path) -> None:
    with open_store(filled_db, create=False) as store:
        overview = store.runs_overview()
    out = io.StringIO()
    render_table(overview, Console(file=out, width=160, force_terminal=True, color_system=None))
    lines = out.getvalue().splitlines()
    assert lines[0].strip() == "revolt runs"
    # The same cells as the plain output, in the same order.
    plain = CliRunner().invoke(cli, ["runs", "--db", str(filled_db)]).output
    expected = [line.split("\t") for line in plain.strip().splitlines()]
    header = [cell.strip() for cell in lines[2].strip("┃").split("┃")]
    rows = [[cell.strip() for cell in line.strip("│").split("│")] for line in lines[4:-1]]
    assert [header, *rows] == expected


def test_an_empty_database_says_so(db_path: Path) -> None:
    open_store(db_path, create=True).close()
    result = CliRunner().invoke(cli, ["runs", "--db", str(db_path)])
    assert result.exit_code == 0
    assert result.output.strip() == f"no experiments in {db_path}"


def test_a_missing_database_is_a_usage_error_and_is_not_created(tmp_path: Path) -> None:
    missing = tmp_path / "results.db"
    result = CliRunner().invoke(cli, ["runs", "--db", str(missing)])
    assert result.exit_code == 2
    assert result.output.strip() == f"Error: no database at {missing}"
    assert not missing.exists()


def test_a_foreign_file_exits_2_without_traceback(tmp_path: Path) -> None:
    path = tmp_path / "notes.db"
    path.write_text("shopping list\n" * 100, encoding="utf-8")
    result = CliRunner().invoke(cli, ["runs", "--db", str(path)])
    assert result.exit_code == 2
    assert "is not a SQLite database" in result.output and "Traceback" not in result.output


def test_names_with_brackets_are_shown_as_written(
    db_path: Path, tiny_config: Callable[..., ExperimentConfig]
) -> None:
    with open_store(db_path, create=True) as store:
        store.create_experiment(tiny_config("baseline", stored_as="speed[fast]"), "0.1.0")
        store.create_experiment(tiny_config("baseline", stored_as="odd[/b]"), "0.1.0")
        overview = store.runs_overview()
    out = io.StringIO()
    render_table(overview, Console(file=out, width=160, force_terminal=True, color_system=None))
    rows = [line.strip("│").split("│") for line in out.getvalue().splitlines()[4:-1]]
    assert [row[0].strip() for row in rows] == ["odd[/b]", "speed[fast]"]
    plain = CliRunner().invoke(cli, ["runs", "--db", str(db_path)]).output
    assert [line.split("\t")[0] for line in plain.splitlines()[1:]] == ["odd[/b]", "speed[fast]"]


def _render(filled_db: Path, width: int, wide: bool = False) -> list[str]:
    with open_store(filled_db, create=False) as store:
        overview = store.runs_overview()
    out = io.StringIO()
    console = Console(file=out, width=width, force_terminal=True, color_system=None)
    render_table(overview, console, wide)
    return out.getvalue().splitlines()


def test_at_80_columns_the_table_keeps_whole_cells_and_says_what_it_left_out(
    filled_db: Path,
) -> None:
    lines = _render(filled_db, 80)
    assert all(len(line) <= 80 for line in lines)
    header = [cell.strip() for cell in lines[2].strip("┃").split("┃")]
    rows = [[cell.strip() for cell in line.strip("│").split("│")] for line in lines[4:-2]]
    plain = CliRunner().invoke(cli, ["runs", "--db", str(filled_db)]).output
    full_header, *full_rows = [line.split("\t") for line in plain.strip().splitlines()]
    assert {"experiment", "rep", "status"} <= set(header) and len(header) < len(full_header)
    # Every shown cell is the whole cell of the plain output, under the same column.
    names = {
        "form.": "formulation",
        "gen": "generation",
        "speed": "best speed",
        "hv": "hypervolume",
    }
    columns = [full_header.index(names.get(h, h)) for h in header]
    assert rows == [[full[i] for i in columns] for full in full_rows]
    hidden = len(full_header) - len(header)
    assert lines[-1].strip() == f"{hidden} more column(s) with --wide"


def test_wide_shows_every_column_whatever_the_width(filled_db: Path) -> None:
    lines = _render(filled_db, 80, wide=True)
    header = [cell.strip() for cell in lines[2].strip("┃").split("┃")]
    plain = CliRunner().invoke(cli, ["runs", "--db", str(filled_db)]).output
    assert header == plain.splitlines()[0].split("\t")
    assert max(len(line) for line in lines) > 80


def test_json_lists_every_run_with_typed_values(filled_db: Path) -> None:
    result = CliRunner().invoke(cli, ["runs", "--db", str(filled_db), "--json"])
    assert result.exit_code == 0, result.output
    records = json.loads(result.output)
    plain = CliRunner().invoke(cli, ["runs", "--db", str(filled_db)]).output
    rows = [line.split("\t") for line in plain.strip().splitlines()[1:]]
    assert [(r["experiment"], str(r["repetition"]), r["status"]) for r in records] == [
        (row[0], row[2], row[4]) for row in rows
    ]
    assert [f"{r['hypervolume']:.3f}" for r in records] == [row[7] for row in rows]
    for record, row in zip(records, rows, strict=True):
        assert (record["started"] or "-").replace("T", " ")[:19] == row[9]
