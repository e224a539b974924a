"""The paper's findings as comparisons of repetitions: one row per finding, one test each.

Each finding (the battery experiment is slower, its spread wider, it keeps its charge, its
robots have fewer joints and are steadier, few robots pass the threshold, bodies converge)
becomes a value per repetition of the final generation's valid robots, compared between
the two experiments by the repetition-level rank test; the paper's robot-level Welch test
stands beside it where the finding is about a measure of robots.
"""

from __future__ import annotations

import math

import pandas as pd

from revolt.analysis.data import AnalysisData, final_generation, require_pair
from revolt.analysis.repetitions import (
    RepetitionComparison,
    clone_warning,
    compare_repetitions,
    identities,
    pairing,
)
from revolt.analysis.stats import ALPHA, RankTest, holm, verdict, welch_test
from revolt.analysis.table_base import Table, TableOptions, threshold_text
from revolt.analysis.terrain import objective_title
from revolt.measures import valid_mask

#: (per-repetition column, what it measures, the robots' measure behind it or None).
FINDINGS = (
    ("speed", "median speed (cm/s)", "speed"),
    ("speed_iqr", "spread of speed, 3rd - 1st quartile (cm/s)", None),
    ("faster", "share faster than the threshold", None),
    ("charge", "median remaining charge (J)", "remaining_charge"),
    ("joints", "median joints", "joints"),
    ("balance", "median balance", "balance"),
    ("bodies", "distinct bodies", None),
)


def per_repetition_findings(keyed: pd.DataFrame, threshold: float) -> pd.DataFrame:
    """One row per experiment and repetition of valid final robots (with ``body`` keys):
    the medians of speed, remaining charge, joints and balance, the IQR of speed, the
    share faster than ``threshold`` and the number of distinct bodies."""
    rows = []
    for (experiment, _), robots in keyed.groupby(["experiment", "repetition"]):
        speed = robots["speed"].astype(float)
        rows.append(
            {
                "experiment": experiment,
                "repetition": int(robots["repetition"].iloc[0]),
                "robots": len(robots),
                "speed": float(speed.median()),
                "speed_iqr": float(speed.quantile(0.75) - speed.quantile(0.25)),
                "faster": float((speed > threshold).mean()),
                "charge": float(robots["remaining_charge"].astype(float).median()),
                "joints": float(robots["joints"].astype(float).median()),
                "balance": float(robots["balance"].astype(float).median()),
                "bodies": int(robots["body"].nunique()),
            }
        )
    return pd.DataFrame(rows)


def _labelled(data: AnalysisData, options: TableOptions) -> tuple[tuple[str, str, str | None], ...]:
    """:data:`FINDINGS` with the speed rows named after the experiments' task objective
    (the paper's "median speed (cm/s)" for the paper's task)."""
    name, unit = objective_title(data).rsplit(" (", 1)
    name, unit = name[:1].lower() + name[1:], unit[:-1]
    named = {
        "speed": f"median {name} ({unit})",
        "speed_iqr": f"spread of {name}, 3rd - 1st quartile ({unit})",
    }
    if options.threshold_start is not None:  # a target's threshold is a distance left
        named["faster"] = "share ending with less distance left than the threshold"
    return tuple((column, named.get(column, what), m) for column, what, m in FINDINGS)


