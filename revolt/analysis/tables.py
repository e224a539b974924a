"""The paper's tables (and a per-generation summary) as functions of the analysis frames."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import pandas as pd

from revolt.analysis.data import AnalysisData, final_generation, require_experiments, require_pair
from revolt.analysis.lineage import lineage_table_frame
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


@dataclass(frozen=True)
class Table:
    """A table's rows, the Welch test between its two groups if it has one, and notes."""

    name: str
    title: str
    frame: pd.DataFrame
    welch: WelchResult | None = None
    notes: tuple[str, ...] = ()

    def flat(self) -> pd.DataFrame:
        """The rows with the test's t and p repeated on each row (for CSV)."""
        frame = self.frame.copy()
        if self.welch is not None:
            frame["welch_t"] = self.welch.t
            frame["welch_p"] = self.welch.p
        return frame


def _group_table(
    name: str, title: str, rows: pd.DataFrame, value: str, pair: tuple[str, str]
) -> Table:
    groups = [rows.loc[rows["experiment"] == exp, value].astype(float).dropna() for exp in pair]
    frame = pd.DataFrame(
        {
            "experiment": list(pair),
            "robots": [len(g) for g in groups],
            f"mean_{value}": [g.mean() for g in groups],
            # Sample SD (n - 1), as a reader of the paper's table would compute it.
            f"sd_{value}": [g.std(ddof=1) for g in groups],
        }
    )
    # When the test is undefined, welch.note says why; renderers print it with the p-value.
    welch = welch_test(groups[0].tolist(), groups[1].tolist(), pair)
    return Table(name, title, frame, welch)


def speed_threshold_table(data: AnalysisData, options: TableOptions) -> Table:
    """Robots faster than the threshold in the final generation: joints per experiment."""
    pair = require_pair(data, "table speed-threshold")
    final = final_generation(data, options.generation)
    fast = final[final["speed"] > options.threshold]
    title = f"Joints of final-generation robots faster than {options.threshold:g} cm/s"
    return _group_table("speed-threshold", title, fast, "joints", pair)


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
    return _group_table("joints", title, chosen, "speed", pair)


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
    "summary": summary_table,
    "lineage": lineage_table,
}
#: The tables made from one generation (the final one, or ``TableOptions.generation``);
#: ``summary`` has a row for every generation.
GENERATION_TABLES = ("speed-threshold", "joints")


def make_table(name: str, data: AnalysisData, options: TableOptions | None = None) -> Table:
    """Build the table called ``name`` (one of :data:`TABLES`)."""
    if name not in TABLES:
        raise UsageError(f"unknown table {name} (choose from {', '.join(TABLES)})")
    return TABLES[name](data, options or TableOptions())
