"""The paper's tables (and a per-generation summary) as functions of the analysis frames."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import pandas as pd

from revolt.analysis.data import AnalysisData, final_generation, require_experiments, require_pair
from revolt.analysis.empty import empty_joints_notes, empty_threshold_notes
from revolt.analysis.lineage import lineage_table_frame
from revolt.analysis.repetitions import (
    RepetitionComparison,
    clone_warning,
    compare_repetitions,
    distinct_counts,
    identities,
    pairing,
    per_repetition,
)
from revolt.analysis.stats import WelchResult, quartile_summary, welch_test
from revolt.errors import UsageError

DEFAULT_JOINTS = 9  # the paper's Table 2 looks at robots with nine joints
SUMMARY_MEASURES = ("speed", "remaining_charge", "balance", "joints")


@dataclass(frozen=True)
class TableOptions:
    """Choices a table may use; the defaults follow the paper."""

    threshold: float = 7.0
    joints: int = DEFAULT_JOINTS
    generation: int | None = None
    robot: str | None = None  # lineage: this robot instead of each experiment's best
    # Table 2's caption says "over 8 joints", its text "9 joints": with ``min_joints`` the
    # table takes every robot with at least that many joints instead of exactly ``joints``.
    min_joints: int | None = None
    # Where the threshold came from when it was not given in cm/s ("the 0.9 quantile ...").
    threshold_basis: str | None = None
    seed: int = 0  # the bootstrap's and the permutation tests' random stream


@dataclass(frozen=True)
class Table:
    """A table's rows, its tests and notes.

    ``welch`` is the paper's robot-level test between the two groups; ``repetitions`` has
    one row per experiment and repetition and ``comparison`` the rank test on them, the
    test whose unit is the repetition.
    """

    name: str
    title: str
    frame: pd.DataFrame
    welch: WelchResult | None = None
    notes: tuple[str, ...] = ()
    repetitions: pd.DataFrame | None = None
    comparison: RepetitionComparison | None = None
    legend: tuple[str, ...] = ()  # what the columns mean, printed beneath the tables

    def flat(self) -> pd.DataFrame:
        """The rows with the tests' results repeated on each row (for CSV)."""
        frame = self.frame.copy()
        if self.welch is not None:
            frame["welch_t"] = self.welch.t
            frame["welch_p"] = self.welch.p
        if self.comparison is not None and self.comparison.test is not None:
            for key, value in comparison_fields(self.comparison).items():
                frame[key] = value
        return frame


def comparison_fields(comparison: RepetitionComparison) -> dict[str, Any]:
    """The repetition-level test as flat fields (CSV columns, JSON)."""
    test = comparison.test
    fields: dict[str, Any] = {"rep_of": comparison.of, "rep_pairing": comparison.pairing}
    if test is None:
        return {**fields, "rep_missing": comparison.missing}
    low, high = test.ci if test.ci is not None else (None, None)
    return {
        **fields,
        "rep_test": test.test,
        "rep_n": f"{test.n[0]}+{test.n[1]}",
        "rep_statistic": test.statistic,
        "rep_p": test.p,
        "rep_method": test.method,
        "rep_smallest_p": test.smallest_p,
        "rep_a12": test.a12,
        "rep_difference": test.difference,
        "rep_ci_low": low,
        "rep_ci_high": high,
        "rep_seed": test.seed,
    }


def _group_table(
    name: str,
    title: str,
    data: AnalysisData,
    groups: tuple[pd.DataFrame, pd.DataFrame],
    value: str,
    options: TableOptions,
) -> Table:
    """Robot-level rows (the paper's) and per-repetition rows of ``value`` in ``chosen``.

    ``groups`` is the final generation and the robots chosen from it.
    """
    final, chosen = groups
    pair = require_pair(data, f"table {name}")
    keyed = identities(data, chosen)
    values = [keyed.loc[keyed["experiment"] == exp, value].astype(float).dropna() for exp in pair]
    counts = [distinct_counts(keyed, exp) for exp in pair]
    frame = pd.DataFrame(
        {
            "experiment": list(pair),
            "robots": [c["robots"] for c in counts],
            "genotypes": [c["genotypes"] for c in counts],
            "outcomes": [c["outcomes"] for c in counts],
            f"mean_{value}": [g.mean() for g in values],
            # Sample SD (n - 1), as a reader of the paper's table would compute it.
            f"sd_{value}": [g.std(ddof=1) for g in values],
        }
    )
    # When the test is undefined, welch.note says why; renderers print it with the p-value.
    welch = welch_test(values[0].tolist(), values[1].tolist(), pair)
    threshold = options.threshold if value == "speed" else None
    summary = per_repetition(final, keyed, value, threshold)
    comparison = compare_repetitions(
        summary, "median", pair, pairing(data, pair), options.seed, what=f"median {value}"
    )
    warning = clone_warning(keyed, pair)
    notes = (f"warning: {warning}",) if warning else ()
    faster = f", faster: the share of them faster than {threshold_text(options)}"
    legend = (
        "genotypes, outcomes: how many distinct genotypes and distinct outcomes (every "
        "measure equal) the robots are",
        f"Per repetition: robots chosen, share: of the repetition's final robots, median, "
        f"mean: of the chosen robots' {value}{faster if threshold is not None else ''}, bodies: "
        "distinct developed bodies among them",
    )
    return Table(name, title, frame, welch, notes, summary, comparison, legend)


