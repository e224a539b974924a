"""`revolt evolve` end to end on the tiny profile: CliRunner, subprocess, refusals."""

from __future__ import annotations

import io
import os
import sqlite3
import subprocess
import sys
from collections.abc import Callable
from contextlib import closing
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner
from conftest import Evolution
from rich.console import Console

from revolt.cli import cli
from revolt.cli.progress import ProgressDisplay
from revolt.config import ExperimentConfig
from revolt.meter import Progress
from revolt.store import open_store

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "experiments.toml"


def evolve(db: Path, *extra: str) -> tuple[int, str]:
    args = ["evolve", "--config", str(CONFIG), "--profile", "tiny", "--db", str(db), "--quiet"]
    result = CliRunner().invoke(cli, [*args, *extra])
    return result.exit_code, result.output


def tables(db: Path) -> tuple[pd.DataFrame, pd.DataFrame, list[tuple[str, str]]]:
    """Everything a run produced that must not depend on timing."""
    with open_store(db, create=False) as store:
        export = store.export_frame()
        population = store.population_frame()
    with closing(sqlite3.connect(db)) as connection:
        genotypes = connection.execute("SELECT id, genotype FROM robot ORDER BY id").fetchall()
    return export, population, genotypes


def test_tiny_profile_through_cli_runner(tiny_evolution: Evolution) -> None:
    # The shared evolution is this command: `revolt evolve --profile tiny --quiet`.
    output = tiny_evolution.output
    assert "baseline rep 0: evaluating the initial population" in output
    assert "baseline rep 0: running generation 2/2" in output
    assert f"Done: baseline, battery stored in {tiny_evolution.db}" in output
    with open_store(tiny_evolution.db, create=False) as store:
        population = store.population_frame()
        runs = store.runs_overview()
    # tiny: mu = 4, generations 0..2, both experiments, one repetition each
    sizes = population.groupby(["experiment", "generation"]).size()
    assert set(sizes.index.get_level_values(0)) == {"baseline", "battery"}
    assert list(sizes.loc["battery"].index) == [0, 1, 2]
    assert (sizes == 4).all()
    assert [(run.experiment, run.status) for run in runs] == [
        ("baseline", "finished"),
        ("battery", "finished"),
    ]


