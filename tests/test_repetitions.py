"""Statistics whose unit is the repetition, on a hand-made store with clones.

Every robot is stored through the store's API with a real genotype whose body the
analysis develops again; the measures are chosen by hand so that the distinct counts,
the per-repetition medians and the tests can be worked out here independently.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from scipy import stats

from revolt.analysis import TableOptions, load_analysis, make_table, render_text
from revolt.analysis.stats import (
    RESAMPLES,
    RankTest,
    a12_effect,
    holm,
    moved_pairs,
    rank_biserial,
    rank_test,
    verdict,
)
from revolt.body import descriptors
from revolt.cli import cli
from revolt.config import ExperimentConfig
from revolt.executors import EvalTask
from revolt.genotype import from_text, to_json
from revolt.measures import GenerationSummary, Measures
from revolt.store import RobotRow, open_store, robot_id

# Two genotypes of one body (same hinge, other oscillator) and one of a larger body.
ONE = to_json(from_text({"C": "C addf AJ1(2,3,4)"}))
SAME_BODY = to_json(from_text({"C": "C addf AJ1(5,6,7)"}))
LARGER = to_json(from_text({"C": "C addf AJ1(2,3,4) addf AJ2(5,6,7)"}))

# Per experiment and repetition: the final population as (genotype, speed) pairs.
# Equal pairs are clones: the same genotype with the same outcome.
POPULATIONS = {
    "baseline": [
        [(ONE, 3.0)] * 4,
        [(ONE, 3.5), (ONE, 3.5), (SAME_BODY, 3.6), (SAME_BODY, 3.6)],
        [(ONE, 4.0), (ONE, 4.0), (ONE, 4.0), (LARGER, 1.0)],
    ],
    "battery": [
        [(ONE, 1.0), (ONE, 1.0), (SAME_BODY, 1.2), (LARGER, 2.0)],
        [(ONE, 2.5), (SAME_BODY, 0.5), (SAME_BODY, 0.7), (LARGER, 0.1)],
        [(ONE, 1.5), (ONE, 1.5), (ONE, 1.5), (SAME_BODY, 1.9)],
    ],
}


def _row(config: ExperimentConfig, rid: str, genotype: str, speed: float) -> RobotRow:
    body = EvalTask.of(config, genotype).develop().body
    energy = 0.05 / speed  # one outcome per speed, as a simulation would give
    return RobotRow(
        id=rid,
        genotype_json=genotype,
        parents=(),
        born=0,
        descriptors=descriptors(body),
        measures=Measures(
            speed=speed,
            remaining_charge=1.0 - energy,
            energy=energy,
            balance=0.9,
            lifetime=2.0,
            depleted=False,
            valid=True,
            failure=None,
            final_pose=(speed, 0.0, 0.1, 0.0, 0.0, 0.0, 1.0),
        ),
    )


def _store(
    path: Path,
    tiny_config: Callable[..., ExperimentConfig],
    battery_seed: int | None = None,
    paired: bool = True,
) -> Path:
    with open_store(path, create=True) as store:
        for name, repetitions in POPULATIONS.items():
            config = tiny_config(name)
            evolution = dataclasses.replace(config.evolution, paired=paired)
            config = dataclasses.replace(config, evolution=evolution)
            if name == "battery" and battery_seed is not None:
                config = dataclasses.replace(config, seed=battery_seed)
            experiment = store.create_experiment(config)
            for repetition, members in enumerate(repetitions):
                run = store.create_run(experiment, repetition, seed=config.seed + repetition)
                rows = [
                    _row(config, robot_id(name, repetition, 0, i), genotype, speed)
                    for i, (genotype, speed) in enumerate(members)
                ]
                ids = [row.id for row in rows]
                store.save_generation(
                    run,
                    0,
                    rows,
                    ids,
                    0.0,
                    {},
                    0.1,
                    len(rows),
                    summary=GenerationSummary.of([r.measures for r in rows]),
                )
                store.set_run_status(run, "finished")
    return path


@pytest.fixture
def clones_db(tmp_path: Path, tiny_config: Callable[..., ExperimentConfig]) -> Path:
    """Both experiments on one seed and shared streams: their repetitions are paired."""
    return _store(tmp_path / "clones.db", tiny_config)


def _joints(genotype: str, tiny_config: Callable[..., ExperimentConfig]) -> int:
    return len(EvalTask.of(tiny_config("baseline"), genotype).develop().body.hinges)


def _chosen_medians(name: str, keep: Callable[[str], bool]) -> list[float]:
    return [
        float(np.median([speed for genotype, speed in members if keep(genotype)]))
        for members in POPULATIONS[name]
    ]


def test_joints_table_counts_distinct_robots_and_tests_the_repetitions(
    clones_db: Path, tiny_config: Callable[..., ExperimentConfig]
) -> None:
    joints = _joints(ONE, tiny_config)
    assert joints == _joints(SAME_BODY, tiny_config) != _joints(LARGER, tiny_config)
    with open_store(clones_db, create=False) as store:
        table = make_table("joints", load_analysis(store), TableOptions(joints=joints))
    rows = table.frame.set_index("experiment")
    # baseline: 11 robots of one body: 2 genotypes, outcomes 3.0, 3.5, 3.6, 4.0.
    assert rows.loc["baseline", ["robots", "genotypes", "outcomes"]].tolist() == [11, 2, 4]
    # battery: 10 robots: outcomes 1.0, 1.2, 2.5, 0.5, 0.7, 1.5, 1.9.
    assert rows.loc["battery", ["robots", "genotypes", "outcomes"]].tolist() == [10, 2, 7]
    assert any(
        "clones dominate" in note and "baseline's 11 robots are 4 distinct outcomes" in note
        for note in table.notes
    )
    assert not any("battery's" in note for note in table.notes)

    per_rep = table.repetitions
    assert per_rep is not None
    assert per_rep["bodies"].tolist() == [1] * 6  # ONE and SAME_BODY develop alike
    assert per_rep["robots"].tolist() == [4, 4, 3, 3, 3, 4]
    assert per_rep["share"].tolist() == pytest.approx([1, 1, 0.75, 0.75, 0.75, 1])
    keep = lambda genotype: genotype != LARGER  # noqa: E731
    baseline, battery = _chosen_medians("baseline", keep), _chosen_medians("battery", keep)
    assert per_rep["median"].tolist() == pytest.approx(baseline + battery)
    # faster than 7 cm/s: none
    assert per_rep["faster"].tolist() == [0.0] * 6

    assert table.comparison is not None and table.comparison.test is not None
    test = table.comparison.test
    seed = tiny_config("baseline").seed
    assert (
        test.paired
        and table.comparison.pairing == f"paired (evolution.paired, both on seed {seed})"
    )
    expected = stats.wilcoxon(baseline, battery, method="exact")
    assert test.test == "Wilcoxon signed-rank" and test.method == "exact"
    assert test.statistic == expected.statistic and test.p == pytest.approx(expected.pvalue)
    assert test.p == pytest.approx(0.25) == test.smallest_p  # 3 pairs, all one way
    # Every baseline repetition beats its battery pair: the paired effect is all one way.
    assert (test.effect_name, test.effect, test.moved) == ("rank-biserial r", 1.0, (3, 0, 0))
    assert test.difference == pytest.approx(np.mean(np.subtract(baseline, battery)))
    bootstrap = stats.bootstrap(
        (np.subtract(baseline, battery),),
        np.mean,
        n_resamples=RESAMPLES,
        method="percentile",
        rng=np.random.default_rng(0),
    )
    assert test.ci == pytest.approx(tuple(bootstrap.confidence_interval))


@pytest.mark.parametrize(
    ("battery_seed", "paired", "why"),
    [(99, True, "their seeds differ"), (None, False, "evolution.paired = false")],
)
def test_independent_experiments_are_compared_with_mann_whitney(
    tmp_path: Path,
    tiny_config: Callable[..., ExperimentConfig],
    battery_seed: int | None,
    paired: bool,
    why: str,
) -> None:
    db = _store(tmp_path / "independent.db", tiny_config, battery_seed, paired)
    joints = _joints(ONE, tiny_config)
    with open_store(db, create=False) as store:
        table = make_table("joints", load_analysis(store), TableOptions(joints=joints, seed=3))
    assert table.comparison is not None and table.comparison.test is not None
    test = table.comparison.test
    assert not test.paired and why in table.comparison.pairing
    keep = lambda genotype: genotype != LARGER  # noqa: E731
    baseline, battery = _chosen_medians("baseline", keep), _chosen_medians("battery", keep)
    expected = stats.mannwhitneyu(baseline, battery, method="exact")
    assert test.test == "Mann-Whitney U" and test.method == "exact"
    assert (test.statistic, test.p) == pytest.approx((expected.statistic, expected.pvalue))
    assert test.smallest_p == pytest.approx(0.1)  # 2 / C(6, 3)
    text = render_text(table, "md")
    assert "Mann-Whitney U U = 9, p = 0.1 (exact" in text and "seed 3" in text
    assert "The paper's robot-level Welch's t-test" in text and "NaN" not in text


def _hand_a12(a: list[float], b: list[float]) -> float:
    wins = sum(1.0 if x > y else 0.5 if x == y else 0.0 for x in a for y in b)
    return wins / (len(a) * len(b))


def test_a12_is_the_share_of_wins_with_ties_counting_half() -> None:
    a, b = [3.0, 2.0, 2.0, 5.0], [2.0, 1.0, 4.0]
    assert a12_effect(a, b) == pytest.approx(_hand_a12(a, b)) == pytest.approx(8 / 12)
    assert a12_effect(b, a) == pytest.approx(1 - 8 / 12)


def _hand_u(a: tuple[float, ...], b: tuple[float, ...]) -> float:
    return sum(1.0 if x > y else 0.5 if x == y else 0.0 for x in a for y in b)


def test_tied_repetitions_get_the_exact_permutation_p() -> None:
    # Ties (integer medians of joints, say) void scipy's exact table: every split of the
    # six values into 3 and 3 is enumerated instead, here by hand.
    a, b = [5.0, 5.0, 6.0], [4.0, 5.0, 4.0]
    result = rank_test(a, b, paired=False, seed=0)
    assert result.method == "exact permutation (ties)"
    pooled = a + b
    observed = abs(_hand_u(tuple(a), tuple(b)) - 4.5)
    splits = list(itertools.combinations(range(6), 3))
    extreme = 0
    for chosen in splits:
        x = tuple(pooled[i] for i in chosen)
        y = tuple(pooled[i] for i in range(6) if i not in chosen)
        extreme += abs(_hand_u(x, y) - 4.5) >= observed - 1e-12
    assert result.p == pytest.approx(extreme / len(splits))
    assert result.statistic == _hand_u(tuple(a), tuple(b))
    assert result.effect == pytest.approx(_hand_a12(a, b)) and result.effect_name == "A12"


def test_one_repetition_each_gives_p_1_and_no_interval() -> None:
    result = rank_test([2.0], [1.0], paired=True, seed=0)
    assert (result.p, result.smallest_p, result.ci) == (1.0, 1.0, None)
    assert result.notes == ("no bootstrap CI from a single pair of repetitions",)
    same = rank_test([1.0, 2.0], [1.0, 2.0], paired=True, seed=0)
    assert (same.p, same.difference, same.ci) == (1.0, 0.0, (0.0, 0.0))


def test_the_seed_is_recorded_and_decides_the_interval() -> None:
    a, b = [3.1, 2.9, 3.6, 3.3, 2.8], [1.2, 2.0, 1.7, 1.1, 2.2]
    first, again = (rank_test(a, b, paired=False, seed=7) for _ in range(2))
    other = rank_test(a, b, paired=False, seed=8)
    assert first == again and first.seed == 7
    assert first.ci != other.ci and first.p == other.p


def test_cli_prints_both_tests_and_takes_a_quantile_threshold(clones_db: Path) -> None:
    result = CliRunner().invoke(
        cli, ["analyze", "--db", str(clones_db), "--table", "speed-threshold", "--threshold",
              "q0.5", "--format", "json", "--seed", "5"]
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    document = json.loads(result.output)
    speeds = [speed for members in POPULATIONS.values() for rep in members for _, speed in rep]
    value = float(np.quantile(speeds, 0.5))
    assert f"faster than {value:.4g} cm/s (the 0.5 quantile" in document["title"]
    fast = [s for members in POPULATIONS.values() for rep in members for _, s in rep if s > value]
    assert sum(row["robots"] for row in document["rows"]) == len(fast)
    assert document["repetition_test"]["rep_seed"] == 5
    assert document["welch"]["label"].startswith("The paper's robot-level")


def test_cli_findings_print_the_holm_adjusted_p_beside_the_raw_p(clones_db: Path) -> None:
    result = CliRunner().invoke(
        cli, ["analyze", "--db", str(clones_db), "--table", "findings", "--format", "json"]
    )
    assert result.exit_code == 0, result.output
    rows = json.loads(result.output)["rows"]
    raw = [row["p"] for row in rows]
    assert [row["p_holm"] for row in rows] == pytest.approx(_hand_holm(raw))
    assert all(row["verdict"] for row in rows)
    text = CliRunner().invoke(cli, ["analyze", "--db", str(clones_db), "--table", "findings"])
    assert text.exit_code == 0 and "p_holm" in text.output and "verdict" in text.output


def test_paper_threshold_scales_by_the_battery_median(clones_db: Path) -> None:
    result = CliRunner().invoke(
        cli, ["analyze", "--db", str(clones_db), "--table", "speed-threshold",
              "--threshold", "paper:2", "--format", "json"]
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    battery = [speed for rep in POPULATIONS["battery"] for _, speed in rep]
    value = 2 * 7.0 * float(np.median(battery)) / 3.95
    title = json.loads(result.output)["title"]
    assert f"faster than {value:.4g} cm/s (2 x the paper's 7 cm/s scaled by battery" in title


@pytest.mark.parametrize("bad", ["q1.5", "paper:-1", "fast", "nan"])
def test_a_bad_threshold_is_one_line_and_exit_2(clones_db: Path, bad: str) -> None:
    result = CliRunner().invoke(
        cli, ["analyze", "--db", str(clones_db), "--table", "joints", "--threshold", bad]
    )
    assert result.exit_code == 2
    assert "--threshold" in result.output and "Traceback" not in result.output
    assert len(result.output.strip().splitlines()) == 1


# --- small runs: tables with nothing in them say why --------------------------------------


def test_an_empty_threshold_table_names_the_fastest_robot_and_a_threshold_to_try(
    tiny_evolved_db: Path,
) -> None:
    with open_store(tiny_evolved_db, create=False) as store:
        final = store.population_frame()
    final = final[final["generation"] == final.groupby("experiment")["generation"].transform("max")]
    line = float(final["speed"].max()) + 1.0
    result = CliRunner().invoke(
        cli, ["analyze", "--db", str(tiny_evolved_db), "--table", "speed-threshold",
              "--threshold", str(line), "--format", "md"]
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "NaN" not in result.output
    for name, rows in final.groupby("experiment"):
        best = rows.sort_values("speed", ascending=False).iloc[0]
        assert (
            f"{name}: no final robot is faster than {line:.4g} cm/s (its fastest, "
            f"{best['robot_id']}, reaches {best['speed']:.3g} cm/s); try a lower --threshold"
        ) in result.output
    assert "--threshold q" in result.output
    assert "Repetition-level test on the median joints per repetition" in result.output
    assert "not computed (no repetition of baseline or battery has a value)" in result.output


def test_an_empty_joints_table_lists_the_joints_there_are(tiny_evolved_db: Path) -> None:
    with open_store(tiny_evolved_db, create=False) as store:
        final = store.population_frame()
    final = final[final["generation"] == final.groupby("experiment")["generation"].transform("max")]
    absent = max(int(final["joints"].max()) + 1, 1)
    result = CliRunner().invoke(
        cli, ["analyze", "--db", str(tiny_evolved_db), "--table", "joints",
              "--joints", str(absent)]
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    text = " ".join(result.output.split())  # Rich wraps long lines
    assert "NaN" not in text
    for name, rows in final.groupby("experiment"):
        most = int(rows["joints"].max())
        assert f"{name}: no final robot has exactly {absent} joints (its {len(rows)} final" in text
        assert f"try --joints {most} or --min-joints {most}" in text


def test_the_report_of_a_small_run_has_no_nan(tiny_evolved_db: Path, tmp_path: Path) -> None:
    out = tmp_path / "report"
    result = CliRunner().invoke(
        cli, ["analyze", "--db", str(tiny_evolved_db), "--all", "--no-videos", "--out", str(out)]
    )
    assert result.exit_code == 0, result.output
    pages = sorted(out.glob("*.md"))
    assert out / "report.md" in pages and out / "joints.md" in pages
    for page in pages:
        assert "NaN" not in page.read_text(), page.name
    for csv in out.glob("*.csv"):
        assert "nan" not in csv.read_text().lower(), csv.name
    # One repetition each: the findings say why they have no interval.
    assert "no bootstrap CI: a group has a single repetition" in (out / "findings.md").read_text()
    per_rep = (out / "joints-repetitions.csv").read_text().splitlines()
    assert per_rep[0].startswith("experiment,repetition,robots,share,median,mean,faster")
    assert "Repetition-level test on the median speed" in (out / "report.md").read_text()


def test_findings_table_tests_each_finding_on_the_repetitions(clones_db: Path) -> None:
    with open_store(clones_db, create=False) as store:
        table = make_table("findings", load_analysis(store), TableOptions(threshold=3.2))
    speeds = {
        name: [[speed for _, speed in members] for members in reps]
        for name, reps in POPULATIONS.items()
    }
    per_rep = table.repetitions
    assert per_rep is not None
    medians = {name: [float(np.median(rep)) for rep in reps] for name, reps in speeds.items()}
    assert per_rep["speed"].tolist() == pytest.approx(medians["baseline"] + medians["battery"])
    faster = [np.mean(np.array(rep) > 3.2) for name in POPULATIONS for rep in speeds[name]]
    assert per_rep["faster"].tolist() == pytest.approx(faster)
    # ONE and SAME_BODY are one body, LARGER another.
    assert per_rep["bodies"].tolist() == [1, 1, 2, 2, 2, 1]
    rows = table.frame.set_index("finding")
    speed = rows.loc["speed"]
    assert speed["baseline"] == "3, 3.55, 4" and speed["battery"] == "1.1, 0.6, 1.5"
    expected = stats.wilcoxon(medians["baseline"], medians["battery"], method="exact")
    assert speed["p"] == pytest.approx(expected.pvalue) and speed["method"] == "exact"
    pooled = [list(itertools.chain.from_iterable(speeds[name])) for name in POPULATIONS]
    welch = stats.ttest_ind(pooled[0], pooled[1], equal_var=False)
    assert speed["welch_p"] == pytest.approx(welch.pvalue)
    # Differences in bodies -1, -1, +1: every sign flip of three equal ranks gives p = 1.
    bodies = rows.loc["bodies"]
    assert bodies["method"] == "exact permutation (ties)" and bodies["p"] == 1.0
    # Paired, so the effect is the rank-biserial r: one rank up, two of the same size down.
    assert bodies["effect"] == pytest.approx((2 - 4) / 6)
    assert rows["p_holm"].tolist() == pytest.approx(_hand_holm(rows["p"].tolist()))
    assert bodies["verdict"].startswith("cannot tell: 3 pairs cannot give p below 0.25")
    assert any("clones dominate" in note for note in table.notes)
    text = render_text(table, "md")
    assert "difference [95% CI]" in text and "NaN" not in text
    assert "p: Wilcoxon signed-rank on those values, paired" in text


def test_one_repetition_against_one_with_a_tie_gives_p_1() -> None:
    result = rank_test([1.0], [1.0], paired=False, seed=0)
    assert (result.p, result.effect, result.ci) == (1.0, 0.5, None)


@pytest.mark.parametrize("width", [80, 200])
def test_a_terminal_shows_every_number_whole(clones_db: Path, width: int) -> None:
    import io

    from rich.console import Console

    from revolt.analysis import to_rich

    with open_store(clones_db, create=False) as store:
        table = make_table("findings", load_analysis(store), TableOptions())
    console = Console(file=io.StringIO(), width=width, force_terminal=False)
    to_rich(table, console)
    text = console.file.getvalue()  # type: ignore[attr-defined]
    assert max(len(line) for line in text.splitlines()) <= width
    per_rep = table.repetitions
    assert per_rep is not None
    for value in per_rep["speed"]:
        assert f"{value:.4g}" in text
    # The narrow terminal gets one line per row, the wide one a table.
    assert ("- finding: speed;" in text) == (width == 80)


def _hand_holm(p: list[float]) -> list[float]:
    """Holm's step-down adjustment written out: the i-th smallest p times (m - i), kept
    non-decreasing and at most 1."""
    order = sorted(range(len(p)), key=lambda i: p[i])
    adjusted, running = [0.0] * len(p), 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(p) - rank) * p[i]))
        adjusted[i] = running
    return adjusted


def test_holm_adjusts_a_family_and_leaves_a_missing_test_out() -> None:
    p = [0.01, 0.04, 0.03, 0.2, 0.004]
    assert holm(p) == pytest.approx(_hand_holm(p))
    # A test not computed is not part of the family: the others are adjusted over four.
    with_gap = holm([0.01, math.nan, 0.04, 0.03, 0.2])
    assert math.isnan(with_gap[1])
    assert [with_gap[i] for i in (0, 2, 3, 4)] == pytest.approx(_hand_holm([0.01, 0.04, 0.03, 0.2]))


def test_ten_against_ten_with_ties_is_enumerated_exactly() -> None:
    a = [1.0, 2.0, 2.0, 3.0, 4.0, 5.0, 5.0, 6.0, 7.0, 8.0]
    b = [2.0, 3.0, 3.0, 4.0, 6.0, 6.0, 7.0, 8.0, 9.0, 9.0]
    result = rank_test(a, b, paired=False, seed=0)
    assert result.method == "exact permutation (ties)"
    pooled = np.array(a + b)
    ranks = stats.rankdata(pooled)
    splits = np.array(list(itertools.combinations(range(20), 10)))
    assert len(splits) == 184_756
    u = ranks[splits].sum(axis=1) - 10 * 11 / 2
    observed = ranks[:10].sum() - 10 * 11 / 2
    extreme = np.abs(u - 50) >= abs(observed - 50) - 1e-9
    assert result.p == pytest.approx(extreme.sum() / len(splits))
    assert result.smallest_p == pytest.approx(2 / 184_756)


def test_rank_biserial_counts_signed_ranks_and_ignores_equal_pairs() -> None:
    a, b = [5.0, 3.0, 4.0, 2.0, 7.0], [1.0, 3.0, 6.0, 1.0, 4.0]
    # Differences 4, 0, -2, 1, 3: ranks of 4, 2, 1, 3 are 4, 2, 1, 3; up 4 + 1 + 3, down 2.
    assert rank_biserial(a, b) == pytest.approx((8 - 2) / 10)
    assert rank_biserial(b, a) == pytest.approx(-(8 - 2) / 10)
    assert moved_pairs(a, b) == (3, 1, 1)
    assert rank_biserial([1.0, 2.0], [1.0, 2.0]) == 0.0


def _test(p: float, smallest: float, ci: tuple[float, float] | None) -> RankTest:
    return RankTest(
        test="Mann-Whitney U",
        paired=False,
        statistic=0.0,
        p=p,
        method="exact",
        effect=0.5,
        effect_name="A12",
        difference=0.1,
        ci=ci,
        n=(10, 10),
        smallest_p=smallest,
        seed=0,
    )


def test_verdicts_follow_the_corrected_p_and_the_floor() -> None:
    assert verdict(_test(0.001, 1e-5, (0.2, 0.9)), 0.01) == "holds"
    floor = _test(1e-5, 1e-5, (0.2, 0.9))
    assert verdict(floor, 7e-5) == "holds, at the least p these repetitions can give"
    # Significant alone, not after its family's correction.
    weak = verdict(_test(0.03, 1e-5, (-0.1, 0.4)), 0.09)
    assert weak == "no evidence of a difference (CI of the difference [-0.1, 0.4])"
    # 2 against 4 repetitions can never reach 0.05: no claim either way.
    small = RankTest(**{**_test(0.13, 2 / 15, None).__dict__, "n": (2, 4)})
    assert verdict(small, 0.13) == "cannot tell: 2 and 4 repetitions cannot give p below 0.133"
