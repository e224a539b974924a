"""No command that writes a file can destroy the database, replace another kind of file
unasked, or leave half a file; its failures are one line with the right exit code."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pandas as pd
import pytest
from click.testing import CliRunner, Result
from helpers import fill_disk

from revolt.cli import cli
from revolt.store import open_store

REPO = Path(__file__).resolve().parents[1]
GOLDEN_CONFIG = REPO / "tests" / "golden" / "regress.toml"
ROBOT = "battery-r0-g2-i1"


def run(*args: str | Path) -> Result:
    return CliRunner().invoke(cli, [str(arg) for arg in args])


def assert_one_line(result: Result, code: int, *fragments: str) -> str:
    assert result.exit_code == code, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1, result.output
    assert lines[0].startswith("Error: ") and "Traceback" not in result.output
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


def _listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


# Every way a command may be asked to write over the database it reads ("DB" is replaced).
AIMED_AT_THE_DATABASE = [
    ["export", "--out", "DB"],
    ["export", "--out", "DB-wal", "--format", "csv"],
    ["export", "--out", "DB-journal"],
    ["analyze", "--table", "summary", "--format", "csv", "--out", "DB"],
    ["analyze", "--figure", "speed", "--out", "DB"],
    ["analyze", "--all", "--out", "DB"],
    ["replay", ROBOT, "--trajectory", "DB"],
    ["replay", ROBOT, "--urdf", "DB"],
    ["replay", ROBOT, "--png", "DB-shm"],
    ["replay", ROBOT, "--trajectory", "LINK"],
]


@pytest.mark.parametrize("args", AIMED_AT_THE_DATABASE, ids=lambda a: " ".join(a))
@pytest.mark.parametrize("force", [False, True], ids=["", "force"])
def test_no_command_writes_over_the_database(filled_db: Path, args: list[str], force: bool) -> None:
    folder = filled_db.parent
    (folder / "link.csv").symlink_to(filled_db)
    before, names = filled_db.read_bytes(), _listing(folder)
    swapped = [
        a.replace("DB", str(filled_db)).replace("LINK", str(folder / "link.csv")) for a in args
    ]
    result = run(*swapped, "--db", filled_db, *(["--force"] if force else []))
    assert_one_line(result, 2, "refusing to write", "database in use")
    assert filled_db.read_bytes() == before
    assert _listing(folder) == names


def test_a_relative_path_to_the_database_is_the_database(
    filled_db: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (filled_db.parent / "sub").mkdir()
    monkeypatch.chdir(filled_db.parent / "sub")
    before = filled_db.read_bytes()
    result = run("export", "--db", filled_db, "--out", "../results.db")
    assert_one_line(result, 2, "refusing to write ../results.db: it is the database in use")
    assert filled_db.read_bytes() == before


def test_another_database_is_replaced_only_with_force(filled_db: Path, tmp_path: Path) -> None:
    other = tmp_path / "other.db"
    shutil.copyfile(filled_db, other)
    before = other.read_bytes()
    refused = run("export", "--db", filled_db, "--out", other, "--format", "csv")
    assert_one_line(refused, 2, "it is a SQLite database, not a csv file", "--force")
    assert other.read_bytes() == before
    forced = run("export", "--db", filled_db, "--out", other, "--format", "csv", "--force")
    assert forced.exit_code == 0, forced.output
    assert len(pd.read_csv(other)) == 48


def test_an_export_replaces_its_own_kind_and_leaves_no_temporary(
    filled_db: Path, tmp_path: Path
) -> None:
    out = tmp_path / "robots.parquet"
    for _ in range(2):
        result = run("export", "--db", filled_db, "--out", out)
        assert result.exit_code == 0, result.output
    assert out.read_bytes()[:4] == b"PAR1"
    assert _listing(tmp_path) == ["results.db", "robots.parquet"]


@pytest.mark.parametrize(
    ("out", "fmt"), [("x.parquet", "csv"), ("x.csv", "parquet"), ("x.pq", "csv")]
)
def test_export_refuses_a_format_the_suffix_contradicts(
    filled_db: Path, tmp_path: Path, out: str, fmt: str
) -> None:
    result = run("export", "--db", filled_db, "--out", tmp_path / out, "--format", fmt)
    assert_one_line(result, 2, f"--format is {fmt}", "change the suffix")
    assert not (tmp_path / out).exists()


def test_export_takes_the_format_from_the_suffix_or_writes_what_it_is_told(
    filled_db: Path, tmp_path: Path
) -> None:
    assert run("export", "--db", filled_db, "--out", tmp_path / "a.csv").exit_code == 0
    assert (tmp_path / "a.csv").read_text().startswith("experiment,")
    result = run("export", "--db", filled_db, "--out", tmp_path / "a.txt", "--format", "parquet")
    assert result.exit_code == 0
    assert (tmp_path / "a.txt").read_bytes()[:4] == b"PAR1"


def test_a_full_disk_exits_1_and_leaves_no_file(
    filled_db: Path, tmpfs: Callable[..., Path]
) -> None:
    full = tmpfs(size="64k")
    fill_disk(full / "filler")
    for args in (
        ["export", "--out", full / "robots.csv"],
        ["analyze", "--table", "summary", "--format", "csv", "--out", full / "summary.csv"],
    ):
        result = run(*args, "--db", filled_db)
        assert_one_line(result, 1, "No space left on device")
        assert _listing(full) == ["filler"]


def test_analyze_on_a_read_only_file_system_exits_1_in_one_line(
    filled_db: Path, tmpfs: Callable[..., Path]
) -> None:
    read_only = tmpfs(read_only=True)
    table = run("analyze", "--db", filled_db, "--table", "summary", "--out", read_only / "s.csv")
    assert_one_line(table, 1, "cannot write", "Read-only file system")
    figure = run("analyze", "--db", filled_db, "--figure", "speed", "--out", read_only)
    assert_one_line(figure, 1, "cannot write", "Read-only file system")


def test_a_figure_out_that_is_an_existing_file_is_one_line(filled_db: Path, tmp_path: Path) -> None:
    notes = tmp_path / "notes.db"
    notes.write_text("my notes")
    result = run("analyze", "--db", filled_db, "--figure", "speed", "--out", notes)
    assert_one_line(result, 2, f"cannot write into {notes}: it is a file, not a folder")
    assert notes.read_text() == "my notes"


def test_analyze_replaces_a_figure_but_not_a_file_of_another_kind(
    filled_db: Path, tmp_path: Path
) -> None:
    assert run("analyze", "--db", filled_db, "--figure", "speed", "--out", tmp_path).exit_code == 0
    again = run("analyze", "--db", filled_db, "--figure", "speed", "--out", tmp_path)
    assert again.exit_code == 0, again.output
    (tmp_path / "speed.png").write_text("not a picture")
    refused = run("analyze", "--db", filled_db, "--figure", "speed", "--out", tmp_path)
    assert_one_line(refused, 2, "it is text, not a png file")
    assert (tmp_path / "speed.png").read_text() == "not a picture"
    report = tmp_path / "report"
    report.mkdir()
    (report / "summary.md").write_bytes(b"\x89PNG\r\n\x1a\n")
    refused = run("analyze", "--db", filled_db, "--all", "--out", report)
    assert_one_line(refused, 2, "summary.md", "it is a PNG image")
    # All files are checked before any is written: the folder is as it was.
    assert _listing(report) == ["summary.md"]


@pytest.mark.parametrize(
    ("args", "what"),
    [
        (["--table", "summary"], "table summary"),
        (["--figure", "speed"], "figure speed"),
        (["--figure", "hypervolume"], "figure hypervolume"),
    ],
)
def test_generation_is_refused_where_it_changes_nothing(
    filled_db: Path, args: list[str], what: str
) -> None:
    result = run("analyze", "--db", filled_db, *args, "--generation", "99")
    assert_one_line(
        result, 2, "--generation", what, "speed-threshold" if "table" in what else "pareto"
    )


def test_generation_applies_where_it_is_used(filled_db: Path) -> None:
    result = run("analyze", "--db", filled_db, "--table", "joints", "--generation", "1")
    assert result.exit_code == 0, result.output
    missing = run("analyze", "--db", filled_db, "--table", "joints", "--generation", "99")
    assert_one_line(missing, 2, "has no generation 99 (stored: 0..2)")


def test_replay_files_replace_only_their_kind_and_appear_whole(
    filled_db: Path, tmp_path: Path
) -> None:
    trajectory, urdf = tmp_path / "run.csv", tmp_path / "robot.urdf"
    video = tmp_path / "run.gif"
    video.write_text("a note, not a video")
    base = ["replay", ROBOT, "--db", filled_db, "--duration", "0.5", "--json"]
    files = ["--trajectory", trajectory, "--urdf", urdf, "--video", video, "--fps", "4"]
    refused = run(*base, *files)
    assert_one_line(refused, 2, f"refusing to replace {video}: it is text, not a gif file")
    assert _listing(tmp_path) == ["results.db", "run.gif"]
    done = run(*base, *files, "--force")
    assert done.exit_code == 0, done.output
    report: dict[str, Any] = json.loads(done.output)
    assert report["files"] == {
        "trajectory": str(trajectory),
        "urdf": str(urdf),
        "video": str(video),
    }
    assert video.read_bytes()[:6] == b"GIF89a"
    assert len(pd.read_csv(trajectory)) >= 2
    assert _listing(tmp_path) == ["results.db", "robot.urdf", "run.csv", "run.gif"]


def test_a_robot_id_that_starts_with_a_dash_is_explained(
    tmp_path: Path, fill_run: Callable[..., list[list[str]]], tiny_config: Callable[[str], Any]
) -> None:
    db = tmp_path / "dash.db"
    with open_store(db, create=True) as store:
        experiment = store.create_experiment(tiny_config("baseline", stored_as="-x"), "0.1.0")
        fill_run(store, store.create_run(experiment, 0, seed=1), "-x", 0, 1, 2, seed=3)
    result = run("replay", "-x-r0-g0-i0", "--db", db)
    assert result.exit_code == 2
    assert "goes after '--': revolt replay -- -x-r0-g0-i0" in result.output
    # ... and that is indeed how it is replayed.
    done = run("replay", "--db", db, "--duration", "0.2", "--json", "--", "-x-r0-g0-i0")
    assert done.exit_code == 0, done.output
    assert json.loads(done.output)["robot_id"] == "-x-r0-g0-i0"


def test_sample_does_not_replace_another_kind_of_file(tmp_path: Path) -> None:
    drawing = tmp_path / "robot.urdf"
    drawing.write_bytes(b"\x89PNG\r\n\x1a\n" + b"\x00" * 16)
    result = run("sample", "--seed", "1", "--urdf", drawing)
    assert_one_line(result, 2, "it is a PNG image, not a urdf file")
    assert run("sample", "--seed", "1", "--urdf", drawing, "--force").exit_code == 0
    assert drawing.read_text().startswith("<?xml")


def test_regress_update_refuses_a_database_before_running(filled_db: Path) -> None:
    before = filled_db.read_bytes()
    result = run("regress", "--config", GOLDEN_CONFIG, "--golden", filled_db, "--update")
    assert_one_line(result, 2, "it is a SQLite database, not a json file")
    assert filled_db.read_bytes() == before