@pytest.mark.slow
def test_tiny_profile_as_subprocess_and_same_seed_same_tables(
    tiny_evolved_db: Path, tmp_path: Path
) -> None:
    # The config's executor (a pool of two worker processes) gives what the shared
    # evolution stored, whose evaluations ran in the driver process.
    db = tmp_path / "pool.db"
    command = [sys.executable, "-m", "revolt", "evolve", "--config", str(CONFIG)]
    command += ["--profile", "tiny", "--quiet"]
    done = subprocess.run([*command, "--db", str(db)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "Done: baseline, battery" in done.stdout
    a, b = tables(db), tables(tiny_evolved_db)
    pd.testing.assert_frame_equal(a[0], b[0])
    pd.testing.assert_frame_equal(a[1], b[1])
    assert a[2] == b[2]


def test_another_seed_gives_other_robots(tiny_evolved_db: Path, tmp_path: Path) -> None:
    db = tmp_path / "seed7.db"
    args = ["--experiment", "baseline", "--seed", "7", "--executor", "pool", "--workers", "0"]
    code, output = evolve(db, *args)
    assert code == 0, output
    reference = [row for row in tables(tiny_evolved_db)[2] if row[0].startswith("baseline-")]
    other = tables(db)[2]
    # The same robot ids (where each was born), other genotypes.
    assert [row[0] for row in other] == [row[0] for row in reference]
    assert other != reference


def test_existing_experiment_needs_resume(
    db_path: Path, tiny_config: Callable[..., ExperimentConfig]
) -> None:
    with open_store(db_path, create=True) as store:
        experiment = store.create_experiment(tiny_config("baseline"))
    code, output = evolve(db_path, "--experiment", "baseline")
    assert code == 2
    assert "'baseline' already exists" in output and "--resume" in output
    assert "Traceback" not in output
    with open_store(db_path, create=False) as store:
        assert store.runs(experiment) == []


def test_a_finished_run_resumes_to_nothing_new(tiny_evolved_copy: Path) -> None:
    before = tables(tiny_evolved_copy)
    args = ["--experiment", "baseline", "--resume", "--workers", "0"]
    code, output = evolve(tiny_evolved_copy, *args)
    assert code == 0, output
    assert "baseline rep 0: already finished (2 generations)" in output
    after = tables(tiny_evolved_copy)
    pd.testing.assert_frame_equal(before[0], after[0])
    pd.testing.assert_frame_equal(before[1], after[1])
    assert before[2] == after[2]


def test_resume_with_another_config_is_refused(
    db_path: Path, tiny_config: Callable[..., ExperimentConfig]
) -> None:
    with open_store(db_path, create=True) as store:
        experiment = store.create_experiment(tiny_config("battery"))
    code, output = evolve(db_path, "--experiment", "battery", "--resume", "--seed", "99")
    assert code == 2
    assert "seed" in output and "differs from the stored experiment" in output
    with open_store(db_path, create=False) as store:
        assert store.runs(experiment) == []


def test_resume_on_another_number_of_workers_is_allowed(tiny_evolved_copy: Path) -> None:
    # The executor does not change results, so it is not part of the stored config.
    code, output = evolve(
        tiny_evolved_copy, "--experiment", "battery", "--resume", "--workers", "1"
    )
    assert code == 0, output
    assert "battery rep 0: already finished (2 generations)" in output


def test_foreign_or_corrupt_database_is_left_untouched(tmp_path: Path) -> None:
    garbage = tmp_path / "garbage.db"
    garbage.write_bytes(b"this is not a database at all" * 100)
    foreign = tmp_path / "foreign.db"
    with sqlite3.connect(foreign) as connection:
        connection.execute("CREATE TABLE notes (body TEXT)")
        connection.execute("INSERT INTO notes VALUES ('keep me')")
    for path in (garbage, foreign):
        content = path.read_bytes()
        code, output = evolve(path)
        assert code == 2, output
        assert str(path) in output or path.name in output
        assert "Traceback" not in output
        assert path.read_bytes() == content


BAD_CONFIGS = [
    # (text replaced, replacement, key the message must name)
    ("mu = 100", "mu = 100\nmuu = 3", "muu"),
    ("mu = 100", "mu = -1", "mu"),
    ("mu = 100", 'mu = "many"', "mu"),
    ("mu = 100", "mu = true", "mu"),
    ("tournament_k = 4", "tournament_k = 0", "tournament_k"),
    ("crossover_rate = 0.8", "crossover_rate = 1.5", "crossover_rate"),
    ("duration = 60.0", "duration = -5.0", "duration"),
    ("timestep = 0.005", "timestep = 0", "timestep"),
    ('power = "positive"', 'power = "sideways"', "power"),
    ("max_joints = 10", "max_joints = -2", "max_joints"),
    ('formulation = "nsga2"', 'formulation = "random"', "formulation"),
    ("[protocol.body]", "[protocol.bodyy]", "bodyy"),
    ("repetitions = 10", "repetitions = 1.5", "repetitions"),
    ('kind = "pool"', 'kind = "slurm"', "kind"),
    ("capacity = 3.47", "capacity = 0.0", "capacity"),
    ("seed = 2021", "seed = -3", "seed"),
    ("mu = 100", "mu = [", "line"),
]


@pytest.mark.parametrize(("old", "new", "key"), BAD_CONFIGS)
def test_bad_config_exits_2_naming_the_key(tmp_path: Path, old: str, new: str, key: str) -> None:
    text = CONFIG.read_text()
    assert old in text
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace(old, new, 1))
    db = tmp_path / "r.db"
    result = CliRunner().invoke(cli, ["evolve", "--config", str(bad), "--db", str(db)])
    assert result.exit_code == 2, result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1, result.output
    assert key in lines[0]
    assert "Traceback" not in result.output
    assert not db.exists()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--profile", "huge"], "huge"),
        (["--experiment", "nope"], "nope"),
        (["--config", "/nonexistent/experiments.toml"], "no such config file"),
    ],
)
def test_bad_selection_exits_2(tmp_path: Path, args: list[str], needle: str) -> None:
    base = ["evolve", "--config", str(CONFIG), "--db", str(tmp_path / "r.db")]
    result = CliRunner().invoke(cli, [*base, *args])
    assert result.exit_code == 2, result.output
    assert needle in result.output
    assert "Traceback" not in result.output


