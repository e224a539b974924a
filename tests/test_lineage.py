"""Lineage: ancestries read from a real evolution, and what the genotypes say of each birth."""

from __future__ import annotations

import itertools
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner, Result

from revolt.analysis import describe_birth, lineage, load_analysis
from revolt.cli import cli
from revolt.genotype import from_text
from revolt.replay import prepare
from revolt.store import open_store

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def run(*args: str | Path) -> Result:
    return CliRunner().invoke(cli, ["analyze", *(str(a) for a in args)])


@pytest.fixture(scope="module")
def robots(views_db: Path) -> pd.DataFrame:
    with open_store(views_db, create=False) as store:
        return store.export_frame().set_index("robot_id", drop=False)


@pytest.fixture(scope="module")
def figure_csv(views_db: Path, tmp_path_factory: pytest.TempPathFactory) -> pd.DataFrame:
    out = tmp_path_factory.mktemp("lineage")
    result = run("--db", views_db, "--figure", "lineage", "--out", out)
    assert result.exit_code == 0, result.output
    image = out / "lineage.png"
    assert image.read_bytes().startswith(PNG_SIGNATURE) and image.stat().st_size > 5_000
    return pd.read_csv(out / "lineage.csv", keep_default_na=False)


def stored_parents(robots: pd.DataFrame, robot_id: str) -> list[str]:
    value = robots.at[robot_id, "parents"]
    return value.split(";") if value else []


def test_each_experiment_gets_the_lineage_of_its_best_final_robot(
    views_db: Path, figure_csv: pd.DataFrame
) -> None:
    with open_store(views_db, create=False) as store:
        best = {name: store.best_robot(name) for name in ("baseline", "battery")}
    assert set(figure_csv["lineage_of"]) == set(best.values())
    for name, robot_id in best.items():
        rows = figure_csv[figure_csv["lineage_of"] == robot_id]
        assert set(rows["experiment"]) == {name}
        itself = rows[rows["depth"] == 0]
        assert itself["robot_id"].tolist() == [robot_id]


def test_lineage_ids_are_the_real_ancestors(figure_csv: pd.DataFrame, robots: pd.DataFrame) -> None:
    for robot_id, rows in figure_csv.groupby("lineage_of"):
        # Walk the stored parents independently: exactly these robots, at these depths.
        expected: dict[str, int] = {str(robot_id): 0}
        frontier = [str(robot_id)]
        while frontier:
            child = frontier.pop(0)
            for parent in stored_parents(robots, child):
                if parent not in expected:
                    expected[parent] = expected[child] + 1
                    frontier.append(parent)
        assert dict(zip(rows["robot_id"], rows["depth"], strict=True)) == expected
        for row in rows.itertuples():
            assert row.parents == robots.at[row.robot_id, "parents"]
            assert row.speed == robots.at[row.robot_id, "speed"]
            assert row.remaining_charge == robots.at[row.robot_id, "remaining_charge"]
        assert rows["born"].min() == 0  # back to the initial population
        assert rows["drawn"].all()  # small lineages are drawn whole


def test_a_lineage_spans_several_generations(figure_csv: pd.DataFrame) -> None:
    # Otherwise the tests above would only see a robot of generation 0 on its own.
    spans = figure_csv.groupby("lineage_of")["born"].nunique()
    assert spans.max() >= 3


def test_the_line_of_descent_runs_parent_to_parent_down_to_generation_0(
    figure_csv: pd.DataFrame, robots: pd.DataFrame
) -> None:
    for robot_id, rows in figure_csv.groupby("lineage_of"):
        line = rows[rows["on_line"]].sort_values("born", ascending=False)
        ids = line["robot_id"].tolist()
        assert ids[0] == robot_id and line["born"].iloc[-1] == 0
        for child, parent in itertools.pairwise(ids):
            assert parent in stored_parents(robots, child)
        assert line["operator"].iloc[-1] == "initial"
        for row in line.iloc[:-1].itertuples():
            two = len(stored_parents(robots, row.robot_id)) == 2
            assert row.operator.startswith("crossover") == two


def test_body_changes_agree_with_the_developed_bodies(
    views_db: Path, figure_csv: pd.DataFrame, robots: pd.DataFrame
) -> None:
    line = figure_csv[figure_csv["on_line"] & (figure_csv["operator"] != "initial")]
    assert set(line["body"]) <= {"new", "kept"} and len(line) > 0
    with open_store(views_db, create=False) as store:
        for row in line.itertuples():
            body = prepare(store.robot(row.robot_id)).robot.body
            parents = {
                prepare(store.robot(p)).robot.body for p in stored_parents(robots, row.robot_id)
            }
            assert (row.body == "kept") == (body in parents), row.robot_id
            if row.body == "kept":
                assert prepare(store.robot(row.kept_from)).robot.body == body


def test_the_table_tells_each_birth_in_words(views_db: Path, figure_csv: pd.DataFrame) -> None:
    result = run("--db", views_db, "--table", "lineage", "--format", "csv")
    assert result.exit_code == 0, result.output
    table = pd.read_csv(pd.io.common.StringIO(result.output), keep_default_na=False)
    for name, rows in table.groupby("experiment"):
        line = figure_csv[(figure_csv["experiment"] == name) & figure_csv["on_line"]]
        line = line.sort_values("born", ascending=False)
        # One row per birth, from the robot back to generation 0, ids shortened to g-i.
        assert rows["robot"].tolist() == [r.split("-", 2)[2] for r in line["robot_id"]]
        assert rows["made_by"].iloc[-1] == "initial population"
        for words, operator in zip(rows["made_by"], line["operator"], strict=True):
            assert words.startswith(operator.split(" ")[0] if operator != "initial" else "init")
        new = rows["body"].str.startswith("new").tolist()
        assert new == (line["body"] == "new").tolist()


