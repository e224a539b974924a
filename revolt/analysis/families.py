"""Families of repetition-level tests, as the studies report them: one row per test, the
Holm-adjusted p of its family beside the raw p, and the verdict after the correction.

A study (the factorial, the window, the engines' transfer) compares many per-repetition
values; each group of comparisons that answers one question is a family, and a finding
holds only if it survives its family's correction. Pure functions of plain lists and
frames: the studies gather the values, these functions test and word them.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence

import pandas as pd

from revolt.analysis.stats import RankTest, holm, rank_test, verdict

__all__ = ["adjust", "listed", "markdown", "slug", "test_row"]


def test_row(
    family: str,
    what: str,
    comparison: str,
    first: Sequence[float],
    second: Sequence[float],
    *,
    paired: bool,
    seed: int,
) -> dict[str, object]:
    """One comparison of ``first`` against ``second`` (per-repetition values) as a row.

    A comparison whose group has no value is kept, with its test "not computed", so the
    table shows what could not be tested; it does not count in its family.
    """
    row: dict[str, object] = {
        "family": family,
        "value": what,
        "comparison": comparison,
        "first": listed(first),
        "second": listed(second),
    }
    if not len(first) or not len(second):
        return {**row, "test": "not computed: a group has no repetition", "p": math.nan}
    return {**row, **_figures(rank_test(list(first), list(second), paired=paired, seed=seed))}


def _figures(result: RankTest) -> dict[str, object]:
    low, high = result.ci if result.ci is not None else (math.nan, math.nan)
    moved = "" if result.moved is None else "{}/{}/{}".format(*result.moved)
    return {
        "test": result.test,
        "method": result.method,
        "n": f"{result.n[0]}+{result.n[1]}",
        "p": result.p,
        "least_p": result.smallest_p,
        "effect_name": result.effect_name,
        "effect": result.effect,
        "up_down_equal": moved,
        "difference": result.difference,
        "ci_low": low,
        "ci_high": high,
        "_test": result,
    }


def adjust(rows: Sequence[dict[str, object]]) -> pd.DataFrame:
    """The rows as a frame with ``p_holm`` (Holm over each ``family``) after ``p``, a
    ``verdict`` per test, and first an ``id`` made of the family, the value and the
    comparison (what a page quotes a test by)."""
    frame = pd.DataFrame(list(rows))
    parts = zip(frame["family"], frame["value"], frame["comparison"], strict=True)
    ids = [slug(f"{f} {v} {c}") for f, v, c in parts]
    if len(set(ids)) != len(ids):
        raise ValueError("two tests of one family compare the same thing")
    frame.insert(0, "id", ids)
    if "_test" not in frame:
        frame["_test"] = None
    frame["p_holm"] = math.nan
    for _, members in frame.groupby("family", sort=False):
        frame.loc[members.index, "p_holm"] = holm(members["p"].astype(float).tolist())
    frame["verdict"] = [
        "not computed" if not isinstance(test, RankTest) else verdict(test, float(p))
        for test, p in zip(frame["_test"], frame["p_holm"], strict=True)
    ]
    columns = [c for c in frame.columns if c not in ("_test", "p_holm", "verdict")]
    at = columns.index("p") + 1
    columns[at:at] = ["p_holm"]
    return frame[[*columns, "verdict"]]


def slug(text: str) -> str:
    """``text`` as an id: lower case, every run of other characters than letters, digits
    and ``_`` one ``-`` (a dot would split a quoted path)."""
    return re.sub(r"[^a-z0-9_]+", "-", text.lower()).strip("-")


def listed(values: Sequence[float]) -> str:
    """Per-repetition values as one cell, to 3 significant digits."""
    return ", ".join(f"{v:.3g}" for v in values)


def markdown(frame: pd.DataFrame) -> str:
    """``frame`` as a Markdown table, numbers to 3 significant digits, NaN as "-"."""

    def cell(value: object) -> str:
        if isinstance(value, float):
            return "-" if math.isnan(value) else f"{value:.3g}"
        return str(value)

    lines = ["| " + " | ".join(map(str, frame.columns)) + " |", "|" + "---|" * len(frame.columns)]
    lines += [
        "| " + " | ".join(cell(v) for v in row) + " |" for row in frame.itertuples(index=False)
    ]
    return "\n".join(lines)
