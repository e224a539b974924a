"""`revolt.outputs`: the database is never a target, kinds are kept, files appear whole."""

from __future__ import annotations

import os
import stat
from collections.abc import Callable
from pathlib import Path

import pytest

from revolt.errors import RevoltError, UsageError
from revolt.outputs import Outputs, describe_file
from revolt.store import open_store


@pytest.fixture
def database(tmp_path: Path) -> Path:
    path = tmp_path / "results.db"
    open_store(path, create=True).close()
    return path


def _listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def test_the_database_is_refused_by_any_name(
    database: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    outputs = Outputs.for_database(database)
    before = database.read_bytes()
    (tmp_path / "link.db").symlink_to(database)
    os.link(database, tmp_path / "hard.db")
    (tmp_path / "sub").mkdir()
    monkeypatch.chdir(tmp_path / "sub")
    names = ["../results.db", tmp_path / "link.db", tmp_path / "hard.db", database]
    for name in names:
        with pytest.raises(UsageError, match=r"it is the database in use$"):
            outputs.write_text(name, "a,b\n", "csv")
    for suffix in ("-wal", "-shm", "-journal"):
        with pytest.raises(UsageError, match=f"it is the {suffix} file of the database in use"):
            outputs.check(f"../results.db{suffix}", "csv")
    # --force replaces files of another kind, never the database.
    with pytest.raises(UsageError, match="database in use"):
        Outputs.for_database(database, force=True).write_text(database, "x", "csv")
    assert database.read_bytes() == before
    assert not (tmp_path / "results.db-journal").exists()


def test_a_server_database_protects_no_file(tmp_path: Path) -> None:
    target = tmp_path / "results.db"
    Outputs.for_database(None).write_text(target, "a\n", "csv")
    assert target.read_text() == "a\n"


def test_only_a_file_of_the_same_kind_is_replaced_without_force(
    database: Path, tmp_path: Path
) -> None:
    other = tmp_path / "other.db"
    open_store(other, create=True).close()
    png = tmp_path / "figure.csv"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + b"\x00" * 32)
    notes = tmp_path / "notes.csv"
    notes.write_text("old,text\n")
    outputs = Outputs.for_database(database)
    with pytest.raises(UsageError, match=r"it is a SQLite database, not a csv file.*--force"):
        outputs.write_text(other, "a\n", "csv")
    with pytest.raises(UsageError, match="it is a PNG image, not a csv file"):
        outputs.write_text(png, "a\n", "csv")
    with pytest.raises(UsageError, match="it is text, not a png file"):
        outputs.check(notes, "png")
    outputs.write_text(notes, "new,text\n", "csv")
    assert notes.read_text() == "new,text\n"
    Outputs.for_database(database, force=True).write_text(other, "a\n", "csv")
    assert other.read_text() == "a\n"


def test_describe_file_reads_the_first_bytes(tmp_path: Path) -> None:
    cases = {
        "a": (b"PAR1....", "a Parquet file"),
        "b": (b"GIF89a..", "a GIF image"),
        "c": (b"\x00\x00\x00\x18ftypmp42", "an MP4 video"),
        "d": (b"%PDF-1.4", "a PDF document"),
        "e": ("héllo, wörld\n".encode() * 2000, "text"),
        "f": (b"\x00\xff\xfe", "binary data"),
        "g": (b"", "empty"),
    }
    for name, (content, expected) in cases.items():
        (tmp_path / name).write_bytes(content)
        assert describe_file(tmp_path / name) == expected, name


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "robots.csv"
    target.write_text("the old export\n")

    def half_then_fail(path: Path) -> None:
        path.write_text("half of the new")
        raise RuntimeError("the writer broke")

    with pytest.raises(RuntimeError, match="the writer broke"):
        Outputs().write_with(target, "csv", half_then_fail)
    assert target.read_text() == "the old export\n"
    assert _listing(tmp_path) == ["robots.csv"]


def test_the_temporary_file_has_the_targets_suffix_and_folder(tmp_path: Path) -> None:
    seen: list[Path] = []
    Outputs().write_with(tmp_path / "run.mp4", "mp4", lambda path: seen.append(path))
    assert seen[0].parent == tmp_path and seen[0].suffix == ".mp4"
    assert seen[0].name.startswith(".")
    assert _listing(tmp_path) == ["run.mp4"]


def test_a_replaced_file_keeps_its_permissions_and_a_new_one_follows_the_umask(
    tmp_path: Path,
) -> None:
    kept = tmp_path / "kept.csv"
    kept.write_text("x\n")
    kept.chmod(0o640)
    Outputs().write_text(kept, "y\n", "csv")
    assert stat.S_IMODE(kept.stat().st_mode) == 0o640
    previous = os.umask(0o022)
    try:
        Outputs().write_text(tmp_path / "new.csv", "z\n", "csv")
    finally:
        os.umask(previous)
    assert stat.S_IMODE((tmp_path / "new.csv").stat().st_mode) == 0o644


def test_a_symlinked_target_is_written_through_and_the_link_kept(tmp_path: Path) -> None:
    real = tmp_path / "real.csv"
    real.write_text("old\n")
    link = tmp_path / "link.csv"
    link.symlink_to(real)
    Outputs().write_text(link, "new\n", "csv")
    assert link.is_symlink() and real.read_text() == "new\n"


def test_wrong_paths_exit_2_and_refusing_file_systems_exit_1(
    tmp_path: Path, tmpfs: Callable[..., Path]
) -> None:
    with pytest.raises(UsageError, match=r"folder .*nowhere does not exist"):
        Outputs().write_text(tmp_path / "nowhere" / "x.csv", "a\n", "csv")
    (tmp_path / "folder.csv").mkdir()
    with pytest.raises(UsageError, match="it is a folder"):
        Outputs().write_text(tmp_path / "folder.csv", "a\n", "csv")
    full = tmpfs(size="64k")
    with pytest.raises(RevoltError, match="No space left on device") as caught:
        Outputs().write_text(full / "big.csv", "x" * 200_000, "csv")
    assert caught.value.exit_code == 1
    assert _listing(full) == []
    read_only = tmpfs(read_only=True)
    with pytest.raises(RevoltError, match="Read-only file system") as caught:
        Outputs().write_text(read_only / "x.csv", "a\n", "csv")
    assert caught.value.exit_code == 1


def test_a_folder_target_must_not_be_a_file(database: Path, tmp_path: Path) -> None:
    outputs = Outputs.for_database(database)
    with pytest.raises(UsageError, match="it is the database in use"):
        outputs.check_folder(database)
    (tmp_path / "plain.txt").write_text("x")
    with pytest.raises(UsageError, match="it is a file, not a folder"):
        outputs.make_folder(tmp_path / "plain.txt")
    assert outputs.make_folder(tmp_path / "a" / "b").is_dir()