def progress(**changes: object) -> Progress:
    base: dict[str, object] = {
        "experiment": "battery",
        "repetition": 0,
        "generation": 1,
        "generations": 2,
        "status": "running",
        "evaluations": 8,
        "evals_per_s": 4.0,
        "best_speed": 1.5,
        "hypervolume": 3.25,
        "eta_s": 65.0,
    }
    return Progress(**(base | changes))  # type: ignore[arg-type]


def test_plain_lines_when_the_console_is_not_a_terminal() -> None:
    buffer = io.StringIO()
    with ProgressDisplay(Console(file=buffer, width=200), live=True) as display:
        display(progress(status="waiting"))
        display(progress(evaluations=8, reused=2))
        # A batch's progress is for the live table only: a log gets a line per generation.
        display(progress(batch_done=3, batch_size=4, batch_reused=1))
        display(progress(generation=2, status="finished", eta_s=0.0))
    lines = buffer.getvalue().splitlines()
    assert len(lines) == 3
    assert lines[0].endswith("battery rep 0: waiting (2 generations)")
    assert lines[1].endswith(
        "battery rep 0: running generation 1/2, 4.0 evals/s, 25% reused, best speed "
        "1.50 cm/s, hypervolume 3.25, eta 1m05s"
    )
    assert "finished generation 2/2" in lines[2]
    assert "\x1b[" not in buffer.getvalue()


def test_the_live_table_shows_the_batch_in_progress_and_the_runs_waiting() -> None:
    buffer = io.StringIO()
    console = Console(file=buffer, width=200, force_terminal=True, color_system=None)
    with ProgressDisplay(console, live=True) as display:
        display(progress(repetition=1, status="waiting"))
        display(progress(batch_done=3, batch_size=12, batch_reused=2))
    shown = buffer.getvalue()  # the last drawing, as the display stopped
    assert "waiting" in shown
    assert "███░░░░░░░░░ 3/12, 2 reused" in shown


def test_names_with_brackets_are_shown_as_written() -> None:
    for terminal in (False, True):
        buffer = io.StringIO()
        console = Console(file=buffer, width=160, force_terminal=terminal, color_system=None)
        with ProgressDisplay(console, live=terminal) as display:
            display(progress(experiment="speed[fast]"))
            display(progress(experiment="odd[/b]"))
        assert "speed[fast]" in buffer.getvalue() and "odd[/b]" in buffer.getvalue()


CHILD = "import os; os.write(1, b'child on fd 1\\n'); os.write(2, b'child on fd 2\\n')"


def test_live_table_keeps_what_child_processes_write_above_it(
    capfd: pytest.CaptureFixture[str],
) -> None:
    buffer = io.StringIO()
    console = Console(file=buffer, force_terminal=True, width=120)
    with ProgressDisplay(console, live=True) as display:
        # Workers write to the inherited descriptors, past Python and Rich.
        subprocess.run([sys.executable, "-c", CHILD], check=True)
        display(progress())
    os.write(1, b"after the display\n")
    shown = buffer.getvalue()
    captured = capfd.readouterr()
    assert "child on fd 1" in shown and "child on fd 2" in shown
    assert "child on fd" not in captured.out + captured.err
    # Descriptors 1 and 2 are given back when the display ends.
    assert "after the display" in captured.out
    # The last drawing of the table holds the run's line.
    assert "revolt evolve" in shown and "1/2" in shown and "3.25" in shown
    assert "1m05s" in shown


