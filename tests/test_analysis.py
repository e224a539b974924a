"""Figures and tables on synthetic frames, checked against pandas/numpy/scipy by hand."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from revolt.analysis import (
    FIGURES,
    AnalysisData,
    FigureOptions,
    TableOptions,
    battery_experiment,
    hypervolume_frame,
    make_figure,
    make_table,
    pareto_points,
    save_figure,
    select_experiments,
    to_markdown,
    welch_test,
)
from revolt.config import ExperimentConfig
from revolt.errors import UsageError
from revolt.evolution import hypervolume_2d
from revolt.genotype import GenotypeSettings, random_genotype, to_json

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
EXPERIMENTS = {"baseline": "speed", "battery": "nsga2"}


def synthetic_population(
    seed: int = 5, repetitions: int = 3, generations: int = 4, size: int = 12
) -> pd.DataFrame:
    """Population rows with the analysis columns; random but reproducible values."""
    rng = np.random.default_rng(seed)
    rows = []
    for exp, formulation in EXPERIMENTS.items():
        for rep in range(repetitions):
            for gen in range(generations):
                for i in range(size):
                    joints = int(rng.integers(0, 11))
                    rows.append(
                        {
                            "experiment": exp,
                            "formulation": formulation,
                            "repetition": rep,
                            "generation": gen,
                            "robot_id": f"{exp}-r{rep}-g{gen}-i{i}",
                            "born": gen,
                            "speed": float(rng.uniform(0, 12)),
                            "remaining_charge": float(rng.uniform(0, 10)),
                            "energy": float(rng.uniform(0, 10)),
                            "balance": float(rng.uniform(0.4, 1.0)),
                            "lifetime": 60.0,
                            "depleted": False,
                            "valid": True,
                            "joints": joints,
                            "bricks": int(rng.integers(0, 21)),
                            "size": joints + 1,
                        }
                    )
    return _with_lineage(pd.DataFrame(rows), seed)


def _with_lineage(frame: pd.DataFrame, seed: int) -> pd.DataFrame:
    """Parents from the run's previous generation and three more descriptors per robot.

    A separate random stream leaves the other columns as they were drawn before.
    """
    rng = np.random.default_rng(seed + 1000)
    parents = []
    for row in frame.itertuples():
        earlier = frame[
            (frame["experiment"] == row.experiment)
            & (frame["repetition"] == row.repetition)
            & (frame["generation"] == row.generation - 1)
        ]["robot_id"].tolist()
        count = int(rng.integers(1, 3))
        parents.append(";".join(rng.choice(earlier, size=count)) if earlier else "")
    frame["parents"] = parents
    for name in ("extensiveness", "coverage", "symmetry"):
        frame[name] = rng.uniform(0, 1, size=len(frame)).round(2)
    return frame


def synthetic_robots(population: pd.DataFrame) -> pd.DataFrame:
    """The robot frame of a synthetic population: every member is born in its generation."""
    return population.drop(columns=["generation"]).reset_index(drop=True)


def synthetic_generations(population: pd.DataFrame, stored: bool = True) -> pd.DataFrame:
    """One row per run and generation; hypervolume stored only for the NSGA-II experiment."""
    keys = ["experiment", "formulation", "repetition", "generation"]
    frame = population[keys].drop_duplicates().reset_index(drop=True)
    rng = np.random.default_rng(11)
    frame["hypervolume"] = [
        float(rng.uniform(10, 80)) if stored and f == "nsga2" else math.nan
        for f in frame["formulation"]
    ]
    frame["wall_time"] = 1.0
    frame["evaluations"] = 12
    return frame


def synthetic_data(seed: int = 5, **kwargs: int) -> AnalysisData:
    population = synthetic_population(seed, **kwargs)
    settings = GenotypeSettings()
    rng = np.random.default_rng(seed + 100)
    genotypes = {rid: to_json(random_genotype(rng, settings)) for rid in population["robot_id"]}
    configs = {
        name: ExperimentConfig.from_dict(
            {"name": name, "seed": 2021, "evolution": {"formulation": formulation}}
        )
        for name, formulation in EXPERIMENTS.items()
    }
    return AnalysisData(
        population,
        synthetic_generations(population),
        configs,
        genotypes=lambda ids: {i: genotypes[i] for i in ids},
        robots=synthetic_robots(population),
    )


@pytest.fixture(scope="module")
def data() -> AnalysisData:
    return synthetic_data()


def _final(data: AnalysisData) -> pd.DataFrame:
    pop = data.population
    return pop[pop["generation"] == pop["generation"].max()]


# --- statistics --------------------------------------------------------------------------


@pytest.mark.parametrize(("name", "column"), [("speed", "speed"), ("battery", "remaining_charge")])
def test_quartile_figures_plot_median_and_quartiles_per_generation(
    data: AnalysisData, name: str, column: str
) -> None:
    plotted = make_figure(name, data).data
    pop = data.population
    assert len(plotted) == 2 * pop["generation"].nunique()
    for row in plotted.itertuples():
        values = pop.loc[
            (pop["experiment"] == row.experiment) & (pop["generation"] == row.generation), column
        ].to_numpy()
        q1, median, q3 = np.percentile(values, [25, 50, 75])
        assert row.median == pytest.approx(median, rel=1e-12)
        assert row.q1 == pytest.approx(q1, rel=1e-12)
        assert row.q3 == pytest.approx(q3, rel=1e-12)
        assert row.n == len(values) == 36


def test_balance_figure_uses_medians_and_battery_max_median_speed(data: AnalysisData) -> None:
    plotted = make_figure("balance", data).data
    pop = data.population
    battery = pop[pop["experiment"] == "battery"]
    medians = battery.groupby("generation")["speed"].apply(lambda s: float(np.median(s)))
    assert plotted["reference_speed"].unique().tolist() == [pytest.approx(medians.max())]
    row = plotted[(plotted["experiment"] == "baseline") & (plotted["generation"] == 2)].iloc[0]
    chosen = pop[(pop["experiment"] == "baseline") & (pop["generation"] == 2)]
    assert row["balance_median"] == pytest.approx(np.median(chosen["balance"]))
    assert row["speed_median"] == pytest.approx(np.median(chosen["speed"]))


def test_balance_figure_spans_the_quartiles_of_balance(data: AnalysisData) -> None:
    plotted = make_figure("balance", data).data
    pop = data.population
    assert len(plotted) == 2 * pop["generation"].nunique()
    for row in plotted.itertuples():
        chosen = pop[(pop["experiment"] == row.experiment) & (pop["generation"] == row.generation)]
        balance = chosen["balance"].to_numpy(dtype=float)
        q1, median, q3 = np.nanpercentile(balance, [25, 50, 75])
        assert (row.balance_q1, row.balance_median, row.balance_q3) == pytest.approx(
            (q1, median, q3), rel=1e-12
        )
        assert row.balance_q1 <= row.balance_median <= row.balance_q3


def test_size_speed_offsets_rows_in_the_image_not_in_the_data(data: AnalysisData) -> None:
    result = make_figure("size-speed", data)
    final = _final(data)
    assert sorted(result.data["joints"]) == sorted(final["joints"])
    ax = result.figure.axes[0]
    drawn = {
        str(c.get_label()): c.get_offsets()[:, 1]
        - result.data.loc[result.data["experiment"] == c.get_label(), "joints"].to_numpy()
        for c in ax.collections
    }
    # Each experiment sits on its own side of the integer row, by a fixed amount.
    assert len(drawn["baseline"]) > 0 and np.allclose(drawn["baseline"], -0.15)
    assert len(drawn["battery"]) > 0 and np.allclose(drawn["battery"], 0.15)


def test_battery_experiment_is_the_nsga2_one_unless_named(data: AnalysisData) -> None:
    assert battery_experiment(data) == "battery"
    assert battery_experiment(data, "baseline") == "baseline"
    with pytest.raises(UsageError, match="no experiment named nope"):
        battery_experiment(data, "nope")


def test_pareto_points_flag_exactly_the_non_dominated_robots(data: AnalysisData) -> None:
    points = pareto_points(data)
    final = _final(data)
    assert len(points) == len(final)
    for exp in EXPERIMENTS:
        rows = points[points["experiment"] == exp]
        xy = rows[["speed", "remaining_charge"]].to_numpy()
        for (x, y), flag in zip(xy, rows["non_dominated"], strict=True):
            dominated = np.any(
                (xy[:, 0] >= x) & (xy[:, 1] >= y) & ((xy[:, 0] > x) | (xy[:, 1] > y))
            )
            assert flag == (not dominated)
        assert rows["non_dominated"].sum() >= 1
        assert rows["generation"].unique().tolist() == [3]


def test_hypervolume_uses_stored_values_and_computes_missing_ones(data: AnalysisData) -> None:
    frame = hypervolume_frame(data)
    gens = data.generations
    stored = gens[gens["experiment"] == "battery"].set_index(["repetition", "generation"])
    for row in frame[frame["experiment"] == "battery"].itertuples():
        assert row.hypervolume == stored.loc[(row.repetition, row.generation), "hypervolume"]
    pop = data.population
    members = pop[
        (pop["experiment"] == "baseline") & (pop["repetition"] == 1) & (pop["generation"] == 2)
    ]
    expected = hypervolume_2d(members[["speed", "remaining_charge"]].to_numpy(), (0.0, 0.0))
    got = frame[
        (frame["experiment"] == "baseline")
        & (frame["repetition"] == 1)
        & (frame["generation"] == 2)
    ]
    assert got["hypervolume"].item() == pytest.approx(expected)
    summary = make_figure("hypervolume", data).data
    row = summary[(summary["experiment"] == "battery") & (summary["generation"] == 0)].iloc[0]
    values = stored.xs(0, level="generation")["hypervolume"].to_numpy()
    assert row["median"] == pytest.approx(np.median(values))
    assert row["q3"] == pytest.approx(np.percentile(values, 75))


def test_speed_threshold_table_matches_pandas_and_scipy(data: AnalysisData) -> None:
    table = make_table("speed-threshold", data, TableOptions(threshold=7.0))
    final = _final(data)
    groups = {
        e: final.loc[(final["experiment"] == e) & (final["speed"] > 7.0), "joints"]
        for e in EXPERIMENTS
    }
    for row in table.frame.itertuples():
        values = groups[row.experiment].to_numpy(dtype=float)
        assert row.robots == len(values) > 2
        assert row.mean_joints == pytest.approx(values.mean())
        assert row.sd_joints == pytest.approx(values.std(ddof=1))
    expected = stats.ttest_ind(groups["baseline"], groups["battery"], equal_var=False)
    assert table.welch is not None
    assert table.welch.p == pytest.approx(expected.pvalue)
    assert table.welch.t == pytest.approx(expected.statistic)


def test_joints_table_matches_pandas_and_scipy(data: AnalysisData) -> None:
    final = _final(data)
    joints = int(final["joints"].mode().iloc[0])
    table = make_table("joints", data, TableOptions(joints=joints))
    groups = {
        e: final.loc[(final["experiment"] == e) & (final["joints"] == joints), "speed"]
        for e in EXPERIMENTS
    }
    for row in table.frame.itertuples():
        values = groups[row.experiment].to_numpy()
        assert row.robots == len(values)
        assert row.mean_speed == pytest.approx(values.mean())
        assert row.sd_speed == pytest.approx(values.std(ddof=1))
    expected = stats.ttest_ind(groups["baseline"], groups["battery"], equal_var=False)
    assert table.welch is not None and table.welch.p == pytest.approx(expected.pvalue)


def test_joints_table_takes_exactly_n_or_at_least_n_and_says_which(data: AnalysisData) -> None:
    final = _final(data)
    joints = int(final["joints"].median())
    exactly = make_table("joints", data, TableOptions(joints=joints))
    at_least = make_table("joints", data, TableOptions(min_joints=joints))
    assert f"exactly {joints} joints" in exactly.title
    assert f"at least {joints} joints" in at_least.title
    for table, chosen in (
        (exactly, final[final["joints"] == joints]),
        (at_least, final[final["joints"] >= joints]),
    ):
        counts = chosen.groupby("experiment").size().to_dict()
        assert dict(zip(table.frame["experiment"], table.frame["robots"], strict=True)) == counts
    assert at_least.frame["robots"].sum() > exactly.frame["robots"].sum()


def test_welch_is_nan_with_a_note_when_a_group_is_too_small(data: AnalysisData) -> None:
    table = make_table("speed-threshold", data, TableOptions(threshold=11.99))
    small = table.frame[table.frame["robots"] < 2]["experiment"].tolist()
    assert small, "a threshold this high should leave a group with fewer than 2 robots"
    assert table.welch is not None and math.isnan(table.welch.p)
    assert table.welch.note is not None and small[0] in table.welch.note
    assert f"not computed (fewer than 2 robots in {small[0]}" in to_markdown(table)
    assert "NaN" not in to_markdown(table)
    result = welch_test([1.0, 2.0], [3.0], ("a", "b"))
    assert math.isnan(result.p) and result.note == "fewer than 2 robots in b"


def test_welch_with_a_constant_group_is_quiet_and_noted() -> None:
    # every baseline robot has 10 joints: scipy alone would warn about precision
    constant, spread = [10.0] * 6, [8.0, 6.0, 10.0, 9.0]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = welch_test(constant, spread, ("baseline", "battery"))
    assert not caught
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        expected = stats.ttest_ind(constant, spread, equal_var=False)
    assert result.p == pytest.approx(expected.pvalue)
    assert result.note == "no spread in baseline"


def test_summary_table_has_quartiles_of_every_measure(data: AnalysisData) -> None:
    frame = make_table("summary", data).frame
    pop = data.population
    assert len(frame) == 8
    row = frame[(frame["experiment"] == "battery") & (frame["generation"] == 1)].iloc[0]
    chosen = pop[(pop["experiment"] == "battery") & (pop["generation"] == 1)]
    for measure in ("speed", "remaining_charge", "balance", "joints"):
        q1, median, q3 = np.percentile(chosen[measure].to_numpy(dtype=float), [25, 50, 75])
        assert row[f"{measure}_median"] == pytest.approx(median)
        assert row[f"{measure}_q1"] == pytest.approx(q1)
        assert row[f"{measure}_q3"] == pytest.approx(q3)
    assert row["robots"] == len(chosen)


# --- selection and errors -----------------------------------------------------------------


def test_comparisons_need_two_experiments(data: AnalysisData) -> None:
    single = select_experiments(data, ["battery"])
    for name in ("speed", "battery", "balance", "size-speed"):
        with pytest.raises(UsageError, match=r"compares 2 experiments .* only 1 .*\(battery\)"):
            make_figure(name, single)
    for name in ("speed-threshold", "joints", "findings"):
        with pytest.raises(UsageError, match="only 1"):
            make_table(name, single)
    assert len(make_figure("pareto", single).data) == len(_final(single))
    assert set(make_table("summary", single).frame["experiment"]) == {"battery"}


def test_unknown_experiment_generation_and_names_are_usage_errors(data: AnalysisData) -> None:
    with pytest.raises(UsageError, match="no experiment named ghost"):
        select_experiments(data, ["ghost"])
    with pytest.raises(UsageError, match="experiment baseline has no generation 9"):
        make_figure("pareto", data, FigureOptions(generation=9))
    with pytest.raises(UsageError, match="unknown figure nope"):
        make_figure("nope", data)
    with pytest.raises(UsageError, match="unknown table nope"):
        make_table("nope", data)


def test_an_earlier_generation_can_be_chosen(data: AnalysisData) -> None:
    points = pareto_points(data, generation=1)
    assert points["generation"].unique().tolist() == [1]
    sizes = make_figure("size-speed", data, FigureOptions(threshold=5.0, generation=1)).data
    assert (sizes["above_threshold"] == (sizes["speed"] > 5.0)).all()


# --- rendering ----------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(FIGURES))
def test_every_figure_renders_a_png_and_its_csv(
    data: AnalysisData, name: str, tmp_path: Path
) -> None:
    result = make_figure(name, data)
    image, table = save_figure(result, tmp_path / name, "png")
    content = image.read_bytes()
    assert content.startswith(PNG_SIGNATURE)
    assert len(content) > 5_000
    written = pd.read_csv(table)
    assert len(written) == len(result.data) > 0
    assert list(written.columns) == [str(c) for c in result.data.columns]


@pytest.mark.parametrize("fmt", ["pdf", "svg"])
def test_figures_render_as_pdf_and_svg(data: AnalysisData, fmt: str, tmp_path: Path) -> None:
    image, _ = save_figure(make_figure("speed", data), tmp_path / "speed", fmt)
    content = image.read_bytes()
    assert image.suffix == f".{fmt}"
    assert content.startswith(b"%PDF") if fmt == "pdf" else b"<svg" in content[:2000]


def test_bodies_figure_draws_the_front_fastest_first(data: AnalysisData) -> None:
    result = make_figure("bodies", data)
    front = pareto_points(data)
    front = front[front["non_dominated"]]
    assert len(result.data) == len(front)
    for _, rows in result.data.groupby("experiment"):
        assert rows["speed"].is_monotonic_decreasing
        assert rows["order"].tolist() == list(range(1, len(rows) + 1))
    drawn = [ax for sub in result.figure.subfigs for ax in sub.axes if ax.patches]
    assert len(drawn) == len(front)


def test_bodies_figure_caps_the_number_of_drawings(data: AnalysisData) -> None:
    result = make_figure("bodies", data, FigureOptions(max_bodies=1))
    assert result.data.groupby("experiment").size().tolist() == [1, 1]
    sizes = pareto_points(data).groupby("experiment")["non_dominated"].sum()
    cut = [exp for exp, size in sizes.items() if size > 1]
    assert cut, "the synthetic fronts should hold more than one robot"
    for exp in cut:
        assert f"{exp}: drew the 1 fastest of {sizes[exp]} robots" in result.notes


def test_bodies_figure_draws_copies_of_one_robot_once() -> None:
    base = synthetic_data()
    front = pareto_points(base)
    front = front[front["non_dominated"] & (front["experiment"] == "battery")]
    front = front.sort_values("speed", ascending=False)  # the figure's order
    assert len(front) >= 3, "the synthetic battery front should hold several robots"
    ids = list(front["robot_id"])
    original = base.genotypes(ids)
    # every battery front robot but the fastest is a copy of the second fastest
    twin = original[ids[1]]
    shared = {rid: (original[rid] if k == 0 else twin) for k, rid in enumerate(ids)}
    data = AnalysisData(
        base.population,
        base.generations,
        base.configs,
        genotypes=lambda wanted: {i: shared.get(i) or base.genotypes([i])[i] for i in wanted},
    )
    result = make_figure("bodies", data)
    battery = result.data[result.data["experiment"] == "battery"]
    assert battery["copies"].tolist() == [1, len(ids) - 1]
    assert f"battery: {len(ids)} front robots, 2 distinct bodies" in result.notes
    everything = make_figure("bodies", data, FigureOptions(copies=True))
    assert (everything.data["experiment"] == "battery").sum() == len(ids)


def test_failed_robots_are_never_on_the_front() -> None:
    population = synthetic_population(seed=9)
    last = population["generation"] == population["generation"].max()
    # The fastest, fullest robot of each experiment failed: it would dominate everything.
    best = population[last].groupby("experiment")["speed"].idxmax()
    population.loc[best, ["speed", "remaining_charge", "valid"]] = [50.0, 10.0, False]
    data = AnalysisData(population, synthetic_generations(population))
    points = pareto_points(data).set_index("robot_id")
    failed = population.loc[best, "robot_id"]
    assert not points.loc[failed, "non_dominated"].any()
    valid = points[points["valid"]]
    for _, rows in valid.groupby("experiment"):
        xy = rows[["speed", "remaining_charge"]].to_numpy()
        for (x, y), flag in zip(xy, rows["non_dominated"], strict=True):
            better = (xy[:, 0] >= x) & (xy[:, 1] >= y) & ((xy[:, 0] > x) | (xy[:, 1] > y))
            assert flag == (not better.any())