def threshold_text(options: TableOptions) -> str:
    """The threshold as a title says it: cm/s, and where it came from."""
    basis = f" ({options.threshold_basis})" if options.threshold_basis else ""
    return f"{options.threshold:.4g} cm/s{basis}"


def speed_threshold_table(data: AnalysisData, options: TableOptions) -> Table:
    """Robots faster than the threshold in the final generation: joints per experiment."""
    pair = require_pair(data, "table speed-threshold")
    final = final_generation(data, options.generation)
    fast = final[final["speed"] > options.threshold]
    title = f"Joints of final-generation robots faster than {threshold_text(options)}"
    table = _group_table("speed-threshold", title, data, (final, fast), "joints", options)
    return _with_notes(table, empty_threshold_notes(final, fast, pair, options.threshold))


def joints_table(data: AnalysisData, options: TableOptions) -> Table:
    """Final-generation robots with ``options.joints`` joints (or at least
    ``options.min_joints``): their speed. The title says which rule was used."""
    pair = require_pair(data, "table joints")
    final = final_generation(data, options.generation)
    if options.min_joints is not None:
        chosen = final[final["joints"] >= options.min_joints]
        which = f"at least {options.min_joints} joints"
    else:
        chosen = final[final["joints"] == options.joints]
        which = f"exactly {options.joints} joints"
    title = f"Speed (cm/s) of final-generation robots with {which}"
    table = _group_table("joints", title, data, (final, chosen), "speed", options)
    return _with_notes(table, empty_joints_notes(final, chosen, pair, which))


def _with_notes(table: Table, notes: Sequence[str]) -> Table:
    return replace(table, notes=(*notes, *table.notes))


def summary_table(data: AnalysisData, options: TableOptions) -> Table:
    """Median and quartiles of speed, charge, balance and joints per experiment and generation."""
    require_experiments(data, "table summary")
    by = ["experiment", "generation"]
    frame: pd.DataFrame | None = None
    for measure in SUMMARY_MEASURES:
        part = quartile_summary(data.population, measure, by).drop(columns="n")
        part = part.rename(columns={c: f"{measure}_{c}" for c in ("median", "q1", "q3")})
        frame = part if frame is None else frame.merge(part, on=by)
    assert frame is not None  # SUMMARY_MEASURES is not empty
    counts = data.population.groupby(by, sort=True).size().rename("robots").reset_index()
    frame = counts.merge(frame, on=by)
    return Table("summary", "Per-generation median and quartiles", frame)


def lineage_table(data: AnalysisData, options: TableOptions) -> Table:
    """The births along the best final robot's line of descent: operator and body change."""
    frame, notes = lineage_table_frame(data, options.robot)
    title = "Line of descent: how each ancestor was made, and whether its body changed"
    return Table("lineage", title, frame, notes=notes)


def findings_table(data: AnalysisData, options: TableOptions) -> Table:
    """Each of the paper's findings tested on the repetitions (see analysis.findings)."""
    from revolt.analysis.findings import findings_table as build  # builds on this module

    return build(data, options)


TableFunction = Callable[[AnalysisData, TableOptions], Table]

TABLES: Mapping[str, TableFunction] = {
    "speed-threshold": speed_threshold_table,
    "joints": joints_table,
    "findings": findings_table,
    "summary": summary_table,
    "lineage": lineage_table,
}
#: The tables made from one generation (the final one, or ``TableOptions.generation``);
#: ``summary`` has a row for every generation.
GENERATION_TABLES = ("speed-threshold", "joints", "findings")


def make_table(name: str, data: AnalysisData, options: TableOptions | None = None) -> Table:
    """Build the table called ``name`` (one of :data:`TABLES`)."""
    if name not in TABLES:
        raise UsageError(f"unknown table {name} (choose from {', '.join(TABLES)})")
    return TABLES[name](data, options or TableOptions())
