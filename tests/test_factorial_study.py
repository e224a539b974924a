"""studies/factorial and studies/window on real evolutions: five tiny cells of
tests/data/factorial.toml (two windows, two energy measures, one battery calibrated
again), each evolved by `revolt evolve` into its own SQLite file."""

from __future__ import annotations

import importlib.util
import math
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from revolt.analysis.data import final_generation
from revolt.analysis.queries import load_analysis
from revolt.cli import cli
from revolt.measures import valid_mask
from revolt.store import open_store

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "tests" / "data" / "factorial.toml"
CELLS = ("long-positive", "long-original", "short-positive", "short-original", "short-original-cal")
FACTORIAL = REPO / "studies" / "factorial" / "factorial.py"
WINDOW = REPO / "studies" / "window" / "window.py"


def _module(path: Path) -> ModuleType:
    spec = importlib.util.spec_from_file_location(path.stem, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up by name
    spec.loader.exec_module(module)
    return module


def _evolve(db: Path, profile: str, *extra: str) -> None:
    args = ["evolve", "--config", str(CONFIG), "--profile", profile, "--db", str(db)]
    result = CliRunner().invoke(cli, [*args, "--workers", "0", "--quiet", *extra])
    assert result.exit_code == 0, result.output


@pytest.fixture(scope="module")
def cells(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("factorial")
    dbs = {name: folder / f"{name}.db" for name in CELLS}
    for name, db in dbs.items():
        _evolve(db, name)
    return dbs


def _run(script: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(script), *args], capture_output=True, text=True, timeout=600
    )


def _hand_holm(p: list[float]) -> list[float]:
    order = sorted(range(len(p)), key=lambda i: p[i])
    adjusted, running = [0.0] * len(p), 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(p) - rank) * p[i]))
        adjusted[i] = running
    return adjusted