def findings_table(data: AnalysisData, options: TableOptions) -> Table:
    """Each finding of the paper, tested on the repetitions of the final generation."""
    pair = require_pair(data, "table findings")
    final = final_generation(data, options.generation)
    valid = final[valid_mask(final)]
    keyed = identities(data, valid)
    summary = per_repetition_findings(keyed, options.threshold)
    paired = pairing(data, pair)
    rows = []
    tests: list[RankTest | None] = []
    said: dict[str, None] = {}  # what the tests could not give (no CI from one repetition)
    findings = _labelled(data, options)
    for column, what, measure in findings:
        comparison = compare_repetitions(summary, column, pair, paired, options.seed, what=what)
        rows.append(_finding_row(column, summary, comparison, keyed, measure))
        tests.append(comparison.test)
        said.update(dict.fromkeys(comparison.test.notes if comparison.test else ()))
    frame = _with_verdicts(pd.DataFrame(rows), tests)
    a, b = pair
    test = "Wilcoxon signed-rank" if paired[0] else "Mann-Whitney U"
    effect = (
        f"effect: the matched-pairs rank-biserial r of {a} over {b} (1: every pair higher "
        f"in {a}, -1: every pair lower)"
        if paired[0]
        else f"effect: A12, the chance that a repetition of {a} has the higher value"
    )
    legend = (
        "Findings, per repetition of its valid final robots: "
        + "; ".join(f"{column}: {what}" for column, what, _ in findings),
        f"{a}, {b}: the value of each repetition; p: {test} on those values, {paired[1]}, "
        f"computed as the method says; p_holm: p adjusted by Holm's method over the "
        f"table's {len(findings)} findings (one family); least_p: the smallest p so few "
        f"repetitions can give; {effect}; difference: {a} - {b}, the mean over repetitions, "
        f"with its 95% bootstrap CI (seed {options.seed}); verdict: a finding holds when "
        f"p_holm < {ALPHA}; welch_p: the paper's robot-level Welch test on the robots' "
        "measure, uncorrected and not a test of repetitions",
        f"Threshold: {threshold_text(options)}",
    )
    warning = clone_warning(keyed, pair)
    notes = (*said, *((f"warning: {warning}",) if warning else ()))
    title = "The paper's findings, tested on repetitions (final generation)"
    return Table("findings", title, frame, notes=notes, repetitions=summary, legend=legend)


def _finding_row(
    column: str,
    summary: pd.DataFrame,
    comparison: RepetitionComparison,
    keyed: pd.DataFrame,
    measure: str | None,
) -> dict[str, object]:
    row: dict[str, object] = {"finding": column}
    for name in comparison.pair:
        values = summary.loc[summary["experiment"] == name, column].dropna()
        row[name] = ", ".join(f"{v:.3g}" for v in values) or "-"
    test = comparison.test
    if test is None:
        row["method"] = f"not computed: {comparison.missing}"
        row.update(dict.fromkeys(("p", "least_p", "effect", "difference"), math.nan))
        row.update(dict.fromkeys(("ci_low", "ci_high"), math.nan))
    else:
        row["method"] = test.method
        low, high = test.ci if test.ci is not None else (math.nan, math.nan)
        row.update(
            p=test.p,
            least_p=test.smallest_p,
            effect=test.effect,
            difference=test.difference,
            ci_low=low,
            ci_high=high,
        )
    row["welch_p"] = _welch_p(keyed, comparison.pair, measure)
    return row


def _with_verdicts(frame: pd.DataFrame, tests: list[RankTest | None]) -> pd.DataFrame:
    """``frame`` with each finding's Holm-adjusted p (the table is one family) beside its
    p, and its verdict after the correction."""
    adjusted = holm(frame["p"].tolist())
    verdicts = [
        "not computed" if test is None else verdict(test, p)
        for test, p in zip(tests, adjusted, strict=True)
    ]
    columns = list(frame.columns)
    frame = frame.assign(p_holm=adjusted, verdict=verdicts)
    at = columns.index("p") + 1
    columns[at:at] = ["p_holm"]
    columns.insert(columns.index("welch_p"), "verdict")
    frame = frame[columns]
    return frame


def _welch_p(keyed: pd.DataFrame, pair: tuple[str, str], measure: str | None) -> float:
    if measure is None:
        return math.nan
    groups = [
        keyed.loc[keyed["experiment"] == name, measure].astype(float).dropna().tolist()
        for name in pair
    ]
    return float(welch_test(groups[0], groups[1], pair).p)
