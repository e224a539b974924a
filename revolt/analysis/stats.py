"""Statistics behind the figures and tables: pure functions of frames and arrays."""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats as scipy_stats


def quartile_summary(frame: pd.DataFrame, value: str, by: Sequence[str]) -> pd.DataFrame:
    """Median, 1st and 3rd quartile and count of ``value`` per group of ``by``.

    Quartiles use linear interpolation between order statistics (pandas' and numpy's
    default), so they agree with ``numpy.percentile``. Missing values are left out.
    """
    grouped = frame.groupby(list(by), sort=True)[value]
    summary = pd.DataFrame(
        {
            "median": grouped.median(),
            "q1": grouped.quantile(0.25),
            "q3": grouped.quantile(0.75),
            "n": grouped.count(),
        }
    )
    return summary.reset_index()


@dataclass(frozen=True)
class WelchResult:
    """Welch's t-test between two groups; ``p`` is NaN when ``note`` says why."""

    t: float
    p: float
    note: str | None = None


def welch_test(a: Sequence[float], b: Sequence[float], names: tuple[str, str]) -> WelchResult:
    """Welch's unequal-variance t-test of ``a`` against ``b``.

    A group with fewer than two values has no variance, so the test is undefined: the
    result is NaN with a note naming the group rather than scipy's warning.
    """
    small = [name for name, group in zip(names, (a, b), strict=True) if len(group) < 2]
    if small:
        return WelchResult(math.nan, math.nan, f"fewer than 2 robots in {', '.join(small)}")
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    with warnings.catch_warnings():
        # A group of identical values (all robots with 10 joints) makes scipy warn about
        # precision; the result is still right, and the note below says what happened.
        warnings.simplefilter("ignore", RuntimeWarning)
        result = scipy_stats.ttest_ind(x, y, equal_var=False)
    t, p = float(result.statistic), float(result.pvalue)
    if math.isnan(p):
        return WelchResult(t, p, "both groups have zero variance")
    constant = [name for name, group in zip(names, (x, y), strict=True) if np.ptp(group) == 0]
    if constant:
        return WelchResult(t, p, f"no spread in {', '.join(constant)}")
    return WelchResult(t, p)
