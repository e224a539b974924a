"""What every table is: its options, its rows and tests, and the text tables share.

The tables themselves (:mod:`revolt.analysis.tables`, :mod:`revolt.analysis.findings`)
build on this module, so neither needs the other to say what a table is.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import pandas as pd

from revolt.analysis.repetitions import RepetitionComparison
from revolt.analysis.stats import WelchResult
from revolt.analysis.threshold import objective_text, passing_text

DEFAULT_JOINTS = 9  # the paper's Table 2 looks at robots with nine joints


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
    # Where the threshold came from when it was not given as a number ("the 0.9 quantile").
    threshold_basis: str | None = None
    seed: int = 0  # the bootstrap's and the permutation tests' random stream
    # How it reads in the task's unit (revolt.analysis.threshold.Threshold): for target
    # experiments the start's distance to the target (cm), else the objective's unit.
    threshold_start: float | None = None
    threshold_unit: str = "cm/s"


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
        "rep_effect": test.effect,
        "rep_effect_name": test.effect_name,
        "rep_difference": test.difference,
        "rep_ci_low": low,
        "rep_ci_high": high,
        "rep_seed": test.seed,
    }


def threshold_text(options: TableOptions) -> str:
    """The threshold as a title says it, in the task's unit, and where it came from."""
    basis = f" ({options.threshold_basis})" if options.threshold_basis else ""
    value, start, unit = options.threshold, options.threshold_start, options.threshold_unit
    return objective_text(value, start, unit) + basis


def passing_threshold(options: TableOptions) -> str:
    """What a robot past the threshold does (``faster than 7 cm/s``), and the basis."""
    basis = f" ({options.threshold_basis})" if options.threshold_basis else ""
    value, start, unit = options.threshold, options.threshold_start, options.threshold_unit
    return passing_text(value, start, unit) + basis
