"""The paper's tables (and a per-generation summary) as functions of the analysis frames."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace

import pandas as pd

from revolt.analysis.data import AnalysisData, final_generation, require_experiments, require_pair
from revolt.analysis.empty import empty_joints_notes, empty_threshold_notes
from revolt.analysis.findings import findings_table
from revolt.analysis.lineage import lineage_table_frame
from revolt.analysis.repetitions import (
    clone_warning,
    compare_repetitions,
    distinct_counts,
    identities,
    pairing,
    per_repetition,
)
from revolt.analysis.stats import quartile_summary, welch_test
from revolt.analysis.table_base import (
    DEFAULT_JOINTS,
    Table,
    TableOptions,
    comparison_fields,
    passing_threshold,
    threshold_text,
)
from revolt.analysis.terrain import objective_title
from revolt.errors import UsageError

__all__ = [
    "DEFAULT_JOINTS",
    "GENERATION_TABLES",
    "TABLES",
    "Table",
    "TableOptions",
    "comparison_fields",
    "findings_table",
    "joints_table",
    "lineage_table",
    "make_table",
    "speed_threshold_table",
    "summary_table",
    "threshold_text",
]

SUMMARY_MEASURES = ("speed", "remaining_charge", "balance", "joints")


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
    faster = f", faster: the share of them {passing_threshold(options)}"
    legend = (
        "genotypes, outcomes: how many distinct genotypes and distinct outcomes (every "
        "measure equal) the robots are",
        f"Per repetition: robots chosen, share: of the repetition's final robots, median, "
        f"mean: of the chosen robots' {value}{faster if threshold is not None else ''}, bodies: "
        "distinct developed bodies among them",
    )
    return Table(name, title, frame, welch, notes, summary, comparison, legend)


def speed_threshold_table(data: AnalysisData, options: TableOptions) -> Table:
    """Robots faster than the threshold in the final generation: joints per experiment."""
    pair = require_pair(data, "table speed-threshold")
    final = final_generation(data, options.generation)
    fast = final[final["speed"] > options.threshold]
    title = f"Joints of final-generation robots {passing_threshold(options)}"
    table = _group_table("speed-threshold", title, data, (final, fast), "joints", options)
    scale = (options.threshold_start, options.threshold_unit)
    return _with_notes(table, empty_threshold_notes(final, fast, pair, options.threshold, scale))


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
    title = f"{objective_title(data)} of final-generation robots with {which}"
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
