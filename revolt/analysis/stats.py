"""Statistics behind the figures and tables: pure functions of frames and arrays."""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats as scipy_stats
from statsmodels.stats.multitest import multipletests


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


# --- Statistics whose unit is the repetition ----------------------------------------------

#: Rearrangements a permutation test enumerates in full (10 against 10 repetitions are
#: 184,756 splits, 10 pairs 1,024 sign patterns); beyond this it draws RESAMPLES.
EXHAUSTIVE = 1_000_000
RESAMPLES = 9_999
CONFIDENCE = 0.95
#: The level a family's Holm-adjusted p must be under for a finding to hold.
ALPHA = 0.05


@dataclass(frozen=True)
class RankTest:
    """A rank test between two experiments' per-repetition values, with effect and CI.

    Every figure reads the first group against the second. ``effect`` is ``effect_name``:
    for independent repetitions the Vargha-Delaney A12, the chance that a repetition of the
    first group has the higher value than one of the second (ties count half; 0.5 is no
    effect); for paired repetitions the matched-pairs rank-biserial correlation, from -1
    (every pair lower in the first) to 1 (every pair higher), with ``moved`` the pairs
    whose first value is higher, lower and equal. ``difference`` is the first minus the
    second, as the mean over repetitions (paired: the mean of the paired differences), and
    ``ci`` its percentile bootstrap interval over repetitions (None when a group has fewer
    than two repetitions; ``notes`` then says so). ``smallest_p`` is the least p the test
    can reach with these numbers of repetitions, whatever the data.
    """

    test: str
    paired: bool
    statistic: float
    p: float
    method: str
    effect: float
    effect_name: str
    difference: float
    ci: tuple[float, float] | None
    n: tuple[int, int]
    smallest_p: float
    seed: int
    notes: tuple[str, ...] = ()
    moved: tuple[int, int, int] | None = None


A12 = "A12"
RANK_BISERIAL = "rank-biserial r"


def a12_effect(a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray) -> float:
    """Vargha-Delaney A12 of ``a`` over ``b``, from the Mann-Whitney U of ``a``."""
    u = scipy_stats.mannwhitneyu(a, b, method="asymptotic").statistic
    return float(u) / (len(a) * len(b))


def rank_biserial(a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray) -> float:
    """The matched-pairs rank-biserial correlation of ``a`` over ``b`` (pairs a[i], b[i]).

    The signed-rank sums of the non-zero differences (tied magnitudes share their mean
    rank), ``(T+ - T-) / (T+ + T-)``: 1 when every pair that moves moves up, 0 when no
    pair moves or ups and downs balance.
    """
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    d = d[d != 0]
    if not len(d):
        return 0.0
    ranks = scipy_stats.rankdata(np.abs(d))
    up, down = float(ranks[d > 0].sum()), float(ranks[d < 0].sum())
    return (up - down) / (up + down)


def moved_pairs(
    a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray
) -> tuple[int, int, int]:
    """How many pairs have the first value higher, lower and equal."""
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    return int((d > 0).sum()), int((d < 0).sum()), int((d == 0).sum())


def rank_test(a: Sequence[float], b: Sequence[float], *, paired: bool, seed: int) -> RankTest:
    """Wilcoxon signed-rank (``paired``: a[i] and b[i] share a seed) or Mann-Whitney U.

    The p-value is exact where it can be: scipy's exact null distribution when there are
    no ties, else a permutation test over every rearrangement when there are at most
    :data:`EXHAUSTIVE`, else over :data:`RESAMPLES` drawn from ``seed``. Both groups need
    at least one value (the caller says why when one has none).
    """
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if paired and len(x) != len(y):
        raise ValueError(f"paired samples of different lengths ({len(x)}, {len(y)})")
    if not len(x) or not len(y):
        raise ValueError("a rank test needs a value in each group")
    rng = np.random.default_rng(seed)
    # Two-sided, the most extreme arrangement of n signs or of m + n ranks is one of two.
    if paired:
        name, (statistic, p, method) = "Wilcoxon signed-rank", _wilcoxon(x, y, rng)
        smallest = 2.0 / 2.0 ** len(x)
        effect, effect_name, moved = rank_biserial(x, y), RANK_BISERIAL, moved_pairs(x, y)
    else:
        name, (statistic, p, method) = "Mann-Whitney U", _mann_whitney(x, y, rng)
        smallest = 2.0 / math.comb(len(x) + len(y), len(x))
        effect, effect_name, moved = a12_effect(x, y), A12, None
    difference, ci, notes = _bootstrap(x, y, paired, rng)
    return RankTest(
        test=name,
        paired=paired,
        statistic=statistic,
        p=p,
        method=method,
        effect=effect,
        effect_name=effect_name,
        difference=difference,
        ci=ci,
        n=(len(x), len(y)),
        smallest_p=min(1.0, smallest),
        seed=seed,
        notes=notes,
        moved=moved,
    )