def test_robot_option_follows_any_stored_robot(views_db: Path, tmp_path: Path) -> None:
    result = run(
        "--db", views_db, "--figure", "lineage", "--robot", "battery-r1-g3-i2", "--out", tmp_path
    )
    assert result.exit_code == 0, result.output
    rows = pd.read_csv(tmp_path / "lineage.csv")
    assert set(rows["lineage_of"]) == {"battery-r1-g3-i2"}
    assert set(rows["repetition"]) == {1} and rows["born"].max() == 3
    table = run("--db", views_db, "--table", "lineage", "--robot", "battery-r1-g3-i2")
    assert table.exit_code == 0 and "g3-i2" in table.output


def test_an_unknown_robot_is_a_one_line_error(views_db: Path) -> None:
    result = run("--db", views_db, "--figure", "lineage", "--robot", "battery-r0-g9-i9")
    assert result.exit_code == 2, result.output
    assert result.output.strip().splitlines() == [
        "Error: no evaluated robot battery-r0-g9-i9 in the analysed experiments"
    ]


def test_library_lineage_matches_the_cli(views_db: Path, figure_csv: pd.DataFrame) -> None:
    robot_id = str(figure_csv["lineage_of"].iloc[0])
    with open_store(views_db, create=False) as store:
        found = lineage(load_analysis(store), robot_id)
    assert sorted(found.ancestors["robot_id"]) == sorted(
        figure_csv.loc[figure_csv["lineage_of"] == robot_id, "robot_id"]
    )
    assert found.line["robot_id"].iloc[0] == robot_id


# --- what the genotypes say about a birth (hand-written genotypes) ---------------------------

MOTHER = from_text({"C": "C addf B", "B": "movef", "AJ1": "addl B", "AJ2": "addr B"})
FATHER = from_text({"C": "C addl B", "B": "addf B", "AJ1": "movel", "AJ2": "addf B movef"})


def test_a_one_parent_child_is_a_copy_or_a_mutation() -> None:
    assert describe_birth(MOTHER, [("m", MOTHER)]).operator == "copy"
    mutated = from_text({"C": "C addf B", "B": "movef", "AJ1": "addl B movef", "AJ2": "addr B"})
    birth = describe_birth(mutated, [("m", MOTHER)])
    assert birth.operator == "mutation" and birth.mutated_rules == ("AJ1",)


def test_crossover_rules_come_from_either_parent_and_the_rest_was_mutated() -> None:
    child = from_text({"C": "C addf B", "B": "addf B", "AJ1": "movel", "AJ2": "addr B movel"})
    birth = describe_birth(child, [("m", MOTHER), ("f", FATHER)])
    assert birth.operator == "crossover + mutation"
    assert birth.inherited == {"m": ("C",), "f": ("B", "AJ1")}
    assert birth.mutated_rules == ("AJ2",)
    clean = from_text({"C": "C addl B", "B": "movef", "AJ1": "addl B", "AJ2": "addf B movef"})
    assert describe_birth(clean, [("m", MOTHER), ("f", FATHER)]).operator == "crossover"
    # The same robot drawn twice by the tournaments: crossover ran, on one genotype.
    itself = describe_birth(MOTHER, [("m", MOTHER), ("m", MOTHER)])
    assert itself.operator == "crossover" and itself.inherited == {"m": ("C", "B", "AJ1", "AJ2")}


# --- how much of a large lineage is drawn (synthetic frames) --------------------------------


def test_a_wide_and_long_lineage_is_cut_to_what_a_figure_can_show() -> None:
    from test_analysis import synthetic_data

    from revolt.analysis.lineage import LINEAGE_COLUMNS, MAX_ROWS, drawn_ancestors

    data = synthetic_data(seed=3, repetitions=1, generations=40, size=12)
    robot_id = "battery-r0-g39-i0"
    found = lineage(data, robot_id)
    drawn = drawn_ancestors(found)
    assert (
        found.ancestors["born"].nunique() == 40
        and found.ancestors.groupby("born").size().max() > LINEAGE_COLUMNS
    )
    generations = sorted(drawn["born"].unique())
    assert len(generations) == MAX_ROWS and {0, 39} <= set(generations)
    assert drawn.groupby("born").size().max() == LINEAGE_COLUMNS
    # The line of descent comes first: every drawn generation shows its member of the line.
    on_line = found.ancestors[found.ancestors["on_line"]]
    shown = on_line[on_line["born"].isin(generations)]
    assert set(shown["robot_id"]) <= set(drawn["robot_id"])
    # Generations where the line's body changed take every row left after the first and
    # the last, spread over the run (here there are more of them than rows).
    changed = set(found.line.loc[found.line["body"] == "new", "generation"])
    assert len(changed) > MAX_ROWS
    inner = set(generations) - {0, 39}
    assert inner <= changed and min(inner) < 5 and max(inner) > 34