@pytest.fixture(scope="module")
def factorial(cells: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("factorial-out")
    args = [a for name in CELLS for a in ("--cell", str(cells[name]))]
    done = _run(FACTORIAL, *args, "--out", str(out))
    assert done.returncode == 0, done.stderr
    return out


def test_cells_are_named_from_their_stored_configs(factorial: Path) -> None:
    summary = pd.read_csv(factorial / "per_repetition.csv")
    assert set(summary["cell"]) == {
        "2s-positive",
        "2s-original",
        "1s-positive",
        "1s-original",
        "1s-original-0_6J",  # the same window and measure on a smaller battery
    }


def test_per_repetition_values_are_the_final_robots_medians(
    cells: dict[str, Path], factorial: Path
) -> None:
    summary = pd.read_csv(factorial / "per_repetition.csv")
    with open_store(cells["short-original"], create=False) as store:
        final = final_generation(load_analysis(store, finished=True))
    valid = final[valid_mask(final)]
    mine = summary[summary["cell"] == "1s-original"].set_index(["experiment", "repetition"])
    for (experiment, repetition), robots in valid.groupby(["experiment", "repetition"]):
        row = mine.loc[(experiment, repetition)]
        assert row["median_speed"] == pytest.approx(float(robots["speed"].median()), abs=1e-12)
        assert row["ran_dry"] == pytest.approx(float(robots["depleted"].astype(bool).mean()))
        assert row["robots"] == len(robots)


def test_every_family_is_holm_corrected_and_the_interaction_is_a_difference_of_differences(
    factorial: Path,
) -> None:
    tests = pd.read_csv(factorial / "tests.csv")
    for _, family in tests.groupby("family"):
        computed = family.dropna(subset=["p"])
        assert computed["p_holm"].tolist() == pytest.approx(_hand_holm(computed["p"].tolist()))
    families = set(tests["family"])
    assert {"1s-original: findings", "2s-positive: reproduction"} <= families
    speed = tests[tests["family"] == "factorial: battery median_speed"].set_index("comparison")
    summary = pd.read_csv(factorial / "per_repetition.csv")
    battery = summary[summary["experiment"] == "battery"].set_index(["cell", "repetition"])
    value = battery["median_speed"]

    def effect(window: str) -> list[float]:
        return [value[(f"{window}-original", r)] - value[(f"{window}-positive", r)] for r in (0, 1)]

    row = speed.loc["interaction: measure effect at 1 s vs at 2 s"]
    assert [float(v) for v in str(row["first"]).split(", ")] == pytest.approx(
        effect("1s"), rel=1e-2
    )
    assert [float(v) for v in str(row["second"]).split(", ")] == pytest.approx(
        effect("2s"), rel=1e-2
    )
    assert row["test"] == "Wilcoxon signed-rank"
    # Two pairs cannot reach p < 0.05: the verdict says so instead of "no difference".
    assert str(row["verdict"]).startswith("cannot tell: 2 pairs")
    assert "calibration 1s-original-0_6J vs 1s-original" in speed.index
    assert not tests["verdict"].str.contains("no difference").any()
    assert tests["id"].is_unique and not tests["id"].str.contains(r"\.").any()
    overview = pd.read_csv(factorial / "overview.csv").set_index("id")
    battery_speeds = value.xs("1s-original").tolist()
    assert overview.loc["1s-original/battery", "median_speed_median"] == pytest.approx(
        float(np.median(battery_speeds))
    )


def test_cells_that_do_not_share_their_initial_populations_are_refused(
    cells: dict[str, Path], tmp_path: Path
) -> None:
    other = tmp_path / "other-seed.db"
    _evolve(other, "short-positive", "--seed", "6")
    done = _run(
        FACTORIAL,
        "--cell",
        str(cells["long-positive"]),
        "--cell",
        str(other),
        "--out",
        str(tmp_path / "out"),
    )
    assert done.returncode != 0
    assert done.stderr.strip().startswith("initial populations differ between cells")
    assert "Traceback" not in done.stderr and not (tmp_path / "out").exists()


def test_trajectory_figures_measure_windows_path_and_turning() -> None:
    window = _module(WINDOW)
    # 8 rows a second for 60 s: 1 cm/s along x for 30 s, then 1 cm/s along y, the core
    # turning steadily by 270 degrees in all (through the +-180 degree wrap of yaw).
    time = np.arange(0, 60.0 + 1e-9, 0.125)
    x = np.where(time <= 30, 0.01 * time, 0.3)
    y = np.where(time <= 30, 0.0, 0.01 * (time - 30))
    yaw = np.angle(np.exp(1j * np.radians(4.5 * time)))
    rows = np.column_stack([time, x, y, np.zeros_like(time), 0 * time, 0 * time, yaw])
    figures = window.trajectory_figures(rows, lifetime=60.0)
    assert figures["speed_10s"] == pytest.approx(1.0)
    assert figures["speed_30s"] == pytest.approx(1.0)
    assert figures["speed_60s"] == pytest.approx(100 * math.hypot(0.3, 0.3) / 60)
    assert figures["path_speed"] == pytest.approx(1.0)
    assert figures["heading_change"] == pytest.approx(270.0)
    # A robot that ran dry at 20 s is measured where it stopped, over the time it lived.
    lived = window.trajectory_figures(rows[time <= 20], lifetime=20.0)
    assert lived["speed_30s"] == lived["speed_60s"] == pytest.approx(1.0)


def test_window_study_replays_every_robot_exactly(cells: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "window"
    # A run of the stored 2 s is the stored evaluation again: the same speed, bit for bit.
    done = _run(WINDOW, "--db", str(cells["long-positive"]), "--out", str(out), "--window", "2",
                "--workers", "1")  # fmt: skip
    assert done.returncode == 0, done.stderr
    robots = pd.read_csv(out / "robots.csv")
    assert (robots["replay_equal"] == 1).all()
    assert (robots["run_speed"] == robots["stored_speed"]).all()
    # Every window past the 2 s run is the whole run, and that is the stored speed.
    assert robots["speed_60s"].to_numpy() == pytest.approx(robots["stored_speed"].to_numpy())
    assert (robots["path_speed"] >= robots["speed_60s"] - 1e-12).all()
    summary = pd.read_csv(out / "per_repetition.csv")
    assert set(summary["experiment"]) == {"baseline", "battery"} and len(summary) == 4
    assert (out / "window.png").stat().st_size > 0 and (out / "study.md").exists()


def test_adjust_corrects_each_family_on_its_own() -> None:
    from revolt.analysis.families import adjust, test_row

    low, high, near = [1, 2, 3, 4, 5, 6], [7, 8, 9, 10, 11, 12], [2, 3, 4, 5, 6, 7]
    rows = [
        test_row("a", "speed", "x vs y", low, high, paired=False, seed=0),
        test_row("a", "joints", "x vs y", low, near, paired=False, seed=0),
        test_row("a", "bodies", "x vs y", [], [1.0], paired=False, seed=0),
        test_row("b", "speed", "x vs y", low, high, paired=False, seed=0),
    ]
    frame = adjust(rows).set_index("id")
    a = frame[frame["family"] == "a"].dropna(subset=["p"])
    assert a["p_holm"].tolist() == pytest.approx(_hand_holm(a["p"].tolist()))
    # Family b has one test: Holm leaves it as it is, whatever family a holds.
    assert frame.loc["b-speed-x-vs-y", "p_holm"] == frame.loc["b-speed-x-vs-y", "p"]
    assert frame.loc["a-bodies-x-vs-y", "verdict"] == "not computed"
    with pytest.raises(ValueError, match="compare the same thing"):
        adjust([rows[0], rows[0]])