def holm(p: Sequence[float]) -> list[float]:
    """Holm-adjusted p of one family of tests (statsmodels); a NaN (a test not computed)
    stays NaN and does not count in the family."""
    values = np.asarray(p, dtype=float)
    adjusted = np.full(len(values), math.nan)
    present = ~np.isnan(values)
    if present.any():
        adjusted[present] = multipletests(values[present], alpha=ALPHA, method="holm")[1]
    return [float(v) for v in adjusted]


def verdict(test: RankTest, p_holm: float) -> str:
    """What a test in its family supports, in words.

    A test whose least possible p is above :data:`ALPHA` supports no claim either way; a
    finding holds when its Holm-adjusted p is below it (said to rest on the floor when the
    raw p is the least these repetitions can give); otherwise there is no evidence of a
    difference, and the CI of the difference says how large one could be.
    """
    if test.smallest_p > ALPHA:
        return f"cannot tell: {_counted(test)} cannot give p below {test.smallest_p:.3g}"
    if p_holm < ALPHA:
        floor = math.isclose(test.p, test.smallest_p, rel_tol=1e-9)
        return "holds, at the least p these repetitions can give" if floor else "holds"
    if test.ci is None:
        return "no evidence of a difference"
    low, high = test.ci
    return f"no evidence of a difference (CI of the difference [{low:.3g}, {high:.3g}])"


def _counted(test: RankTest) -> str:
    if test.paired:
        return f"{test.n[0]} pairs"
    return f"{test.n[0]} and {test.n[1]} repetitions"


def _permutation(count: int, rng: np.random.Generator) -> tuple[Any, str]:
    """scipy's permutation method for ``count`` possible rearrangements, and its label."""
    if count <= EXHAUSTIVE:
        return scipy_stats.PermutationMethod(n_resamples=EXHAUSTIVE), "exact permutation (ties)"
    method = scipy_stats.PermutationMethod(n_resamples=RESAMPLES, rng=rng)
    return method, f"permutation, {RESAMPLES} resamples (ties)"


def _mann_whitney(
    x: np.ndarray, y: np.ndarray, rng: np.random.Generator
) -> tuple[float, float, str]:
    pooled = np.concatenate([x, y])
    if len(np.unique(pooled)) == len(pooled):
        method: Any = "exact"
        label = "exact"
    elif min(len(x), len(y)) < 2:
        # A permutation test needs two values a group; one against one can only give 1.
        method, label = "exact", "exact, ties not corrected"
    else:  # scipy's exact distribution assumes no ties
        method, label = _permutation(math.comb(len(pooled), len(x)), rng)
    result = scipy_stats.mannwhitneyu(x, y, method=method)
    return float(result.statistic), float(result.pvalue), label


def _wilcoxon(x: np.ndarray, y: np.ndarray, rng: np.random.Generator) -> tuple[float, float, str]:
    d = x - y
    if not np.any(d):
        # scipy has no test to run on all-zero differences: there is no difference at all.
        return 0.0, 1.0, "every pair equal"
    magnitudes = np.abs(d[d != 0])
    if np.all(d != 0) and len(np.unique(magnitudes)) == len(magnitudes):
        method: Any = "exact"
        label = "exact"
    else:  # zeros or tied differences change the null distribution
        method, label = _permutation(2 ** len(d), rng)
    result = scipy_stats.wilcoxon(x, y, method=method)
    return float(result.statistic), float(result.pvalue), label


def _bootstrap(
    x: np.ndarray, y: np.ndarray, paired: bool, rng: np.random.Generator
) -> tuple[float, tuple[float, float] | None, tuple[str, ...]]:
    """The mean difference x - y and its percentile bootstrap CI over repetitions."""
    if paired:
        d = x - y
        difference = float(np.mean(d))
        if len(d) < 2:
            return difference, None, ("no bootstrap CI from a single pair of repetitions",)
        result = scipy_stats.bootstrap(
            (d,),
            np.mean,
            n_resamples=RESAMPLES,
            method="percentile",
            confidence_level=CONFIDENCE,
            rng=rng,
        )
    else:
        difference = float(np.mean(x) - np.mean(y))
        if min(len(x), len(y)) < 2:
            return difference, None, ("no bootstrap CI: a group has a single repetition",)
        result = scipy_stats.bootstrap(
            (x, y),
            _mean_difference,
            n_resamples=RESAMPLES,
            method="percentile",
            confidence_level=CONFIDENCE,
            rng=rng,
        )
    low, high = result.confidence_interval
    return difference, (float(low), float(high)), ()


def _mean_difference(x: np.ndarray, y: np.ndarray, axis: int = -1) -> Any:
    return np.mean(x, axis=axis) - np.mean(y, axis=axis)