def _last_drawing(console: Console) -> list[str]:
    with ProgressDisplay(console, live=True, wide=False) as display:
        display(progress(experiment="battery-long-name", batch_done=3, batch_size=100))
        display(progress(experiment="baseline", repetition=1, status="waiting"))
    return console.file.getvalue().splitlines()  # type: ignore[attr-defined]


def test_the_live_table_fits_an_80_column_terminal() -> None:
    console = Console(file=io.StringIO(), width=80, force_terminal=True, color_system=None)
    lines = _last_drawing(console)
    drawn = [line for line in lines if line.startswith(("┃", "│"))]
    # (Lines with the cursor's control codes are redraws; their text is checked below.)
    assert drawn and all(len(line) <= 80 for line in lines if "\x1b" not in line)
    # Whole cells, never cut: the name, the generation, the eta.
    assert any("battery-long-name" in line and "1/2" in line for line in drawn)
    assert "1m05s" in "".join(drawn)
    assert "more column(s) with --wide" in "".join(lines)
    wide = Console(file=io.StringIO(), width=80, force_terminal=True, color_system=None)
    with ProgressDisplay(wide, live=True, wide=True) as display:
        display(progress())
    # Every column, folded where the width runs out, never cut short.
    shown = wide.file.getvalue()  # type: ignore[attr-defined]
    assert "3.25" in shown and "4.0" in shown and "1m05s" in shown and "…" not in shown


def more_repetitions(folder: Path, repetitions: int) -> Path:
    """experiments.toml with the tiny profile's number of repetitions changed."""
    text = CONFIG.read_text()
    old = "[profiles.tiny]         # seconds: tests and CI\nrepetitions = 1\n"
    assert old in text
    path = folder / "experiments.toml"
    path.write_text(text.replace(old, old.replace("= 1", f"= {repetitions}")))
    return path


def test_a_resume_may_add_repetitions_as_if_run_at_once(
    tiny_evolved_copy: Path, tmp_path: Path
) -> None:
    two = more_repetitions(tmp_path, 2)
    args = ["evolve", "--config", str(two), "--profile", "tiny", "--quiet", "--workers", "0"]
    grown = CliRunner().invoke(cli, [*args, "--db", str(tiny_evolved_copy), "--resume"])
    assert grown.exit_code == 0, grown.output
    assert "battery rep 0: already finished" in grown.output
    with open_store(tiny_evolved_copy, create=False) as store:
        assert {r.name: r.config.repetitions for r in store.experiments()} == {
            "baseline": 2,
            "battery": 2,
        }
    fresh = tmp_path / "fresh.db"
    at_once = CliRunner().invoke(cli, [*args, "--db", str(fresh)])
    assert at_once.exit_code == 0, at_once.output
    extended, whole = tables(tiny_evolved_copy), tables(fresh)
    assert set(extended[0]["repetition"]) == {0, 1}
    pd.testing.assert_frame_equal(extended[0], whole[0])
    pd.testing.assert_frame_equal(extended[1], whole[1])
    assert extended[2] == whole[2]


def test_a_resume_may_not_drop_repetitions(tiny_evolved_copy: Path, tmp_path: Path) -> None:
    two = more_repetitions(tmp_path, 2)
    base = ["evolve", "--profile", "tiny", "--quiet", "--workers", "0", "--resume"]
    grown = [*base, "--config", str(two), "--db", str(tiny_evolved_copy)]
    assert CliRunner().invoke(cli, [*grown, "--experiment", "battery"]).exit_code == 0
    before = tables(tiny_evolved_copy)
    code, output = evolve(tiny_evolved_copy, "--experiment", "battery", "--resume")
    assert code == 2
    assert "repetitions: 1 is fewer than the 2 of the stored experiment 'battery'" in output
    assert "Traceback" not in output
    after = tables(tiny_evolved_copy)
    pd.testing.assert_frame_equal(before[0], after[0])
    assert before[2] == after[2]
